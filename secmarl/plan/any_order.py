"""The fast planner over robust steps only (``crossing="any-order"``).

A plan is secure for every order of its crossings iff every step is robust
(:func:`secmarl.security.crossing.step_is_robust`, where the definition and its argument live).
:class:`RobustModel` is the fast planner's product model with full synchronous steps instead of
micro-moves, so the intermediate states are known when a step is generated, and only robust
steps kept; the searches and bounds of :mod:`secmarl.plan.astar` are unchanged, so the plan is
Algorithm 1's optimum on the robust secure graph, i.e. optimal among robust plans.
"""

from __future__ import annotations

import itertools

from secmarl.plan.product_model import _Model
from secmarl.security.crossing import step_is_robust

__all__ = ["RobustModel"]


class RobustModel(_Model):
    """The fast planner's model with full robust steps (every node is at level 0)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._robust: dict[tuple[int, int], bool] = {}

    def _step_ok(self, code: int, code2: int) -> bool:
        key = (code, code2)
        out = self._robust.get(key)
        if out is None:
            out = not self.type_b or step_is_robust(
                self._type_b_ok, self.real_of(code), self.real_of(code2)
            )
            self._robust[key] = out
        return out

    def successors(self, node: tuple, relation: bool) -> list[tuple[tuple, float]]:
        _, s, code, copies = node
        real = self.real_of(code)
        post = self.rpost if relation else self.post
        res = []
        for moves in itertools.product(*(self.succ[i][r] for i, r in enumerate(real))):
            if self.type_a:
                c2 = []
                for i, (r2, _) in enumerate(moves):
                    x = post(i, copies[i], r2)
                    if not x:
                        break
                    c2.append(x)
                else:
                    c2 = tuple(c2)
                if not isinstance(c2, tuple):
                    continue
            else:
                c2 = copies
            code2 = sum(r2 * st for (r2, _), st in zip(moves, self.stride, strict=True))
            lid = self.full_info(code2)
            if lid < 0 or not self._step_ok(code, code2):
                continue
            w = sum(wt for _, wt in moves)
            for s2 in self.delta(s, lid):
                res.append(((0, s2, code2, c2), w))
        self.edges += len(res)
        return res

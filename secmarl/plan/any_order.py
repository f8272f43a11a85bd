"""Asynchrony-robust security (``crossing="any-order"``): the plan survives any crossing order.

Definition 7's global transitions switch all agents at the same instant.  Real agents cross
their facets one after the other, in an order nobody controls, and the intruder sees each
crossing as it happens.  A global step ``q -> q'`` with crossing agents ``D = {i : q_i != q'_i}``
passes, for an order of ``D`` (ties allowed), through the states ``q[S]`` (agents of ``S``
already in ``q'``, the others still in ``q``) for the sets ``S`` of a chain from ``{}`` to
``D``; over all orders these are exactly the ``q[S]`` with ``S`` a subset of ``D``.  A step is
**robust** iff

* (Type-B) every ``q[S]``, ``S`` a subset of ``D``, is Type-B secure (Def. 6), and
* (Type-A) for every order the copy can cross so that every intermediate observation matches
  and no agent is secret in both runs.  Observations are per agent and the copy is the
  intruder's hypothesis, so the copy of agent ``i`` crosses at the instant the real agent ``i``
  crosses (or at any instant if the real one stays): its intermediate pairs are the step's end
  pairs ``(q_i, c_i)`` and ``(q'_i, c'_i)``, already checked.  Type-A adds no condition.

A plan is robust iff all its steps are.  The robust planner searches the secure product over the
robust steps only (full synchronous steps instead of micro-moves, so the intermediate states are
known when a step is generated), with the fast planner's searches and bounds unchanged: the plan
is Algorithm 1's optimum on the robust secure graph, i.e. optimal among robust plans.
"""

from __future__ import annotations

import itertools

from secmarl._fast import _Model

__all__ = ["RobustModel", "step_is_robust", "CROSSINGS"]

CROSSINGS = ("synchronous", "any-order")


def step_is_robust(type_b_ok, q, q2) -> bool:
    """Whether every intermediate state ``q[S]`` of the step ``q -> q2`` passes ``type_b_ok``."""
    moving = [i for i in range(len(q)) if q[i] != q2[i]]
    for k in range(1, len(moving)):  # S = {} and S = D are the step's ends
        for sub in itertools.combinations(moving, k):
            mid = list(q)
            for i in sub:
                mid[i] = q2[i]
            if not type_b_ok(mid):
                return False
    return True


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

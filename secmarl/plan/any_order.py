"""The fast planner's search for plans secure for every crossing order (``crossing="any-order"``).

The model is :mod:`secmarl.security.crossing`: every fine run (each step replaced by any order
of its crossings, independently at every occurrence) must be Type-A/B secure.
:class:`RobustModel` is the fast planner's product model with full synchronous steps instead of
micro-moves (both ends of a step, hence its intermediate samples, are known when it is
generated), and :meth:`RobustModel.search` the fast planner's two A* searches
(:mod:`secmarl.plan.kernel_python`) on richer nodes:

* prefix node ``(s, code, copies, fams)``: per agent the copy set ``C`` of the synchronous run
  (the plan's own copy, Definitions 8-9, as in the synchronous planner) and the family ``F``
  (antichain of minimal copy sets) reached over all orders of the prefix's steps; a step whose
  family would hold the empty set, or whose intermediate states break Type-B, is not generated.
  A settled node is dominated by an earlier one with the same ``(s, code)`` whose sets contain
  its sets (``C``) and whose family covers its family (``F``, :func:`covers`);
* cycle node ``(s, code, rels, lams)``: per agent the synchronous relation (start copy ->
  copies, as in the synchronous cycle search) and the antichain of relations of all fine runs
  of the cycle so far.  It closes at the accepting node ``a`` when a start copy of every agent
  is back (the plan's copy lasso) and iterating the lap's relations from ``a``'s family never
  empties a set (:func:`closure_ok`): every fine run of every lap is then Type-A secure.

The bounds are the fast planner's; the result is the cheapest lasso of Algorithm 1's form with a
synchronous copy lasso that is secure for every order (the argument: ``docs/planning.md``).  The
budget (``--max-states``, ``--timeout``) is checked per settled node and every 256 candidate
steps of a node, whose number is the product of the agents' branchings.
"""

from __future__ import annotations

import itertools
import math

from secmarl.plan.kernel_python import _copy_of, _Found, cycle_astar, prefix_astar
from secmarl.plan.product_model import _bits, _Model
from secmarl.security.crossing import (
    apply,
    closure_ok,
    covers,
    family_image,
    relations_image,
    type_b_step_ok,
)
from secmarl.util.budget import current as current_budget

__all__ = ["RobustModel"]

_INF = math.inf


class RobustModel(_Model):
    """The fast planner's model with full steps, secure for every crossing order."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._secret = [w.secret for w in self.wts]
        self._robust_b: dict[tuple[int, int], bool] = {}
        self._clear()

    def _clear(self) -> None:
        self._fam: list[dict] = [{} for _ in range(self.M)]
        self._lam: list[dict] = [{} for _ in range(self.M)]
        self._posts = [self._post_of(i) for i in range(self.M)]

    def _post_of(self, i: int):
        return lambda mask, r: self.post(i, mask, r)

    def restrict_copies(self, masks) -> None:
        super().restrict_copies(masks)
        self._clear()

    # -- one step ---------------------------------------------------------------------------
    def _steps(self, code: int, guard, stage: str, size: int):
        """``(real, real2, code2, lid, n, w)`` of every step from ``code`` that passes Type-B
        at its end and (Type-B) at every intermediate state; ``n`` crossing agents.  The budget
        is checked every 256 candidates (``size`` plus the steps passed so far: states reached).
        """
        real = self.real_of(code)
        choices = itertools.product(*(self.succ[i][r] for i, r in enumerate(real)))
        passed = 0
        for k, moves in enumerate(choices):
            if guard is not None and k & 255 == 255:
                guard.check(stage, size + passed)
                guard.check_time(stage, size + passed)
            real2 = [r2 for r2, _ in moves]
            code2 = sum(r2 * st for r2, st in zip(real2, self.stride, strict=True))
            lid = self.full_info(code2)
            if lid < 0:
                continue
            if self.type_b and not self._b_ok(code, code2, real, real2):
                continue
            passed += 1
            n = sum(1 for a, b in zip(real, real2, strict=True) if a != b)
            yield real, real2, code2, lid, n, sum(w for _, w in moves)

    def _b_ok(self, code: int, code2: int, real, real2) -> bool:
        key = (code, code2)
        out = self._robust_b.get(key)
        if out is None:
            out = self._robust_b[key] = type_b_step_ok(self.obs, self._secret, real, real2)
        return out

    def family(self, i: int, fam: tuple[int, ...], r: int, r2: int, n: int):
        """Agent ``i``'s family after the step ``r -> r2`` (``None``: some order empties it)."""
        key = (fam, r, r2, n)
        cache = self._fam[i]
        if key not in cache:
            cache[key] = family_image(self._posts[i], fam, r, r2, n)
        return cache[key]

    def relations(self, i: int, lam: tuple, r: int, r2: int, n: int) -> tuple:
        """Agent ``i``'s antichain of fine-run relations after the step ``r -> r2``."""
        key = (lam, r, r2, n)
        cache = self._lam[i]
        out = cache.get(key)
        if out is None:
            out = cache[key] = relations_image(self._posts[i], lam, r, r2, n)
        return out

    def prefix_successors(self, node: tuple, guard=None, size: int = 0):
        s, code, copies, fams = node
        res = []
        for real, real2, code2, lid, n, w in self._steps(code, guard, "prefix search", size):
            if self.type_a:
                c2, f2 = [], []
                for i in range(self.M):
                    x = self.post(i, copies[i], real2[i])
                    f = self.family(i, fams[i], real[i], real2[i], n) if x else None
                    if f is None:
                        break
                    c2.append(x)
                    f2.append(f)
                else:
                    for s2 in self.delta(s, lid):
                        res.append(((s2, code2, tuple(c2), tuple(f2)), w))
                continue
            for s2 in self.delta(s, lid):
                res.append(((s2, code2, (), ()), w))
        self.edges += len(res)
        if guard is not None:
            guard.check("prefix search", size + len(res))
        return res

    def cycle_successors(self, node: tuple, dead, guard=None, size: int = 0):
        s, code, rels, lams = node
        res = []
        for real, real2, code2, lid, n, w in self._steps(code, guard, "suffix search", size):
            if self.type_a:
                r2s, l2s = [], []
                for i in range(self.M):
                    x = self.rpost(i, rels[i], real2[i])
                    lam = None if x is None else self.relations(i, lams[i], real[i], real2[i], n)
                    if lam is None or dead(i, lam):
                        break
                    r2s.append(x)
                    l2s.append(lam)
                else:
                    for s2 in self.delta(s, lid):
                        res.append(((s2, code2, tuple(r2s), tuple(l2s)), w))
                continue
            for s2 in self.delta(s, lid):
                res.append(((s2, code2, (), ()), w))
        self.edges += len(res)
        if guard is not None:
            guard.check("suffix search", size + len(res))
        return res

    # -- the searches -------------------------------------------------------------------------
    def search(self, init: list[tuple], beta: float) -> _Found:
        """The prefix A* with one cycle search per settled accepting node, as
        :func:`secmarl.plan.kernel_python.search_python` (``init``: :meth:`initial_nodes`)."""
        starts = sorted({(s, code, c, tuple((m,) for m in c)) for _, s, code, c in init})

        guard = current_budget()
        res = prefix_astar(
            starts,
            beta,
            self.stop_lb,
            hd=lambda v: self.to_accepting((0, v[0], v[1])),
            successors=lambda u, n: self.prefix_successors(u, guard, n),
            accepting=lambda u: u[0] in self.accepting,
            cycle_lower=lambda u: self.cycle_lower(u[0], self.real_of(u[1])),
            cycle=lambda u, budget: self._cycle(u, budget, guard),
            dominance=(lambda u: u[:2], lambda u: u, _dominates) if self.type_a else None,
        )
        n = len(res.dist)
        counts = dict(nodes=n, states=n, edges=self.edges, cycle_searches=res.searches)
        if res.best_a is None:
            return _Found(_INF, 0.0, [], 0.0, [], None, accepting_seen=res.accepting_seen, **counts)
        c_cost, cycle_codes, copy = res.best_cycle
        return _Found(
            cost=res.best,
            prefix_cost=res.dist[res.best_a],
            prefix_codes=[v[1] for v in res.chain()],
            suffix_cost=c_cost,
            cycle_codes=cycle_codes,
            copy=copy,
            accepting_seen=res.accepting_seen,
            **counts,
        )

    def _cycle(self, a: tuple, budget: float, guard):
        """Cheapest cycle (cost < budget) from the accepting prefix node ``a`` back to it that
        closes the synchronous copy and is secure for every order: ``(cost, codes, copy)``."""
        s_a, code_a, copies_a, fams_a = a
        target = self.real_of(code_a)
        if self.type_a:
            starts = [_bits(m) for m in copies_a]
            rels = tuple(tuple(1 << c for c in st) for st in starts)
            base = [self.allowed[i][r] for i, r in enumerate(target)]
            lams = tuple(
                ((tuple((1 << c) if b >> c & 1 else 0 for c in range(self.p))),) for b in base
            )
        else:
            starts, rels, lams = [], (), ()
        start = (s_a, code_a, rels, lams)
        dead_memo: dict[tuple[int, tuple], bool] = {}
        ok_memo: dict[tuple[int, tuple], bool] = {}

        def dead(i: int, lam: tuple) -> bool:  # some fine run already empties a start set
            key = (i, lam)
            out = dead_memo.get(key)
            if out is None:
                out = dead_memo[key] = any(not apply(r, x) for r in lam for x in fams_a[i])
            return out

        def closes(v: tuple) -> bool:
            if v[0] != s_a or v[1] != code_a:
                return False
            if not self.type_a:
                return True
            for rows, st in zip(v[2], starts, strict=True):
                if not any(rows[k] >> c & 1 for k, c in enumerate(st)):
                    return False
            for i, lam in enumerate(v[3]):
                key = (i, lam)
                if key not in ok_memo:
                    ok_memo[key] = closure_ok(fams_a[i], lam)
                if not ok_memo[key]:
                    return False
            return True

        tables = self.cycle_tables(s_a, target)
        stride, p, M = self.stride, self.p, self.M

        def h(v: tuple) -> float:
            s, code = v[0], v[1]
            if tables is None:
                return sum(self.dist[i][(code // stride[i]) % p][target[i]] for i in range(M))
            return sum(tables[0][i][s][(code // stride[i]) % p] for i in range(M))

        found = cycle_astar(
            start,
            budget,
            h,
            lambda u, n: self.cycle_successors(u, dead, guard, n),
            closes,
        )
        if found is None:
            return None
        d, u, chain = found
        return d, [v[1] for v in chain[:-1]], _copy_of(self.type_a, u[2], starts)


def _dominates(o: tuple, u: tuple) -> bool:
    """Whether the settled prefix node ``o`` can do whatever ``u`` can (same ``(s, code)``)."""
    return all(c & ~x == 0 for c, x in zip(u[2], o[2], strict=True)) and all(
        covers(fo, fu) for fo, fu in zip(o[3], u[3], strict=True)
    )

"""Candidate observation lassos for randomised secure plans (issue 21).

The flow LP (:mod:`secmarl.plan.opacity_lp`) is exact for a *fixed* observation lasso ``O``;
this module proposes the lassos ``O``.  Besides the deterministic plan's own observations, the
natural candidate is the observation sequence of the cheapest *pair* of runs that look alike:
:func:`pair_observations` searches the synchronous product of two copies of the real system's
product with the automaton, restricted to pairs of states with equal global observations in
which no agent is secret in both, with edge weight ``theta w_1 + (1 - theta) w_2`` and a
generalized Büchi condition (both runs accepting, degeneralized with one bit); with
``switches=True`` both runs also switch region at the same steps (the game's step flag).  For
``theta >= 1/2`` the mixture ``{run 1: theta, run 2: 1 - theta}`` of such a pair has posterior
at most ``theta`` (only one of the runs is secret at a time, per agent), and each run is the
other's Type-A copy (same observations, never secret together); its observation sequence is
what the LP then optimises over, with more runs and laps.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from secmarl.errors import BudgetExceededError
from secmarl.plan.opacity_lp import ObservationLasso, SecureModel

__all__ = ["PairGraph", "pair_observations", "minimal_cycle", "observation_lasso"]


def minimal_cycle(cycle: tuple) -> tuple:
    """The shortest ``d`` dividing ``len(cycle)`` with ``cycle`` ``d``-periodic, as a cycle."""
    n = len(cycle)
    for d in range(1, n + 1):
        if n % d == 0 and all(cycle[j] == cycle[(j + d) % n] for j in range(n)):
            return tuple(cycle[:d])
    return tuple(cycle)


def observation_lasso(
    model: SecureModel, prefix, suffix, switches: bool = False
) -> ObservationLasso:
    """The observation lasso of a lasso of real states (cycle reduced to its minimal period).

    ``switches=True``: with the step flags (:class:`~secmarl.plan.opacity_lp.ObservationLasso`).
    """
    prefix, suffix = tuple(prefix), tuple(suffix)
    if not switches:
        return ObservationLasso(
            tuple(model.obs(q) for q in prefix), minimal_cycle(tuple(model.obs(q) for q in suffix))
        )
    path = prefix + suffix[:1]
    flags_prefix = tuple(path[t] != path[t - 1] for t in range(1, len(path)))
    pairs = minimal_cycle(tuple((model.obs(q), q != suffix[r - 1]) for r, q in enumerate(suffix)))
    return ObservationLasso(
        tuple(model.obs(q) for q in prefix),
        tuple(o for o, _ in pairs),
        flags_prefix,
        tuple(f for _, f in pairs),
    )


class PairGraph:
    """The alike-pair product, built lazily with integer nodes (reused across ``theta``).

    A node is ``(c1, c2, k)``: two product states ``(q, s)`` with equal observations and no
    agent secret in both, and the degeneralization bit ``k`` (0: waiting for run 1 to accept,
    1: for run 2).  ``succ(u)`` lists ``(v, w_1, w_2)``.
    """

    def __init__(self, model: SecureModel, switches: bool = False) -> None:
        self.model = model
        self.switches = switches
        self.acc = model.automaton.accepting
        self.keys: list[tuple] = []
        self.index: dict[tuple, int] = {}
        self._succ: dict[int, list] = {}
        self._comp: dict[tuple, dict] = {}
        self._mask: dict = {}
        comps = model.initial_nodes()
        self.starts = [
            self.node((c1, c2, 0))
            for c1 in comps
            for c2 in comps
            if model.obs(c1[0]) == model.obs(c2[0]) and self.ok(c1, c2)
        ]

    def mask(self, c) -> int:
        hit = self._mask.get(c[0])
        if hit is None:
            hit = self._mask[c[0]] = sum(1 << i for i, b in enumerate(self.model.secret(c[0])) if b)
        return hit

    def ok(self, c1, c2) -> bool:
        return not self.mask(c1) & self.mask(c2)

    def node(self, key) -> int:
        k = self.index.get(key)
        if k is None:
            k = self.index[key] = len(self.keys)
            self.keys.append(key)
        return k

    def comp(self, c) -> dict:
        hit = self._comp.get(c)
        if hit is None:
            hit = {}
            for y, t, w in self.model.successors(*c):
                hit.setdefault(self.model.obs(y), []).append(((y, t), w, self.mask((y, t))))
            self._comp[c] = hit
        return hit

    def accepting(self, u: int) -> bool:
        _, c2, k = self.keys[u]
        return k == 1 and c2[1] in self.acc

    def succ(self, u: int) -> list:
        hit = self._succ.get(u)
        if hit is not None:
            return hit
        c1, c2, k = self.keys[u]
        if k == 0 and c1[1] in self.acc:
            k = 1
        elif k == 1 and c2[1] in self.acc:
            k = 0
        b2 = self.comp(c2)
        out = []
        for o, outs in self.comp(c1).items():
            for d2, w2, m2 in b2.get(o, ()):
                for d1, w1, m1 in outs:
                    if m1 & m2:
                        continue
                    if self.switches and (d1[0] != c1[0]) != (d2[0] != c2[0]):
                        continue  # the step flag tells them apart
                    out.append((self.node((d1, d2, k)), w1, w2))
        self._succ[u] = out
        return out


def pair_observations(
    graph: PairGraph, theta: float, beta: float, *, max_states: int = 400_000
) -> tuple[ObservationLasso, tuple, tuple, float] | None:
    """The cheapest alike pair of runs: ``(O, run 1, run 2, J)`` or ``None`` if there is none.

    ``graph`` is built over the *real* system (a gWTS: states are global states) with the
    automaton.  The runs are ``(prefix, suffix)`` of global states; ``J = beta J_prefix +
    (1 - beta) J_suffix`` of the pair lasso under the weight ``theta w_1 + (1 - theta) w_2``,
    minimal over the accepting pair nodes (one Dijkstra from the starts, one from every
    accepting node, in :mod:`scipy.sparse.csgraph`).
    """
    seen = set(graph.starts)
    stack = list(graph.starts)
    while stack:  # every reachable node (ids are dense: 0 .. len(graph.keys) - 1)
        u = stack.pop()
        for v, _, _ in graph.succ(u):
            if v not in seen:
                seen.add(v)
                stack.append(v)
                if len(seen) > max_states:
                    raise BudgetExceededError(
                        f"the pair search of the opacity planner passed {max_states} states",
                        stage="opacity",
                    )
    n = len(graph.keys)
    rows, cols, vals = [], [], []
    for u in seen:
        for v, w1, w2 in graph.succ(u):
            rows.append(u)
            cols.append(v)
            vals.append(theta * w1 + (1.0 - theta) * w2)
    if not rows:
        return None
    mat = csr_matrix((np.array(vals), (np.array(rows), np.array(cols))), shape=(n, n))
    d0, pred0, _ = dijkstra(mat, indices=graph.starts, min_only=True, return_predecessors=True)
    acc = np.array(sorted(u for u in seen if graph.accepting(u)), dtype=np.int64)
    acc = acc[np.isfinite(d0[acc])] if len(acc) else acc
    if not len(acc):
        return None
    dacc = dijkstra(mat, indices=acc)
    # cycle through a: the cheapest a -> p plus the edge p -> a
    matt = mat.T.tocsr()
    cyc = np.full(len(acc), math.inf)
    for r, a in enumerate(acc):
        lo, hi = matt.indptr[a], matt.indptr[a + 1]
        if hi > lo:
            cyc[r] = float(np.min(dacc[r, matt.indices[lo:hi]] + matt.data[lo:hi]))
    total = beta * d0[acc] + (1.0 - beta) * cyc
    r = int(np.argmin(total))
    if not np.isfinite(total[r]):
        return None
    a = int(acc[r])
    prefix = []
    u = int(pred0[a])
    while u >= 0:
        prefix.append(u)
        u = int(pred0[u])
    prefix.reverse()
    lo, hi = matt.indptr[a], matt.indptr[a + 1]
    ps = matt.indices[lo:hi]
    p = int(ps[np.argmin(dacc[r, ps] + matt.data[lo:hi])])
    _, pred = dijkstra(mat, indices=a, return_predecessors=True)
    cycle = [p]
    while cycle[-1] != a:
        cycle.append(int(pred[cycle[-1]]))
    cycle.reverse()
    keys = graph.keys
    run1 = (tuple(keys[x][0][0] for x in prefix), tuple(keys[x][0][0] for x in cycle))
    run2 = (tuple(keys[x][1][0] for x in prefix), tuple(keys[x][1][0] for x in cycle))
    o = observation_lasso(graph.model, *run1, switches=graph.switches)
    return o, run1, run2, float(total[r])

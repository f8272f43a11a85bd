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

__all__ = [
    "TupleGraph",
    "PairGraph",
    "tuple_observations",
    "tuple_candidates",
    "all_observation_lassos",
    "pair_observations",
    "minimal_cycle",
    "observation_lasso",
    "shifted",
]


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


def shifted(o: ObservationLasso, d: int) -> ObservationLasso:
    """The same observation sequence as ``o`` with its cycle entered ``d`` steps later.

    ``prefix + cycle[:d]`` then the rotated cycle (with the step flags, when ``o`` has them):
    the runs of ``Pi(shifted(o, d), c)`` may leave their transient up to ``d`` steps later
    than those of ``Pi(o, c)`` (docs/opacity.md, "the split").
    """
    if d < 0:
        raise ValueError(f"d must be >= 0, not {d}")
    m, n = len(o.prefix), len(o.cycle)
    prefix = tuple(o.at(t) for t in range(m + d))
    cycle = tuple(o.at(m + d + r) for r in range(n))
    if not o.switches:
        return ObservationLasso(prefix, cycle)
    flags_prefix = tuple(o.flag(t) for t in range(1, m + d + 1))
    flags_cycle = tuple(o.flag(m + d + r + n) for r in range(n))
    return ObservationLasso(prefix, cycle, flags_prefix, flags_cycle)


class TupleGraph:
    """The alike ``k``-tuple product, built lazily with integer nodes (reused across ``theta``).

    A node is ``(comps, b)``: ``k`` product states ``(q, s)`` with equal observations, every
    agent secret in at most ``cap`` of them, and the degeneralization index ``b`` (waiting for
    component ``b`` to accept; the node is accepting when ``b = k - 1`` and that component
    accepts).  ``succ(u)`` lists ``(v, (w_1, .., w_k))``.  With ``switches=True`` all ``k``
    moves switch region or all stay (the game's step flag).  ``k = 2, cap = 1`` is the alike
    pair.
    """

    def __init__(
        self, model: SecureModel, k: int = 2, cap: int = 1, switches: bool = False
    ) -> None:
        if k < 2 or not 1 <= cap < k:
            raise ValueError(f"need k >= 2 and 1 <= cap < k, not k={k}, cap={cap}")
        self.model = model
        self.k, self.cap = int(k), int(cap)
        self.switches = switches
        self.acc = model.automaton.accepting
        self.keys: list[tuple] = []
        self.index: dict[tuple, int] = {}
        self._edges: tuple | None = None
        self._comp: dict[tuple, dict] = {}
        self._mask: dict = {}
        self._agents = len(model.wts)
        by_obs: dict = {}
        for c in model.initial_nodes():
            by_obs.setdefault(model.obs(c[0]), []).append((c, 0.0, self.mask(c), False))
        self.starts = [
            self.node((tuple(x[0] for x in combo), 0))
            for group in by_obs.values()
            for combo in self._combos([group] * self.k)
        ]

    def mask(self, c) -> tuple[int, ...]:
        hit = self._mask.get(c[0])
        if hit is None:
            hit = self._mask[c[0]] = tuple(int(b) for b in self.model.secret(c[0]))
        return hit

    def _combos(self, lists):
        """The ``k``-tuples of ``(state, w, mask, moved)`` within the secret cap (and flag)."""
        k, cap, agents = self.k, self.cap, self._agents

        def rec(j, counts, moved, acc):
            if j == k:
                yield tuple(acc)
                return
            for item in lists[j]:
                if self.switches and j and item[3] != moved:
                    continue
                new = tuple(a + b for a, b in zip(counts, item[2], strict=True))
                if max(new, default=0) > cap:
                    continue
                acc.append(item)
                yield from rec(j + 1, new, item[3] if j == 0 else moved, acc)
                acc.pop()

        yield from rec(0, (0,) * agents, None, [])

    def node(self, key) -> int:
        u = self.index.get(key)
        if u is None:
            u = self.index[key] = len(self.keys)
            self.keys.append(key)
        return u

    def comp(self, c) -> dict:
        hit = self._comp.get(c)
        if hit is None:
            hit = {}
            for y, t, w in self.model.successors(*c):
                d = (y, t)
                item = (d, w, self.mask(d), self.model.real(y) != self.model.real(c[0]))
                hit.setdefault(self.model.obs(y), []).append(item)
            self._comp[c] = hit
        return hit

    def accepting(self, u: int) -> bool:
        comps, b = self.keys[u]
        return b == self.k - 1 and comps[b][1] in self.acc

    def succ(self, u: int) -> list:
        """``[(v, (w_1, .., w_k)), ...]`` (not cached: :meth:`explore` keeps the arrays)."""
        comps, b = self.keys[u]
        if comps[b][1] in self.acc:
            b = (b + 1) % self.k
        branches = [self.comp(c) for c in comps]
        out = []
        for o in branches[0]:
            lists = [br.get(o, ()) for br in branches]
            if not all(lists):
                continue
            for combo in self._combos(lists):
                key = (tuple(x[0] for x in combo), b)
                out.append((self.node(key), tuple(x[1] for x in combo)))
        return out

    def explore(self, max_states: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every node reachable from the starts: edge arrays ``(rows, cols, W)`` (cached).

        ``W[e, j]`` is the weight of component ``j``'s move on edge ``e``.

        Raises
        ------
        BudgetExceededError
            More than ``max_states`` nodes.
        """
        if self._edges is not None:
            return self._edges
        seen = set(self.starts)
        stack = list(self.starts)
        rows, cols, ws = [], [], []
        while stack:
            u = stack.pop()
            for v, w in self.succ(u):
                rows.append(u)
                cols.append(v)
                ws.append(w)
                if v not in seen:
                    seen.add(v)
                    stack.append(v)
                    if len(seen) > max_states:
                        raise BudgetExceededError(
                            f"the {self.k}-tuple search of the opacity planner passed "
                            f"{max_states} states",
                            stage="opacity",
                        )
        self._comp.clear()
        self._edges = (
            np.array(rows, dtype=np.int64),
            np.array(cols, dtype=np.int64),
            np.array(ws, dtype=float).reshape(len(rows), self.k),
        )
        return self._edges


def PairGraph(model: SecureModel, switches: bool = False) -> TupleGraph:  # noqa: N802
    """The alike-pair product: :class:`TupleGraph` with ``k = 2``, ``cap = 1``."""
    return TupleGraph(model, 2, 1, switches)


def pair_observations(
    graph: TupleGraph, theta: float, beta: float, *, max_states: int = 400_000
) -> tuple[ObservationLasso, tuple, tuple, float] | None:
    """The cheapest alike pair of runs: ``(O, run 1, run 2, J)`` or ``None`` if there is none.

    :func:`tuple_observations` with the weights ``(theta, 1 - theta)``.
    """
    hit = tuple_observations(graph, (theta, 1.0 - theta), beta, max_states=max_states)
    return None if hit is None else (hit[0], hit[1][0], hit[1][1], hit[2])


def tuple_observations(
    graph: TupleGraph, weights, beta: float, *, max_states: int = 400_000
) -> tuple[ObservationLasso, tuple, float] | None:
    """The cheapest alike ``k``-tuple of runs: ``(O, runs, J)`` or ``None`` if there is none.

    ``graph`` is built over the *real* system (a gWTS: states are global states) with the
    automaton.  The runs are ``(prefix, suffix)`` of global states; ``J = beta J_prefix +
    (1 - beta) J_suffix`` of the tuple lasso under the edge weight ``sum_j weights[j] w_j``,
    minimal over the accepting tuple nodes (one Dijkstra from the starts, one from every
    accepting node, in :mod:`scipy.sparse.csgraph`).
    """
    hits = tuple_candidates(graph, weights, beta, 1, max_states=max_states)
    return hits[0] if hits else None


def tuple_candidates(
    graph: TupleGraph, weights, beta: float, count: int, *, max_states: int = 400_000
) -> list[tuple[ObservationLasso, tuple, float]]:
    """Up to ``count`` alike tuples with *distinct* observation lassos, cheapest first.

    For every accepting tuple node ``a`` the cheapest tuple lasso through ``a`` (prefix from a
    start to ``a``, cycle from ``a`` back to ``a``), in order of ``J``; the first ``count``
    distinct observation lassos among them (at most ``8 count`` anchors are unrolled).
    """
    rows, cols, ws = graph.explore(max_states)
    n = len(graph.keys)
    if not len(rows):
        return []
    vals = ws @ np.array([float(x) for x in weights])
    mat = csr_matrix((vals, (rows, cols)), shape=(n, n))
    d0, pred0, _ = dijkstra(mat, indices=graph.starts, min_only=True, return_predecessors=True)
    acc = np.array([u for u in range(n) if graph.accepting(u)], dtype=np.int64)
    acc = acc[np.isfinite(d0[acc])] if len(acc) else acc
    if not len(acc):
        return []
    dacc = dijkstra(mat, indices=acc)
    # cycle through a: the cheapest a -> p plus the edge p -> a
    matt = mat.T.tocsr()
    cyc = np.full(len(acc), math.inf)
    for r, a in enumerate(acc):
        lo, hi = matt.indptr[a], matt.indptr[a + 1]
        if hi > lo:
            cyc[r] = float(np.min(dacc[r, matt.indices[lo:hi]] + matt.data[lo:hi]))
    total = beta * d0[acc] + (1.0 - beta) * cyc
    out: list = []
    seen: set = set()
    for r in np.argsort(total, kind="stable")[: 8 * count]:
        if len(out) >= count or not np.isfinite(total[r]):
            break
        o, runs = _unroll(graph, mat, matt, pred0, int(acc[r]), dacc[r])
        if o not in seen:
            seen.add(o)
            out.append((o, runs, float(total[r])))
    return out


def _unroll(graph: TupleGraph, mat, matt, pred0, a: int, da) -> tuple[ObservationLasso, tuple]:
    """The tuple lasso through the accepting node ``a``: its observations and its runs."""
    prefix = []
    u = int(pred0[a])
    while u >= 0:
        prefix.append(u)
        u = int(pred0[u])
    prefix.reverse()
    lo, hi = matt.indptr[a], matt.indptr[a + 1]
    ps = matt.indices[lo:hi]
    p = int(ps[np.argmin(da[ps] + matt.data[lo:hi])])
    _, pred = dijkstra(mat, indices=a, return_predecessors=True)
    cycle = [p]
    while cycle[-1] != a:
        cycle.append(int(pred[cycle[-1]]))
    cycle.reverse()
    keys = graph.keys
    runs = tuple(
        (tuple(keys[x][0][j][0] for x in prefix), tuple(keys[x][0][j][0] for x in cycle))
        for j in range(graph.k)
    )
    return observation_lasso(graph.model, *runs[0], switches=graph.switches), runs


def all_observation_lassos(
    model: SecureModel, max_prefix: int, max_cycle: int, *, limit: int = 20_000
) -> list[ObservationLasso]:
    """Every observation lasso with ``m <= max_prefix`` and minimal cycle ``L <= max_cycle``
    whose ``m + L`` symbols some path of the real system shows (symbols only, no flags).

    The exhaustive class of :func:`secmarl.plan.opacity.opacity_plan` (``exhaustive=``).

    Raises
    ------
    BudgetExceededError
        More than ``limit`` lassos.
    """
    system = model.system
    out: list[ObservationLasso] = []
    start: dict = {}
    for x in system.initial:
        start.setdefault(model.obs(x), set()).add(x)

    def grow(word: tuple, states: set) -> None:
        n = len(word)
        for m in range(max(0, n - max_cycle), min(max_prefix, n - 1) + 1):
            cyc = word[m:]
            if minimal_cycle(cyc) == cyc:
                out.append(ObservationLasso(word[:m], cyc))
                if len(out) > limit:
                    raise BudgetExceededError(
                        f"more than {limit} observation lassos", stage="opacity"
                    )
        if n >= max_prefix + max_cycle:
            return
        nxt: dict = {}
        for x in states:
            for y, _ in system.edges[x]:
                nxt.setdefault(model.obs(y), set()).add(y)
        for o in sorted(nxt):
            grow((*word, o), nxt[o])

    for o in sorted(start):
        grow((o,), start[o])
    return out

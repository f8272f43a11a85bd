"""Per-agent relaxations of the product, and the cycle lower bound the fast planner stops on.

Agent ``i``'s *relaxation* of an automaton is the graph over ``(automaton state, region of
agent i)`` with an edge ``(s, r) -> (t, r')`` of weight ``w`` when agent ``i`` can move
``r -> r'`` at cost ``w`` and the guard of ``s -> t``, checking only agent ``i``'s literals and
the negated bare ones, holds at the labels of ``r'`` (the letter the product reads on entering
the new state).  Every path of the product projects, agent by agent, onto a path of each
agent's relaxation of the same cost share, because the real letter satisfies every guard it
takes and the relaxed guard is weaker.

:func:`accepting_cycle_bound` turns this into a lower bound on the cost of any product cycle
through an accepting state: such a cycle projects onto a closed walk (of one step or more) of
each agent's relaxation through an accepting automaton state, and costs add over agents.  The
fast planner stops its prefix search once ``beta (g + h) + (1 - beta) lb`` reaches the best
lasso (:mod:`secmarl.plan.astar`), so a larger ``lb`` cuts the search without changing the plan.

Coupled tasks (issue 25 item 3): :func:`satisfiable_cubes` drops the guard cubes that an agent
outside a relaxation can satisfy in no region (still a relaxation: the real letter satisfies
a cube with every agent somewhere), and :class:`GroupRelaxation` relaxes a pair of agents
tied by a guard cube (:func:`coupled_pairs`) jointly, with the two agents' micro-moves as
phases, so that ``goal_1 & home_2`` must hold at one step; :func:`group_tables` gives its A*
tables, never below the two agents' own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from secmarl.ltl.labels import split_proposition

__all__ = [
    "GroupRelaxation",
    "Relaxation",
    "accepting_cycle_bound",
    "cheapest_closed_walk",
    "coupled_pairs",
    "cube_satisfiability",
    "cycle_shares",
    "group_tables",
    "relaxed_holds",
    "satisfiable_cubes",
]

_INF = math.inf
_WORK_LIMIT = 50_000_000  # sources x relaxation nodes above which the bound is skipped
_MATRIX_LIMIT = 4_000_000  # distances computed at once


def cube_satisfiability(
    automaton, agents: Sequence[Sequence[frozenset[str]]]
) -> list[list[tuple[bool, ...]]]:
    """``out[k][c][a]``: whether agent ``a`` has some region whose labels (``agents[a]``)
    satisfy cube ``c`` of ``automaton.edges[k]`` restricted to ``a`` (its positive and
    negative literals, the negated bare ones); the table :func:`satisfiable_cubes` reads."""
    distinct = [set(labels) for labels in agents]
    out = []
    for e in automaton.edges:
        row = []
        for cube in e.guard.cubes:
            pos: dict[int, set[str]] = {}
            neg: dict[int | None, set[str]] = {}
            for lab, k in map(split_proposition, cube.pos):
                pos.setdefault(k, set()).add(lab)
            for lab, k in map(split_proposition, cube.neg):
                neg.setdefault(k, set()).add(lab)
            bare = neg.get(None, set())
            row.append(
                tuple(
                    any(
                        pos.get(a + 1, set()) <= lab and not ((neg.get(a + 1, set()) | bare) & lab)
                        for lab in labels
                    )
                    for a, labels in enumerate(distinct)
                )
            )
        out.append(row)
    return out


def satisfiable_cubes(table: list[list[tuple[bool, ...]]], skip: Sequence[int]) -> list[list[bool]]:
    """``out[k][c]``: whether every agent not in ``skip`` can satisfy cube ``c`` of edge ``k``
    somewhere (``table`` from :func:`cube_satisfiability`).

    A letter the product reads satisfies one of its guard's cubes with every agent somewhere,
    so a relaxation may drop the cubes this rules out (issue 25 item 3: ``goal_5 & home_5`` in
    one cube, a counter of a degeneralized automaton passing two conjuncts of one agent at
    once, cannot hold when no region has both labels) and stays a relaxation."""
    return [
        [all(ok for a, ok in enumerate(cube) if a not in skip) for cube in row] for row in table
    ]


def reverse_to_targets(
    rows: np.ndarray,
    cols: np.ndarray,
    weights: np.ndarray,
    size: int,
    targets: Sequence[int],
    costs: Sequence[float],
) -> np.ndarray:
    """Cheapest ``path cost + costs[k]`` from every node of the graph ``rows -> cols`` (weights
    ``weights``, ``size`` nodes) to some ``targets[k]`` (inf: none): one Dijkstra on the reversed
    graph from a virtual source joined to each target."""
    aug = csr_matrix(
        (
            np.concatenate([weights, np.asarray(costs, dtype=float)]),
            (
                np.concatenate([cols, np.full(len(targets), size)]),
                np.concatenate([rows, np.asarray(targets, dtype=np.int64)]),
            ),
        ),
        shape=(size + 1, size + 1),
    )
    return dijkstra(aug, directed=True, indices=size)[:size]


def _closed_walks(search, closing, sources: Sequence[int], size: int) -> dict[int, float]:
    """Cheapest closed walk through each node of ``sources`` (inf: none).

    ``dist = Dijkstra(search)`` from ``x``, closed by the edges of row ``x`` of ``closing``:
    ``min_j dist[j] + closing[x, j]``.  With ``search`` the graph and ``closing`` its reverse
    this is a path ``x -> y`` and the edge ``y -> x``; with the two swapped, a first step
    ``x -> y`` and a path ``y -> x`` (the same walks).  One Dijkstra per source, in chunks that
    keep the distance matrix small.
    """
    walks = dict.fromkeys(sources, _INF)
    chunk = max(1, _MATRIX_LIMIT // max(size, 1))
    for k in range(0, len(sources), chunk):
        part = list(sources[k : k + chunk])
        dist = dijkstra(search, directed=True, indices=part)
        for row, x in zip(np.atleast_2d(dist), part, strict=True):
            lo, hi = closing.indptr[x], closing.indptr[x + 1]
            if hi > lo:
                walks[x] = float(np.min(row[closing.indices[lo:hi]] + closing.data[lo:hi]))
    return walks


def relaxed_holds(
    automaton, i: int, labels: Sequence[frozenset[str]], others=None
) -> list[list[bool]]:
    """``holds[k][r]``: whether the guard of ``automaton.edges[k]``, relaxed for agent ``i``,
    holds at the labels of agent ``i``'s region ``r`` (evaluated once per distinct label set).
    ``others`` (optional, :func:`cube_satisfiability` of every agent's region labels): keep
    only the cubes the other agents can satisfy somewhere (:func:`satisfiable_cubes`)."""
    sat = None if others is None else satisfiable_cubes(others, (i,))
    cubes = []  # per edge: (labels that must hold, labels that must not) per cube
    for ke, e in enumerate(automaton.edges):
        row = []
        for kc, cube in enumerate(e.guard.cubes):
            if sat is not None and not sat[ke][kc]:
                continue
            pos, neg = set(), set()
            for ap in cube.pos:
                lab, k = split_proposition(ap)
                if k == i + 1:
                    pos.add(lab)
            for ap in cube.neg:
                lab, k = split_proposition(ap)
                if k is None or k == i + 1:
                    neg.add(lab)
            row.append((frozenset(pos), frozenset(neg)))
        cubes.append(row)
    cache: dict[frozenset[str], list[bool]] = {}
    columns = []
    for lab in labels:
        col = cache.get(lab)
        if col is None:
            col = cache[lab] = [
                any(pos <= lab and not (neg & lab) for pos, neg in row) for row in cubes
            ]
        columns.append(col)
    return [[col[k] for col in columns] for k in range(len(cubes))]


class Relaxation:
    """Agent ``i``'s relaxation of ``automaton`` as a sparse graph (module doc), with the
    shortest-path tables the planner's bounds need.

    Nodes are ``s * p + r``; parallel edges keep their cheapest weight.  Distances come from
    scipy's Dijkstra (explicit zero weights are edges), on the reversed graph for costs *to*
    a set of nodes.

    Parameters
    ----------
    automaton : BuchiAutomaton
    i : int
        The agent.
    labels : sequence of frozenset
        ``labels[r]``: the labels of the agent's region ``r``.
    succ : sequence
        ``succ[r]``: the agent's ``(r2, w)`` moves.
    others : list, optional
        :func:`cube_satisfiability` of every agent's region labels: guard cubes some other
        agent can satisfy nowhere are dropped (:func:`satisfiable_cubes`).
    """

    def __init__(
        self, automaton, i: int, labels: Sequence[frozenset[str]], succ, others=None
    ) -> None:
        self.automaton = automaton
        self.p = p = len(succ)
        self.n = n = automaton.n_states
        self.size = size = n * p
        self.holds = relaxed_holds(automaton, i, labels, others)
        moves = [(r, r2, w) for r, row in enumerate(succ) for r2, w in row]
        mr = np.array([m[0] for m in moves], dtype=np.int64)
        m2 = np.array([m[1] for m in moves], dtype=np.int64)
        mw = np.array([m[2] for m in moves], dtype=float)
        rows, cols, wts = [], [], []
        for k, e in enumerate(automaton.edges):
            ok = np.asarray(self.holds[k], dtype=bool)[m2] if len(moves) else mr[:0] > 0
            rows.append(e.source * p + mr[ok])
            cols.append(e.target * p + m2[ok])
            wts.append(mw[ok])
        if rows:
            r_, c_, w_ = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
        else:
            r_ = c_ = np.zeros(0, dtype=np.int64)
            w_ = np.zeros(0)
        # cheapest of parallel edges: sort by (row, col, weight), keep the first of each pair
        order = np.lexsort((w_, c_, r_))
        r_, c_, w_ = r_[order], c_[order], w_[order]
        first = np.ones(len(r_), dtype=bool)
        first[1:] = (r_[1:] != r_[:-1]) | (c_[1:] != c_[:-1])
        self.rows, self.cols, self.weights = r_[first], c_[first], w_[first]
        self.graph = csr_matrix((self.weights, (self.rows, self.cols)), shape=(size, size))
        self.reverse = csr_matrix((self.weights, (self.cols, self.rows)), shape=(size, size))

    def to_targets(self, targets: Sequence[int], costs: Sequence[float]) -> np.ndarray:
        """Cheapest ``path cost + costs[k]`` from every node to some ``targets[k]`` (inf: none):
        one Dijkstra on the reversed graph from a virtual source joined to each target."""
        return reverse_to_targets(self.rows, self.cols, self.weights, self.size, targets, costs)

    def tables(self, dist: np.ndarray) -> tuple[list, list]:
        """``(V, U)``: ``V[s][r] = dist[s * p + r]`` and ``U[s][r]`` the cheapest ``V[t][r]``
        over the edges ``s -> t`` whose relaxed guard holds at ``r`` (letter not yet read)."""
        n, p = self.n, self.p
        V = dist.reshape(n, p)
        U = np.full((n, p), _INF)
        for k, e in enumerate(self.automaton.edges):
            ok = np.asarray(self.holds[k], dtype=bool)
            U[e.source] = np.minimum(U[e.source], np.where(ok, V[e.target], _INF))
        return V.tolist(), U.tolist()

    def closed_walks(self) -> dict[int, float] | None:
        """Cheapest closed walk (one step or more) from each node ``s * p + r`` with ``s``
        accepting back to itself (inf: none); None when that is too large to compute here.  A
        closed walk from ``x`` is a path from ``x`` to a predecessor ``y`` and the edge
        ``y -> x``; one Dijkstra per source, in chunks that keep the distances small."""
        p = self.p
        sources = [f * p + r for f in sorted(self.automaton.accepting) for r in range(p)]
        if len(sources) * self.size > _WORK_LIMIT:
            return None
        # distances from x, closed by an edge y -> x (row x of the reversed graph)
        return _closed_walks(self.graph, self.reverse, sources, self.size)


def cheapest_closed_walk(walks: dict[int, float] | None) -> float:
    """The cheapest of :meth:`Relaxation.closed_walks` (0 when they were too large to compute,
    inf when there are none)."""
    if walks is None:
        return 0.0
    return min(walks.values(), default=_INF)


def cycle_shares(relaxations: Sequence[Sequence[Relaxation]]) -> list[float]:
    """Per-agent lower bounds on the cost of a product cycle through an accepting product state,
    from ``relaxations[j][i]``: agent ``i``'s relaxation of the task's automaton ``j`` (one, or
    the classes of a :class:`secmarl.plan.task_automaton.ProductAutomaton`, each of which must
    accept on
    every such cycle).  Per agent the largest over the automata of the cheapest accepting closed
    walk of its relaxation (the module doc); the bound is their sum."""
    return [
        max(cheapest_closed_walk(part[i].closed_walks()) for part in relaxations)
        for i in range(len(relaxations[0]))
    ]


def accepting_cycle_bound(wts, parts: Sequence, succ) -> list[float]:
    """:func:`cycle_shares` of the automata ``parts``; ``succ[i][r]``: agent ``i``'s moves."""
    return cycle_shares(
        [[Relaxation(a, i, w.labels, succ[i]) for i, w in enumerate(wts)] for a in parts]
    )


# -- coupled tasks: group relaxations (issue 25 item 3) ------------------------------------------
_GROUP_LIMIT = 250_000  # most (automaton state, region, region) nodes of one pair's relaxation
_GROUP_WALK_LIMIT = 200_000  # sources x nodes above which a pair's closed walks are skipped


def coupled_pairs(automaton, M: int) -> list[tuple[int, int]]:
    """Disjoint pairs of agents tied by the task: agents whose positive literals occur in one
    guard cube, matched greedily (the pairs sharing most cubes first, then by index); each
    agent is in at most one pair, sorted by first agent."""
    count: dict[tuple[int, int], int] = {}
    for e in automaton.edges:
        for cube in e.guard.cubes:
            agents = sorted(
                {k - 1 for k in (split_proposition(ap)[1] for ap in cube.pos) if k and k <= M}
            )
            for a, i in enumerate(agents):
                for j in agents[a + 1 :]:
                    count[(i, j)] = count.get((i, j), 0) + 1
    used: set[int] = set()
    out = []
    for (i, j), _ in sorted(count.items(), key=lambda kv: (-kv[1], kv[0])):
        if i not in used and j not in used:
            out.append((i, j))
            used |= {i, j}
    return sorted(out)


def _cube_columns(
    automaton, i: int, labels: Sequence[frozenset[str]], sat=None
) -> list[list[np.ndarray]]:
    """``out[k][c][r]``: whether cube ``c`` of edge ``k``, relaxed to agent ``i`` (its positive
    and negative literals, the negated bare ones), holds at the labels of region ``r``
    (nowhere when ``sat[k][c]`` is false)."""
    out = []
    for ke, e in enumerate(automaton.edges):
        row = []
        for kc, cube in enumerate(e.guard.cubes):
            pos = {lab for lab, k in map(split_proposition, cube.pos) if k == i + 1}
            neg = {lab for lab, k in map(split_proposition, cube.neg) if k is None or k == i + 1}
            col = [pos <= lab and not (neg & lab) for lab in labels]
            if sat is not None and not sat[ke][kc]:
                col = [False] * len(labels)
            row.append(np.array(col, dtype=bool))
        out.append(row)
    return out


class GroupRelaxation:
    """The relaxation of a pair ``(i, j)`` of agents (``i < j``): the graph over ``(phase,
    automaton state, region of i, region of j)`` with the agents' micro-moves (phase 0: the
    letter read; 1: agent ``i`` has moved, ``j`` not; 2: both have moved, letter not read) and
    the letter edges ``(2, s, ri, rj) -> (0, t, ri, rj)`` where the guard of ``s -> t``,
    relaxed to the literals of ``i`` and ``j`` (and the negated bare ones), holds at
    ``(ri, rj)`` together.  A product path projects onto it with the cost share
    ``w_i + w_j``, and the phase is a function of the product node's level, so a sum over a
    partition of the agents into pairs and single agents (:class:`Relaxation`) bounds the
    product's costs and stays a shortest-path potential.  ``others`` (optional, the
    :func:`cube_satisfiability` table) drops the cubes the other agents can satisfy nowhere
    (:func:`satisfiable_cubes`).  Node ``x = ph * N + (s * p + ri) * p
    + rj`` with ``N = n p^2``.
    """

    def __init__(self, automaton, pair: tuple[int, int], labels, succ, others=None) -> None:
        i, j = pair
        self.automaton = automaton
        self.pair = pair
        self.p = p = len(succ[0])
        self.n = n = automaton.n_states
        self.N = N = n * p * p
        self.size = 3 * N
        sat = None if others is None else satisfiable_cubes(others, pair)
        ci = _cube_columns(automaton, i, labels[0], sat)
        cj = _cube_columns(automaton, j, labels[1], sat)
        self.holds = [
            np.logical_or.reduce([np.outer(a, b) for a, b in zip(ri, rj, strict=True)])
            if ri
            else np.zeros((p, p), dtype=bool)
            for ri, rj in zip(ci, cj, strict=True)
        ]
        rows, cols, wts = [], [], []
        s_ = np.arange(n)[:, None, None]
        other = np.arange(p)[None, None, :]
        for r, row in enumerate(succ[0]):  # phase 0 -> 1: agent i moves
            for r2, w in row:
                src = (s_ * p + r) * p + other
                dst = N + (s_ * p + r2) * p + other
                rows.append(src.ravel())
                cols.append(dst.ravel())
                wts.append(np.full(src.size, float(w)))
        other = np.arange(p)[None, :, None]
        for r, row in enumerate(succ[1]):  # phase 1 -> 2: agent j moves
            for r2, w in row:
                src = N + (s_ * p + other) * p + r
                dst = 2 * N + (s_ * p + other) * p + r2
                rows.append(src.ravel())
                cols.append(dst.ravel())
                wts.append(np.full(src.size, float(w)))
        cells = np.arange(p * p)
        for k, e in enumerate(automaton.edges):  # phase 2 -> 0: the letter is read
            ok = cells[self.holds[k].ravel()]
            rows.append(2 * N + e.source * p * p + ok)
            cols.append(e.target * p * p + ok)
            wts.append(np.zeros(len(ok)))
        r_ = np.concatenate(rows).astype(np.int64) if rows else np.zeros(0, dtype=np.int64)
        c_ = np.concatenate(cols).astype(np.int64) if cols else np.zeros(0, dtype=np.int64)
        w_ = np.concatenate(wts) if wts else np.zeros(0)
        order = np.lexsort((w_, c_, r_))
        r_, c_, w_ = r_[order], c_[order], w_[order]
        first = np.ones(len(r_), dtype=bool)
        first[1:] = (r_[1:] != r_[:-1]) | (c_[1:] != c_[:-1])
        self.rows, self.cols, self.weights = r_[first], c_[first], w_[first]
        size = self.size
        self.graph = csr_matrix((self.weights, (self.rows, self.cols)), shape=(size, size))
        self.reverse = csr_matrix((self.weights, (self.cols, self.rows)), shape=(size, size))

    to_targets = Relaxation.to_targets

    def accepting_nodes(self) -> list[int]:
        """The phase-0 nodes ``(s, ri, rj)`` with ``s`` accepting, in order."""
        pp = self.p * self.p
        return [f * pp + c for f in sorted(self.automaton.accepting) for c in range(pp)]

    def closed_walks(self) -> dict[int, float] | None:
        """Cheapest closed walk (one step or more) from each accepting phase-0 node back to
        itself (inf: none); None when that is too large to compute here (one Dijkstra per
        source on the reversed graph: at most ``_GROUP_WALK_LIMIT`` sources x nodes)."""
        sources = self.accepting_nodes()
        if len(sources) * self.size > _GROUP_WALK_LIMIT:
            return None
        # distances *to* x (the reversed graph: few nodes lead into an accepting state),
        # closed by a first step x -> y
        return _closed_walks(self.reverse, self.graph, sources, self.size)


def group_tables(
    rel: GroupRelaxation, terminal: dict[int, float] | None, single: Sequence[tuple]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pair's A* tables ``(G0, G1, G2)`` (flat over ``(s * p + ri) * p + rj``): the
    cheapest cost from each phase node to an accepting phase-0 node plus its ``terminal``
    cost, and at least the sum of the two agents' own tables ``single = ((V_i, U_i), (V_j,
    U_j))`` of the same phase (the pointwise maximum of two consistent potentials is one)."""
    targets = rel.accepting_nodes()
    costs = [0.0 if terminal is None else terminal[x] for x in targets]
    dist = rel.to_targets(targets, costs)
    N, p, n = rel.N, rel.p, rel.n
    (Vi, Ui), (Vj, Uj) = (tuple(np.asarray(t, dtype=float) for t in pair) for pair in single)

    def outer(a, b):
        return (a[:, :, None] + b[:, None, :]).reshape(n * p * p)

    return (
        np.maximum(dist[:N], outer(Vi, Vj)),
        np.maximum(dist[N : 2 * N], outer(Ui, Vj)),
        np.maximum(dist[2 * N :], outer(Ui, Uj)),
    )

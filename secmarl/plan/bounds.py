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
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from secmarl.ltl.labels import split_proposition

__all__ = [
    "Relaxation",
    "accepting_cycle_bound",
    "cheapest_closed_walk",
    "cycle_shares",
    "relaxed_holds",
]

_INF = math.inf
_WORK_LIMIT = 50_000_000  # sources x relaxation nodes above which the bound is skipped
_MATRIX_LIMIT = 4_000_000  # distances computed at once


def relaxed_holds(automaton, i: int, labels: Sequence[frozenset[str]]) -> list[list[bool]]:
    """``holds[k][r]``: whether the guard of ``automaton.edges[k]``, relaxed for agent ``i``,
    holds at the labels of agent ``i``'s region ``r`` (evaluated once per distinct label set)."""
    cubes = []  # per edge: (labels that must hold, labels that must not) per cube
    for e in automaton.edges:
        row = []
        for cube in e.guard.cubes:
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
    """

    def __init__(self, automaton, i: int, labels: Sequence[frozenset[str]], succ) -> None:
        self.automaton = automaton
        self.p = p = len(succ)
        self.n = n = automaton.n_states
        self.size = size = n * p
        self.holds = relaxed_holds(automaton, i, labels)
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
        size = self.size
        aug = csr_matrix(
            (
                np.concatenate([self.weights, np.asarray(costs, dtype=float)]),
                (
                    np.concatenate([self.cols, np.full(len(targets), size)]),
                    np.concatenate([self.rows, np.asarray(targets, dtype=np.int64)]),
                ),
            ),
            shape=(size + 1, size + 1),
        )
        return dijkstra(aug, directed=True, indices=size)[:size]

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
        walks = dict.fromkeys(sources, _INF)
        rev = self.reverse
        chunk = max(1, _MATRIX_LIMIT // max(self.size, 1))
        for k in range(0, len(sources), chunk):
            part = sources[k : k + chunk]
            dist = dijkstra(self.graph, directed=True, indices=part)
            for row, x in zip(np.atleast_2d(dist), part, strict=True):
                lo, hi = rev.indptr[x], rev.indptr[x + 1]
                if hi > lo:
                    walks[x] = float(np.min(row[rev.indices[lo:hi]] + rev.data[lo:hi]))
        return walks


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

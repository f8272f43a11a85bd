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
lasso (:mod:`secmarl._fast`), so a larger ``lb`` cuts the search without changing the plan.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from secmarl.labels import split_proposition

__all__ = ["accepting_cycle_bound", "closed_walks", "relaxed_edges", "relaxed_holds"]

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


def relaxed_edges(automaton, i: int, labels: Sequence[frozenset[str]], succ) -> list[tuple]:
    """Edges ``(s, r, t, r2, w)`` of agent ``i``'s relaxation of ``automaton``.

    ``labels[r]``: the labels of agent ``i``'s region ``r``; ``succ[r]``: its ``(r2, w)`` moves.
    """
    out = []
    holds = relaxed_holds(automaton, i, labels)
    for k, e in enumerate(automaton.edges):
        ok = holds[k]
        for r, moves in enumerate(succ):
            for r2, w in moves:
                if ok[r2]:
                    out.append((e.source, r, e.target, r2, w))
    return out


def closed_walks(automaton, i: int, labels, succ) -> dict[int, float] | None:
    """Cheapest closed walk (one step or more) of agent ``i``'s relaxation of ``automaton`` from
    each node ``s * p + r`` with ``s`` accepting back to itself (inf: none); None when that is
    too large to compute here.  One Dijkstra per accepting node (scipy's, in chunks of sources
    that keep the distance matrix small); a closed walk from ``x`` is a path from ``x`` to a
    predecessor ``y`` of ``x`` and the edge ``y -> x``."""
    p = len(succ)
    size = automaton.n_states * p
    sources = [f * p + r for f in sorted(automaton.accepting) for r in range(p)]
    if len(sources) * size > _WORK_LIMIT:
        return None
    best_edge: dict[tuple[int, int], float] = {}
    for s, r, t, r2, w in relaxed_edges(automaton, i, labels, succ):
        key = (s * p + r, t * p + r2)
        if w < best_edge.get(key, _INF):
            best_edge[key] = w
    walks = dict.fromkeys(sources, _INF)
    if not best_edge or not sources:
        return walks
    rows, cols = zip(*best_edge, strict=True)
    graph = csr_matrix(  # duplicates were merged above; explicit zeros stay (zero-cost) edges
        (np.fromiter(best_edge.values(), float), (np.array(rows), np.array(cols))),
        shape=(size, size),
    )
    into: dict[int, list[tuple[int, float]]] = {}
    for (y, x), w in best_edge.items():
        into.setdefault(x, []).append((y, w))
    chunk = max(1, _MATRIX_LIMIT // size)
    for k in range(0, len(sources), chunk):
        part = sources[k : k + chunk]
        dist = dijkstra(graph, directed=True, indices=part)
        for row, x in zip(dist, part, strict=True):
            walks[x] = min((float(row[y]) + w for y, w in into.get(x, ())), default=_INF)
    return walks


def _cheapest_accepting_cycle(automaton, i: int, labels, succ) -> float:
    """Cheapest closed walk of agent ``i``'s relaxation through an accepting node (0 when too
    large to compute)."""
    walks = closed_walks(automaton, i, labels, succ)
    if walks is None:
        return 0.0
    return min(walks.values(), default=_INF)


def accepting_cycle_bound(wts, parts: Sequence, succ) -> list[float]:
    """Per-agent lower bounds on the cost of a product cycle through an accepting product state.

    ``parts``: the task's automata (one, or the classes of a
    :class:`secmarl.conjuncts.ProductAutomaton`, each of which must accept on every such
    cycle); ``succ[i][r]``: agent ``i``'s moves.  Per agent the largest over the parts of the
    cheapest accepting closed walk of its relaxation (the module doc); the bound is their sum.
    """
    return [
        max(_cheapest_accepting_cycle(a, i, w.labels, succ[i]) for a in parts)
        for i, w in enumerate(wts)
    ]

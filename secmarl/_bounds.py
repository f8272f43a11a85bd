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

import heapq
import math
from collections.abc import Sequence

from secmarl.labels import split_proposition

__all__ = ["accepting_cycle_bound", "relaxed_edges"]

_INF = math.inf
_WORK_LIMIT = 4_000_000  # sources x relaxation nodes above which a part's bound is skipped


def _relaxed(cube, i: int, labels: frozenset[str]) -> bool:
    """``cube`` with only agent ``i``'s literals and the negated bare ones kept, at ``labels``."""
    for ap in cube.pos:
        lab, k = split_proposition(ap)
        if k == i + 1 and lab not in labels:
            return False
    for ap in cube.neg:
        lab, k = split_proposition(ap)
        if (k is None or k == i + 1) and lab in labels:
            return False
    return True


def relaxed_edges(automaton, i: int, labels: Sequence[frozenset[str]], succ) -> list[tuple]:
    """Edges ``(s, r, t, r2, w)`` of agent ``i``'s relaxation of ``automaton``.

    ``labels[r]``: the labels of agent ``i``'s region ``r``; ``succ[r]``: its ``(r2, w)`` moves.
    """
    out = []
    p = len(succ)
    for e in automaton.edges:
        holds = [any(_relaxed(cube, i, labels[r]) for cube in e.guard.cubes) for r in range(p)]
        for r in range(p):
            for r2, w in succ[r]:
                if holds[r2]:
                    out.append((e.source, r, e.target, r2, w))
    return out


def _cheapest_accepting_cycle(automaton, i: int, labels, succ) -> float:
    """Cheapest closed walk (one step or more) of agent ``i``'s relaxation of ``automaton``
    through a node with an accepting automaton state; 0 when too large to compute here."""
    p = len(succ)
    n = automaton.n_states
    acc = sorted(automaton.accepting)
    if len(acc) * p * n * p > _WORK_LIMIT:
        return 0.0
    out: list[list[tuple[int, float]]] = [[] for _ in range(n * p)]
    for s, r, t, r2, w in relaxed_edges(automaton, i, labels, succ):
        out[s * p + r].append((t * p + r2, w))
    best = _INF
    for f in acc:
        for r in range(p):
            src = f * p + r
            dist = {src: 0.0}
            heap = [(0.0, src)]
            while heap:
                d, x = heapq.heappop(heap)
                if d >= best:
                    break
                if d > dist[x]:
                    continue
                for y, w in out[x]:
                    nd = d + w
                    if y == src:
                        best = min(best, nd)
                    elif nd < dist.get(y, _INF) and nd < best:
                        dist[y] = nd
                        heapq.heappush(heap, (nd, y))
    return best


def accepting_cycle_bound(wts, parts: Sequence, succ) -> float:
    """Lower bound on the cost of a product cycle through an accepting product state.

    ``parts``: the task's automata (one, or the classes of a
    :class:`secmarl.conjuncts.ProductAutomaton`, each of which must accept on every such
    cycle); ``succ[i][r]``: agent ``i``'s moves.  Per agent the largest over the parts of the
    cheapest accepting closed walk of its relaxation, summed over agents (the module doc).
    """
    total = 0.0
    for i, w in enumerate(wts):
        total += max(_cheapest_accepting_cycle(a, i, w.labels, succ[i]) for a in parts)
    return total

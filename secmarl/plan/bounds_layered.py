"""Layered relaxations: the per-agent product automaton's terminal and synchronous bounds.

:class:`LayeredRelaxation` splits an agent's :class:`~secmarl.plan.bounds.Relaxation` of one
task class into two layers ("this class must still accept" / "has accepted"), and the functions
below build the A* tables of :meth:`secmarl.plan.task_automaton.ProductAutomaton.terminal_bound`
and ``cycle_tables`` from it (issue 25; docs/planning.md, "Per-agent task automata").
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from secmarl.plan.bounds import _MATRIX_LIMIT, Relaxation, reverse_to_targets

__all__ = [
    "LayeredRelaxation",
    "layered_return_tables",
    "layered_sync_tables",
    "layered_terminal_tables",
    "terminal_costs",
]

_INF = math.inf


def sync_minimum(cells: Sequence[tuple], steps: Sequence[int]) -> float:
    """``min over c in steps of sum over cells (t, layer, comp, r) of t[c][layer][comp][r]``:
    the synchronous bound's minimum over step counts of the agents' summed tables (the same
    order of additions in every caller, so the kernels agree bit for bit)."""
    least = _INF
    for c in steps:
        total = 0.0
        for t, layer, comp, r in cells:
            total += t[c][layer][comp][r]
        if total < least:
            least = total
    return least


class LayeredRelaxation:
    """Agent ``i``'s relaxation ``rel`` of one class of a
    :class:`~secmarl.plan.task_automaton.ProductAutomaton` with a layer that remembers whether
    the class has been accepting on the way.

    Two copies of ``rel``'s nodes: layer 0 (the class still has to be accepting) and layer 1
    (it has been; node ``size + x``); an edge into a state of ``accepting`` (the class's
    accepting states) leads from layer 0 to layer 1, every other edge stays in its layer.  A
    real run projects, for each class and agent, onto a path of this graph that enters layer 1
    at (or before) the position where the product's counter passes the class
    (:meth:`~secmarl.plan.task_automaton.ProductAutomaton.cycle_layers` says which layer a
    product node reads).
    """

    def __init__(self, rel: Relaxation, accepting) -> None:
        self.rel = rel
        self.n, self.p, self.size = n, p, size = rel.n, rel.p, rel.size
        acc = np.zeros(n, dtype=bool)
        acc[[f for f in accepting if 0 <= f < n]] = True
        self.acc = acc
        up = acc[rel.cols // p]  # edges entering an accepting state: layer 0 -> 1
        src = np.concatenate([rel.rows, rel.rows + size])
        dst = np.concatenate([np.where(up, rel.cols + size, rel.cols), rel.cols + size])
        wts = np.concatenate([rel.weights, rel.weights])
        self.graph = csr_matrix((wts, (src, dst)), shape=(2 * size, 2 * size))
        self.reverse = csr_matrix((wts, (dst, src)), shape=(2 * size, 2 * size))
        self._walks: np.ndarray | None = None

    def tables(self, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(D, U)`` of shape ``(2, n, p)`` from distances ``dist`` over the layered nodes:
        ``D[L][t][r] = dist[L * size + t * p + r]`` (the letter of ``r`` read) and
        ``U[L][t][r]`` the cheapest ``D[L'][t'][r]`` over the edges ``t -> t'`` whose relaxed
        guard holds at ``r`` (the letter not yet read; ``L' = 1`` when ``L = 1`` or ``t'`` is
        accepting).  With ``dist`` a shortest-path potential of the layered graph both are
        consistent: a micro-move of the agent is one of its edges, a letter read one of
        ``U``'s minima."""
        rel, n, p = self.rel, self.n, self.p
        D = np.asarray(dist, dtype=float).reshape(2, n, p)
        U = np.full((2, n, p), _INF)
        for k, e in enumerate(rel.automaton.edges):
            ok = np.asarray(rel.holds[k], dtype=bool)
            lift = 1 if self.acc[e.target] else 0
            for layer in (0, 1):
                U[layer, e.source] = np.minimum(
                    U[layer, e.source], np.where(ok, D[max(layer, lift), e.target], _INF)
                )
        return D, U

    def to_targets(self, targets: Sequence[int], costs: Sequence[float]) -> np.ndarray:
        """Cheapest ``path cost + costs[k]`` from every layered node to ``targets[k]``."""
        rev = self.reverse.tocoo()  # graph edges col -> row
        return reverse_to_targets(rev.col, rev.row, rev.data, 2 * self.size, targets, costs)

    def closed_walks(self) -> np.ndarray:
        """``W[x]``: the cheapest closed walk (one step or more) from ``x = t * p + r`` back to
        itself through an accepting state of the class (inf: none): the cheapest path from
        ``(0, x)`` to ``(1, x)`` (it has a step: only an edge changes the layer); computed
        once."""
        if self._walks is not None:
            return self._walks
        size = self.size
        out = np.full(size, _INF)
        chunk = max(1, _MATRIX_LIMIT // max(2 * size, 1))
        for k in range(0, size, chunk):
            part = np.arange(k, min(size, k + chunk))
            dist = np.atleast_2d(dijkstra(self.graph, directed=True, indices=part))
            out[part] = dist[np.arange(len(part)), size + part]
        self._walks = out
        return out


def layered_return_tables(rel: Relaxation, accepting, target: int) -> tuple[np.ndarray, np.ndarray]:
    """The cycle search's tables of agent ``i`` back to ``target = s * p + r`` in its
    relaxation ``rel`` of one class (``accepting``: the class's accepting states):
    :meth:`LayeredRelaxation.tables` of the cheapest cost to ``(1, target)``.  A real cycle
    back to a product state projects, for each class and agent, onto a path of the layered
    graph that ends in layer 1 (the class must be accepting before the cycle closes).
    Returns ``(D, U)`` as arrays of shape ``(2, n, p)`` (inf: no such path)."""
    lay = LayeredRelaxation(rel, accepting)
    return lay.tables(lay.to_targets([lay.size + target], [0.0]))


def terminal_costs(lay: LayeredRelaxation, factor: float) -> np.ndarray:
    """``factor`` times the class's closed walks (:meth:`LayeredRelaxation.closed_walks`) per
    node ``x = t * p + r``: the terminal cost of ending a prefix at ``(1, x)`` (no walk: 0, so
    that such states are still reached; capped at ``1e300``)."""
    walks = lay.closed_walks()
    return np.where(walks < _INF, np.minimum(factor * walks, 1e300), 0.0)


def layered_terminal_tables(
    lay: LayeredRelaxation, factor: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The prefix search's tables of agent ``i`` in its layered relaxation ``lay`` of one class
    with terminal cycle costs: :meth:`LayeredRelaxation.tables` of the cheapest ``path cost +``
    :func:`terminal_costs` to a layer-1 node ``(1, x)``; returns ``(D, U, costs)``.

    Admissible: a lasso through an accepting product state ``a`` (counter complete, every
    class passed) projects onto a layered path from the node's layer to ``(1, a_j, r_i(a))``
    and, its cycle returning to ``a`` with every class accepting again on the way, onto a
    closed walk of ``W`` from there; with ``factor = (1 - beta) / beta`` the lasso's objective
    over ``beta`` is at least ``g`` plus each agent's path and ``factor`` times its walk, in
    every class.  Consistent: a shortest-path potential of the layered graph."""
    costs = terminal_costs(lay, factor)
    size = lay.size
    D, U = lay.tables(lay.to_targets(np.arange(size, 2 * size), costs))
    return D, U, costs


def _step_min(src: np.ndarray, dst: np.ndarray, w: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``out[x] = min over edges x -> y of w + v[y]`` (inf: no edge)."""
    out = np.full(len(v), _INF)
    np.minimum.at(out, src, w + v[dst])
    return out


def layered_sync_tables(
    lay: LayeredRelaxation, costs: np.ndarray, free: np.ndarray, horizon: int
) -> tuple[np.ndarray, np.ndarray]:
    """Agent ``i``'s prefix tables by the number of steps left (the prefix's length is common
    to all agents: issue 25's diagnosis of the sequencing families).

    ``E[c][L][t][r]`` for ``c < horizon``: the cheapest walk of exactly ``c`` steps from
    ``(L, t, r)`` (the letter of ``r`` read) to a layer-1 node ``(1, x)`` plus ``costs[x]``
    (:func:`terminal_costs`); ``E[horizon]``: the same over walks of at least ``horizon``
    steps (from ``free``, the cheapest over any length: :func:`layered_terminal_tables`'s
    ``D``).  ``U[c]``: the same with the letter of ``r`` still to be read and ``c`` letters
    left, the pending one included (``U[0]`` inf).  Returns arrays of shape ``(horizon + 1, 2,
    n, p)``.

    Every agent of a lasso through an accepting state ``c`` letters ahead walks exactly ``c``
    steps of its relaxation to it, so ``min over c of sum_i E_i[c]`` (the bucket
    ``c = horizon`` standing for every longer prefix) bounds the lasso's cost to come.  It is
    consistent: each ``E[c]`` is one step of ``E[c - 1]`` (a micro-move leads from ``E[c]`` to
    ``U[c]``, a letter from ``U[c]`` to ``E[c - 1]``), and the bucket ``E[horizon]`` (at least
    ``horizon`` steps) is one step of the bucket's own predecessor, which it never exceeds
    (longer walks are a subset)."""
    size, n, p = lay.size, lay.n, lay.p
    g = lay.graph.tocoo()
    src, dst, w = g.row.astype(np.int64), g.col.astype(np.int64), g.data.astype(float)
    exact = np.full(2 * size, _INF)
    exact[size:] = costs
    at_least = np.asarray(free, dtype=float).reshape(2 * size)
    E = np.empty((horizon + 1, 2 * size))
    U = np.full((horizon + 1, 2, n, p), _INF)
    for c in range(horizon):
        E[c] = exact
        if c + 1 < horizon:
            exact = _step_min(src, dst, w, exact)
    for c in range(1, horizon + 1):  # at least c steps: one step of at least c - 1
        prev = at_least
        at_least = _step_min(src, dst, w, at_least)
        if c == horizon:
            E[horizon] = at_least
            U[horizon] = lay.tables(prev)[1]
    for c in range(1, horizon):
        U[c] = lay.tables(E[c - 1])[1]
    return E.reshape(horizon + 1, 2, n, p), U

"""A dense, task-grounded potential for the drone env: distance in the abstraction's product.

The environment's ``"progress"`` reward measures progress in the task automaton alone; on the
case study that distance is 1 from the start until the first acceptance, so it gives no signal.
:class:`AbstractionPotential` measures progress in the product of the agents' *abstraction* with
the automaton instead, the graph the planner searches:

* **Product.** Nodes ``(x, s)``: a global state ``x`` (one region index per agent, every
  combination) and an automaton state ``s``.  The gWTS is the synchronous product of the agents'
  WTSs (Definition 2, :func:`secmarl.abstraction.build_wts`), an edge ``(x, s) -> (x', s')``
  exists iff ``x -> x'`` in the gWTS and ``s' in delta(s, L(x'))`` (the product convention of
  ``docs/architecture.md``; ``L`` is :func:`secmarl.ltl.labels.global_letter`).
* **Targets.** Accepting nodes (``s in F``) that lie on a cycle of that product (an SCC with
  more than one node, or a self-loop), so acceptance can recur.
* **Distance.** ``D(x, s)``: fewest *moves* from ``(x, s)`` to a target, one per global step,
  where a move is a gWTS edge with ``x' != x``.  Edges with ``x' = x`` (every agent stays) are
  kept for the cycle test only: the environment reads a new letter only when some drone switches
  region (Definition 7), so staying is stuttering and never advances its automaton.  ``D`` is
  computed once, by a multi-source breadth-first search backwards from the targets
  (``scipy.sparse.csgraph``, unit weights).
* **Potential of the environment's state** (regions ``x``, tracked automaton set ``S``,
  positions ``p``)::

      phi = d + c,   d = min_{s in S} D(x, s),
      c = min over next global states x' on a shortest path of
          mean over the agents i with x'_i != x_i of
          min(1, |p_i - centroid(x'_i)| / R(x_i, x'_i))

  with ``R(q, q')`` the largest distance from a point of region ``q`` (a vertex) to the centroid
  of ``q'``.  ``c`` in ``[0, 1]`` is the fraction of the way still to go to the next region's
  centroid, relative to the farthest point of the current region, so every move inside a region
  towards the next one gets signal (normalising by the centroid-to-centroid distance instead
  would saturate at 1, and give no signal, in the far half of a large region); ``c = 0`` at a
  target.  ``phi = d_max + 2`` (``d_max``
  the largest finite distance) when no target is reachable (empty set: task violated) or a drone
  is outside the workspace.

Along a shortest path of moves, ``d`` decreases by exactly 1 per step; no step lowers it by more
(``tests/test_env_shaping.py`` checks both against a brute-force product).  The reward built on it,
``phi_before - phi_after`` (Ng, Harada, Russell 1999, potential-based shaping with the
undiscounted difference), telescopes: over an episode it sums to ``phi_0 - phi_T``.

Examples
--------
>>> from secmarl.abstraction.wts import WTS, Transition
>>> from secmarl.ltl import translate
>>> w = WTS(agent="a", states=("A", "B", "C"), initial=(0,),
...         transitions=tuple(Transition(i, j, 1.0) for i, j in
...                           [(0, 0), (0, 1), (1, 0), (1, 2), (2, 1), (2, 2)]),
...         labels=(frozenset(), frozenset(), frozenset({"goal"})), observations=("y",) * 3,
...         secret=(False,) * 3)
>>> pot = AbstractionPotential.build([w], translate("G F goal"))
>>> pot.abstract_distance((0,), pot.automaton.step(pot.automaton.initial, frozenset()))
2.0
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from secmarl.ltl.labels import global_letter

__all__ = ["AbstractionPotential", "ProductTooLarge", "MAX_PRODUCT_STATES", "type_b_states"]

MAX_PRODUCT_STATES = 2_000_000


class ProductTooLarge(ValueError):
    """The explicit product would have more than ``max_states`` nodes."""


def _global_adjacency(wts: Sequence[Any]) -> sparse.csr_matrix:
    """Boolean adjacency of the gWTS over mixed-radix global indices (agent 0 most significant)."""
    adj = None
    for w in wts:
        n = int(w.n_states)
        rows = [tr.source for tr in w.transitions]
        cols = [tr.target for tr in w.transitions]
        local = sparse.csr_matrix(
            (np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, n), dtype=np.int8
        )
        adj = local if adj is None else sparse.kron(adj, local, format="csr")
    assert adj is not None
    adj.sum_duplicates()
    adj.data[:] = 1
    return adj


def type_b_states(wts: Sequence[Any]) -> np.ndarray:
    """Which global states satisfy Type-B (Definition 6): a boolean mask over the gWTS.

    A global state ``x`` (one region per agent) is Type-B secure iff every agent ``i`` in one
    of its secret regions has another agent ``j != i`` whose region shows the same
    observation symbol.  The mask is indexed like :func:`_global_adjacency` (mixed radix,
    agent 0 most significant), the ``keep`` argument of :meth:`AbstractionPotential.build`.

    Parameters
    ----------
    wts : sequence of WTS
        One per agent (``secret`` and ``observations`` per region).

    Returns
    -------
    numpy.ndarray
        Shape ``(prod(n_states),)``, boolean.

    Examples
    --------
    >>> from secmarl.abstraction.wts import WTS, Transition
    >>> def w(name, secret):
    ...     return WTS(agent=name, states=("A", "B"), initial=(0,),
    ...                transitions=(Transition(0, 1, 1.0),), labels=(frozenset(),) * 2,
    ...                observations=("y1", "y2"), secret=secret)
    >>> type_b_states([w("a", (False, True)), w("b", (False, False))]).tolist()
    [True, True, False, True]
    """
    sizes = [int(w.n_states) for w in wts]
    grids = np.indices(sizes).reshape(len(sizes), -1)  # (M, N): agent k's region per state
    symbols: dict[str, int] = {}
    obs = np.stack(
        [
            np.array([symbols.setdefault(o, len(symbols)) for o in w.observations])[grids[k]]
            for k, w in enumerate(wts)
        ]
    )
    secret = np.stack([np.asarray(w.secret, dtype=bool)[grids[k]] for k, w in enumerate(wts)])
    same = obs[:, None, :] == obs[None, :, :]  # (M, M, N)
    same[np.arange(len(wts)), np.arange(len(wts))] = False
    return ~(secret & ~same.any(axis=1)).any(axis=0)


def _unit(matrix: sparse.spmatrix) -> sparse.csr_matrix:
    out = sparse.csr_matrix(matrix)
    out.sum_duplicates()
    out.data = np.ones_like(out.data, dtype=np.float64)
    return out


@dataclass(frozen=True, eq=False)
class AbstractionPotential:
    """Distances in the (gWTS x NBA) product and the potential of an environment state.

    Build with :meth:`build`.  Attributes are read-only arrays.

    Attributes
    ----------
    n_regions : tuple of int
        Regions per agent (global index = mixed radix, agent 0 most significant).
    n_nba : int
        Automaton states ``S``.
    distance : ndarray of float, shape (prod(n_regions), S)
        ``D(x, s)``, ``inf`` where no target is reachable.
    target : ndarray of bool, same shape
        Accepting product nodes on a cycle.
    unreachable : float
        ``d_max + 2``, the potential's value when no target is reachable.
    """

    automaton: Any
    n_regions: tuple[int, ...]
    n_nba: int
    distance: np.ndarray
    target: np.ndarray
    unreachable: float
    _moves: sparse.csr_matrix = field(repr=False)
    _centroids: np.ndarray | None = field(repr=False)
    _reach: np.ndarray | None = field(repr=False)
    _radix: np.ndarray = field(repr=False)
    _next_cache: dict = field(default_factory=dict, repr=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def build(
        cls,
        wts: Sequence[Any],
        automaton: Any,
        *,
        centroids: np.ndarray | None = None,
        vertices: Sequence[np.ndarray] | None = None,
        max_states: int = MAX_PRODUCT_STATES,
        keep: np.ndarray | None = None,
    ) -> AbstractionPotential:
        """Build the product and its distances.

        Parameters
        ----------
        wts
            One WTS per agent (:func:`secmarl.abstraction.build_wts`), same state list each.
        automaton
            The task's :class:`secmarl.ltl.BuchiAutomaton`.
        centroids
            ``(p, n)`` region centroids for the continuous sub-term (``None``: ``c = 0``).
        vertices
            Per region, its ``(k, n)`` vertices, for ``R(q, q')`` (``None``: the region's
            centroid stands for its farthest point, ``R = |centroid(q) - centroid(q')|``).
        max_states
            Refuse (:class:`ProductTooLarge`) products with more nodes than this.
        keep
            Optional boolean mask over the global states (mixed-radix index): only edges between
            kept states are product edges, so distances are measured inside that part of the
            gWTS (e.g. the Type-B secure global states, :mod:`secmarl.rl.options`).  ``None``
            (default): the whole gWTS.
        """
        n_regions = tuple(int(w.n_states) for w in wts)
        n_global = int(np.prod(n_regions))
        S = int(automaton.n_states)
        if n_global * S > max_states:
            raise ProductTooLarge(
                f"the product has {n_global} x {S} = {n_global * S} states (limit {max_states})"
            )
        adj = _global_adjacency(wts).tocoo()
        if keep is not None:
            keep = np.asarray(keep, dtype=bool).reshape(n_global)
            inside = keep[adj.row] & keep[adj.col]
            adj = sparse.coo_matrix(
                (adj.data[inside], (adj.row[inside], adj.col[inside])), shape=adj.shape
            )
        radix = np.array(
            [int(np.prod(n_regions[k + 1 :])) for k in range(len(n_regions))], dtype=np.int64
        )
        # letter of every global state, restricted to the automaton's APs
        aps = frozenset(automaton.aps)
        codes = np.empty(n_global, dtype=np.int64)
        letters: dict[frozenset[str], int] = {}
        for g, x in enumerate(itertools.product(*(range(n) for n in n_regions))):
            labels = [w.labels[xi] for w, xi in zip(wts, x, strict=True)]
            letter = global_letter(labels, restrict=aps)
            codes[g] = letters.setdefault(letter, len(letters))
        # NBA transition pairs per letter
        pairs = []
        for letter in letters:
            src = [s for s in range(S) for _ in automaton.successors(s, letter)]
            dst = [t for s in range(S) for t in automaton.successors(s, letter)]
            pairs.append((np.array(src, dtype=np.int64), np.array(dst, dtype=np.int64)))
        rows_all, cols_all = [], []
        gsrc, gdst = adj.row.astype(np.int64), adj.col.astype(np.int64)
        for code, (ns, nd) in enumerate(pairs):
            sel = codes[gdst] == code
            if not sel.any() or ns.size == 0:
                continue
            a, b = gsrc[sel], gdst[sel]
            rows_all.append((a[:, None] * S + ns[None, :]).ravel())
            cols_all.append((b[:, None] * S + nd[None, :]).ravel())
        N = n_global * S
        rows = np.concatenate(rows_all) if rows_all else np.zeros(0, dtype=np.int64)
        cols = np.concatenate(cols_all) if cols_all else np.zeros(0, dtype=np.int64)
        full = _unit(sparse.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(N, N)))
        move = (rows // S) != (cols // S)
        moves = _unit(
            sparse.coo_matrix((np.ones(int(move.sum())), (rows[move], cols[move])), shape=(N, N))
        )

        # targets: accepting nodes on a cycle of the full product
        _, comp = csgraph.connected_components(full, directed=True, connection="strong")
        size = np.bincount(comp, minlength=N)
        self_loop = np.zeros(N, dtype=bool)
        self_loop[rows[rows == cols]] = True
        on_cycle = (size[comp] > 1) | self_loop
        accepting = np.zeros(S, dtype=bool)
        accepting[list(automaton.accepting)] = True
        target = on_cycle & np.tile(accepting, n_global)

        # backward multi-source BFS over the moves (unit weights: Dijkstra = BFS)
        if target.any():
            dist = csgraph.dijkstra(
                moves.T.tocsr(), directed=True, indices=np.flatnonzero(target), min_only=True
            )
        else:
            dist = np.full(N, np.inf)
        finite = dist[np.isfinite(dist)]
        unreachable = float(finite.max() + 2) if finite.size else 2.0
        cen = reach = None
        if centroids is not None:
            cen = np.asarray(centroids, dtype=float)
            pts = [cen[i][None, :] for i in range(len(cen))] if vertices is None else vertices
            reach = np.array(
                [
                    [np.linalg.norm(np.asarray(v, dtype=float) - c, axis=1).max() for c in cen]
                    for v in pts
                ]
            )
        return cls(
            automaton=automaton,
            n_regions=n_regions,
            n_nba=S,
            distance=dist.reshape(n_global, S),
            target=target.reshape(n_global, S),
            unreachable=unreachable,
            _moves=moves,
            _centroids=cen,
            _reach=reach,
            _radix=radix,
        )

    # ------------------------------------------------------------------ queries
    def global_index(self, regions: Iterable[int]) -> int:
        """Mixed-radix index of a global state (region indices in agent order)."""
        return int(np.dot(np.asarray(list(regions), dtype=np.int64), self._radix))

    def global_state(self, index: int) -> tuple[int, ...]:
        """Inverse of :meth:`global_index`."""
        return tuple(int(v) for v in (index // self._radix) % np.asarray(self.n_regions))

    def abstract_distance(self, regions: Sequence[int], states: Iterable[int]) -> float:
        """``d = min_{s in states} D(x, s)`` (``inf``: no target reachable, empty set)."""
        states = list(states)
        if not states or min(regions) < 0:
            return float("inf")
        return float(self.distance[self.global_index(regions), states].min())

    def next_states(self, regions: Sequence[int], states: frozenset[int]) -> np.ndarray:
        """Global states ``x'`` one move along a shortest path, shape ``(K, M)`` (cached)."""
        key = (tuple(int(r) for r in regions), states)
        hit = self._next_cache.get(key)
        if hit is not None:
            return hit
        g = self.global_index(regions)
        d = self.abstract_distance(regions, states)
        out: set[int] = set()
        if np.isfinite(d) and d > 0:
            S = self.n_nba
            for s in states:
                if self.distance[g, s] != d:
                    continue
                row = g * S + s
                succ = self._moves.indices[self._moves.indptr[row] : self._moves.indptr[row + 1]]
                good = succ[self.distance.reshape(-1)[succ] == d - 1]
                out.update(int(v) for v in good // S)
        arr = np.array([self.global_state(v) for v in sorted(out)], dtype=np.int64).reshape(
            -1, len(self.n_regions)
        )
        self._next_cache[key] = arr
        return arr

    def continuous_term(
        self, regions: Sequence[int], states: frozenset[int], positions: np.ndarray
    ) -> float:
        """``c`` in ``[0, 1]``: the fraction of the way left to the next region's centroid."""
        if self._centroids is None:
            return 0.0
        nxt = self.next_states(regions, states)
        if nxt.shape[0] == 0:
            return 0.0
        cen = self._centroids
        here = np.asarray(regions, dtype=np.int64)
        p = np.asarray(positions, dtype=float)
        moving = nxt != here[None, :]  # (K, M)
        goal = cen[nxt]  # (K, M, n)
        span = self._reach[here[None, :], nxt]  # (K, M)
        left = np.linalg.norm(p[None, :, :] - goal, axis=2)
        frac = np.minimum(1.0, left / np.maximum(span, 1e-12))
        per = np.where(moving, frac, 0.0).sum(axis=1) / np.maximum(moving.sum(axis=1), 1)
        return float(per.min())

    def potential(
        self, regions: Sequence[int], states: frozenset[int], positions: np.ndarray | None = None
    ) -> float:
        """``phi = d + c`` of the module docstring (``unreachable`` when ``d`` is infinite)."""
        d = self.abstract_distance(regions, states)
        if not np.isfinite(d):
            return self.unreachable
        if positions is None or d == 0:
            return d
        return d + self.continuous_term(regions, states, positions)

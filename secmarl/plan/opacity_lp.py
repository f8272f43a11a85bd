"""The flow LP of a randomised secure plan over one observation lasso (issue 21).

Fix an *observation lasso* ``O = o_0 .. o_{m-1} (o_m .. o_{m+L-1})^omega`` (global observation
symbols) and a number of laps ``c``.  The graph ``G(O, c)`` has one layer per step of
``O``'s prefix and ``c L`` ring layers; a node of layer ``t`` is a product state ``(x, s)`` of
the secure system ``W`` (:func:`secmarl.security.twin.secure_system`: real, and for Type-A copy,
components) and the Büchi automaton whose real state shows ``O(t)``; ring nodes carry one more
bit, "an accepting automaton state has been seen in this lap", and the ring's last layer wraps
to its first only from nodes with the bit set.  Edges are product edges between consecutive
layers (weight ``w_g`` of the real move).

A unit flow through ``G(O, c)`` -- from the initial nodes through the prefix layers into the
first ring layer, then a circulation of the ring whose first-layer flow equals what the prefix
delivers -- *is* a mixture of lassos (:func:`decompose`): each prefix path is matched with an
entry of a ring cycle at the same node, and a ring cycle that wraps ``j`` times is entered at
each of its ``j`` passes with the cycle's flow.  With these rotations the probability of every
node at step ``m + l c L + r`` is the flow through its ring layer ``r``, for every lap ``l``.
Every run of the mixture shows ``O``, so the intruder's observation prefix is the same for all
of them and the current-state posterior of agent ``i`` at step ``t`` is the flow through the
nodes of layer ``t`` where agent ``i`` is secret: the constraint ``posterior <= theta`` is one
linear inequality per layer and agent.  The objective is the expected
``beta J_prefix + (1 - beta) J_suffix`` with ``J_prefix`` the cost of the first ``m`` steps and
``J_suffix`` the cost of one lap of the ring, ``c L`` steps: the mixture's distribution over
states is periodic with that period, so this is the expected cost of one period of the policy
(for one run of period ``c L``, its ``Plan``-style ``J_suffix``).
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import coo_matrix

from secmarl.abstraction.gwts import observation
from secmarl.abstraction.wts import WTS
from secmarl.errors import BudgetExceededError, SolverError
from secmarl.ltl.labels import global_letter

__all__ = [
    "ObservationLasso",
    "SecureModel",
    "LayeredGraph",
    "build_layers",
    "solve_flow",
    "decompose",
]

Obs = tuple[str, ...]


@dataclass(frozen=True)
class ObservationLasso:
    """``prefix cycle^omega`` of global observations; ``cycle`` is of minimal period.

    With step flags (``flags_cycle`` not ``None``; the security game's discrete-step flag,
    ``docs/opacity.md``): ``flags_prefix[t - 1]`` is the flag of step ``t = 1 .. m`` (the move
    into ``O(t)``; the last one enters the cycle), ``flags_cycle[r]`` that of the move into
    cycle position ``r`` (``r = 0``: the wrap from the cycle's end).  The cycle is then of
    minimal period as pairs (symbols, flag).
    """

    prefix: tuple[Obs, ...]
    cycle: tuple[Obs, ...]
    flags_prefix: tuple[bool, ...] | None = None
    flags_cycle: tuple[bool, ...] | None = None

    def at(self, t: int) -> Obs:
        """``O(t)``."""
        m = len(self.prefix)
        return self.prefix[t] if t < m else self.cycle[(t - m) % len(self.cycle)]

    @property
    def switches(self) -> bool:
        """Whether the lasso carries step flags."""
        return self.flags_cycle is not None

    def flag(self, t: int) -> bool | None:
        """The step flag of ``t >= 1`` (some agent switched region), ``None`` without flags."""
        if self.flags_cycle is None:
            return None
        m = len(self.prefix)
        return self.flags_prefix[t - 1] if t <= m else self.flags_cycle[(t - m) % len(self.cycle)]


class SecureModel:
    """The secure system of a security kind with the automaton, as the LP and search need it.

    ``real(x)`` is the real global state of a node of the secure system ``system``; observations,
    letters and secret flags are cached per real state.
    """

    def __init__(self, wts: Sequence[WTS], system, automaton, twin: bool) -> None:
        self.wts = tuple(wts)
        self.system = system
        self.automaton = automaton
        self.twin = twin
        self.aps = frozenset(automaton.aps)
        self._obs: dict = {}
        self._letter: dict = {}
        self._secret: dict = {}

    def real(self, x: Hashable):
        return x[0] if self.twin else x

    def obs(self, x: Hashable) -> Obs:
        q = self.real(x)
        hit = self._obs.get(q)
        if hit is None:
            hit = self._obs[q] = observation(self.wts, q)
        return hit

    def letter(self, x: Hashable) -> frozenset[str]:
        q = self.real(x)
        hit = self._letter.get(q)
        if hit is None:
            labels = [w.labels[qi] for w, qi in zip(self.wts, q, strict=True)]
            hit = self._letter[q] = global_letter(labels, self.aps)
        return hit

    def secret(self, x: Hashable) -> tuple[bool, ...]:
        q = self.real(x)
        hit = self._secret.get(q)
        if hit is None:
            hit = self._secret[q] = tuple(w.secret[qi] for w, qi in zip(self.wts, q, strict=True))
        return hit

    def initial_nodes(self) -> list[tuple[Hashable, int]]:
        out = []
        for x in self.system.initial:
            for s0 in self.automaton.initial:
                for s in self.automaton.successors(s0, self.letter(x)):
                    out.append((x, s))
        return sorted(set(out), key=repr)

    def successors(self, x: Hashable, s: int):
        for y, w in self.system.edges[x]:
            for t in self.automaton.successors(s, self.letter(y)):
                yield y, t, w


@dataclass
class LayeredGraph:
    """``G(O, c)``: nodes ``(layer, x, s, bit)`` (bit 0 in the prefix), edges with weights."""

    model: SecureModel
    lasso: ObservationLasso
    laps: int
    nodes: list[tuple[int, Hashable, int, int]]
    edges: list[tuple[int, int, float]]
    m: int
    ring: int

    def is_wrap(self, k: int) -> bool:
        u, v, _ = self.edges[k]
        return self.nodes[u][0] == self.m + self.ring - 1 and self.nodes[v][0] == self.m


def build_layers(
    model: SecureModel, lasso: ObservationLasso, laps: int, *, max_nodes: int = 2_000_000
) -> LayeredGraph:
    """Build ``G(O, c)`` forward from the initial nodes, then drop nodes without a way on."""
    m, ring = len(lasso.prefix), laps * len(lasso.cycle)
    acc = model.automaton.accepting
    index: dict[tuple, int] = {}
    nodes: list[tuple] = []
    out: list[list[tuple[int, float]]] = []

    def add(key) -> int:
        k = index.get(key)
        if k is None:
            if len(nodes) >= max_nodes:
                raise BudgetExceededError(
                    f"the layered graph of the opacity LP passed {max_nodes} nodes",
                    stage="opacity",
                )
            k = index[key] = len(nodes)
            nodes.append(key)
            out.append([])
        return k

    initial = [(x, s) for x, s in model.initial_nodes() if model.obs(x) == lasso.at(0)]
    initial_set = set(initial)
    frontier = [add((0, x, s, int(m == 0 and s in acc))) for x, s in initial]
    while frontier:
        nxt = []
        for k in frontier:
            layer, x, s, bit = nodes[k]
            if layer == m + ring - 1 and not bit:
                continue  # the lap saw no accepting state: no wrap
            new_layer = layer + 1 if layer + 1 < m + ring else m
            want = lasso.at(new_layer)
            # the step flag of the move: prefix steps 1 .. m, then one ring lap's (any lap)
            flag = lasso.flag(layer + 1 if layer < m else m + ring + (layer + 1 - m) % ring)
            for y, t, w in model.successors(x, s):
                if model.obs(y) != want:
                    continue
                if flag is not None and (model.real(y) != model.real(x)) != flag:
                    continue
                if new_layer < m:
                    b = 0
                elif new_layer == m:
                    if m == 0 and (y, t) not in initial_set:
                        continue  # with no prefix, every entry of the ring is a start
                    b = int(t in acc)
                else:
                    b = int(bit or t in acc)
                key = (new_layer, y, t, b)
                fresh = key not in index
                v = add(key)
                out[k].append((v, w))
                if fresh:
                    nxt.append(v)
        frontier = nxt
    # prune: repeatedly drop nodes without out-edges (no lasso goes through them)
    alive = [True] * len(nodes)
    changed = True
    while changed:
        changed = False
        for k in range(len(nodes)):
            if alive[k] and not any(alive[v] for v, _ in out[k]):
                alive[k] = False
                changed = True
    keep = [k for k in range(len(nodes)) if alive[k]]
    renum = {k: i for i, k in enumerate(keep)}
    new_nodes = [nodes[k] for k in keep]
    edges = [(renum[k], renum[v], w) for k in keep for v, w in out[k] if alive[v]]
    return LayeredGraph(model, lasso, laps, new_nodes, edges, m, ring)


def solve_flow(
    g: LayeredGraph, beta: float, theta: float | None
) -> tuple[float, np.ndarray, float] | None:
    """The cheapest unit flow of ``g`` with every layer's secret mass at most ``theta``.

    ``theta=None`` minimises ``theta`` instead (the smallest feasible one).  Returns
    ``(objective, edge flows, theta)`` or ``None`` when infeasible.
    """
    n, e = len(g.nodes), len(g.edges)
    if n == 0:
        return None
    layers = g.m + g.ring
    starts = [k for k, nd in enumerate(g.nodes) if nd[0] == 0]
    nvar = e + (len(starts) if g.m > 0 else 0) + 1  # edges, supplies, theta
    tvar = nvar - 1
    supply = {k: e + i for i, k in enumerate(starts)} if g.m > 0 else {}
    rows, cols, vals = [], [], []
    eq_rhs = []
    r = 0
    src, dst = np.array([u for u, _, _ in g.edges]), np.array([v for _, v, _ in g.edges])
    out_of = [[] for _ in range(n)]
    in_of = [[] for _ in range(n)]
    for k in range(e):
        out_of[src[k]].append(k)
        in_of[dst[k]].append(k)
    wrap = np.array([g.is_wrap(k) for k in range(e)], dtype=bool)
    for v, nd in enumerate(g.nodes):
        layer = nd[0]
        if layer == 0 and g.m > 0:  # supply = out
            rows += [r] * (len(out_of[v]) + 1)
            cols += out_of[v] + [supply[v]]
            vals += [1.0] * len(out_of[v]) + [-1.0]
        elif layer == g.m:  # ring entry: prefix in = out, wrap in = out
            pre = [k for k in in_of[v] if not wrap[k]]
            wr = [k for k in in_of[v] if wrap[k]]
            if g.m > 0:
                rows += [r] * (len(pre) + len(out_of[v]))
                cols += pre + out_of[v]
                vals += [1.0] * len(pre) + [-1.0] * len(out_of[v])
                eq_rhs.append(0.0)
                r += 1
            rows += [r] * (len(wr) + len(out_of[v]))
            cols += wr + out_of[v]
            vals += [1.0] * len(wr) + [-1.0] * len(out_of[v])
        else:
            rows += [r] * (len(in_of[v]) + len(out_of[v]))
            cols += in_of[v] + out_of[v]
            vals += [1.0] * len(in_of[v]) + [-1.0] * len(out_of[v])
        eq_rhs.append(0.0)
        r += 1
    # unit mass: supplies (or the ring's first layer when there is no prefix)
    first = list(supply.values()) if g.m > 0 else [k for k in range(e) if g.nodes[src[k]][0] == 0]
    rows += [r] * len(first)
    cols += first
    vals += [1.0] * len(first)
    eq_rhs.append(1.0)
    r += 1
    a_eq = coo_matrix((vals, (rows, cols)), shape=(r, nvar)).tocsr()
    # secret mass per layer and agent <= theta
    rows, cols, vals, ub_rhs = [], [], [], []
    r = 0
    agents = len(g.model.wts)
    for layer in range(layers):
        for i in range(agents):
            ks = []
            for v, nd in enumerate(g.nodes):
                if nd[0] == layer and g.model.secret(nd[1])[i]:
                    ks += [supply[v]] if (layer == 0 and g.m > 0) else out_of[v]
            if not ks:
                continue
            rows += [r] * (len(ks) + 1)
            cols += ks + [tvar]
            vals += [1.0] * len(ks) + [-1.0]
            ub_rhs.append(0.0)
            r += 1
    a_ub = coo_matrix((vals, (rows, cols)), shape=(r, nvar)).tocsr() if r else None
    weights = np.array([w for _, _, w in g.edges])
    ring_edge = np.array([g.nodes[u][0] >= g.m for u in src]) if e else np.zeros(0, bool)
    cost = np.where(ring_edge, (1.0 - beta) * weights, beta * weights)
    c = np.zeros(nvar)
    bounds = [(0, None)] * (nvar - 1)
    if theta is None:
        c[tvar] = 1.0
        bounds.append((0, 1))
    else:
        c[:e] = cost
        bounds.append((theta, theta))
    res = linprog(
        c,
        A_ub=a_ub,
        b_ub=np.array(ub_rhs) if r else None,
        A_eq=a_eq,
        b_eq=np.array(eq_rhs),
        bounds=bounds,
        method="highs",
    )
    if res.status == 2:
        return None
    if res.status != 0:
        raise SolverError(f"the opacity LP failed: {res.message}")
    x = np.maximum(res.x[:e], 0.0)
    return float(cost @ x), x, float(res.x[tvar])


def decompose(g: LayeredGraph, flow: np.ndarray, eps: float = 1e-10):
    """Split a unit flow of ``g`` into ``(probability, node path)`` lassos (module docstring).

    Each lasso is ``(weight, prefix nodes, cycle nodes)``: ``prefix`` the nodes of layers
    ``0 .. m-1``, ``cycle`` the ring nodes from an entry at layer ``m`` round to it (``j`` laps).
    Residues below ``eps`` left by the LP's tolerances are dropped.
    """
    f = flow.copy()
    out_of: list[list[int]] = [[] for _ in g.nodes]
    for k, (u, _, _) in enumerate(g.edges):
        out_of[u].append(k)

    def best_edge(u: int) -> int | None:
        ks = [k for k in out_of[u] if f[k] > eps]
        return max(ks, key=lambda k: f[k]) if ks else None

    prefix_paths: dict[int, list[list]] = {}
    if g.m > 0:
        for start in [k for k, nd in enumerate(g.nodes) if nd[0] == 0]:
            while True:
                path_nodes, path_edges, u = [start], [], start
                while g.nodes[u][0] < g.m:
                    k = best_edge(u)
                    if k is None:
                        break
                    path_edges.append(k)
                    u = g.edges[k][1]
                    path_nodes.append(u)
                if g.nodes[u][0] != g.m or not path_edges:
                    break
                amount = min(f[k] for k in path_edges)
                for k in path_edges:
                    f[k] -= amount
                prefix_paths.setdefault(u, []).append([amount, path_nodes[:-1]])
    entries: dict[int, list[list]] = {}
    for start in [k for k, nd in enumerate(g.nodes) if nd[0] == g.m]:
        while best_edge(start) is not None:
            walk_nodes, walk_edges, u, seen = [start], [], start, {start: 0}
            cycle = None
            while cycle is None:
                k = best_edge(u)
                if k is None:
                    break
                walk_edges.append(k)
                u = g.edges[k][1]
                if g.nodes[u][0] == g.m and u in seen:
                    cycle = (seen[u], len(walk_edges))
                    break
                walk_nodes.append(u)
                if g.nodes[u][0] == g.m:
                    seen[u] = len(walk_nodes) - 1
            if cycle is None:
                for k in walk_edges:  # a residue that leads nowhere
                    f[k] = 0.0
                continue
            a, b = cycle
            cyc_nodes, cyc_edges = walk_nodes[a:b], walk_edges[a:b]
            amount = min(f[k] for k in cyc_edges)
            for k in cyc_edges:
                f[k] -= amount
            for pos, v in enumerate(cyc_nodes):
                if g.nodes[v][0] == g.m:
                    rotated = cyc_nodes[pos:] + cyc_nodes[:pos]
                    entries.setdefault(v, []).append([amount, rotated])
    out = []
    for v, ents in entries.items():
        if g.m == 0:
            out += [(amount, [], cyc) for amount, cyc in ents if amount > eps]
            continue
        pres = prefix_paths.get(v, [])
        i = j = 0
        while i < len(pres) and j < len(ents):
            amount = min(pres[i][0], ents[j][0])
            if amount > eps:
                out.append((amount, pres[i][1], ents[j][1]))
            pres[i][0] -= amount
            ents[j][0] -= amount
            if pres[i][0] <= eps:
                i += 1
            if ents[j][0] <= eps:
                j += 1
    return out

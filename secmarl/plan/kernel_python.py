"""The reference search kernel of the fast planner (Python), node for node as the C++ one.

:func:`search_python` is the multi-source A* on the prefix with one :func:`_cycle` search per
accepting settled node (idea 3 of :mod:`secmarl.plan.astar`); :class:`_Found` is what both
kernels return.  Every change here must keep ``tests/test_plan_kernel.py`` (same plan, same
counters as :mod:`secmarl.plan.kernel_compiled`) green.
"""

from __future__ import annotations

import heapq
import itertools
import math
import weakref
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from secmarl.plan.bounds_layered import sync_minimum
from secmarl.plan.product_model import _bits, _Model
from secmarl.util.budget import current as current_budget

__all__: list[str] = []  # private to secmarl.plan

_INF = math.inf


def _closes(model: _Model, node: tuple, target: tuple, starts) -> bool:
    """Whether a cycle-search node is back at ``target`` with some copy back to itself."""
    if node[0] != 0 or node[1] != target[1] or node[2] != target[2]:
        return False
    if not model.type_a:
        return True
    return all(
        any((rows[k] >> c) & 1 for k, c in enumerate(st))
        for rows, st in zip(node[3], starts, strict=True)
    )


def _cycle(model: _Model, a: tuple, budget: float):
    """Cheapest cycle from accepting subset node ``a`` back to it (cost < budget) or None.

    Returns ``(cost, nodes, copy)``: the real cycle's level-0 nodes from ``a`` and the copy
    global state it closes on.
    """
    if model.type_a:
        starts = [_bits(m) for m in a[3]]
        start = (a[0], a[1], a[2], tuple(tuple(1 << c for c in st) for st in starts))
    else:
        starts, start = [], a
    h = cycle_bound(model, a[1], a[2])
    found = cycle_astar(
        start,
        budget,
        h,
        lambda u, _n: model.successors(u, True),
        lambda u: _closes(model, u, a, starts),
    )
    if found is None:
        return None
    d, u, chain = found
    return d, [n for n in chain[:-1] if n[0] == 0], _copy_of(model.type_a, u[3], starts)


_PRODUCT_TABLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def product_cycle_tables(model: _Model):
    """The cycle searches' tables of a per-agent product automaton
    (:meth:`~secmarl.plan.task_automaton.ProductAutomaton.cycle_tables` of ``model.aut`` over
    the model's moves and labels, one cached instance per model; both kernels read it), or
    None for other automata (monolithic ones have :meth:`_Model.cycle_tables`)."""
    if model.has_cycle_tables or not hasattr(model.aut, "cycle_tables"):
        return None
    hit = _PRODUCT_TABLES.get(model)
    if hit is None:
        hit = _PRODUCT_TABLES[model] = model.aut.cycle_tables(
            model.succ, model.labels, layered=getattr(model, "layered_relaxations", None)
        )
    return hit


def cycle_bound(model: _Model, s_a: int, code_a: int) -> Callable[[tuple], float]:
    """The cycle search's A* bound back to the level-0 node with automaton state ``s_a`` and
    real code ``code_a``: a consistent lower bound on the cost from a node to it (every agent
    gets back).  Monolithic automata: :meth:`_Model.cycle_tables`; per-agent product automata:
    the larger of :meth:`~secmarl.plan.task_automaton.ProductAutomaton.cycle_tables`' two
    bounds (per agent the largest class; by the number of letters left); other automata: the
    agents' shortest distances back."""
    target = model.real_of(code_a)
    dists = model.dist
    stride, p, M = model.stride, model.p, model.M
    tables = model.cycle_tables(s_a, target)
    layered = None if tables is not None else product_cycle_tables(model)
    if layered is not None:  # per-agent automata: the larger of ProductAutomaton.cycle_tables'
        # two bounds (per agent the largest class; by the number of letters left)
        aut, n = model.aut, model.aut.n_parts
        back, _ = aut.decode(s_a)
        rows = [[layered(j, i, back[j], target[i]) for j in range(n)] for i in range(M)]
        classes, steps = layered.classes, range(layered.horizon + 1)
        sync = [layered.sync(i, back[classes[i]], target[i]) for i in range(M)]

    def h(node: tuple) -> float:
        lvl, s, code = node[0], node[1], node[2]
        if layered is not None:
            comps, k = aut.decode(s)
            layers = aut.cycle_layers(lvl, k)
            out = 0.0
            for i in range(M):
                r = (code // stride[i]) % p
                best = 0.0
                for j in range(n):
                    v = rows[i][j][1 if i < lvl else 0][layers[j]][comps[j]][r]
                    if v > best:
                        best = v
                out += best
            cells = [
                (sync[i][1 if i < lvl else 0], layers[j], comps[j], (code // stride[i]) % p)
                for i, j in enumerate(classes)
            ]
            least = sync_minimum(cells, steps)
            return out if out >= least else least
        if tables is None:
            return sum(dists[i][(code // stride[i]) % p][target[i]] for i in range(M))
        out = 0.0
        for i in range(M):
            out += (tables[1] if i < lvl else tables[0])[i][s][(code // stride[i]) % p]
        return out

    return h


def _copy_of(type_a: bool, rows_per_agent, starts) -> tuple[int, ...] | None:
    """The copy a closing cycle node lists: per agent, the first start copy its relation keeps."""
    if not type_a:
        return None
    return tuple(
        next(c for k, c in enumerate(st) if (rows[k] >> c) & 1)
        for rows, st in zip(rows_per_agent, starts, strict=True)
    )


def cycle_astar(
    start: tuple,
    budget: float,
    h: Callable[[tuple], float],
    successors: Callable[[tuple, int], Iterable[tuple[tuple, float]]],
    closes: Callable[[tuple], bool],
) -> tuple[float, tuple, list[tuple]] | None:
    """A* from ``start`` (not itself a goal: a cycle has at least one step) to the first node
    with ``closes``, cut at ``budget``; ``(cost, node, chain start ... node)`` or ``None``
    (shared by this kernel and :mod:`secmarl.plan.any_order`)."""
    dist: dict[tuple, float] = {}
    parent: dict[tuple, tuple] = {}
    heap: list = []
    tick = itertools.count()
    for v, w in successors(start, 0):
        f = w + h(v)
        if f < budget and w < dist.get(v, _INF):
            dist[v] = w
            parent[v] = start
            heapq.heappush(heap, (f, next(tick), w, v))
    guard = current_budget()
    while heap:
        f, _, d, u = heapq.heappop(heap)
        if guard is not None:
            guard.check("suffix search", len(dist))
        if f >= budget:
            return None
        if d > dist[u]:
            continue  # stale entry
        if closes(u):
            chain = [u]
            v = parent[u]
            while True:  # u may equal start (the copy came back to the identity relation)
                chain.append(v)
                if v == start:
                    break
                v = parent[v]
            return d, u, chain[::-1]
        for v, w in successors(u, len(dist)):
            nd = d + w
            if nd < dist.get(v, _INF):
                f2 = nd + h(v)
                if f2 < budget:
                    dist[v] = nd
                    parent[v] = u
                    heapq.heappush(heap, (f2, next(tick), nd, v))
    return None


@dataclass(frozen=True)
class _Found:
    """Outcome of the prefix search: the best lasso (``cost`` inf: none) and counters."""

    cost: float
    prefix_cost: float
    prefix_codes: list[int]  # real codes of the prefix's level-0 nodes, ending at the accepting
    suffix_cost: float
    cycle_codes: list[int]  # real codes of the cycle's level-0 nodes, from the accepting one
    copy: tuple[int, ...] | None  # the copy global state the cycle closes on (Type-A)
    nodes: int
    states: int
    edges: int
    cycle_searches: int
    accepting_seen: int
    kernel: str = "python"


@dataclass
class _Prefix:
    """What :func:`prefix_astar` found: the best lasso's accepting node and cycle, the prefix
    costs and parents of every node reached, and the counters."""

    best: float
    best_a: tuple | None
    best_cycle: tuple | None
    dist: dict
    parent: dict
    accepting_seen: int
    searches: int

    def chain(self) -> list[tuple]:
        """The prefix from an initial node to ``best_a``."""
        out = [self.best_a]
        while self.parent[out[-1]] is not None:
            out.append(self.parent[out[-1]])
        return out[::-1]


def prefix_astar(
    init,
    beta: float,
    stop_lb: float,
    *,
    hd: Callable[[tuple], float],
    successors: Callable[[tuple, int], Iterable[tuple[tuple, float]]],
    accepting: Callable[[tuple], bool],
    cycle_lower: Callable[[tuple], float],
    cycle: Callable[[tuple, float], tuple | None],
    dominance: tuple[Callable, Callable, Callable] | None = None,
) -> _Prefix:
    """Multi-source A* on the prefix with one cycle search per settled accepting node (shared
    by this kernel and :mod:`secmarl.plan.any_order`).

    A* with the consistent bound ``hd`` (cost to an accepting node): nodes are settled with
    exact prefix costs, ordered by ``g + h``; a node can still lead to a lasso with
    ``J >= beta (g + h) + (1 - beta) lb``, which gives the stopping rule.  ``dominance`` =
    ``(key, stored, covers)``: a node is skipped when a node settled earlier under the same
    ``key(u)`` (so no dearer) ``covers(stored_value, u)``, i.e. reaches whatever ``u`` reaches.
    ``cycle(u, budget)`` returns ``(cost, ...)`` of the cheapest cycle under ``budget``.
    """
    dist: dict[tuple, float] = dict.fromkeys(init, 0.0)
    parent: dict[tuple, tuple | None] = dict.fromkeys(init)
    tick = itertools.count()
    heap = [(hd(v), next(tick), 0.0, v) for v in init]
    heap = [e for e in heap if e[0] < _INF]
    heapq.heapify(heap)
    done: set[tuple] = set()
    best, best_a, best_cycle = _INF, None, None
    lb = stop_lb if stop_lb < _INF else 0.0
    accepting_seen = searches = 0
    settled: dict[tuple, list] = {}
    guard = current_budget()
    while heap:
        f, _, d, u = heapq.heappop(heap)
        if guard is not None:
            guard.check("prefix search", len(dist))
        if u in done or d > dist[u]:
            continue
        if beta * f + (1.0 - beta) * lb >= best:
            break
        done.add(u)
        if dominance is not None:
            key, stored, covers = dominance
            others = settled.setdefault(key(u), [])
            if any(covers(o, u) for o in others):
                continue
            others.append(stored(u))
        if accepting(u):
            accepting_seen += 1
            budget = _INF if beta >= 1.0 or best == _INF else (best - beta * d) / (1.0 - beta)
            if cycle_lower(u) < budget:  # else no cycle through u can be cheap enough
                searches += 1
                found = cycle(u, budget)
                if found is not None:
                    j = beta * d + (1.0 - beta) * found[0]
                    if j < best:
                        best, best_a, best_cycle = j, u, found
        for v, w in successors(u, len(dist)):
            nd = d + w
            if nd < dist.get(v, _INF):
                h = hd(v)
                if h == _INF:
                    continue  # no accepting state reachable from v
                dist[v] = nd
                parent[v] = u
                heapq.heappush(heap, (nd + h, next(tick), nd, v))
    return _Prefix(best, best_a, best_cycle, dist, parent, accepting_seen, searches)


def search_python(model: _Model, init: list[tuple], beta: float) -> _Found:
    """The reference kernel: multi-source A* on the prefix, one :func:`_cycle` per accepting
    settled node (the module docstring)."""
    # dominance: a node settled earlier (so no dearer: same key, same bound h) whose copy sets
    # contain ours reaches every twin state we reach, at no higher cost
    res = prefix_astar(
        init,
        beta,
        model.stop_lb,
        hd=model.to_accepting,
        successors=lambda u, _n: model.successors(u, False),
        accepting=lambda u: u[0] == 0 and u[1] in model.accepting,
        cycle_lower=lambda u: model.cycle_lower(u[1], model.real_of(u[2])),
        cycle=lambda u, budget: _cycle(model, u, budget),
        dominance=(
            (
                lambda u: u[:3],
                lambda u: u[3],
                lambda other, u: all(c & ~o == 0 for c, o in zip(u[3], other, strict=True)),
            )
            if model.type_a
            else None
        ),
    )
    best, best_a, best_cycle = res.best, res.best_a, res.best_cycle
    dist, accepting_seen, searches = res.dist, res.accepting_seen, res.searches
    states = sum(1 for n in dist if n[0] == 0)
    if best_a is None:
        return _Found(
            _INF, 0.0, [], 0.0, [], None, len(dist), states, model.edges, searches, accepting_seen
        )
    chain = res.chain()
    c_cost, cycle_nodes, copy_a = best_cycle
    return _Found(
        cost=best,
        prefix_cost=dist[best_a],
        prefix_codes=[n[2] for n in chain if n[0] == 0],
        suffix_cost=c_cost,
        cycle_codes=[n[2] for n in cycle_nodes],
        copy=copy_a,
        nodes=len(dist),
        states=states,
        edges=model.edges,
        cycle_searches=searches,
        accepting_seen=accepting_seen,
    )

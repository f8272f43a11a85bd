"""Kernel of ``objective="run"``: the cheapest infinite run, each run at its own best split.

Algorithm 1 scores a product lasso: a prefix to an accepting product state ``a`` and a cycle
through ``a``.  The same infinite *real* run ``u v^omega`` has many such descriptions, and the
one Algorithm 1 finds is not its cheapest: the loop has to start at an accepting state and close
on the whole twin-and-automaton state, so it may start late and go round the real period more
than once.  Here a run is scored by

``J_run(rho) = min over splits (u, v) of rho = u v^omega of beta w(u) + (1 - beta) w(v)``

(``w`` the real cost, ``w(u)`` including the step into ``v``'s first state).  With positive
weights the minimum is at the run's own split: ``u`` the shortest pre-period and ``v`` the
shortest period.  This module computes ``J*_run = min over secure accepting runs rho`` exactly.

A real lasso ``u v^omega`` is a run of the secure product iff (i) it is a path of ``T_g`` (of
``T_g^B`` for Type-B), (ii) the automaton accepts its word and (iii) for Type-A, every agent has
an infinite copy path (Defs. 5, 8-9; the copy constraints are per agent and do not involve the
automaton).  Write ``x = (q, s, C)`` for the prefix search's subset node at the end of ``u``
(``q`` the first state of ``v``, ``s`` an automaton state there, ``C_i`` the copies agent ``i``
admits there).  Reading one lap of ``v`` acts on automaton states as a relation ``A`` with a
sub-relation ``F`` of the pairs joined by a path through an accepting state, and on agent
``i``'s copies as a relation ``R_i``.  Then (ii) holds for some run through ``s`` iff in the lap
graph ``A`` some ``F`` edge ``a -> b`` has ``a`` reachable from ``s`` and ``a`` reachable from
``b``; (iii) holds iff in the lap graph ``R_i`` some copy on a cycle is reachable from ``C_i``
(a finite graph has an infinite path from a node iff a cycle is reachable).

So ``J*_run = min over settled level-0 prefix nodes x of beta g(x) + (1 - beta) lap(x)`` with
``g`` the prefix search's exact cost (Dijkstra, no bound: the period may start anywhere) and
``lap(x)`` the cheapest real cycle from ``q`` whose relations close for ``x``: a Dijkstra/A*
over ``(level, real, A/F rows, R rows)`` micro-nodes, bounded by the budget it needs to win.
Both searches reuse :class:`secmarl.plan.product_model._Model` (micro-moves, Type-B, copy
post-images).
"""

from __future__ import annotations

import heapq
import itertools
import math
import time

from secmarl.plan.astar import FastResult, _copy_run
from secmarl.plan.product_model import _bits, _Model
from secmarl.security.twin import initial_problem

__all__ = ["solve_run"]

_INF = math.inf


def _reach(succ: list[int], start: int) -> int:
    """Mask of the nodes reachable (0 or more steps) from the mask ``start``."""
    seen, frontier = start, start
    while frontier:
        nxt = 0
        for b in _bits(frontier):
            nxt |= succ[b]
        frontier = nxt & ~seen
        seen |= nxt
    return seen


class _Laps:
    """Automaton lap relations: rows ``(A, F)`` per start state, as bit masks."""

    def __init__(self, model: _Model) -> None:
        self.model = model
        self.n = n = model.aut.n_states
        self.acc = sum(1 << s for s in model.accepting)
        self.identity = tuple(x for s in range(n) for x in (1 << s, 0))
        self._img: dict[tuple[int, int], int] = {}
        self._read: dict[tuple, tuple[int, ...] | None] = {}

    def img(self, mask: int, lid: int) -> int:
        key = (mask, lid)
        out = self._img.get(key)
        if out is None:
            out = 0
            for s in _bits(mask):
                for t in self.model.delta(s, lid):
                    out |= 1 << t
            self._img[key] = out
        return out

    def read(self, rows: tuple[int, ...], lid: int) -> tuple[int, ...] | None:
        """Rows after reading the letter ``lid``; None if no automaton run survives."""
        key = (rows, lid)
        if key in self._read:
            return self._read[key]
        out = []
        alive = False
        for k in range(0, len(rows), 2):
            a = self.img(rows[k], lid) if rows[k] else 0
            f = (self.img(rows[k + 1], lid) if rows[k + 1] else 0) | (a & self.acc)
            alive = alive or bool(a)
            out += (a, f)
        res = tuple(out) if alive else None
        self._read[key] = res
        return res

    def accepts_from(self, rows: tuple[int, ...], s: int) -> bool:
        """Some run from ``s`` over infinitely many laps visits accepting infinitely often."""
        succ = [rows[2 * k] for k in range(self.n)]
        for a in _bits(_reach(succ, 1 << s)):
            for b in _bits(rows[2 * a + 1]):
                if (_reach(succ, 1 << b) >> a) & 1:
                    return True
        return False


def _copy_cycle(rel: tuple[int, ...], start: int) -> list[int] | None:
    """Lap-level copy path from the mask ``start`` into a cycle: ``c_0 .. c_t .. c_{t+m}`` with
    ``c_{t+m} = c_t`` (``m >= 1`` laps), shortest cycle first; None if there is none."""
    succ = list(rel)
    best = None
    for c in _bits(_reach(succ, start)):
        # shortest cycle through c (BFS in laps)
        prev = {}
        frontier = [c]
        found = False
        while frontier and not found:
            nxt = []
            for x in frontier:
                for y in _bits(succ[x]):
                    if y == c:
                        prev[c] = x
                        found = True
                        break
                    if y not in prev:
                        prev[y] = x
                        nxt.append(y)
                if found:
                    break
            frontier = nxt
        if not found:
            continue
        cyc = [c]
        x = prev[c]
        while x != c:
            cyc.append(x)
            x = prev[x]
        cyc.append(c)
        cyc.reverse()  # c ... c
        if best is None or len(cyc) < len(best[1]):
            best = (c, cyc)
    if best is None:
        return None
    c, cyc = best
    # shortest lap path from start into c
    prev = {b: None for b in _bits(start)}
    frontier = list(prev)
    while c not in prev:
        nxt = []
        for x in frontier:
            for y in _bits(succ[x]):
                if y not in prev:
                    prev[y] = x
                    nxt.append(y)
        frontier = nxt
    path = [c]
    while prev[path[-1]] is not None:
        path.append(prev[path[-1]])
    path.reverse()
    return path + cyc[1:]


class _LapSearch:
    """Real cycles from one real state ``q`` in cost order (A*), shared by every prefix node at
    ``q`` and resumed on demand: :meth:`cheapest` returns the cheapest lap whose relations close
    for a given automaton state and copy sets.

    A node is ``(level, real code, automaton rows, copy relations)``; the bound ``h`` (every
    agent walks back to its region of ``q``) is consistent and zero at ``q``, so closing nodes
    come off the heap in the order of their exact cost.
    """

    def __init__(self, model: _Model, laps: _Laps, code: int) -> None:
        self.model, self.laps, self.code = model, laps, code
        self.real = real = model.real_of(code)
        if model.type_a:
            rels = tuple(
                tuple((1 << c) if (model.allowed[i][r] >> c) & 1 else 0 for c in range(model.p))
                for i, r in enumerate(real)
            )
        else:
            rels = ()
        self.start = (0, code, laps.identity, rels)
        self.dist: dict[tuple, float] = {}
        self.parent: dict[tuple, tuple] = {}
        self.heap: list = []
        self.tick = itertools.count()
        self.closing: list[tuple[float, tuple]] = []  # popped level-0 nodes at q, cost order
        self._copy_ok: dict[tuple, bool] = {}
        self._acc_ok: dict[tuple, bool] = {}
        for v, w in self._succ(self.start):
            self._push(v, w, self.start)

    def _h(self, c: int) -> float:
        m = self.model
        return sum(m.dist[i][(c // m.stride[i]) % m.p][self.real[i]] for i in range(m.M))

    def _push(self, v, nd, u) -> None:
        if nd < self.dist.get(v, _INF):
            self.dist[v] = nd
            self.parent[v] = u
            heapq.heappush(self.heap, (nd + self._h(v[1]), next(self.tick), nd, v))

    def _succ(self, node):
        model, laps = self.model, self.laps
        lvl, cd, rows, rl = node
        stride = model.stride[lvl]
        r = (cd // stride) % model.p
        last = lvl == model.M - 1
        for r2, w in model.succ[lvl][r]:
            if model.type_a:
                y = model.rpost(lvl, rl[lvl], r2)
                if y is None:
                    continue
                rl2 = rl[:lvl] + (y,) + rl[lvl + 1 :]
            else:
                rl2 = rl
            cd2 = cd + stride * (r2 - r)
            if not last:
                yield (lvl + 1, cd2, rows, rl2), w
                continue
            lid = model.full_info(cd2)
            if lid < 0:
                continue
            rows2 = laps.read(rows, lid)
            if rows2 is not None:
                yield (0, cd2, rows2, rl2), w

    def _closes(self, node, s: int, copies) -> bool:
        key = (node[2], s)
        ok = self._acc_ok.get(key)
        if ok is None:
            ok = self._acc_ok[key] = self.laps.accepts_from(node[2], s)
        if not ok:
            return False
        for rel, cm in zip(node[3], copies, strict=True):
            key = (rel, cm)
            ok = self._copy_ok.get(key)
            if ok is None:
                ok = self._copy_ok[key] = _copy_cycle(rel, cm) is not None
            if not ok:
                return False
        return True

    def cheapest(self, s: int, copies, budget: float):
        """``(cost, level-0 real codes of the lap from q, copy relations)`` of the cheapest lap
        closing for ``(s, copies)`` with cost below ``budget``, or None."""
        for d, u in self.closing:
            if d >= budget:
                return None
            if self._closes(u, s, copies):
                return self._result(d, u)
        heap = self.heap
        while heap:
            f, _, d, u = heap[0]
            if f >= budget:
                return None
            heapq.heappop(heap)
            if d > self.dist[u]:
                continue
            for v, w in self._succ(u):
                self._push(v, d + w, u)
            if u[0] == 0 and u[1] == self.code:
                self.closing.append((d, u))
                if self._closes(u, s, copies):
                    return self._result(d, u)
        return None

    def _result(self, d, u):
        chain = [u]
        v = self.parent[u]
        while True:
            chain.append(v)
            if v == self.start:
                break
            v = self.parent[v]
        chain.reverse()
        return d, [n[1] for n in chain[:-1] if n[0] == 0], u[3]


def solve_run(
    wts, automaton, security: str, beta: float, bound: float = _INF, copy_masks=None
) -> FastResult | tuple[str, str] | None:
    """Cheapest secure accepting run under ``J_run`` (see the module docstring).

    The result lists the twin lasso ``prefix + suffix^omega`` (``suffix`` may repeat the real
    period when a copy needs several laps); ``prefix_cost``/``suffix_cost`` are the real run's
    own split, computed by the caller.  ``bound``: only runs with ``J_run < bound`` are
    searched for (the caller passes Algorithm 1's plan scored as a run); None if there is none.
    """
    t0 = time.perf_counter()
    problem = initial_problem(wts, security)
    if problem is not None:
        return problem
    model = _Model(wts, automaton, type_a=security in ("A", "AB"), type_b=security in ("B", "AB"))
    if copy_masks is not None and model.type_a:
        model.restrict_copies(copy_masks)
    laps = _Laps(model)
    init = model.initial_nodes()
    t1 = time.perf_counter()
    if not init:
        return ("prefix", "the automaton rejects the first letter of every initial state")
    hd = model.to_accepting
    dist: dict[tuple, float] = {v: 0.0 for v in init if hd(v) < _INF}
    parent: dict[tuple, tuple | None] = dict.fromkeys(dist)
    tick = itertools.count()
    heap = [(0.0, next(tick), v) for v in dist]
    heapq.heapify(heap)
    done: set[tuple] = set()
    settled: dict[tuple, list[tuple]] = {}
    best, best_x, best_lap = bound, None, None
    searches_at: dict[int, _LapSearch] = {}
    lb = model.cycle_lb if model.cycle_lb < _INF else 0.0
    accepting_seen = searches = 0
    while heap:
        d, _, u = heapq.heappop(heap)
        if u in done or d > dist[u]:
            continue
        if beta * d + (1.0 - beta) * lb >= best:
            break
        done.add(u)
        if model.type_a:
            key = u[:3]
            sets = settled.setdefault(key, [])
            if any(all(c & ~o == 0 for c, o in zip(u[3], other, strict=True)) for other in sets):
                continue
            sets.append(u[3])
        if u[0] == 0:
            accepting_seen += u[1] in model.accepting
            budget = _INF if beta >= 1.0 or best == _INF else (best - beta * d) / (1.0 - beta)
            real = model.real_of(u[2])
            if sum(model.min_cycle[i][r] for i, r in enumerate(real)) < budget:
                searches += 1
                search = searches_at.get(u[2])
                if search is None:
                    search = searches_at[u[2]] = _LapSearch(model, laps, u[2])
                found = search.cheapest(u[1], u[3], budget)
                if found is not None:
                    j = beta * d + (1.0 - beta) * found[0]
                    if j < best:
                        best, best_x, best_lap = j, u, found
        for v, w in model.successors(u, False):
            nd = d + w
            if nd < dist.get(v, _INF) and hd(v) < _INF:
                dist[v] = nd
                parent[v] = u
                heapq.heappush(heap, (nd, next(tick), v))
    t2 = time.perf_counter()
    if best_x is None:
        if bound < _INF:
            return None
        if accepting_seen == 0:
            return ("prefix", "no accepting product state is reachable")
        return ("suffix", "no accepting cycle reachable")
    chain = [best_x]
    while parent[chain[-1]] is not None:
        chain.append(parent[chain[-1]])
    chain.reverse()
    real_p = [model.real_of(n[2]) for n in chain if n[0] == 0]  # ends with q
    lap_cost, lap_codes, rels = best_lap
    real_c = [model.real_of(c) for c in lap_codes]  # starts with q
    if model.type_a:
        seqs = [_copy_cycle(rel, cm) for rel, cm in zip(rels, best_x[3], strict=True)]
        # agent i: lap-start copies c_0 .. c_{t_i} .. c_{t_i + m_i} (= c_{t_i})
        trans = [len(sq) - 1 - _period(sq) for sq in seqs]
        T = max(trans)
        L = math.lcm(*(_period(sq) for sq in seqs))

        def lap_start(i: int, k: int) -> int:
            sq, t = seqs[i], trans[i]
            m = len(sq) - 1 - t
            return sq[k] if k <= t else sq[t + (k - t) % m]

        copy_p = _copy_run(model, real_p, model.cinit, [lap_start(i, 0) for i in range(model.M)])
        copy_laps = []
        for k in range(T + L):
            firsts = [1 << lap_start(i, k) for i in range(model.M)]
            ends = [lap_start(i, k + 1) for i in range(model.M)]
            copy_laps.append(_copy_run(model, real_c + [real_c[0]], firsts, ends)[:-1])
    else:
        T, L = 0, 1
        copy_p = [None] * len(real_p)
        copy_laps = [[None] * len(real_c)]
    prefix = [(tuple(r), c) for r, c in zip(real_p[:-1], copy_p[:-1], strict=True)]
    for k in range(T):
        prefix += [(tuple(r), c) for r, c in zip(real_c, copy_laps[k], strict=True)]
    suffix = []
    for k in range(T, T + L):
        suffix += [(tuple(r), c) for r, c in zip(real_c, copy_laps[k], strict=True)]
    res = FastResult(
        prefix=prefix,
        suffix=suffix,
        prefix_cost=dist[best_x],
        suffix_cost=lap_cost,
        cost=best,
        nodes=len(dist),
        states=sum(1 for n in dist if n[0] == 0),
        edges=model.edges,
        cycle_searches=searches,
    )
    res.seconds = {"product": t1 - t0, "search": t2 - t1}
    return res


def _period(seq: list[int]) -> int:
    """Cycle length ``m`` of a lap path ``c_0 .. c_t .. c_{t+m}`` (``c_{t+m} = c_t``)."""
    last = seq[-1]
    return len(seq) - 1 - seq.index(last)

"""Kernels of the fast planner: the cheapest lasso of (secure twin) x NBA, built on the fly.

The search space is exactly the product of Definition 10 (reading the first letter) over the
secure graph of :func:`secmarl.twin.secure_system`, but it is never built.  Three ideas:

1. **Per-agent pairs.**  For Type-A the twin state is, per agent, a pair ``(real, copy)`` of
   regions with equal observation and not both secret (Defs. 7-8 are conjunctions over agents).
   Each agent's admissible pairs and pair moves (both components take a WTS transition and land
   on an admissible pair; weight = the real move's, copies are free) are tabulated once.  Without
   Type-A a "pair" is just the real region.
2. **Micro-moves.**  A synchronous step of ``M`` agents is serialised into ``M`` micro-moves:
   agent ``0`` moves, then agent ``1``, ...; the intermediate nodes carry the level (how many
   agents have moved).  When the last agent has moved, the Type-B condition (Def. 9) is checked
   on the new real global state and the automaton reads its letter.  A path between two level-0
   nodes is exactly one product edge and its weight is ``sum_i w_i = w_g``; so shortest paths and
   cycles between level-0 nodes, hence the optimal lasso, are unchanged, while the edges per
   global step drop from the *product* of the agents' branchings to their *sum*.
3. **Integer codes and bounded search.**  A node is one Python int (mixed radix: level, NBA
   state, one pair index per agent); a micro-move changes one digit, so successors are a few
   integer operations on precomputed tables.  One multi-source Dijkstra settles prefix costs in
   increasing order; every accepting node it settles starts a cycle search bounded by the budget
   ``(J* - beta d) / (1 - beta)`` it would need to win, and the prefix search stops as soon as
   ``beta d >= J*``.  The result is the minimum of ``beta d(a) + (1 - beta) c(a)`` over all
   accepting ``a``, i.e. Algorithm 1's optimum.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from secmarl.labels import global_letter, split_proposition
from secmarl.twin import initial_problem
from secmarl.wts import WTS

__all__ = ["FastResult", "solve_fast"]

_INF = math.inf


@dataclass
class FastResult:
    """Raw result of :func:`solve_fast` (real and copy global states of the lasso)."""

    prefix: list[tuple[tuple[int, ...], tuple[int, ...] | None]]
    suffix: list[tuple[tuple[int, ...], tuple[int, ...] | None]]
    prefix_cost: float
    suffix_cost: float
    cost: float
    nodes: int = 0  # distinct micro-product nodes reached
    states: int = 0  # distinct level-0 (product) states reached
    edges: int = 0  # micro-edges generated
    cycle_searches: int = 0
    seconds: dict[str, float] = field(default_factory=dict)


class _Model:
    """Tables of the on-the-fly product; see the module docstring for the encoding."""

    def __init__(self, wts: Sequence[WTS], automaton, type_a: bool, type_b: bool) -> None:
        self.wts = tuple(wts)
        self.M = M = len(wts)
        self.nS = automaton.n_states
        self.aut = automaton
        self.type_a, self.type_b = type_a, type_b
        symbols: dict[str, int] = {}
        self.obs = [[symbols.setdefault(o, len(symbols)) for o in w.observations] for w in wts]
        self.pair_real: list[list[int]] = []
        self.pair_copy: list[list[int]] = []
        self.moves: list[list[tuple[tuple[int, float], ...]]] = []
        self.init_pairs: list[list[int]] = []
        for i, w in enumerate(wts):
            n, obs, sec = w.n_states, self.obs[i], w.secret
            if type_a:
                pairs = [
                    (r, c)
                    for r in range(n)
                    for c in range(n)
                    if obs[r] == obs[c] and not (sec[r] and sec[c])
                ]
            else:
                pairs = [(r, -1) for r in range(n)]
            index = {p: k for k, p in enumerate(pairs)}
            moves = []
            for r, c in pairs:
                out = []
                for r2, wt in w.successors(r):
                    if type_a:
                        for c2, _ in w.successors(c):
                            k2 = index.get((r2, c2))
                            if k2 is not None:
                                out.append((k2, wt))
                    else:
                        out.append((index[(r2, -1)], wt))
                moves.append(tuple(out))
            init = set(w.initial)
            self.init_pairs.append(
                [k for k, (r, c) in enumerate(pairs) if r in init and (c < 0 or c in init)]
            )
            self.pair_real.append([r for r, _ in pairs])
            self.pair_copy.append([c for _, c in pairs])
            self.moves.append(moves)
        self.K = [len(p) for p in self.pair_real]
        strides = [1] * M
        for i in range(M - 2, -1, -1):
            strides[i] = strides[i + 1] * self.K[i + 1]
        self.strides = strides
        self.unit = [M * self.nS * s for s in strides]  # id increment per pair-index step
        aps = automaton.aps
        self.aps = frozenset(aps)
        relevant = []
        for i in range(M):
            rel = {lab for lab, k in map(split_proposition, aps) if k is None or k == i + 1}
            relevant.append(rel)
        self.label_class: list[list[int]] = []
        self.class_labels: list[list[frozenset[str]]] = []
        for i, w in enumerate(wts):
            seen: dict[frozenset[str], int] = {}
            self.label_class.append(
                [seen.setdefault(frozenset(lab & relevant[i]), len(seen)) for lab in w.labels]
            )
            self.class_labels.append(list(seen))
        self._full: dict[int, int] = {}  # pairs code -> letter id, or -1 if Type-B fails
        self._letters: dict[tuple[int, ...], int] = {}
        self._letter_sets: list[frozenset[str]] = []
        self._delta: dict[tuple[int, int], tuple[int, ...]] = {}
        self.accepting = frozenset(automaton.accepting)
        self.memo: dict[int, tuple[tuple[int, float], ...]] = {}
        self.edges = 0

    # -- decoding -------------------------------------------------------------------------
    def pairs_of(self, code: int) -> list[int]:
        """Pair indices of a pairs code (``code = node // (M * nS)``)."""
        out = []
        for i in range(self.M):
            out.append((code // self.strides[i]) % self.K[i])
        return out

    def global_states(self, node: int) -> tuple[tuple[int, ...], tuple[int, ...] | None]:
        """``(real, copy)`` global states of a node (``copy`` is ``None`` without Type-A)."""
        ks = self.pairs_of(node // (self.M * self.nS))
        real = tuple(self.pair_real[i][k] for i, k in enumerate(ks))
        if not self.type_a:
            return real, None
        return real, tuple(self.pair_copy[i][k] for i, k in enumerate(ks))

    def nba_state(self, node: int) -> int:
        return (node // self.M) % self.nS

    def is_accepting(self, node: int) -> bool:
        return node % self.M == 0 and (node // self.M) % self.nS in self.accepting

    # -- letters, Type-B ----------------------------------------------------------------
    def _letter_id(self, real: Sequence[int]) -> int:
        key = tuple(self.label_class[i][r] for i, r in enumerate(real))
        lid = self._letters.get(key)
        if lid is None:
            labels = [self.class_labels[i][c] for i, c in enumerate(key)]
            lid = len(self._letter_sets)
            self._letters[key] = lid
            self._letter_sets.append(global_letter(labels, self.aps))
        return lid

    def _type_b_ok(self, real: Sequence[int]) -> bool:
        obs = [self.obs[i][r] for i, r in enumerate(real)]
        for i, r in enumerate(real):
            if self.wts[i].secret[r] and not any(
                obs[k] == obs[i] for k in range(self.M) if k != i
            ):
                return False
        return True

    def full_info(self, code: int) -> int:
        """Letter id of the real state of a pairs code, or -1 if it violates Type-B."""
        lid = self._full.get(code)
        if lid is None:
            ks = self.pairs_of(code)
            real = [self.pair_real[i][k] for i, k in enumerate(ks)]
            lid = -1 if self.type_b and not self._type_b_ok(real) else self._letter_id(real)
            self._full[code] = lid
        return lid

    def delta(self, s: int, lid: int) -> tuple[int, ...]:
        key = (s, lid)
        out = self._delta.get(key)
        if out is None:
            out = tuple(sorted(self.aut.successors(s, self._letter_sets[lid])))
            self._delta[key] = out
        return out

    # -- the graph ----------------------------------------------------------------------
    def initial_nodes(self) -> list[int]:
        M, nS = self.M, self.nS
        out = []
        for ks in itertools.product(*self.init_pairs):
            code = sum(k * s for k, s in zip(ks, self.strides, strict=True))
            lid = self.full_info(code)
            if lid < 0:
                continue
            for s0 in self.aut.initial:
                for s in self.delta(s0, lid):
                    out.append(M * (s + nS * code))
        return sorted(set(out))

    def successors(self, node: int) -> tuple[tuple[int, float], ...]:
        out = self.memo.get(node)
        if out is not None:
            return out
        M, nS = self.M, self.nS
        lvl = node % M
        unit = self.unit[lvl]
        k = (node // unit) % self.K[lvl]
        moves = self.moves[lvl][k]
        res: list[tuple[int, float]] = []
        if lvl < M - 1:
            for k2, w in moves:
                res.append((node + unit * (k2 - k) + 1, w))
        else:
            s = (node // M) % nS
            base = node - lvl - M * s  # level 0, NBA state 0
            for k2, w in moves:
                n0 = base + unit * (k2 - k)
                lid = self.full_info(n0 // (M * nS))
                if lid < 0:
                    continue
                for s2 in self.delta(s, lid):
                    res.append((n0 + M * s2, w))
        out = tuple(res)
        self.memo[node] = out
        self.edges += len(out)
        return out


def _cycle(model: _Model, a: int, budget: float) -> tuple[float, list[int]] | None:
    """Cheapest cycle through ``a`` with cost ``< budget`` (nodes from ``a``), or ``None``."""
    succ = model.successors
    dist: dict[int, float] = {}
    parent: dict[int, int] = {}
    heap: list[tuple[float, int]] = []
    for v, w in succ(a):
        if w < budget and w < dist.get(v, _INF):
            dist[v] = w
            parent[v] = a
            heapq.heappush(heap, (w, v))
    while heap:
        d, u = heapq.heappop(heap)
        if d >= budget:
            return None
        if d > dist[u]:
            continue
        if u == a:
            path = [a]
            v = parent[a]
            while v != a:
                path.append(v)
                v = parent[v]
            path.append(a)
            path.reverse()  # a ... a
            return d, path[:-1]
        for v, w in succ(u):
            nd = d + w
            if nd < budget and nd < dist.get(v, _INF):
                dist[v] = nd
                parent[v] = u
                heapq.heappush(heap, (nd, v))
    return None


def solve_fast(
    wts: Sequence[WTS], automaton, security: str, beta: float
) -> FastResult | tuple[str, str]:
    """Cheapest lasso of ``secure_system(wts, security) x automaton`` under ``J``.

    Returns a :class:`FastResult`, or ``(stage, message)`` when no lasso exists.
    """
    t0 = time.perf_counter()
    problem = initial_problem(wts, security)
    if problem is not None:
        return problem
    model = _Model(wts, automaton, type_a=security in ("A", "AB"), type_b=security in ("B", "AB"))
    init = model.initial_nodes()
    t1 = time.perf_counter()
    if not init:
        return ("prefix", "the automaton rejects the first letter of every initial state")
    dist: dict[int, float] = dict.fromkeys(init, 0.0)
    parent: dict[int, int] = dict.fromkeys(init, -1)
    heap = [(0.0, v) for v in init]
    heapq.heapify(heap)
    done: set[int] = set()
    best = _INF
    best_a = -1
    best_cycle: list[int] = []
    best_c = _INF
    accepting_seen = 0
    searches = 0
    succ = model.successors
    M = model.M
    while heap:
        d, u = heapq.heappop(heap)
        if u in done or d > dist[u]:
            continue
        if beta * d >= best:
            break
        done.add(u)
        if model.is_accepting(u):
            accepting_seen += 1
            if beta >= 1.0:
                budget = _INF
            else:
                budget = (best - beta * d) / (1.0 - beta) if best < _INF else _INF
            searches += 1
            found = _cycle(model, u, budget)
            if found is not None:
                c, cyc = found
                j = beta * d + (1.0 - beta) * c
                if j < best:
                    best, best_a, best_cycle, best_c = j, u, cyc, c
        for v, w in succ(u):
            nd = d + w
            if nd < dist.get(v, _INF):
                dist[v] = nd
                parent[v] = u
                heapq.heappush(heap, (nd, v))
    t2 = time.perf_counter()
    states = len({n - n % M for n in dist})
    if best_a < 0:
        if accepting_seen == 0:
            return ("prefix", "no accepting product state is reachable")
        return ("suffix", "no accepting cycle reachable")
    chain = []
    v = best_a
    while v >= 0:
        chain.append(v)
        v = parent[v]
    chain.reverse()
    prefix_nodes = [n for n in chain[:-1] if n % M == 0]
    cycle_nodes = [n for n in best_cycle if n % M == 0]
    res = FastResult(
        prefix=[model.global_states(n) for n in prefix_nodes],
        suffix=[model.global_states(n) for n in cycle_nodes],
        prefix_cost=dist[best_a],
        suffix_cost=best_c,
        cost=best,
        nodes=len(dist),
        states=states,
        edges=model.edges,
        cycle_searches=searches,
    )
    res.seconds = {"product": t1 - t0, "search": t2 - t1}
    return res

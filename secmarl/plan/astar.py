"""Kernels of the fast planner: the cheapest lasso of (secure twin) x NBA without building it.

The optimum is exactly Algorithm 1's on the product of Definition 10 (reading the first letter)
over :func:`secmarl.twin.secure_system`:

``J* = min over accepting a = (q, c, s) of  beta d(a) + (1 - beta) cyc(a)``

(``q`` real, ``c`` copy global state, ``s`` NBA state; ``d`` the cheapest product path from the
initial states, ``cyc`` the cheapest product cycle through ``a``).  Three ideas make it cheap:

1. **Copies as exact sets, closed by membership.**  Copy moves cost nothing and, by Defs. 7-8,
   constrain each agent separately (equal observation, not both secret, a WTS move).  So along a
   real path the copies it admits are, per agent, exactly a set ``C_i`` that evolves
   deterministically (the post-image restricted to the admissible copies of the new real
   region).  A twin prefix to ``a`` of real cost ``g`` exists iff a real path of cost ``g``
   reaches ``(q, s)`` with ``c_i in C_i`` for all ``i``, so ``d(a)`` is the cost at which the
   first *subset node* ``(q, s, C)`` with ``c in C`` is settled.  For the cycle the copy must
   come back to the same ``c``: the cycle search tracks per agent the *relation* (start copy ->
   current copies), starting from the identity on ``C``, and closes at ``(q, s)`` when some start
   copy of every agent has come back to itself.  The lasso closes on the whole twin state -- this
   is *not* the subset construction that closes on the set (that one changes the cost).
2. **Micro-moves.**  A synchronous step is serialised into one move per agent (agent ``0``, then
   ``1``, ...); when the last agent has moved, Type-B (Def. 9) is checked on the new real state
   and the automaton reads its letter.  A path between two level-0 nodes is one product edge of
   weight ``sum_i w_i = w_g``, so costs are unchanged while the edges per step drop from the
   product of the agents' branchings to their sum.
3. **One bounded search.**  A multi-source A* settles exact prefix costs ``g`` in the order of
   ``g + h``, where ``h`` is a consistent lower bound on the cost to an accepting node: the sum
   over agents of each agent's cheapest cost in its own relaxation of the product (a guard only
   checks that agent's literals and the negated bare ones).  Each accepting node it settles
   starts one cycle search (A* with ``h`` = the agents' shortest walks back) bounded by the
   budget ``(J - beta g) / (1 - beta)`` it needs to win; the prefix search stops once
   ``beta (g + h) + (1 - beta) c_min >= J`` (``c_min``: the cheapest closed walks of all agents).
   A settled subset node whose copy sets are contained in those of an earlier settled node with
   the same real state, NBA state and level is dominated (the copy post-image is monotone) and
   is not expanded.

Every candidate lasso found is a real product lasso (so its ``J >= J*``), and for the optimal
``a*`` the first subset node containing its copy is settled at ``d(a*)`` and its cycle search
finds a cycle of cost ``<= cyc(a*)``: the minimum is ``J*``.
"""

from __future__ import annotations

import gc
import heapq
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from secmarl._bounds import Relaxation, cheapest_closed_walk, cycle_shares
from secmarl._budget import current as current_budget
from secmarl.labels import global_letter, split_proposition
from secmarl.twin import initial_problem
from secmarl.wts import WTS

__all__ = ["FastResult", "solve_fast"]

_INF = math.inf

GlobalPair = tuple[tuple[int, ...], tuple[int, ...] | None]


@dataclass
class FastResult:
    """Raw result of :func:`solve_fast` (``(real, copy)`` global states of the lasso)."""

    prefix: list[GlobalPair]
    suffix: list[GlobalPair]
    prefix_cost: float
    suffix_cost: float
    cost: float
    nodes: int = 0  # distinct micro-nodes expanded or reached by the prefix search
    states: int = 0  # distinct level-0 (subset product) states among them
    edges: int = 0  # micro-edges generated
    cycle_searches: int = 0
    seconds: dict[str, float] = field(default_factory=dict)
    kernel: str = "python"  # the search kernel that ran: "compiled" or "python"


def _bits(mask: int) -> list[int]:
    out, k = [], 0
    while mask:
        if mask & 1:
            out.append(k)
        mask >>= 1
        k += 1
    return out


class _Model:
    """Tables of the on-the-fly product (see the module docstring)."""

    def __init__(
        self, wts: Sequence[WTS], automaton, type_a: bool, type_b: bool, beta: float | None = None
    ) -> None:
        self.wts = tuple(wts)
        self.M = M = len(wts)
        self.p = p = wts[0].n_states
        self.aut = automaton
        self.type_a, self.type_b = type_a, type_b
        self.stride = [p ** (M - 1 - i) for i in range(M)]
        symbols: dict[str, int] = {}
        self.obs = [[symbols.setdefault(o, len(symbols)) for o in w.observations] for w in wts]
        self.succ = [[w.successors(r) for r in range(p)] for w in wts]
        # admissible copies of each real region, copy successor masks, initial copies
        self.allowed = []
        self.csucc = []
        self.cinit = []
        for i, w in enumerate(wts):
            obs, sec = self.obs[i], w.secret
            self.allowed.append(
                [
                    sum(1 << c for c in range(p) if obs[c] == obs[r] and not (sec[c] and sec[r]))
                    for r in range(p)
                ]
            )
            self.csucc.append([sum(1 << t for t, _ in w.successors(c)) for c in range(p)])
            self.cinit.append(sum(1 << c for c in w.initial))
        # lower bounds: per-agent shortest distances and cheapest closed walk through a region
        self.dist = []
        self.min_cycle = []
        for i in range(M):
            d = [[_INF] * p for _ in range(p)]
            for r in range(p):
                d[r][r] = 0.0
                for t, w in self.succ[i][r]:
                    d[r][t] = min(d[r][t], w)
            for k in range(p):
                dk = d[k]
                for a in range(p):
                    dak = d[a][k]
                    if dak < _INF:
                        da = d[a]
                        for b in range(p):
                            if dak + dk[b] < da[b]:
                                da[b] = dak + dk[b]
            self.dist.append(d)
            self.min_cycle.append(
                [min((w + d[t][r] for t, w in self.succ[i][r]), default=_INF) for r in range(p)]
            )
        self.cycle_lb = sum(min(mc) for mc in self.min_cycle)
        self._post: list[dict[tuple[int, int], int]] = [{} for _ in range(M)]
        self._rpost: list[dict[tuple[tuple[int, ...], int], tuple[int, ...] | None]] = [
            {} for _ in range(M)
        ]
        aps = frozenset(automaton.aps)
        self.aps = aps
        relevant = [
            {lab for lab, k in map(split_proposition, aps) if k is None or k == i + 1}
            for i in range(M)
        ]
        self.label_class, self.class_labels = [], []
        for i, w in enumerate(wts):
            seen: dict[frozenset[str], int] = {}
            self.label_class.append(
                [seen.setdefault(frozenset(lab & relevant[i]), len(seen)) for lab in w.labels]
            )
            self.class_labels.append(list(seen))
        self._full: dict[int, int] = {}
        self._letters: dict[tuple[int, ...], int] = {}
        self._letter_sets: list[frozenset[str]] = []
        self._delta: dict[tuple[int, int], tuple[int, ...]] = {}
        self.edges = 0
        self._bound = self._cycle_bound = None
        self.part_tables: list[tuple[list, list]] = []
        if hasattr(automaton, "relaxed_bound"):  # per-agent task automata (secmarl.conjuncts)
            self.accepting = automaton.accepting

            part_relaxations: list[list[Relaxation]] = []

            def relax(part):
                rels = [Relaxation(part, i, w.labels, self.succ[i]) for i, w in enumerate(wts)]
                part_relaxations.append(rels)
                tables = self._relaxed_values(wts, part, relaxations=rels)
                self.part_tables.append(tables)
                return tables

            self._bound = automaton.relaxed_bound(relax)
            self._cycle_bound = automaton.cycle_bound(self.succ, wts)
        self.walks: list[dict[int, float] | None] = [None] * M
        terminal = [None] * M
        if self._bound is None:
            self.accepting = frozenset(automaton.accepting)
            # each agent's cheapest closed walk from an accepting node of its relaxation; with
            # 0 < beta < 1 the lasso's cycle share (1 - beta) / beta of it is the A* bound's
            # terminal cost (the objective over beta: see _relaxed_values)
            self._relaxation = [
                Relaxation(automaton, i, w.labels, self.succ[i]) for i, w in enumerate(wts)
            ]
            self.walks = [rel.closed_walks() for rel in self._relaxation]
            if beta is not None and 0.0 < beta < 1.0:
                k = (1.0 - beta) / beta
                # no closed walk (inf): 0, so that such accepting states are still reached
                # and a failing search names the right stage ("suffix")
                terminal = [
                    None if c is None else {x: k * v if v < _INF else 0.0 for x, v in c.items()}
                    for c in self.walks
                ]
            self.V, self.U = self._relaxed_values(wts, automaton, terminal, self._relaxation)
        self._hd: dict[tuple[int, int, int], float] = {}
        self._cycle_tables: dict[tuple[int, int, int], tuple[list, list]] = {}
        # the prefix search stops once beta * (g + h) + (1 - beta) * stop_lb reaches the best
        # lasso: stop_lb bounds the cycle shares of the agents whose bound has no terminal cost
        # (secmarl._bounds; the plain cycle_lb above also bounds a lap of objective "run",
        # which need not be closed in the automaton)
        if self._bound is None:
            shares = [cheapest_closed_walk(c) for c in self.walks]
        else:
            shares = cycle_shares(part_relaxations)
        self.stop_lb = sum(
            max(min(self.min_cycle[i]), shares[i]) for i in range(M) if terminal[i] is None
        )

    def restrict_copies(self, masks: Sequence[int]) -> None:
        """Credible copies: agent ``i``'s copy only in the regions of ``masks[i]`` (before any
        search: the post-image caches are cleared)."""
        self.allowed = [[a & m for a in row] for row, m in zip(self.allowed, masks, strict=True)]
        self._post = [{} for _ in range(self.M)]
        self._rpost = [{} for _ in range(self.M)]

    def _relaxed_values(self, wts, automaton, terminal=None, relaxations=None) -> tuple[list, list]:
        """Per-agent relaxations of the product for a consistent A* bound: ``(V, U)``.

        ``V[i][s][r]``: cheapest cost for agent ``i`` alone, from region ``r`` with the NBA in
        ``s`` (the letter of ``r`` read), to an accepting NBA state, where a guard only checks
        agent ``i``'s literals and the negated bare ones (everything else is relaxed).  The real
        run makes every agent walk a solution of its own relaxation, and costs add over agents,
        so ``sum_i V[i]`` bounds the cost to an accepting product state from below.
        ``U[i][s][r]`` is the same when agent ``i`` has just moved into ``r`` and the NBA has
        not read the new letter yet (intermediate micro-move levels).

        ``terminal[i]`` (optional, a dict ``{s * p + r: cost}`` over accepting nodes) makes
        ``V`` the cheapest cost to an accepting node *plus* that node's terminal cost, so that
        ``beta * (g + sum_i V[i])`` bounds the objective of every lasso through a node: with
        ``(1 - beta) / beta`` times agent ``i``'s cheapest closed walk from the accepting node
        (the lasso's cycle projects onto one), ``J = beta g(a) + (1 - beta) cyc(a)`` is at least
        that.  ``V`` stays a shortest-path potential, so the bound stays consistent.
        """
        p = self.p
        acc = sorted(automaton.accepting)
        Vs, Us = [], []
        for i, w in enumerate(wts):
            if relaxations is not None:
                rel = relaxations[i]
            else:
                rel = Relaxation(automaton, i, w.labels, self.succ[i])
            targets = [f * p + r for f in acc for r in range(p)]
            term = None if terminal is None else terminal[i]
            costs = [0.0 if term is None else term[x] for x in targets]
            V, U = rel.tables(rel.to_targets(targets, costs))
            Vs.append(V)
            Us.append(U)
        return Vs, Us

    def to_accepting(self, node: tuple) -> float:
        """Consistent lower bound on the cost from ``node`` to an accepting level-0 node."""
        lvl, s, code = node[0], node[1], node[2]
        key = (lvl, s, code)
        out = self._hd.get(key)
        if out is None:
            if self._bound is not None:
                out = self._bound(lvl, s, self.real_of(code))
            else:
                out = 0.0
                for i, r in enumerate(self.real_of(code)):
                    out += (self.U if i < lvl else self.V)[i][s][r]
            self._hd[key] = out
        return out

    def cycle_lower(self, s: int, real: Sequence[int]) -> float:
        """Lower bound on the cost of a cycle through the accepting level-0 node ``(real, s)``."""
        out = sum(self.min_cycle[i][r] for i, r in enumerate(real))
        if self._cycle_bound is not None:
            out = max(out, self._cycle_bound(s, real))
        elif all(c is not None for c in self.walks):
            p = self.p
            out = max(out, sum(self.walks[i][s * p + r] for i, r in enumerate(real)))
        return out

    def cycle_tables(self, s: int, real: Sequence[int]) -> tuple[list, list] | None:
        """A* bound tables of the cycle search back to the level-0 node ``(real, s)``.

        ``(D, U)`` with ``D[i][t][r]`` agent ``i``'s cheapest cost in its relaxation from
        ``(t, r)`` (the letter of ``r`` read) to ``(s, real[i])``, and ``U[i][t][r]`` the same
        with the letter of ``r`` still to be read (the ``V``/``U`` pair of
        :meth:`_relaxed_values` with a single target): the cycle projects onto such a path of
        every agent, so their sum is a consistent bound (at least every agent's shortest walk
        back).  Monolithic automata only (None otherwise); cached per agent and target.
        """
        if self._bound is not None:
            return None
        p = self.p
        Ds, Us = [], []
        for i, r_a in enumerate(real):
            key = (i, s, r_a)
            hit = self._cycle_tables.get(key)
            if hit is None:
                rel = self._relaxation[i]
                D, U = rel.tables(rel.to_targets([s * p + r_a], [0.0]))
                hit = self._cycle_tables[key] = (D, U)
            Ds.append(hit[0])
            Us.append(hit[1])
        return Ds, Us

    # -- copies -----------------------------------------------------------------------------
    def post(self, i: int, mask: int, r: int) -> int:
        """Copies of agent ``i`` after a move of the real agent into ``r`` (0 = none)."""
        key = (mask, r)
        out = self._post[i].get(key)
        if out is None:
            img, m, c = 0, mask, 0
            succ = self.csucc[i]
            while m:
                if m & 1:
                    img |= succ[c]
                m >>= 1
                c += 1
            out = img & self.allowed[i][r]
            self._post[i][key] = out
        return out

    def rpost(self, i: int, rel: tuple[int, ...], r: int) -> tuple[int, ...] | None:
        """Relation rows (one copy set per start copy) after a move into ``r``; None if dead."""
        key = (rel, r)
        if key in self._rpost[i]:
            return self._rpost[i][key]
        rows = tuple(self.post(i, m, r) if m else 0 for m in rel)
        out = rows if any(rows) else None
        self._rpost[i][key] = out
        return out

    # -- letters and Type-B -------------------------------------------------------------------
    def real_of(self, code: int) -> list[int]:
        return [(code // s) % self.p for s in self.stride]

    def full_info(self, code: int) -> int:
        """Letter id of the real state ``code``, or -1 if it violates Type-B (Def. 9)."""
        lid = self._full.get(code)
        if lid is None:
            real = self.real_of(code)
            if self.type_b and not self._type_b_ok(real):
                lid = -1
            else:
                lid = self.letter_id(tuple(self.label_class[i][r] for i, r in enumerate(real)))
            self._full[code] = lid
        return lid

    def letter_id(self, key: tuple[int, ...]) -> int:
        """Letter id of the agents' label classes ``key`` (one per agent)."""
        lid = self._letters.get(key)
        if lid is None:
            lid = len(self._letter_sets)
            self._letters[key] = lid
            labels = [self.class_labels[i][c] for i, c in enumerate(key)]
            self._letter_sets.append(global_letter(labels, self.aps))
        return lid

    def _type_b_ok(self, real: Sequence[int]) -> bool:
        obs = [self.obs[i][r] for i, r in enumerate(real)]
        for i, r in enumerate(real):
            if self.wts[i].secret[r] and all(obs[k] != obs[i] for k in range(self.M) if k != i):
                return False
        return True

    def delta(self, s: int, lid: int) -> tuple[int, ...]:
        key = (s, lid)
        out = self._delta.get(key)
        if out is None:
            out = tuple(sorted(self.aut.successors(s, self._letter_sets[lid])))
            self._delta[key] = out
        return out

    # -- the micro-move graph -------------------------------------------------------------------
    # A node is (level, s, real code, copies); copies is a tuple with one entry per agent: a
    # copy mask in the prefix search, a relation (tuple of masks) in a cycle search, () if no
    # Type-A.
    def initial_nodes(self) -> list[tuple]:
        out = []
        for real in itertools.product(*(w.initial for w in self.wts)):
            code = sum(r * s for r, s in zip(real, self.stride, strict=True))
            lid = self.full_info(code)
            if lid < 0:
                continue
            if self.type_a:
                copies = tuple(self.cinit[i] & self.allowed[i][r] for i, r in enumerate(real))
                if not all(copies):
                    continue
            else:
                copies = ()
            for s0 in self.aut.initial:
                for s in self.delta(s0, lid):
                    out.append((0, s, code, copies))
        return sorted(set(out))

    def successors(self, node: tuple, relation: bool) -> list[tuple[tuple, float]]:
        lvl, s, code, copies = node
        stride = self.stride[lvl]
        r = (code // stride) % self.p
        res = []
        type_a = self.type_a
        post = self.rpost if relation else self.post
        last = lvl == self.M - 1
        for r2, w in self.succ[lvl][r]:
            if type_a:
                x = post(lvl, copies[lvl], r2)
                if not x:
                    continue
                c2 = copies[:lvl] + (x,) + copies[lvl + 1 :]
            else:
                c2 = copies
            code2 = code + stride * (r2 - r)
            if not last:
                res.append(((lvl + 1, s, code2, c2), w))
                continue
            lid = self.full_info(code2)
            if lid < 0:
                continue
            for s2 in self.delta(s, lid):
                res.append(((0, s2, code2, c2), w))
        self.edges += len(res)
        return res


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
    target = model.real_of(a[2])
    dists = model.dist
    stride, p, M = model.stride, model.p, model.M
    tables = model.cycle_tables(a[1], target)

    def h(node: tuple) -> float:  # consistent lower bound: every agent gets back (docstrings)
        lvl, s, code = node[0], node[1], node[2]
        if tables is None:
            return sum(dists[i][(code // stride[i]) % p][target[i]] for i in range(M))
        out = 0.0
        for i in range(M):
            out += (tables[1] if i < lvl else tables[0])[i][s][(code // stride[i]) % p]
        return out

    dist: dict[tuple, float] = {}
    parent: dict[tuple, tuple] = {}
    heap: list = []
    tick = itertools.count()
    for v, w in model.successors(start, True):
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
        if _closes(model, u, a, starts):
            chain = [u]
            v = parent[u]
            while True:  # u may equal start (the copy came back to the identity relation)
                chain.append(v)
                if v == start:
                    break
                v = parent[v]
            chain.reverse()  # start ... u
            copy = None
            if model.type_a:
                copy = tuple(
                    next(c for k, c in enumerate(st) if (rows[k] >> c) & 1)
                    for rows, st in zip(u[3], starts, strict=True)
                )
            return d, [n for n in chain[:-1] if n[0] == 0], copy
        for v, w in model.successors(u, True):
            nd = d + w
            if nd < dist.get(v, _INF):
                f2 = nd + h(v)
                if f2 < budget:
                    dist[v] = nd
                    parent[v] = u
                    heapq.heappush(heap, (f2, next(tick), nd, v))
    return None


def _copy_run(model: _Model, reals: list[list[int]], first: list[int], last: list[int]):
    """A copy global path along ``reals`` starting in ``first`` (per-agent allowed start sets
    as masks) and ending in the copy ``last``: backtracking over per-agent forward sets."""
    n = len(reals)
    out = [[0] * model.M for _ in range(n)]
    for i in range(model.M):
        sets = [first[i] & model.allowed[i][reals[0][i]]]
        for j in range(1, n):
            sets.append(model.post(i, sets[-1], reals[j][i]))
        c = last[i]
        assert (sets[-1] >> c) & 1, "copy reconstruction lost its end state"
        out[n - 1][i] = c
        for j in range(n - 2, -1, -1):
            c = next(b for b in _bits(sets[j]) if (model.csucc[i][b] >> c) & 1)
            out[j][i] = c
    return [tuple(row) for row in out]


def solve_fast(
    wts: Sequence[WTS],
    automaton,
    security: str,
    beta: float,
    copy_masks=None,
    crossing: str = "synchronous",
    kernel: str = "auto",
    bound: str = "cycle",
) -> FastResult | tuple[str, str]:
    """Cheapest lasso of ``secure_system(wts, security) x automaton`` under ``J``.

    Returns a :class:`FastResult`, or ``(stage, message)`` when no lasso exists.  The cyclic
    garbage collector is paused during the search: it only allocates acyclic tuples, and with
    millions of live dictionary keys the collector's passes would dominate the run time.
    ``copy_masks`` (per agent, regions a copy may visit) restricts the copies
    (``copies="task-safe"``, :mod:`secmarl._credible`); ``crossing="any-order"`` searches
    the robust steps only (:mod:`secmarl._crossing`).  ``kernel``: ``"python"`` (this module's
    reference search), else the C++ search of :mod:`secmarl._compiled` wherever it is built
    and supports the model (:func:`secmarl._compiled.unsupported`), Python elsewhere; both
    give the same plan.  ``bound``: ``"cycle"`` (default: the A* bound carries each agent's
    cheapest accepting closed walk as a terminal cost, :mod:`secmarl._bounds`) or ``"plain"``
    (the bound before issue 17: distances to acceptance only, for benchmarks and tests); both
    give the same optimum.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        return _solve(wts, automaton, security, beta, copy_masks, crossing, kernel, bound)
    finally:
        if enabled:
            gc.enable()


def _solve(
    wts,
    automaton,
    security: str,
    beta: float,
    copy_masks=None,
    crossing="synchronous",
    kernel: str = "auto",
    bound: str = "cycle",
) -> FastResult | tuple[str, str]:
    t0 = time.perf_counter()
    problem = initial_problem(wts, security)
    if problem is not None:
        return problem
    model_cls = _Model
    if crossing != "synchronous":
        from secmarl._crossing import RobustModel as model_cls
    model = model_cls(
        wts,
        automaton,
        type_a=security in ("A", "AB"),
        type_b=security in ("B", "AB"),
        beta=beta if bound == "cycle" else None,
    )
    if bound == "plain":
        model.stop_lb = model.cycle_lb
    if copy_masks is not None and model.type_a:
        model.restrict_copies(copy_masks)
    init = model.initial_nodes()
    t1 = time.perf_counter()
    if not init:
        if copy_masks is not None and model.type_a:
            return ("twin", "no initial copy satisfies the task's invariants (copies task-safe)")
        return ("prefix", "the automaton rejects the first letter of every initial state")
    found = _search(model, init, beta, kernel)
    t2 = time.perf_counter()
    if found.cost == _INF:
        if found.accepting_seen == 0:
            return ("prefix", "no accepting product state is reachable")
        return ("suffix", "no accepting cycle reachable")
    real_p = [model.real_of(c) for c in found.prefix_codes]  # ends with the accepting state
    real_c = [model.real_of(c) for c in found.cycle_codes]
    copy_a = found.copy
    if model.type_a:
        copy_p = _copy_run(model, real_p, model.cinit, list(copy_a))
        copy_c = _copy_run(model, real_c + [real_c[0]], [1 << c for c in copy_a], list(copy_a))
        copy_c = copy_c[:-1]
    else:
        copy_p = [None] * len(real_p)
        copy_c = [None] * len(real_c)
    prefix = [(tuple(r), c) for r, c in zip(real_p[:-1], copy_p[:-1], strict=True)]
    suffix = [(tuple(r), c) for r, c in zip(real_c, copy_c, strict=True)]
    res = FastResult(
        prefix=prefix,
        suffix=suffix,
        prefix_cost=found.prefix_cost,
        suffix_cost=found.suffix_cost,
        cost=found.cost,
        nodes=found.nodes,
        states=found.states,
        edges=found.edges,
        cycle_searches=found.cycle_searches,
        kernel=found.kernel,
    )
    res.seconds = {"product": t1 - t0, "search": t2 - t1}
    return res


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


def _search(model: _Model, init: list[tuple], beta: float, kernel: str) -> _Found:
    """The prefix search with the kernel ``kernel`` (see :func:`solve_fast`)."""
    if kernel != "python":
        from secmarl import _compiled

        if _compiled.unsupported(model) is None:
            return _compiled.search(model, init, beta)
    return _search_python(model, init, beta)


def _search_python(model: _Model, init: list[tuple], beta: float) -> _Found:
    """The reference kernel: multi-source A* on the prefix, one :func:`_cycle` per accepting
    settled node (the module docstring)."""
    # A* on the prefix with the consistent bound h = to_accepting: nodes are settled with exact
    # prefix costs, ordered by g + h; a node can still lead to a lasso with
    # J >= beta (g + h) + (1 - beta) lb, which gives the stopping rule.
    hd = model.to_accepting
    dist: dict[tuple, float] = dict.fromkeys(init, 0.0)
    parent: dict[tuple, tuple | None] = dict.fromkeys(init)
    tick = itertools.count()
    heap = [(hd(v), next(tick), 0.0, v) for v in init]
    heap = [e for e in heap if e[0] < _INF]
    heapq.heapify(heap)
    done: set[tuple] = set()
    best, best_a, best_cycle = _INF, None, None
    lb = model.stop_lb if model.stop_lb < _INF else 0.0
    accepting_seen = searches = 0
    settled: dict[tuple, list[tuple]] = {}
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
        if model.type_a:
            # dominance: a node settled earlier (so no dearer: same key, same bound h) whose
            # copy sets contain ours reaches every twin state we reach, at no higher cost
            key = u[:3]
            sets = settled.setdefault(key, [])
            if any(all(c & ~o == 0 for c, o in zip(u[3], other, strict=True)) for other in sets):
                continue
            sets.append(u[3])
        if u[0] == 0 and u[1] in model.accepting:
            accepting_seen += 1
            budget = _INF if beta >= 1.0 or best == _INF else (best - beta * d) / (1.0 - beta)
            real = model.real_of(u[2])
            if model.cycle_lower(u[1], real) >= budget:
                found = None  # no cycle through u can be cheap enough
            else:
                searches += 1
                found = _cycle(model, u, budget)
            if found is not None:
                j = beta * d + (1.0 - beta) * found[0]
                if j < best:
                    best, best_a, best_cycle = j, u, found
        for v, w in model.successors(u, False):
            nd = d + w
            if nd < dist.get(v, _INF):
                h = hd(v)
                if h == _INF:
                    continue  # no accepting state reachable from v
                dist[v] = nd
                parent[v] = u
                heapq.heappush(heap, (nd + h, next(tick), nd, v))
    states = sum(1 for n in dist if n[0] == 0)
    if best_a is None:
        return _Found(
            _INF, 0.0, [], 0.0, [], None, len(dist), states, model.edges, searches, accepting_seen
        )
    chain = [best_a]
    while parent[chain[-1]] is not None:
        chain.append(parent[chain[-1]])
    chain.reverse()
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

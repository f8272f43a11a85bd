"""The on-the-fly secure product that the fast planner searches (never built whole).

:class:`_Model` holds the tables of ``secure_system(wts, security) x automaton`` as the searches
of :mod:`secmarl.plan.kernel_python` and :mod:`secmarl.plan.kernel_compiled` explore it: per
agent the WTS moves and the copy post-images as bit masks, the Type-B check of a real global
state, the automaton's successors per letter class, and the A* bound tables of
:mod:`secmarl.plan.bounds`.  A node is ``(level, s, code, copies)``: ``level`` agents have made
their micro-move of the current step, ``s`` is the automaton state, ``code`` the real global
state (mixed radix, one digit per agent), ``copies`` per agent the copy set (prefix search) or
copy relation (cycle search).  See :mod:`secmarl.plan.astar` for the algorithm.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

from secmarl.abstraction.wts import WTS
from secmarl.ltl.labels import global_letter, split_proposition
from secmarl.plan.bounds import (
    _GROUP_LIMIT,
    GroupRelaxation,
    Relaxation,
    cheapest_closed_walk,
    coupled_pairs,
    cube_satisfiability,
    cycle_shares,
    group_tables,
)
from secmarl.util.budget import check_time

__all__: list[str] = []  # private to secmarl.plan

_INF = math.inf


def _bits(mask: int) -> list[int]:
    out, k = [], 0
    while mask:
        if mask & 1:
            out.append(k)
        mask >>= 1
        k += 1
    return out


#: Bytes per entry of the dense distance tables (a list slot and, once finite, a float object).
_TABLE_ENTRY_BYTES = 32


def _check_table_memory(M: int, p: int) -> None:
    """Refuse up front distance tables (``p x p`` per agent) above the memory budget.

    Without this, a scenario with 10^5 regions fills the machine's memory before any budget
    (``--timeout``, ``--max-states``) is consulted (issue 26).
    """
    from secmarl.errors import BudgetExceededError
    from secmarl.scenario.limits import MEMORY_BUDGET

    need = M * p * p * _TABLE_ENTRY_BYTES
    if need > MEMORY_BUDGET:
        raise BudgetExceededError(
            f"product (distance tables): {p} regions need {M} x {p}^2 shortest distances "
            f"(about {need / 1024**3:.3g} GiB), above the memory budget "
            f"{MEMORY_BUDGET / 1024**3:g} GiB: the fast planner's A* bounds cannot be built "
            "for this many regions",
            stage="product (distance tables)",
        )


#: Largest terminal cost of the cycle bound; beyond it sums of bounds could overflow.
_TERMINAL_LIMIT = 1e300


def _terminal_factor(beta: float | None, walks: Sequence[dict[int, float] | None]) -> float | None:
    """``(1 - beta) / beta``, the cycle bound's factor on the closed walks, or None (the plain
    bound: the same optimum) when ``beta`` is 0, 1 or unset, or so small (a subnormal
    ``beta``) that the terminal costs would overflow to ``inf`` and prune every accepting
    state (issue 26)."""
    if beta is None or not 0.0 < beta < 1.0:
        return None
    k = (1.0 - beta) / beta
    big = max((v for c in walks if c is not None for v in c.values() if v < _INF), default=0.0)
    return k if k * big * max(1, len(walks)) <= _TERMINAL_LIMIT else None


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
        self.labels = [w.labels for w in wts]
        # admissible copies of each real region, copy successor masks, initial copies
        self.allowed = []
        self.csucc = []
        self.cinit = []
        for i, w in enumerate(wts):
            obs, sec = self.obs[i], w.secret
            # copies of r: the regions observed alike, only the non-secret ones when r is
            # secret; one mask per observation (linear in p, not p^2; issue 26)
            same: dict[int, int] = {}
            public: dict[int, int] = {}
            for c in range(p):
                same[obs[c]] = same.get(obs[c], 0) | (1 << c)
                if not sec[c]:
                    public[obs[c]] = public.get(obs[c], 0) | (1 << c)
            self.allowed.append(
                [public.get(obs[r], 0) if sec[r] else same[obs[r]] for r in range(p)]
            )
            self.csucc.append([sum(1 << t for t, _ in w.successors(c)) for c in range(p)])
            self.cinit.append(sum(1 << c for c in w.initial))
        # lower bounds: per-agent shortest distances and cheapest closed walk through a region
        _check_table_memory(M, p)
        self.dist = []
        self.min_cycle = []
        for i in range(M):
            d = [[_INF] * p for _ in range(p)]
            for r in range(p):
                d[r][r] = 0.0
                for t, w in self.succ[i][r]:
                    d[r][t] = min(d[r][t], w)
            for k in range(p):
                check_time("product (distance tables)", k, "regions done")  # O(p^3) in all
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
        if hasattr(
            automaton, "relaxed_bound"
        ):  # per-agent task automata (secmarl.plan.task_automaton)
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
        # coupled pairs (bounds.GroupRelaxation): the bound's terms, in order of first agent
        self.pairs: list[tuple[int, int]] = []
        self.group: dict[tuple[int, int], tuple[list, list, list]] = {}
        self.group_walks: dict[tuple[int, int], list[float]] = {}
        self.terms: list[tuple[int, ...]] = [(i,) for i in range(M)]
        terminal = [None] * M
        if self._bound is None:
            self.accepting = frozenset(automaton.accepting)
            # each agent's cheapest closed walk from an accepting node of its relaxation; with
            # 0 < beta < 1 the lasso's cycle share (1 - beta) / beta of it is the A* bound's
            # terminal cost (the objective over beta: see _relaxed_values)
            # cubes another agent can satisfy nowhere are dropped (bounds.satisfiable_cubes;
            # not for the plain bound, the baseline before issue 25)
            others = None if beta is None else cube_satisfiability(automaton, self.labels)
            self._cube_sat = others
            self._relaxation = [
                Relaxation(automaton, i, w.labels, self.succ[i], others) for i, w in enumerate(wts)
            ]
            self.walks = [rel.closed_walks() for rel in self._relaxation]
            k = _terminal_factor(beta, self.walks)
            if k is not None:
                # no closed walk (inf): 0, so that such accepting states are still reached
                # and a failing search names the right stage ("suffix")
                terminal = [
                    None if c is None else {x: k * v if v < _INF else 0.0 for x, v in c.items()}
                    for c in self.walks
                ]
            self.V, self.U = self._relaxed_values(wts, automaton, terminal, self._relaxation)
            if beta is not None:  # not the plain bound
                self._group_bounds(automaton, _terminal_factor(beta, self.walks))
        self._hd: dict[tuple[int, int, int], float] = {}
        self._cycle_tables: dict[tuple[int, int, int], tuple[list, list]] = {}
        # the prefix search stops once beta * (g + h) + (1 - beta) * stop_lb reaches the best
        # lasso: stop_lb bounds the cycle shares of the agents whose bound has no terminal cost
        # (secmarl.plan.bounds; the plain cycle_lb above also bounds a lap of objective "run",
        # which need not be closed in the automaton)
        if self._bound is None:
            shares = [cheapest_closed_walk(c) for c in self.walks]
        else:
            shares = cycle_shares(part_relaxations)
        self.stop_lb = sum(
            max(min(self.min_cycle[i]), shares[i]) for i in range(M) if terminal[i] is None
        )

    def _group_bounds(self, automaton, k: float | None) -> None:
        """The pair terms of the A* bound (issue 25 item 3): for each pair of agents tied by a
        guard cube (:func:`~secmarl.plan.bounds.coupled_pairs`) whose relaxation has at most
        ``_GROUP_LIMIT`` nodes per phase, the tables of
        :func:`~secmarl.plan.bounds.group_tables` (terminal cost ``k`` times the pair's
        cheapest closed walk, or none) and, when computed, the pair's closed walks (the cycle
        bound).  The other agents keep their own tables."""
        p = self.p
        for pair in coupled_pairs(automaton, self.M):
            if automaton.n_states * p * p > _GROUP_LIMIT:
                continue
            i, j = pair
            rel = GroupRelaxation(
                automaton,
                pair,
                (self.wts[i].labels, self.wts[j].labels),
                (self.succ[i], self.succ[j]),
                self._cube_sat,
            )
            walks = rel.closed_walks()
            terminal = None
            if k is not None and walks is not None:
                # capped: a lower value stays a bound, and no product of k overflows to inf
                terminal = {
                    x: min(k * v, _TERMINAL_LIMIT) if v < _INF else 0.0 for x, v in walks.items()
                }
            elif k is not None:  # the two agents' own terminal costs (their closed walks)
                terminal = {}
                for x in rel.accepting_nodes():
                    s, c = divmod(x, p * p)
                    ri, rj = divmod(c, p)
                    terminal[x] = sum(
                        k * v if v < _INF else 0.0
                        for v in (
                            0.0 if w is None else w[s * p + r]
                            for w, r in ((self.walks[i], ri), (self.walks[j], rj))
                        )
                    )
            single = ((self.V[i], self.U[i]), (self.V[j], self.U[j]))
            self.group[pair] = tuple(t.tolist() for t in group_tables(rel, terminal, single))
            if walks is not None and self.walks[i] is not None and self.walks[j] is not None:
                wi, wj = self.walks[i], self.walks[j]
                size = automaton.n_states * p * p
                dense = [_INF] * size
                for x, v in walks.items():
                    s, c = divmod(x, p * p)
                    ri, rj = divmod(c, p)
                    dense[x] = max(v, wi[s * p + ri] + wj[s * p + rj])
                self.group_walks[pair] = dense
            self.pairs.append(pair)
        paired = {a for pr in self.pairs for a in pr}
        self.terms = sorted([(i,) for i in range(self.M) if i not in paired] + self.pairs)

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
                real = self.real_of(code)
                p = self.p
                for term in self.terms:
                    if len(term) == 1:
                        i = term[0]
                        out += (self.U if i < lvl else self.V)[i][s][real[i]]
                    else:
                        i, j = term
                        table = self.group[term][(i < lvl) + (j < lvl)]
                        out += table[(s * p + real[i]) * p + real[j]]
            self._hd[key] = out
        return out

    def cycle_lower(self, s: int, real: Sequence[int]) -> float:
        """Lower bound on the cost of a cycle through the accepting level-0 node ``(real, s)``."""
        out = sum(self.min_cycle[i][r] for i, r in enumerate(real))
        if self._cycle_bound is not None:
            out = max(out, self._cycle_bound(s, real))
        elif all(c is not None for c in self.walks):
            p = self.p
            w = 0.0
            for term in self.terms:
                if len(term) == 1 or term not in self.group_walks:
                    for i in term:
                        w += self.walks[i][s * p + real[i]]
                else:
                    i, j = term
                    w += self.group_walks[term][(s * p + real[i]) * p + real[j]]
            out = max(out, w)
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
        Ds, Us = [], []
        for i, r_a in enumerate(real):
            D, U = self.cycle_table(i, s, r_a)
            Ds.append(D)
            Us.append(U)
        return Ds, Us

    @property
    def has_cycle_tables(self) -> bool:
        """Whether :meth:`cycle_tables` has tables (a monolithic automaton)."""
        return self._bound is None

    def cycle_table(self, i: int, s: int, r_a: int) -> tuple[list, list]:
        """Agent ``i``'s pair ``(D[i], U[i])`` of :meth:`cycle_tables` back to ``(s, r_a)``
        (cached; monolithic automata only)."""
        key = (i, s, r_a)
        hit = self._cycle_tables.get(key)
        if hit is None:
            rel = self._relaxation[i]
            D, U = rel.tables(rel.to_targets([s * self.p + r_a], [0.0]))
            hit = self._cycle_tables[key] = (D, U)
        return hit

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
        """Letter id of the real state ``code``, or -1 if it violates Type-B (Def. 10)."""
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

"""Per-agent task automata: one Büchi automaton per independent conjunct, their product on the fly.

Multi-agent tasks are usually conjunctions of per-agent formulas over disjoint propositions
(``G F (goal_1 & F home_1) & G F (goal_2 & F home_2) & ...``).  One monolithic automaton for such
a conjunction is exponential in the number of conjuncts, but each conjunct alone is small.
:func:`split_task` groups the top-level conjuncts into classes that share no proposition (two
conjuncts sharing one, directly or through a third, stay together) and :func:`task_automaton`
translates each class separately; :class:`ProductAutomaton` is their synchronous product with a
*generalized* Büchi condition (every class accepting infinitely often), degeneralized on the fly:

* a state is ``(s_1, ..., s_n, k)``: the classes' automaton states and a counter ``k``: the
  classes ``1..k`` have been accepting, in this order, since the last accepting product state;
* reading a letter moves every class (``s_j' in delta_j(s_j, letter)``), restarts the counter
  at 0 if it was complete (``k = n``: the previous state was accepting), then advances it over
  every class that is accepting now, as far as it goes (``while s'_{k+1} in F_{k+1}: k += 1``);
* accepting: ``k = n``.  A position at which every class is accepting (a region satisfying
  all the conjuncts) therefore closes a cycle in one lap.  The counter multiplies the states
  by at most ``n + 1``; the set of classes seen in any order would be ``2^n``.  The classes are
  visited in the order of their first conjunct in the formula, so that order can matter for
  the optimum (as the choice of automaton does, below).

The language is exactly that of the conjunction.  Algorithm 1's objective (cheapest prefix to an
accepting product state plus cheapest cycle through it) depends on where an automaton places its
accepting states, so the optimum over this product can differ from the optimum over a monolithic
translation of the same formula (both are costs of real lassos that satisfy the task);
:meth:`ProductAutomaton.to_buchi` gives the same automaton explicitly, on which ``paper`` and the
Python kernel compute the same optimum as the on-the-fly product (``tests/test_plan_conjuncts``).

The planner's A* bound on this product (:meth:`ProductAutomaton.relaxed_bound`) is per agent the
largest of the classes' per-agent relaxations over the classes still missing from ``seen``, summed
over agents; it is consistent (see the method).

Examples
--------
>>> [str(f) for f in split_task("G F a_1 & G F b_2 & G (a_1 -> F c_1)")]
['G F a_1 & G (a_1 -> F c_1)', 'G F b_2']
>>> aut = task_automaton("G F a_1 & G F b_2", split=True)
>>> nxt = aut.successors(aut.initial[0], frozenset({"a_1", "b_2"}))
>>> aut.n_parts, any(s in aut.accepting for s in nxt)    # both classes accepting at once
(2, True)
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Sequence

import numpy as np

from secmarl.errors import TranslationBudgetError
from secmarl.ltl import BuchiAutomaton, Cube, Edge, Formula, Guard, parse, translate
from secmarl.ltl.formula import conjunction
from secmarl.plan.automaton_prune import prune
from secmarl.util.budget import current as current_budget

__all__ = ["split_task", "task_automaton", "prune", "ProductAutomaton"]


def _flatten(f: Formula) -> list[Formula]:
    """The top-level conjuncts of ``f``, left to right (iterative: any chain length)."""
    out, stack = [], [f]
    while stack:
        g = stack.pop()
        if g.op == "and":
            stack += reversed(g.args)
        else:
            out.append(g)
    return out


def split_task(formula: Formula | str) -> list[Formula]:
    """The top-level conjuncts of ``formula`` grouped into classes over disjoint propositions.

    Classes keep the conjuncts' order of first appearance; a conjunct without propositions
    (``G F true``) joins the first class.  One class means the formula does not split.
    """
    f = parse(formula) if isinstance(formula, str) else formula
    parts = _flatten(f)
    parent = list(range(len(parts)))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    owner: dict[str, int] = {}
    for k, g in enumerate(parts):
        for name in sorted(g.aps):
            if name in owner:
                parent[find(k)] = find(owner[name])
            else:
                owner[name] = k
    groups: dict[int, list[Formula]] = {}
    free: list[Formula] = []
    for k, g in enumerate(parts):
        if g.aps:
            groups.setdefault(find(k), []).append(g)
        else:
            free.append(g)
    classes = list(groups.values())
    if not classes:
        return [f]
    classes[0] = classes[0] + free
    return [conjunction(c) for c in classes]


AUTO_LIMIT = 1000
"""``split="auto"`` keeps the monolithic translation while it stays within this many states
(the translator's budget, counted before its reductions) and takes the per-agent product
beyond: with the fast planner's bound (terminal cycle costs, :mod:`secmarl.plan.bounds`) the
monolithic automaton searches faster wherever it can be built (docs/performance.md)."""


def task_automaton(formula: Formula | str, *, split: bool | str = "auto"):
    """The planner's automaton of a task.

    Parameters
    ----------
    formula : Formula or str
    split : {"auto", True, False}
        ``True``: a :class:`ProductAutomaton` whenever the formula splits into several classes;
        ``False``: always the monolithic :func:`secmarl.ltl.translate`; ``"auto"`` (the
        planner's default): the monolithic translation unless it exceeds
        :data:`AUTO_LIMIT` states, then the product of the classes' automata.
    """
    f = parse(formula) if isinstance(formula, str) else formula
    classes = split_task(f) if split else [f]
    if len(classes) == 1:
        return translate(f)
    if split == "auto":
        try:
            return translate(f, max_states=AUTO_LIMIT)
        except TranslationBudgetError:
            pass
    return ProductAutomaton([prune(translate(c)) for c in classes], classes)


SYNC_HORIZON = 24
"""Prefix lengths the per-agent product's synchronous bound counts exactly
(:meth:`ProductAutomaton.terminal_bound`; longer prefixes share one bucket)."""


class _Accepting:
    """``s in accepting`` for a :class:`ProductAutomaton` (the set itself is never built)."""

    __slots__ = ("_n",)

    def __init__(self, n: int) -> None:
        self._n = n

    def __contains__(self, s: object) -> bool:
        return isinstance(s, int) and s % (self._n + 1) == self._n


class ProductAutomaton:
    """Generalized Büchi product of per-class automata, degeneralized on the fly (module doc).

    A state is the integer ``k + (n + 1) * sum_j s_j * R_j`` (``R_j`` the mixed radix of the
    class states, ``k`` the counter).  It offers what the planner and the product construction
    need of a :class:`~secmarl.ltl.BuchiAutomaton`: ``initial``, ``accepting`` (a container),
    ``aps``, ``n_states`` and ``successors(state, letter)``; :meth:`to_buchi` builds it
    explicitly.

    Parameters
    ----------
    parts : sequence of BuchiAutomaton
        One automaton per class (over pairwise disjoint propositions).
    formulas : sequence of Formula, optional
        The classes, for display.
    """

    def __init__(self, parts: Sequence[BuchiAutomaton], formulas: Sequence[Formula] = ()) -> None:
        self.parts = tuple(parts)
        self.formulas = tuple(formulas)
        self.n_parts = n = len(self.parts)
        self.full = n  # the counter value of the accepting states
        radix, r = [], 1
        for a in reversed(self.parts):
            radix.append(r)
            r *= a.n_states
        self.radix = tuple(reversed(radix))
        self.n_states = r * (n + 1)
        self.aps = frozenset().union(*(a.aps for a in self.parts))
        self.accepting = _Accepting(n)
        self._acc = tuple(a.accepting for a in self.parts)
        self.initial = tuple(
            sorted(self.encode(c, 0) for c in itertools.product(*(a.initial for a in self.parts)))
        )

    # -- states -------------------------------------------------------------------------------
    def encode(self, states: Sequence[int], k: int) -> int:
        """The state code of class states ``states`` with counter ``k``."""
        rest = sum(s * r for s, r in zip(states, self.radix, strict=True))
        return k + (self.n_parts + 1) * rest

    def decode(self, code: int) -> tuple[tuple[int, ...], int]:
        """``(class states, counter)`` of a state code."""
        rest, k = divmod(code, self.n_parts + 1)
        comps = tuple((rest // r) % a.n_states for r, a in zip(self.radix, self.parts, strict=True))
        return comps, k

    def _advance(self, k: int, targets: Sequence[int]) -> int:
        """The counter after reading into class states ``targets`` from counter ``k``."""
        if k == self.full:
            k = 0
        while k < self.n_parts and targets[k] in self._acc[k]:
            k += 1
        return k

    def accepting_state(self, code: int) -> bool:
        """Whether ``code`` is accepting (the counter is complete)."""
        return code in self.accepting

    def successors(self, state: int, letter) -> tuple[int, ...]:
        """States reachable from ``state`` by reading ``letter`` (sorted)."""
        if not isinstance(letter, frozenset):
            letter = frozenset(letter)
        comps, k = self.decode(state)
        per = []
        for a, s in zip(self.parts, comps, strict=True):
            nxt = a.successors(s, letter)
            if not nxt:
                return ()
            per.append(nxt)
        out = set()
        for combo in itertools.product(*per):
            out.add(self.encode(combo, self._advance(k, combo)))
        return tuple(sorted(out))

    # -- the planner's bound ----------------------------------------------------------------
    def relaxed_bound(self, relaxation):
        """A consistent lower bound on the cost to an accepting product state, per node.

        ``relaxation(part)`` returns ``(V, U)`` of :func:`secmarl.plan.astar.relaxation` for one
        class automaton (``V[i][s][r]``: agent ``i``'s cheapest cost in its own relaxation of
        that class from region ``r`` in state ``s`` to an accepting state; ``U`` the same before
        the letter of ``r`` is read).  Returns ``bound(level, state, real) -> float``: per agent
        the largest value over the classes the counter still has to pass (``k..n-1``; all of
        them after an accepting state once the pending letter of ``level > 0`` is read), summed
        over agents.  Each of these classes must be accepting at some point of the real run and
        every agent walks a solution of each relaxation, so each agent pays at least the
        largest of them; the counter passes a class only when it is accepting (value 0), and
        restarts only after an accepting state (bound 0), so the bound stays consistent.
        """
        tables = [relaxation(a) for a in self.parts]
        n, full = self.n_parts, self.full
        inf = math.inf

        def bound(level: int, state: int, real: Sequence[int]) -> float:
            comps, k = self.decode(state)
            if k == full:
                if level == 0:
                    return 0.0
                k = 0  # the pending letter starts a new round
            need = range(k, n)
            total = 0.0
            for i, r in enumerate(real):
                best = 0.0
                for j in need:
                    V, U = tables[j]
                    v = (U if i < level else V)[i][comps[j]][r]
                    if v > best:
                        best = v
                if best == inf:
                    return inf
                total += best
            return total

        return bound

    def cycle_bound(self, succ, wts):
        """A lower bound on the cost of a cycle from an accepting product state back to itself.

        After an accepting state the counter restarts, so every class must be accepting again
        before the cycle closes
        (the closing position included), so agent ``i`` walks, in its relaxation of class ``j``
        (guards checking only agent ``i``'s literals and the negated bare ones), a closed walk
        from ``(s_j, r_i)`` back to itself of length >= 1 through an accepting state of class
        ``j``.  Returns ``bound(state, real) -> float``: per agent the largest such cheapest
        walk over the classes, summed over agents (values computed lazily, one small Dijkstra
        per class, agent, class state and region).  ``succ[i][r]``: agent ``i``'s
        ``(target, weight)`` moves.
        """
        from secmarl.plan.bounds import relaxed_holds

        p = len(succ[0])
        cache: dict[tuple[int, int, int, int], float] = {}
        holds: dict[tuple[int, int], list[list[tuple[int, int, float]]]] = {}

        def graph(j: int, i: int) -> list[list[tuple[int, int, float]]]:
            """Out-edges of agent ``i``'s relaxation of class ``j``: node ``s * p + r``."""
            key = (j, i)
            if key not in holds:
                a = self.parts[j]
                out: list[list[tuple[int, int, float]]] = [[] for _ in range(a.n_states * p)]
                for e, ok in zip(a.edges, relaxed_holds(a, i, wts[i].labels), strict=True):
                    for r in range(p):
                        for r2, w in succ[i][r]:
                            if ok[r2]:
                                out[e.source * p + r].append((e.target, r2, w))
                holds[key] = out
            return holds[key]

        def closed_walk(j: int, i: int, s: int, r: int) -> float:
            key = (j, i, s, r)
            hit = cache.get(key)
            if hit is not None:
                return hit
            out, acc = graph(j, i), self._acc[j]
            goal = s * p + r
            dist: dict[tuple[int, int], float] = {}
            heap = [(0.0, goal, 0)]
            best = math.inf
            started = False
            while heap:
                d, x, seen = heapq.heappop(heap)
                if started and x == goal and seen:
                    best = d
                    break
                if started and dist.get((x, seen), math.inf) < d:
                    continue
                started = True
                for t, r2, w in out[x]:
                    y, f = t * p + r2, seen or t in acc
                    nd = d + w
                    if nd < dist.get((y, f), math.inf):
                        dist[(y, f)] = nd
                        heapq.heappush(heap, (nd, y, f))
            cache[key] = best
            return best

        def bound(state: int, real: Sequence[int]) -> float:
            comps, _ = self.decode(state)
            total = 0.0
            for i, r in enumerate(real):
                total += max(closed_walk(j, i, comps[j], r) for j in range(self.n_parts))
            return total

        return bound

    def layered(self, succ, labels):
        """``layered(j, i)``: agent ``i``'s
        :class:`~secmarl.plan.bounds_layered.LayeredRelaxation` of
        class ``j`` (cached).  ``succ[i][r]``: agent ``i``'s ``(target, weight)`` moves;
        ``labels[i][r]``: its region labels."""
        from secmarl.plan.bounds import Relaxation
        from secmarl.plan.bounds_layered import LayeredRelaxation

        cache: dict[tuple[int, int], LayeredRelaxation] = {}

        def layered(j: int, i: int) -> LayeredRelaxation:
            hit = cache.get((j, i))
            if hit is None:
                rel = Relaxation(self.parts[j], i, labels[i], succ[i])
                hit = cache[(j, i)] = LayeredRelaxation(rel, self._acc[j])
            return hit

        return layered

    def cycle_tables(self, succ, labels, horizon: int = SYNC_HORIZON, layered=None):
        """The cycle searches' A* tables back to an accepting product state, per class.

        Returns ``table(j, i, s, r) -> (D, U)``: agent ``i``'s tables of
        :func:`secmarl.plan.bounds_layered.layered_return_tables` in its relaxation of class ``j``
        back to ``(s, r)`` (``s`` the class state of the target, ``r`` the agent's region in
        it), nested lists ``[layer][class state][region]``, cached.  A node's bound is per
        agent the largest class value in the layer :meth:`cycle_layers` names, summed over
        agents (the pointwise maximum and the sum of consistent potentials are consistent).
        ``layered``: :meth:`layered` of the same moves and labels, to share its cache.
        ``table.sync(i, s, r) -> (E, U)``: agent ``i``'s tables by the number of letters left
        (:func:`secmarl.plan.bounds_layered.layered_sync_tables` to ``(1, s, r)`` in its class
        ``table.classes[i]``, :meth:`agent_class`; ``[step][layer][class state][region]``,
        steps ``0..table.horizon``): every agent of the cycle gets back after the same number
        of letters, so ``min over c of sum_i E_i[c]`` is a bound too, and the node's bound is
        the larger of the two (the argument of :meth:`terminal_bound`).
        """
        from secmarl.plan.bounds_layered import layered_return_tables, layered_sync_tables

        layered = self.layered(succ, labels) if layered is None else layered
        cache: dict[tuple[int, int, int, int], tuple] = {}

        def arrays(j: int, i: int, s: int, r: int) -> tuple:
            key = (j, i, s, r)
            hit = cache.get(key)
            if hit is None:
                lay = layered(j, i)
                D, U = layered_return_tables(lay.rel, self._acc[j], s * lay.p + r)
                hit = cache[key] = (D, U, [None, None])
            return hit

        def table(j: int, i: int, s: int, r: int) -> tuple[list, list]:
            D, U, lists = arrays(j, i, s, r)
            if lists[0] is None:
                lists[0] = (D.tolist(), U.tolist())
            return lists[0]

        def sync(i: int, s: int, r: int) -> tuple[list, list]:
            j = self.agent_class(i)
            D, _, lists = arrays(j, i, s, r)
            if lists[1] is None:
                lay = layered(j, i)
                costs = np.full(lay.size, math.inf)
                costs[s * lay.p + r] = 0.0
                E, U = layered_sync_tables(lay, costs, D, horizon)
                lists[1] = (E.tolist(), U.tolist())
            return lists[1]

        table.sync = sync
        table.horizon = horizon
        table.classes = [self.agent_class(i) for i in range(len(succ))]
        return table

    def terminal_bound(
        self, succ, labels, factor: float, horizon: int = SYNC_HORIZON, layered=None
    ):
        """The prefix search's A* bound with terminal cycle costs (the monolithic automaton's
        bound, :meth:`secmarl.plan.product_model._Model._relaxed_values`, for this product),
        and its version by the number of steps left.

        *Free part.*  Per class ``j`` and agent ``i`` the tables of
        :func:`secmarl.plan.bounds_layered.layered_terminal_tables` (``factor = (1 - beta) / beta``
        times the class's cheapest accepting closed walks as terminal costs); per agent the
        largest class value in the layer :meth:`cycle_layers` names, summed over agents.  A
        lasso through an accepting product state ``a`` needs, for each agent, a path to ``a``
        and a closed walk back through every class's accepting states, and every class bounds
        both parts of the same agent's walk, so the largest class does; costs add over agents,
        so ``beta (g + bound)`` is at most the lasso's objective.

        *Synchronous part.*  All agents reach ``a`` after the same number of letters, so per
        agent one class (:meth:`agent_class`) gives the tables of
        :func:`secmarl.plan.bounds_layered.layered_sync_tables` (``horizon`` exact lengths, then one
        bucket for every longer prefix), and ``min over c of sum_i E_i[c]`` bounds the same
        objective: an agent that would reach its own optimum early must keep moving, at a cost.

        The bound is the larger of the two.  Consistent: each table is a shortest-path potential
        of its layered (and step-counting) graph, the layers only drop to 1 where the graph
        does (:meth:`cycle_layers`), and maxima, minima and sums of consistent potentials over
        the same steps are consistent.  The prefix search then needs no separate stop share
        (``stop_lb`` 0): every agent's cycle share is in the bound.

        ``layered``: :meth:`layered` of the same moves and labels, to share its cache.
        Returns ``(bound(level, state, real) -> float, tables, sync)`` with ``tables[j] = (V,
        U)``, ``V[i][L][s][r]``, and ``sync = (horizon, classes, E, U)``, ``E[i][c][L][s][r]``
        of agent ``i``'s class ``classes[i]`` (nested lists, for the compiled kernel).
        """
        from secmarl.plan.bounds_layered import (
            layered_sync_tables,
            layered_terminal_tables,
            sync_minimum,
        )

        layered = self.layered(succ, labels) if layered is None else layered
        M = len(succ)
        tables, free = [], {}
        for j in range(self.n_parts):
            per = [layered_terminal_tables(layered(j, i), factor) for i in range(M)]
            for i, t in enumerate(per):
                free[(j, i)] = t
            tables.append(([D.tolist() for D, _, _ in per], [U.tolist() for _, U, _ in per]))
        classes = [self.agent_class(i) for i in range(M)]
        sync_e, sync_u = [], []
        for i, j in enumerate(classes):
            D, _, costs = free[(j, i)]
            E, U = layered_sync_tables(layered(j, i), costs, D, horizon)
            sync_e.append(E.tolist())
            sync_u.append(U.tolist())
        n = self.n_parts
        steps = range(horizon + 1)

        def bound(level: int, state: int, real: Sequence[int]) -> float:
            comps, k = self.decode(state)
            layers = self.cycle_layers(level, k)
            total = 0.0
            for i, r in enumerate(real):
                best = 0.0
                for j in range(n):
                    v = tables[j][1 if i < level else 0][i][layers[j]][comps[j]][r]
                    if v > best:
                        best = v
                total += best
            rows = [
                ((sync_u if i < level else sync_e)[i], layers[j], comps[j], r)
                for i, (j, r) in enumerate(zip(classes, real, strict=True))
            ]
            least = sync_minimum(rows, steps)
            return total if total >= least else least

        return bound, tables, (horizon, classes, sync_e, sync_u)

    def agent_class(self, i: int) -> int:
        """The class of agent ``i``'s synchronous bound (:meth:`terminal_bound`): the first
        whose propositions name agent ``i`` (``name_{i+1}``), else class 0 (any class bounds
        every agent)."""
        from secmarl.ltl.labels import split_proposition

        for j, a in enumerate(self.parts):
            if any(split_proposition(ap)[1] == i + 1 for ap in a.aps):
                return j
        return 0

    def cycle_layers(self, level: int, k: int) -> list[int]:
        """Per class, the layer of :meth:`cycle_tables` that a cycle-search node with counter
        ``k`` at micro-move ``level`` reads: 1 where the class needs no further accepting
        position before the cycle closes, else 0.

        A cycle back to an accepting state (counter ``n``) restarts the counter after its
        first letter and must bring it to ``n`` again, so every class the counter has not
        passed (``j >= k``; all of them at ``level > 0`` with ``k = n``: the pending letter
        restarts it) must still be accepting at a later position: layer 0.  A class the
        counter has passed (``j < k``) needs nothing more: layer 1; so do all classes at
        ``level = 0`` with ``k = n``.  Consistency: a letter that moves the counter past ``j``
        (or to ``n``) puts class ``j`` in an accepting state at that position (the counter
        only advances over accepting classes; from ``n`` it restarts and must cover every
        class), and the tables' ``U`` rises to layer 1 on exactly such a letter, so every
        node's layers are at least those the tables' edge into it reaches.
        """
        n = self.n_parts
        if k == n:
            return [1 if level == 0 else 0] * n
        return [1 if j < k else 0 for j in range(n)]

    # -- explicit form ------------------------------------------------------------------------
    def to_buchi(self) -> BuchiAutomaton:
        """The reachable part of this product as an explicit :class:`BuchiAutomaton` (renumbered;
        for the ``paper`` baseline and tests: its size is the product of the classes')."""
        outs = [[[] for _ in range(a.n_states)] for a in self.parts]
        for j, a in enumerate(self.parts):
            for e in a.edges:
                if not e.guard.is_false:
                    outs[j][e.source].append((e.target, e.guard.cubes))
        index = {c: k for k, c in enumerate(self.initial)}
        queue = list(self.initial)
        edges: dict[tuple[int, int], list[Cube]] = {}
        budget = current_budget()
        while queue:
            if budget is not None:
                budget.check("task automaton (explicit product)", len(index))
            code = queue.pop()
            comps, k = self.decode(code)
            for combo in itertools.product(*(outs[j][s] for j, s in enumerate(comps))):
                cubes = []
                for parts in itertools.product(*(cs for _, cs in combo)):
                    pos = frozenset().union(*(c.pos for c in parts))
                    neg = frozenset().union(*(c.neg for c in parts))
                    if not pos & neg:
                        cubes.append(Cube(pos, neg))
                if not cubes:
                    continue
                targets = [t for t, _ in combo]
                tgt = self.encode(targets, self._advance(k, targets))
                if tgt not in index:
                    index[tgt] = len(index)
                    queue.append(tgt)
                edges.setdefault((index[code], index[tgt]), []).extend(cubes)
        return BuchiAutomaton(
            n_states=len(index),
            initial=tuple(sorted(index[c] for c in self.initial)),
            accepting=frozenset(k for c, k in index.items() if c in self.accepting),
            edges=tuple(
                Edge(s, t, Guard(tuple(dict.fromkeys(cs)))) for (s, t), cs in edges.items()
            ),
            aps=self.aps,
        )

    def __repr__(self) -> str:
        names = " ; ".join(str(f) for f in self.formulas) or f"{self.n_parts} parts"
        return f"ProductAutomaton({names})"

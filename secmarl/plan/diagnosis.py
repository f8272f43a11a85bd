"""Why a scenario has no plan: diagnosis by relaxation of the security requirement.

When :func:`secmarl.plan.plan` finds no secure plan, the requirement that kills it is found by
planning again with weaker requirements, in this order:

1. ``none`` -- does the task have a run in ``T_g`` at all?  If not the *task* fails (no security
   involved), in one of three readings (:mod:`secmarl.plan.diagnosis_task`): unsatisfiable on
   its own (naming conflicting conjuncts), unsatisfiable in this workspace (naming the
   propositions no agent can reach, and from where), or no run of ``T_g`` from the initial
   regions (the Büchi states the product never reaches, accepting states on no cycle).
2. ``B`` -- with Type-B only (for ``B`` and ``AB``).  If not, *Type-B* fails: the long form names
   the agents and secret regions whose observation no other agent can share (Def. 6 forbids
   them), the first step of the cheapest unsecured plan that violates Type-B, and the task
   propositions / Büchi states that are lost under Type-B.
3. ``A`` -- with Type-A only (for ``A`` and ``AB``).  If not, *Type-A* fails: the long form names
   the regions an agent can never occupy under Type-A (no copy can follow it there, Def. 5) and
   the first step of the cheapest plan without Type-A at which an agent has no copy.
4. For ``AB`` with plans under A and under B alone, the *combination* fails.

:func:`diagnose` returns a :class:`Diagnosis`: ``summary`` is the one-line reason used in the
``no plan`` message, ``details`` the long form printed by ``secmarl plan --explain``.

Examples
--------
>>> from secmarl.abstraction.wts import WTS, Transition
>>> from secmarl.ltl import translate
>>> w = WTS(agent="a1", states=("A", "B"), initial=(0,),
...         transitions=(Transition(0, 1, 1.0), Transition(1, 1, 1.0)),
...         labels=(frozenset(), frozenset({"goal"})), observations=("y", "z"),
...         secret=(False, True))
>>> d = diagnose(None, security="A", wts=[w], automaton=translate("F goal"), beta=0.5)
>>> d.failing, d.relaxations
('A', (('none', True), ('A', False)))
>>> print(d.summary)
Type-A security makes the task infeasible (a plan exists without security): agent a1 can
never be in B under Type-A (no copy can be in a non-secret region with its observation z)
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace

import networkx as nx

from secmarl.abstraction.gwts import letter_of, observation
from secmarl.abstraction.wts import WTS
from secmarl.ltl.labels import split_proposition
from secmarl.plan.diagnosis_task import _language_empty, task_reading
from secmarl.plan.inputs import Problem, as_scenario_or_none, resolve
from secmarl.plan.options import PlanOptions
from secmarl.plan.result import Plan
from secmarl.plan.solve import NoLasso, solve
from secmarl.security.type_b import is_type_b

__all__ = ["Diagnosis", "diagnose", "diagnose_problem", "PRODUCT_LIMIT"]

PRODUCT_LIMIT = 20_000
"""Product states explored at most by the explicit reachability analysis of the long form."""

_ORDER = {"none": ("none",), "B": ("none", "B"), "A": ("none", "A"), "AB": ("none", "B", "A")}
_NAME = {"none": "the task", "B": "Type-B", "A": "Type-A", "AB": "Type-A with Type-B"}


@dataclass(frozen=True)
class Diagnosis:
    """Which requirement makes a scenario infeasible, and why.

    Attributes
    ----------
    security : str
        The requested security kind.
    failing : {"task", "B", "A", "AB", "crossing", "copies", ""}
        ``task``: no run satisfies the task even without security; ``B``/``A``: the first
        relaxation (none, then B, then A) without a plan; ``AB``: each of A and B alone has a
        plan, together they have none; ``crossing`` / ``copies`` (set by :func:`secmarl.plan.plan`):
        the requested security has a plan under the paper's semantics, only
        ``crossing="any-order"`` / ``copies="task-safe"`` has none; ``""``: every kind tried has
        a plan.
    relaxations : tuple of (str, bool)
        The security kinds tried, in order, and whether each has a plan.
    summary : str
        One line naming the failing requirement and its first reason.
    details : tuple of str
        The long form (``secmarl plan --explain``), one finding per line.
    """

    security: str
    failing: str
    relaxations: tuple[tuple[str, bool], ...]
    summary: str
    details: tuple[str, ...]


def diagnose(
    scenario,
    *,
    security: str | None = None,
    wts: Sequence[WTS] | None = None,
    automaton=None,
    beta: float | None = None,
    algorithm: str = "fast",
) -> Diagnosis:
    """Diagnose a scenario without a plan under ``security`` (arguments as :func:`plan`).

    The relaxations are solved with :func:`secmarl.plan.solve.solve` (``AB`` itself only when
    none, B and A all have plans).  If every kind tried has a plan the diagnosis says so with
    ``failing = ""``.
    """
    scenario = as_scenario_or_none(scenario)
    options = PlanOptions(security=security, beta=beta, algorithm=algorithm)
    options = options.with_defaults(scenario)
    return diagnose_problem(resolve(scenario, wts, automaton), options)


def diagnose_problem(problem: Problem, options: PlanOptions) -> Diagnosis:
    """:func:`diagnose` of resolved inputs under ``options`` (security, beta and algorithm
    read; what :func:`secmarl.plan.plan` calls on failure)."""
    security, wts, automaton = options.security, problem.wts, problem.automaton
    kinds = _ORDER.get(security, (security,))
    plans: dict[str, object] = {}
    results: list[tuple[str, bool]] = []
    for kind in kinds:
        plans[kind] = _try(problem, kind, options)
        results.append((kind, plans[kind] is not None))
    if security == "AB" and all(ok for _, ok in results):  # AB is stricter than A and B
        plans["AB"] = _try(problem, "AB", options)
        results.append(("AB", plans["AB"] is not None))
    failed = [k for k, ok in results if not ok]
    if not failed:
        return Diagnosis(security, "", tuple(results), f"a plan exists (security {security})", ())
    first = failed[0]
    if first == "none":
        failing = "task"
        scenario = problem.scenario
        reading = task_reading(wts, automaton, None if scenario is None else scenario.task.ltl)
        if reading is not None:
            head, details = reading
        else:
            details = _task_details(wts, automaton)
            head = (
                "no run of the agents from their initial regions satisfies the task, even "
                "without security"
            )
    elif first == "B":
        details = _type_b_details(wts, automaton, plans["none"])
        head = "Type-B security makes the task infeasible (a plan exists without security)"
        failing = "B"
    elif first == "A":
        base = "B" if security == "AB" else "none"
        details = _type_a_details(wts, plans[base], base)
        with_ = "with Type-B only" if base == "B" else "without security"
        head = f"Type-A security makes the task infeasible (a plan exists {with_})"
        failing = "A"
    else:
        details = _type_a_details(wts, plans["B"], "B") + _type_b_details(
            wts, automaton, plans["A"], base="A"
        )
        head = (
            "Type-A and Type-B together make the task infeasible (each alone has a plan, "
            "with Type-A alone and with Type-B alone)"
        )
        failing = "AB"
    summary = head + (f": {details[0]}" if details else "")
    tried = ", ".join(f"{k}: {'plan' if ok else 'no plan'}" for k, ok in results)
    details = (f"relaxations tried (security {security}): {tried}", *details)
    return Diagnosis(security, failing, tuple(results), summary, tuple(details))


def _try(problem: Problem, kind: str, options: PlanOptions) -> Plan | None:
    """The plan of ``problem`` under security ``kind`` (Definition 5's copies, no diagnosis)."""
    relaxed = PlanOptions(
        security=kind, algorithm=options.algorithm, beta=options.beta, diagnose=False
    )
    res = solve(replace(problem, scenario=None), relaxed)
    return None if isinstance(res, NoLasso) else res


# -- reachability helpers ---------------------------------------------------------------------


def _reachable_regions(w: WTS) -> set[int]:
    seen = set(w.initial)
    todo = deque(seen)
    while todo:
        q = todo.popleft()
        for t, _ in w.successors(q):
            if t not in seen:
                seen.add(t)
                todo.append(t)
    return seen


def _never_true(wts, aps, visitable) -> list[str]:
    """Task propositions true in no region an agent can occupy (``visitable[i]`` per agent)."""
    out = []
    for ap in sorted(aps):
        label, k = split_proposition(ap)
        agents = range(len(wts)) if k is None else [k - 1] if 0 < k <= len(wts) else []
        where = [(i, q) for i in agents for q in visitable[i] if label in wts[i].labels[q]]
        if where:
            continue
        who = "no agent" if k is None or not agents else f"agent {wts[k - 1].agent}"
        out.append(f"{ap} is never true: {who} can be in a region labelled {label!r}")
    return out


def _explore(wts, automaton, keep):
    """Reachable part of ``T_g x NBA`` restricted to global states with ``keep(q)``.

    Returns ``(graph, letters_seen, complete)``; ``complete`` is False when the exploration
    stopped at :data:`PRODUCT_LIMIT` states.
    """
    letter = letter_of(wts, automaton.aps)
    graph = nx.DiGraph()
    seen_letters: set[str] = set()
    todo = deque()
    for q in itertools.product(*(w.initial for w in wts)):
        if not keep(q):
            continue
        lt = letter(q)
        seen_letters |= lt
        for s0 in automaton.initial:
            for s in automaton.successors(s0, lt):
                if (q, s) not in graph:
                    graph.add_node((q, s))
                    todo.append((q, s))
    while todo:
        if graph.number_of_nodes() > PRODUCT_LIMIT:
            return graph, seen_letters, False
        q, s = todo.popleft()
        for combo in itertools.product(*(w.successors(qi) for w, qi in zip(wts, q, strict=True))):
            q2 = tuple(t for t, _ in combo)
            if not keep(q2):
                continue
            lt = letter(q2)
            seen_letters |= lt
            for s2 in automaton.successors(s, lt):
                if (q2, s2) not in graph:
                    graph.add_node((q2, s2))
                    todo.append((q2, s2))
                graph.add_edge((q, s), (q2, s2))
    return graph, seen_letters, True


def _nba_findings(graph, automaton, complete: bool, what: str, missing_too=True) -> list[str]:
    out = []
    if graph.number_of_nodes() == 0:
        return [f"{what}: the automaton rejects the first letter of every initial state"]
    reached = sorted({s for _, s in graph.nodes})
    missing = sorted(set(range(automaton.n_states)) - set(reached))
    acc = [v for v in graph.nodes if v[1] in automaton.accepting]
    if not complete:
        out.append(f"{what}: explored the first {PRODUCT_LIMIT} product states only")
    if not acc and complete:
        out.append(
            f"{what}: no accepting Büchi state is reachable (accepting "
            f"{sorted(automaton.accepting)}; reached {reached})"
        )
    elif complete:
        on_cycle = any(
            len(c) > 1 or graph.has_edge(next(iter(c)), next(iter(c)))
            for c in nx.strongly_connected_components(graph)
            if any(v[1] in automaton.accepting for v in c)
        )
        if not on_cycle:
            out.append(
                f"{what}: accepting Büchi states are reachable but none lies on a cycle "
                "(what the task asks to repeat forever cannot be repeated)"
            )
    if missing and missing_too:
        out.append(f"{what}: Büchi states never reached: {missing} (reached {reached})")
    return out


def _nba_empty(automaton) -> bool:
    """Whether the automaton accepts no word at all (the formula is unsatisfiable)."""
    return _language_empty(automaton, lambda e: bool(e.guard.cubes))


def _task_details(wts, automaton) -> tuple[str, ...]:
    if _nba_empty(automaton):
        return ("the task formula is unsatisfiable: its Büchi automaton accepts no word",)
    visitable = [_reachable_regions(w) for w in wts]
    out = _never_true(wts, automaton.aps, visitable)
    graph, _, complete = _explore(wts, automaton, lambda q: True)
    out += _nba_findings(graph, automaton, complete, "without security")
    return tuple(out)


# -- Type-B -------------------------------------------------------------------------------------


def _type_b_violation(wts, q) -> str:
    obs = observation(wts, q)
    for i, (w, qi) in enumerate(zip(wts, q, strict=True)):
        if w.secret[qi] and not any(obs[k] == obs[i] for k in range(len(q)) if k != i):
            return (
                f"{w.agent} is in secret {w.states[qi]} (observation {obs[i]}) and no other "
                "agent observes it"
            )
    return ""  # pragma: no cover  (only called on violating states)


def _type_b_details(wts, automaton, base_plan, base: str = "none") -> tuple[str, ...]:
    out = []
    visitable = [_reachable_regions(w) for w in wts]
    for i, w in enumerate(wts):
        for q in sorted(visitable[i]):
            if not w.secret[q]:
                continue
            o = w.observations[q]
            if not any(
                wts[j].observations[r] == o for j in range(len(wts)) if j != i for r in visitable[j]
            ):
                out.append(
                    f"agent {w.agent} can never be in secret {w.states[q]} under Type-B: no other "
                    f"agent can observe {o} (Def. 6)"
                )
    if base_plan is not None:
        run = list(base_plan.prefix) + list(base_plan.suffix)
        for step, q in enumerate(run):
            if not is_type_b(wts, q):
                names = ", ".join(wts[i].states[r] for i, r in enumerate(q))
                where = "prefix" if step < len(base_plan.prefix) else "suffix"
                plan_name = "without security" if base == "none" else f"with Type-{base} only"
                out.append(
                    f"the cheapest plan {plan_name} violates Type-B at step {step} ({where}) in "
                    f"({names}): {_type_b_violation(wts, q)}"
                )
                break
    g_all, seen_all, c1 = _explore(wts, automaton, lambda q: True)
    g_b, seen_b, c2 = _explore(wts, automaton, lambda q: is_type_b(wts, q))
    if c1 and c2:
        lost = sorted(set(automaton.aps) & (seen_all - seen_b))
        if lost:
            out.append("under Type-B these task propositions are never true: " + ", ".join(lost))
        lost_s = sorted({s for _, s in g_all.nodes} - {s for _, s in g_b.nodes})
        if lost_s:
            out.append(
                f"under Type-B the Büchi states {lost_s} are never reached (they are without "
                "security)"
            )
    out += _nba_findings(g_b, automaton, c2, "under Type-B", missing_too=not (c1 and c2))
    return tuple(out)


# -- Type-A -------------------------------------------------------------------------------------


def _copy_ok(w: WTS, q: int, c: int) -> bool:
    return w.observations[q] == w.observations[c] and not (w.secret[q] and w.secret[c])


def _twin_regions(w: WTS) -> set[int]:
    """Regions agent ``w`` can occupy in its own Secure Twin (a copy can always follow)."""
    start = [(q, c) for q in w.initial for c in w.initial if _copy_ok(w, q, c)]
    seen = set(start)
    todo = deque(start)
    while todo:
        q, c = todo.popleft()
        for q2, _ in w.successors(q):
            for c2, _ in w.successors(c):
                if _copy_ok(w, q2, c2) and (q2, c2) not in seen:
                    seen.add((q2, c2))
                    todo.append((q2, c2))
    return {q for q, _ in seen}


def _copy_gap(w: WTS, i: int, run: list, loop: int) -> tuple[int, int] | None:
    """First ``(step, region)`` of the lasso at which agent ``i`` has no copy, or ``None``."""
    n = len(run)
    copies = {c for c in w.initial if _copy_ok(w, run[0][i], c)}
    if not copies:
        return 0, run[0][i]
    seen_at_loop: set[frozenset[int]] = set()
    step, pos = 0, 0
    while True:
        nxt = pos + 1 if pos + 1 < n else loop
        q2 = run[nxt][i]
        copies = {c2 for c in copies for c2, _ in w.successors(c) if _copy_ok(w, q2, c2)}
        step += 1
        pos = nxt
        if not copies:
            return step, q2
        if pos == loop:
            key = frozenset(copies)
            if key in seen_at_loop:
                return None
            seen_at_loop.add(key)


def _type_a_details(wts, base_plan, base: str) -> tuple[str, ...]:
    out = []
    for w in wts:
        lost = sorted(_reachable_regions(w) - _twin_regions(w))
        for q in lost:
            o = w.observations[q]
            why = (
                f"no copy can be in a non-secret region with its observation {o}"
                if w.secret[q]
                else f"no copy can follow it to a region with observation {o}"
            )
            out.append(f"agent {w.agent} can never be in {w.states[q]} under Type-A ({why})")
    if base_plan is not None:
        run = list(base_plan.prefix) + list(base_plan.suffix)
        plan_name = "without security" if base == "none" else f"with Type-{base} only"
        for i, w in enumerate(wts):
            gap = _copy_gap(w, i, run, len(base_plan.prefix))
            if gap is not None:
                step, q = gap
                kind = "secret " if w.secret[q] else ""
                out.append(
                    f"the cheapest plan {plan_name} has no Type-A copy for {w.agent} at step "
                    f"{step}: it is in {kind}{w.states[q]} (observation {w.observations[q]}) and "
                    "no copy path with the same observations reaches a region there that is "
                    "not secret where the agent is (Def. 5)"
                )
                break
    return tuple(out)

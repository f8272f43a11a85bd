"""Secure optimal plans: Algorithm 1 of the paper, as written and fast (Sec. 4.3-4.4).

:func:`plan` computes the cheapest prefix-suffix run (lasso) of the product of the secure gWTS
(none: ``T_g``; B: ``T_g^B``; A: Secure Twin-gWTS ``V_s``; AB: ``V_s`` on top of ``T_g^B``) with
the Büchi automaton of the task, under ``J = beta J_prefix + (1 - beta) J_suffix`` with the
weights of the real agents (copy moves cost nothing, Def. 7).  Two algorithms return the same
optimum:

* ``"paper"`` (:mod:`secmarl._paper`): explicit product, one centralized QP per transition of the
  secure graph, a Dijkstra per accepting state -- the baseline;
* ``"fast"`` (default, :mod:`secmarl._fast`): on-the-fly product with per-agent micro-moves,
  one bounded multi-source search, the QPs solved once per local transition by the abstraction.

:func:`evaluate` gives the cost of a given lasso under the same objective (the cheapest product
run whose real -- and, if given, copy -- projection is that lasso), or says why it is no run.

Examples
--------
>>> from secmarl.wts import WTS, Transition
>>> from secmarl.ltl import translate
>>> w = WTS(agent="a1", states=("A", "B"), initial=(0,),
...         transitions=(Transition(0, 1, 1.0), Transition(1, 0, 1.0), Transition(0, 0, 0.5)),
...         labels=(frozenset(), frozenset({"goal"})), observations=("y", "y"),
...         secret=(False, False))
>>> p = plan(None, security="none", wts=[w], automaton=translate("G F goal"), beta=0.5)
>>> p.prefix, p.suffix, p.cost
(((0,),), ((1,), (0,)), 1.5)
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import networkx as nx

from secmarl.errors import InputError, NoPlanError
from secmarl.product import GlobalState, is_type_b, letter_of, observation
from secmarl.twin import SECURITY_KINDS
from secmarl.wts import WTS

__all__ = [
    "Plan",
    "PlanStats",
    "Evaluation",
    "plan",
    "evaluate",
    "lasso_costs",
    "run_split",
    "ALGORITHMS",
    "OBJECTIVES",
]

ALGORITHMS = ("fast", "paper")
OBJECTIVES = ("lasso", "run")


@dataclass(frozen=True)
class PlanStats:
    """What a planner call explored and where its time went.

    Attributes
    ----------
    product_states : int
        Product states reached (fast: level-0 nodes of the micro-move graph; paper: nodes of the
        explicit product).
    product_edges : int
        Edges generated (fast: micro-edges; paper: edges of the explicit product).
    qps : int
        QPs solved inside the call (fast: one per local candidate transition, by the abstraction;
        paper: that plus one centralized QP per transition of the secure graph).
    seconds : mapping
        ``qp``, ``product``, ``search``, ``total`` (and ``ltl``), measured in the process.
    nodes : int
        Fast only: all nodes of the micro-move graph reached (intermediate levels included).
    kernel : str
        Fast only: the search kernel that ran, ``"compiled"`` or ``"python"`` (see ``plan``'s
        ``kernel``); empty for the other algorithms.
    """

    product_states: int
    product_edges: int
    qps: int
    seconds: Mapping[str, float]
    algorithm: str = "fast"
    nodes: int = 0
    kernel: str = ""


@dataclass(frozen=True)
class Plan:
    """An optimal secure plan ``prefix + suffix^omega``.

    The run fields hold region *indices*; the ``named_*`` properties give the same runs with
    region *names* (what the CLI and the plan document print), and ``str(plan)`` is a readable
    summary::

        plan.prefix        == ((3, 3), (4, 2))          # index tuples, state i is regions[i]
        plan.named_prefix  == (("q4", "q4"), ("q5", "q3"))

    Attributes
    ----------
    prefix, suffix : tuple of GlobalState
        The real run as region indices (one per agent); ``prefix`` may be empty when the
        optimal cycle starts at an initial state (then ``suffix[0]`` is initial), otherwise
        ``prefix[0]`` is initial.
    copy_prefix, copy_suffix : tuple of GlobalState or None
        The copy run (Type-A, same lengths) as region indices, ``None`` without Type-A.
    cost, prefix_cost, suffix_cost : float
        ``J = beta J_prefix + (1 - beta) J_suffix``; ``J_prefix`` sums ``w_g`` over
        ``prefix[0] -> ... -> prefix[-1] -> suffix[0]``, ``J_suffix`` over one lap of the suffix.
    security : str
        ``none``, ``A``, ``B`` or ``AB``.
    stats : PlanStats
    agents, regions : tuple of str
        Agent names and region names (state ``i`` is ``regions[i]``).
    beta : float
    objective : {"lasso", "run"}
        ``lasso`` (Algorithm 1): the costs are those of the listed lasso.  ``run``: the listed
        twin lasso is one description of the run; ``prefix_cost`` and ``suffix_cost`` are those
        of the *real* run's own split (:func:`run_split`).
    run_prefix, run_period : int
        The real run's shortest pre-period and period (states), so that its own split is
        ``states[:run_prefix]`` and ``states[run_prefix:run_prefix + run_period]``.
    copies : {"paper", "task-safe"}
        ``task-safe``: the copy was required to keep the task's invariants
        (:mod:`secmarl._credible`).
    credible : bool or None
        Whether the listed copy keeps the task's invariants (``None``: no Type-A, no task
        formula known, or a task outside the supported fragment).  With ``copies="paper"`` the
        planner still breaks ties between copies of the same real run towards credible ones.
    crossing : {"synchronous", "any-order"}
        ``any-order``: every step is secure for every order of the agents' crossings
        (:mod:`secmarl._crossing`).
    """

    prefix: tuple[GlobalState, ...]
    suffix: tuple[GlobalState, ...]
    copy_prefix: tuple[GlobalState, ...] | None
    copy_suffix: tuple[GlobalState, ...] | None
    cost: float
    prefix_cost: float
    suffix_cost: float
    security: str
    stats: PlanStats
    agents: tuple[str, ...] = ()
    regions: tuple[str, ...] = ()
    beta: float = 0.5
    objective: str = "lasso"
    run_prefix: int = 0
    run_period: int = 0
    copies: str = "paper"
    credible: bool | None = None
    crossing: str = "synchronous"

    def _named(self, seq) -> tuple[tuple[str, ...], ...] | None:
        if seq is None:
            return None
        return tuple(tuple(self.regions[i] for i in q) for q in seq)

    @property
    def named_prefix(self) -> tuple[tuple[str, ...], ...]:
        """``prefix`` with region names instead of indices."""
        return self._named(self.prefix)

    @property
    def named_suffix(self) -> tuple[tuple[str, ...], ...]:
        """``suffix`` with region names instead of indices."""
        return self._named(self.suffix)

    @property
    def named_copy_prefix(self) -> tuple[tuple[str, ...], ...] | None:
        """``copy_prefix`` with region names (``None`` without Type-A)."""
        return self._named(self.copy_prefix)

    @property
    def named_copy_suffix(self) -> tuple[tuple[str, ...], ...] | None:
        """``copy_suffix`` with region names (``None`` without Type-A)."""
        return self._named(self.copy_suffix)

    def __str__(self) -> str:
        def run(p, s) -> str:
            fmt = " ".join("(" + ", ".join(q) + ")" for q in p)
            return (
                (fmt + " " if fmt else "")
                + "["
                + " ".join("(" + ", ".join(q) + ")" for q in s)
                + "]^w"
            )

        lines = [
            f"Plan(security {self.security}, cost {self.cost:.6g} = {self.beta:g} * "
            f"{self.prefix_cost:.6g} + {1 - self.beta:g} * {self.suffix_cost:.6g}; "
            f"agents {', '.join(self.agents)})",
            f"  real {run(self.named_prefix, self.named_suffix)}",
        ]
        if self.copy_suffix is not None:
            lines.append(f"  copy {run(self.named_copy_prefix, self.named_copy_suffix)}")
        return "\n".join(lines)


@dataclass(frozen=True)
class Evaluation:
    """Result of :func:`evaluate`.

    ``ok`` says whether the lasso is a run of the secure product; then ``cost`` and friends are
    those of the cheapest product lasso projecting onto it (``laps`` suffix laps per product
    cycle, ``plan`` the unrolled run with its copy); otherwise ``reason`` says why not and
    ``step`` (0-based index into ``prefix + suffix``) where, if it is one step.
    """

    ok: bool
    cost: float = math.inf
    prefix_cost: float = math.inf
    suffix_cost: float = math.inf
    laps: int = 0
    reason: str = ""
    step: int | None = None
    plan: Plan | None = None


def lasso_costs(
    wts: Sequence[WTS], prefix: Sequence[GlobalState], suffix: Sequence[GlobalState]
) -> tuple[float, float]:
    """``(J_prefix, J_suffix)`` of a lasso, summing ``w_g`` step by step (contract order)."""

    def wg(a: GlobalState, b: GlobalState) -> float:
        return float(sum(w.weight(p, q) for w, p, q in zip(wts, a, b, strict=True)))

    seq = list(prefix) + [suffix[0]]
    pc = sum((wg(a, b) for a, b in zip(seq, seq[1:], strict=False)), 0.0)
    cyc = list(suffix) + [suffix[0]]
    sc = sum((wg(a, b) for a, b in zip(cyc, cyc[1:], strict=False)), 0.0)
    return pc, sc


def run_split(prefix: Sequence[GlobalState], suffix: Sequence[GlobalState]) -> tuple[int, int]:
    """``(k, n)``: shortest pre-period and period of the infinite run ``prefix suffix^omega``.

    >>> run_split([(0,), (1,), (2,)], [(1,), (2,)])
    (1, 2)
    >>> run_split([], [(0,), (1,), (0,), (1,)])
    (0, 2)
    """
    seq = [tuple(q) for q in prefix] + [tuple(q) for q in suffix]
    k, n = len(prefix), len(suffix)
    period = next(
        d
        for d in range(1, n + 1)
        if n % d == 0 and all(seq[k + j] == seq[k + (j + d) % n] for j in range(n))
    )
    while k > 0 and seq[k - 1] == seq[k - 1 + period]:
        k -= 1
    return k, period


def _run_costs(wts, prefix, suffix) -> tuple[float, float, int, int]:
    """``(J_prefix, J_suffix, k, n)`` of the real run at its own split (:func:`run_split`)."""
    k, n = run_split(prefix, suffix)
    seq = [tuple(q) for q in prefix] + [tuple(q) for q in suffix]
    seq = seq + seq[len(prefix) :] * 2  # long enough for k + n
    pc, sc = lasso_costs(wts, seq[:k], seq[k : k + n])
    return pc, sc, k, n


_KERNELS = ("auto", "compiled", "python")


def _check_args(security: str, algorithm: str, beta: float, objective: str = "lasso") -> None:
    if objective not in OBJECTIVES:
        raise InputError(
            f"must be one of {', '.join(OBJECTIVES)}, not {objective!r}", field="objective"
        )
    if security not in SECURITY_KINDS:
        raise InputError(
            f"must be one of {', '.join(SECURITY_KINDS)}, not {security!r}", field="security"
        )
    if algorithm not in ALGORITHMS:
        raise InputError(
            f"must be one of {', '.join(ALGORITHMS)}, not {algorithm!r}", field="algorithm"
        )
    if not (0.0 <= beta <= 1.0) or math.isnan(beta):
        raise InputError(f"must be in [0, 1], not {beta}", field="beta")


def _translate(text: str):
    """The task's automaton: per-class automata with their product on the fly when the formula
    splits into conjuncts over disjoint propositions (:mod:`secmarl.conjuncts`), else one."""
    from secmarl.conjuncts import task_automaton

    return task_automaton(text)


def _as_scenario(scenario):
    if scenario is None:
        return None
    from secmarl.scenario import as_scenario

    return as_scenario(scenario)


def _inputs(scenario, security, wts, automaton, beta):
    """Resolve defaults; returns (security, wts, automaton, beta, qps, seconds)."""
    seconds = {"qp": 0.0, "ltl": 0.0}
    qps = 0
    if security is None:
        if scenario is None:
            raise InputError("give a scenario or an explicit security", field="security")
        security = scenario.task.security
    if beta is None:
        if scenario is None:
            raise InputError("give a scenario or an explicit beta", field="beta")
        beta = scenario.task.beta
    if wts is None:
        from secmarl.abstraction import build_wts

        t = time.perf_counter()
        wts = build_wts(scenario)
        seconds["qp"] = time.perf_counter() - t
        if scenario.kind == "geometric":  # agents with equal dynamics share their QPs
            per_key = {}
            for agent, w in zip(scenario.agents, wts, strict=True):
                per_key[agent.dynamics_key()] = len(w.transitions) + len(w.rejected)
            qps = sum(per_key.values())
    if automaton is None:
        t = time.perf_counter()
        automaton = _translate(scenario.task.ltl)
        seconds["ltl"] = time.perf_counter() - t
    _check_weights(wts)
    return security, tuple(wts), automaton, float(beta), qps, seconds


#: Largest transition weight: any sum of up to 1e200 of them stays a finite float.
MAX_WEIGHT = 1e100


def _check_weights(wts) -> None:
    """Costs that would overflow to ``inf`` are bad input, not "no plan" (issue 11)."""
    for w in wts:
        for t in w.transitions:
            if not (0.0 <= t.weight <= MAX_WEIGHT):  # also rejects NaN
                raise InputError(
                    f"agent {w.agent!r}: transition {w.states[t.source]} -> "
                    f"{w.states[t.target]} has weight {t.weight!r}; weights must be finite "
                    f"and at most {MAX_WEIGHT:g} so that plan costs cannot overflow",
                    field="weight",
                )


def _option_diagnosis(d, crossing: str, copies: str | None):
    """The diagnosis when only a beyond-the-paper option (crossing, copies) has no plan."""
    options = [f"crossing={crossing!r}"] if crossing != "synchronous" else []
    options += [f"copies={copies!r}"] if copies is not None else []
    summary = (
        f"{' and '.join(options)} makes the task infeasible (a plan exists with security "
        f"{d.security} under the paper's synchronous crossings and Definition 5's copies)"
    )
    details = (*d.details, summary)
    failing = "crossing" if crossing != "synchronous" else "copies"
    return replace(d, failing=failing, summary=summary, details=details)


def plan(
    scenario,
    *,
    security: str | None = None,
    algorithm: str = "fast",
    wts: Sequence[WTS] | None = None,
    automaton=None,
    beta: float | None = None,
    diagnose: bool = True,
    objective: str = "lasso",
    copies: str = "paper",
    ltl: str | None = None,
    crossing: str = "synchronous",
    kernel: str = "auto",
) -> Plan:
    """The optimal secure plan of a scenario (Algorithm 1).

    Parameters
    ----------
    scenario : Scenario, path, packaged name or None
        The scenario (``plan("two_drones")`` works; ``None`` is allowed when ``security``,
        ``wts``, ``automaton`` and ``beta`` are all given).
    security : {"none", "A", "B", "AB"}, optional
        Default: the scenario's ``task.security``.
    algorithm : {"fast", "paper"}
        Both return the same optimal cost; ``paper`` is the slow baseline.
    wts : sequence of WTS, optional
        Default: :func:`secmarl.abstraction.build_wts` (its QPs are counted in ``stats``).
    automaton : BuchiAutomaton, optional
        Default: the translation of the scenario's ``task.ltl``.
    beta : float, optional
        Default: the scenario's ``task.beta``.
    diagnose : bool
        When there is no plan, find the failing requirement by relaxation
        (:func:`secmarl.diagnose.diagnose`; up to three more plans) and name it in the error.
    objective : {"lasso", "run"}
        ``lasso`` (default): Algorithm 1, the cheapest product lasso whose suffix starts at an
        accepting state.  ``run``: the cheapest secure accepting run, each run scored at its
        own split (shortest pre-period and period of the real run, ``J_suffix`` one real
        period); never above ``lasso`` (docs/planning.md).  Fast algorithm only.
    copies : {"paper", "task-safe"}
        ``paper`` (default): Definition 5's copies, ties between copies of the plan's real run
        broken towards copies that keep the task's invariants.  ``task-safe``: only credible
        copies (they keep the invariants ``G b`` of the task, :mod:`secmarl._credible`); the
        plan is optimal among those.  Fast algorithm only.
    crossing : {"synchronous", "any-order"}
        ``synchronous`` (default): Definition 7, all agents switch at one instant.
        ``any-order``: the plan is secure for every order in which the agents of a step cross
        (Type-B on every intermediate global state; copies that cross with the real agents
        match every intermediate observation); optimal among such plans.  Fast algorithm,
        ``objective="lasso"`` only.
    ltl : str, optional
        The task formula (default: the scenario's ``task.ltl``); needed for ``task-safe``
        without a scenario.
    kernel : {"auto", "compiled", "python"}
        The fast algorithm's search kernel: ``compiled`` (C++, built by ``pip install``;
        :mod:`secmarl._compiled`), ``python`` (the reference kernel) or ``auto`` (default:
        compiled where it is built and supports the case, else Python).  Both return the same
        plan; ``crossing="any-order"`` and ``objective="run"`` search in Python.

    Returns
    -------
    Plan

    Raises
    ------
    NoPlanError
        No secure satisfying lasso exists; ``stage`` names what emptied the search and
        ``diagnosis`` (with ``diagnose=True``) which requirement fails and why.
    InputError
        Unknown security, algorithm or objective, beta outside [0, 1].
    """
    t0 = time.perf_counter()
    scenario = _as_scenario(scenario)
    security, wts, automaton, beta, qps, seconds = _inputs(scenario, security, wts, automaton, beta)
    _check_args(security, algorithm, beta, objective)
    if objective == "run" and algorithm != "fast":
        raise InputError("objective 'run' needs the fast algorithm", field="algorithm")
    from secmarl._crossing import CROSSINGS

    if crossing not in CROSSINGS:
        raise InputError(
            f"must be one of {', '.join(CROSSINGS)}, not {crossing!r}", field="crossing"
        )
    if kernel not in _KERNELS:
        raise InputError(f"must be one of {', '.join(_KERNELS)}, not {kernel!r}", field="kernel")
    if kernel == "compiled":
        from secmarl._compiled import _MISSING, AVAILABLE

        if not AVAILABLE:
            raise InputError(f"{_MISSING}; use kernel 'python' or 'auto'", field="kernel")
    if crossing != "synchronous" and (algorithm != "fast" or objective != "lasso"):
        raise InputError(
            "crossing 'any-order' needs the fast algorithm and objective 'lasso'", field="crossing"
        )
    masks, invariants = _copy_masks(scenario, wts, copies, ltl, algorithm)
    if security not in ("A", "AB"):
        masks = invariants = None
    default = algorithm == "fast" and objective == "lasso" and masks is None
    if hasattr(automaton, "to_buchi") and not (default and crossing == "synchronous"):
        automaton = automaton.to_buchi()  # per-agent task automata made explicit for the others
    if objective == "run":
        from secmarl._fast import solve_fast
        from secmarl._run import solve_run

        res = solve_fast(wts, automaton, security, beta, masks, kernel=kernel)  # bounds the run
        if not isinstance(res, tuple):
            pc, sc, _, _ = _run_costs(wts, [r for r, _ in res.prefix], [r for r, _ in res.suffix])
            better = solve_run(
                wts, automaton, security, beta, bound=beta * pc + (1 - beta) * sc, copy_masks=masks
            )
            res = res if better is None else better
    elif masks is not None or crossing != "synchronous":
        from secmarl._fast import solve_fast

        res = solve_fast(wts, automaton, security, beta, masks, crossing, kernel=kernel)
    elif algorithm == "fast":
        from secmarl._fast import solve_fast

        res = solve_fast(wts, automaton, security, beta, kernel=kernel)
    else:
        from secmarl._paper import solve_paper

        res = solve_paper(wts, automaton, security, beta, scenario=scenario)
    if isinstance(res, tuple):
        stage, message = res
        if not diagnose:
            raise NoPlanError(f"{message} (security {security})", stage=stage)
        from secmarl.diagnose import diagnose as _diagnose

        if hasattr(automaton, "to_buchi"):
            automaton = automaton.to_buchi()
        d = _diagnose(
            None, security=security, wts=wts, automaton=automaton, beta=beta, algorithm=algorithm
        )
        if not d.failing and (crossing != "synchronous" or masks is not None):
            d = _option_diagnosis(d, crossing, copies if masks is not None else None)
        raise NoPlanError(
            f"{d.summary} (security {security}; search: {message})", stage=stage, diagnosis=d
        )
    total = time.perf_counter() - t0
    sec = dict(seconds)
    sec["qp"] += res.seconds.get("qp", 0.0)
    sec["product"] = res.seconds.get("product", 0.0)
    sec["search"] = res.seconds.get("search", 0.0)
    sec["total"] = total
    if algorithm == "fast":
        stats = PlanStats(res.states, res.edges, qps, sec, "fast", res.nodes, res.kernel)
    else:
        stats = PlanStats(res.states, res.edges, qps + res.qps, sec, "paper", res.states)
    prefix, suffix, credible = res.prefix, res.suffix, None
    if invariants is not None:
        prefix, suffix, credible = _prefer_credible(wts, prefix, suffix, invariants)
    out = _make_plan(wts, prefix, suffix, security, beta, stats, objective, copies, credible)
    return out if crossing == "synchronous" else replace(out, crossing=crossing)


def _copy_masks(scenario, wts, copies, ltl, algorithm):
    """``(masks enforced by the search, invariant masks for tie-breaking)``, per agent."""
    from secmarl._credible import COPY_MODES, safe_regions

    if copies not in COPY_MODES:
        raise InputError(f"must be one of {', '.join(COPY_MODES)}, not {copies!r}", field="copies")
    text = ltl if ltl is not None else (scenario.task.ltl if scenario is not None else None)
    if copies == "task-safe":
        if algorithm != "fast":
            raise InputError("copies 'task-safe' needs the fast algorithm", field="algorithm")
        if text is None:
            raise InputError("credible copies need the task formula (ltl=...)", field="copies")
        masks = [safe_regions(text, w.labels, len(wts))[i] for i, w in enumerate(wts)]
        return masks, masks
    if text is None:
        return None, None
    try:
        return None, [safe_regions(text, w.labels, len(wts))[i] for i, w in enumerate(wts)]
    except InputError:
        return None, None  # outside the fragment: no tie-breaking, Definition 5 as is


def _prefer_credible(wts, prefix, suffix, masks):
    """Per agent, replace a copy that breaks an invariant by a credible copy of the same shape
    along the same real lasso, if one exists; returns the pairs and whether all are credible."""
    real = [tuple(r) for r, _ in list(prefix) + list(suffix)]
    cop = [list(c) for _, c in list(prefix) + list(suffix)]
    loop = len(prefix)
    from secmarl._credible import credible_copy

    all_ok = True
    for i, m in enumerate(masks):
        if all((m >> c[i]) & 1 for c in cop):
            continue
        path = credible_copy(wts, real, loop, i, m)
        if path is None:
            all_ok = False
            continue
        for j, c in enumerate(path):
            cop[j][i] = c
    pairs = [(r, tuple(c)) for r, c in zip(real, cop, strict=True)]
    return pairs[:loop], pairs[loop:], all_ok


def _make_plan(
    wts, prefix, suffix, security, beta, stats, objective="lasso", copies="paper", credible=None
) -> Plan:
    real_p = tuple(tuple(r) for r, _ in prefix)
    real_s = tuple(tuple(r) for r, _ in suffix)
    type_a = security in ("A", "AB")
    copy_p = tuple(tuple(c) for _, c in prefix) if type_a else None
    copy_s = tuple(tuple(c) for _, c in suffix) if type_a else None
    if objective == "run":
        pc, sc, k, n = _run_costs(wts, real_p, real_s)
    else:
        pc, sc = lasso_costs(wts, real_p, real_s)
        k, n = len(real_p), len(real_s)
    return Plan(
        prefix=real_p,
        suffix=real_s,
        copy_prefix=copy_p,
        copy_suffix=copy_s,
        cost=beta * pc + (1.0 - beta) * sc,
        prefix_cost=pc,
        suffix_cost=sc,
        security=security,
        stats=stats,
        agents=tuple(w.agent for w in wts),
        regions=tuple(wts[0].states) if wts else (),
        beta=beta,
        objective=objective,
        run_prefix=k,
        run_period=n,
        copies=copies,
        credible=credible,
    )


# -- evaluating a given lasso --------------------------------------------------------------


def _path_problem(wts, seq, nxt, k, security) -> tuple[str, int] | None:
    """Why the real lasso is not a path of the secure gWTS (reason, step), or ``None``."""
    M = len(wts)
    for step, q in enumerate(seq):
        if len(q) != M:
            return f"has {len(q)} regions, expected one per agent ({M})", step
    if any(seq[0][i] not in wts[i].initial for i in range(M)):
        bad = next(i for i in range(M) if seq[0][i] not in wts[i].initial)
        return f"agent {wts[bad].agent} does not start in an initial region", 0
    for step, q in enumerate(seq):
        q2 = seq[nxt[step]]
        for i in range(M):
            if not wts[i].has_transition(q[i], q2[i]):
                a, b = wts[i].states[q[i]], wts[i].states[q2[i]]
                return f"agent {wts[i].agent}: {a} -> {b} is not a transition", step
        if security in ("B", "AB") and not is_type_b(wts, q):
            return "violates Type-B (Def. 6): a secret agent's observation is unshared", step
    return None


def evaluate(
    scenario,
    prefix: Sequence[GlobalState],
    suffix: Sequence[GlobalState],
    *,
    copy_prefix: Sequence[GlobalState] | None = None,
    copy_suffix: Sequence[GlobalState] | None = None,
    security: str | None = None,
    wts: Sequence[WTS] | None = None,
    automaton=None,
    beta: float | None = None,
    objective: str = "lasso",
) -> Evaluation:
    """Check a lasso is a run of the secure product and give its cost under the plan objective.

    The product is restricted to runs whose real projection is ``prefix + suffix^omega`` (and
    whose copy projection is ``copy_prefix + copy_suffix^omega`` if given); the cost is that of
    the cheapest lasso of this restricted product (Algorithm 1 on it), which may go round the
    suffix ``laps > 1`` times when the copy or the automaton needs a longer period.  With
    ``objective="run"`` the cost is instead that of the real run at its own split
    (:func:`run_split`), whatever product lasso realises it.
    """
    scenario = _as_scenario(scenario)
    security, wts, automaton, beta, _, _ = _inputs(scenario, security, wts, automaton, beta)
    _check_args(security, "fast", beta, objective)
    prefix = [tuple(q) for q in prefix]
    suffix = [tuple(q) for q in suffix]
    if not suffix:
        return Evaluation(False, reason="the suffix is empty")
    seq = prefix + suffix
    k, n = len(prefix), len(seq)
    nxt = [i + 1 if i + 1 < n else k for i in range(n)]
    problem = _path_problem(wts, seq, nxt, k, security)
    if problem is not None:
        return Evaluation(False, reason=problem[0], step=problem[1])
    type_a = security in ("A", "AB")
    copies = None
    if type_a and copy_suffix is not None:
        cseq = [tuple(q) for q in (copy_prefix or [])] + [tuple(q) for q in copy_suffix]
        if len(cseq) != n:
            return Evaluation(False, reason="copy run and real run differ in length")
        if any(len(c) != len(wts) for c in cseq):
            return Evaluation(False, reason="copy states need one region per agent")
        copies = [[c] for c in cseq]
    graph, init = _restricted_product(wts, automaton, seq, nxt, type_a, copies)
    acc = [v for v in graph.nodes if v[2] in automaton.accepting]
    best = (math.inf, None, None, math.inf, math.inf)
    for a in acc:
        try:
            pc, ppath = nx.multi_source_dijkstra(graph, init, target=a)
        except nx.NetworkXNoPath:
            continue
        dist, paths = nx.single_source_dijkstra(graph, a)
        for pred in graph.predecessors(a):
            if pred in dist:
                sc = dist[pred] + graph.edges[pred, a]["weight"]
                j = beta * pc + (1.0 - beta) * sc
                if j < best[0]:
                    best = (j, ppath[:-1], paths[pred], pc, sc)
    if best[1] is None:
        if not init:
            why = "no initial product state (no initial copy for Type-A, or the first letter)"
        else:
            why = "no accepting product lasso projects onto this run"
            why += " (no copy run for Type-A, Def. 5, or the trace violates the task)"
        return Evaluation(False, reason=why)
    j, ppath, cpath, pc, sc = best
    laps = sum(1 for v in cpath if v[0] == cpath[0][0])
    if objective == "run":
        pc, sc, _, _ = _run_costs(wts, prefix, suffix)
        j = beta * pc + (1.0 - beta) * sc
    pl = _make_plan(
        wts,
        [(seq[v[0]], v[1]) for v in ppath],
        [(seq[v[0]], v[1]) for v in cpath],
        security,
        beta,
        PlanStats(graph.number_of_nodes(), graph.number_of_edges(), 0, {}, "evaluate"),
    )
    return Evaluation(True, cost=j, prefix_cost=pc, suffix_cost=sc, laps=laps, plan=pl)


def _restricted_product(wts, automaton, seq, nxt, type_a, copies):
    """Product of the given real lasso (positions), copies and the NBA, as a networkx graph."""
    import itertools

    M = len(wts)
    letter = letter_of(wts, automaton.aps)

    def copy_options(pos):
        if not type_a:
            return [None]
        if copies is not None:
            return copies[pos]
        q = seq[pos]
        per_agent = []
        for i, w in enumerate(wts):
            per_agent.append(
                [
                    c
                    for c in range(w.n_states)
                    if w.observations[c] == w.observations[q[i]]
                    and not (w.secret[c] and w.secret[q[i]])
                ]
            )
        return list(itertools.product(*per_agent))

    options = [copy_options(p) for p in range(len(seq))]

    def copy_ok(c, c2) -> bool:
        return c is None or all(wts[i].has_transition(c[i], c2[i]) for i in range(M))

    def secure(pos, c) -> bool:
        if c is None:
            return True
        q = seq[pos]
        return observation(wts, q) == observation(wts, c) and not any(
            w.secret[a] and w.secret[b] for w, a, b in zip(wts, q, c, strict=True)
        )

    graph = nx.DiGraph()
    init = []
    l0 = frozenset(letter(seq[0]))
    for c in options[0]:
        if c is not None and any(c[i] not in wts[i].initial for i in range(M)):
            continue
        if not secure(0, c):
            continue
        for s0 in automaton.initial:
            for s in automaton.successors(s0, l0):
                init.append((0, c, s))
    init = list(dict.fromkeys(init))
    stack = list(init)
    graph.add_nodes_from(init)
    while stack:
        pos, c, s = stack.pop()
        p2 = nxt[pos]
        wgt = float(sum(w.weight(a, b) for w, a, b in zip(wts, seq[pos], seq[p2], strict=True)))
        lt = frozenset(letter(seq[p2]))
        for c2 in options[p2]:
            if not (copy_ok(c, c2) and secure(p2, c2)):
                continue
            for s2 in automaton.successors(s, lt):
                v = (p2, c2, s2)
                if v not in graph:
                    graph.add_node(v)
                    stack.append(v)
                graph.add_edge((pos, c, s), v, weight=wgt)
    return graph, init

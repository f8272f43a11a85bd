"""Randomised secure plans against a policy-aware intruder (issue 21, docs/opacity.md).

A deterministic secure plan is read with certainty by an intruder who knows it: the run is
known, so is every secret visit.  :func:`opacity_plan` returns a *mixture of lassos*
(:class:`OpacityPlan`): every run satisfies the task and is Type-A/B secure with its own copy
run, exactly as a :class:`~secmarl.plan.result.Plan`, and for every agent and every observation
prefix of positive probability the intruder's posterior that the agent is in a secret region
now is at most ``theta`` (:func:`secmarl.security.posterior.posterior`, checked exactly on the
result).

**The class searched.**  For an observation lasso ``O`` (prefix of ``m`` steps, cycle of
``L``) and a number of laps ``c``, ``Pi(O, c)`` is the set of finite mixtures of secure
satisfying lassos that all show ``O``, enter their cycle at step ``m``, visit an accepting
automaton state in every lap of ``c L`` steps, and whose distribution over the product states
(secure state, automaton state) is the same at steps ``m + r`` and ``m + r + l c L`` for every
``l`` (the policy is periodic with period ``c L``; a run of several laps comes with all its
rotations, equally weighted).  These mixtures are exactly the unit flows of the layered graph
of :mod:`secmarl.plan.opacity_lp`, so the optimum over ``Pi(O, c)`` is an LP, solved up to
floating point.  The lassos tried are ``O_plan`` (the deterministic optimal plan's) and
``O_pair`` (the cheapest pair of alike runs, :mod:`secmarl.plan.opacity_candidates`, weighted
``max(theta, 1/2)``), with ``c in laps``; the result is the cheapest mixture of their union and
``smallest_theta`` the smallest ``theta`` any of them admits (``docs/opacity.md``).

**The cost.**  ``J = sum_j p_j J_j`` with ``J_j = beta J_prefix + (1 - beta) J_suffix`` at the
mixture's common split: ``J_prefix`` the first ``m`` steps, ``J_suffix`` the cost of one
period ``c L`` of the policy (the distribution over states repeats with that period; a run
whose suffix spans several periods counts its suffix cost divided by their number, one shorter
than the period its cost times their ratio).  For the deterministic plan (one run,
``O = O_plan``, ``c = 1``) this is ``Plan.cost``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from scipy.optimize import linprog

from secmarl.abstraction.gwts import global_wts
from secmarl.abstraction.wts import WTS
from secmarl.errors import (
    BudgetExceededError,
    InputError,
    NoPlanError,
    SolverError,
)
from secmarl.ltl.lasso import accepts_lasso, evaluate_lasso
from secmarl.plan.deterministic import plan_or_raise
from secmarl.plan.inputs import as_scenario_or_none, resolve
from secmarl.plan.opacity_candidates import (
    TupleGraph,
    all_observation_lassos,
    observation_lasso,
    shifted,
    tuple_candidates,
)
from secmarl.plan.opacity_lp import (
    ObservationLasso,
    SecureModel,
    build_layers,
    decompose,
    solve_flow,
)
from secmarl.plan.opacity_model import (
    MixtureRun,
    OpacityPlan,
    mixture_document,
    read_mixture,
    run_plan,
)
from secmarl.plan.options import PlanOptions
from secmarl.plan.result import Plan, lasso_costs
from secmarl.security.posterior import posterior, posterior_nodes
from secmarl.security.twin import SECURITY_KINDS, secure_system
from secmarl.security.type_b import type_b_wts

__all__ = [
    "MixtureRun",
    "OpacityPlan",
    "opacity_plan",
    "smallest_theta",
    "mixture_document",
    "read_mixture",
    "run_plan",
    "DEFAULT_LAPS",
    "SearchClass",
    "DEFAULT_TUPLES",
    "DEFAULT_ANCHORS",
    "DEFAULT_SHIFTS",
]

#: Numbers of laps ``c`` of the ring tried for every observation lasso.
DEFAULT_LAPS = (1, 2, 3, 4)
#: Sizes ``k`` of the alike tuples whose observations are candidates.
DEFAULT_TUPLES = (2, 3)
#: Distinct observation lassos taken per tuple search (its cheapest accepting anchors).
DEFAULT_ANCHORS = 2
#: Every candidate is also tried with its cycle entered up to this many steps later.
DEFAULT_SHIFTS = 1
#: Nodes of a tuple search (``k >= 3``) beyond which it is skipped (``OpacityPlan.skipped``).
TUPLE_BUDGET = 20_000
_MARGIN = 1e-6  # relative: the weights are re-solved with theta (1 - _MARGIN), then checked exactly


def _inputs(scenario, security, wts, automaton, beta):
    sc = as_scenario_or_none(scenario)
    if sc is None and (wts is None or automaton is None or security is None or beta is None):
        raise InputError("without a scenario give security, wts, automaton and beta")
    problem = resolve(sc, wts, automaton)
    security = sc.task.security if security is None else security
    if security not in SECURITY_KINDS:
        raise InputError(f"security must be one of {SECURITY_KINDS}, not {security!r}")
    beta = sc.task.beta if beta is None else float(beta)
    if not 0.0 <= beta <= 1.0:
        raise InputError(f"beta must be in [0, 1], not {beta!r}", field="beta")
    return sc, problem, security, beta


@dataclass(frozen=True)
class SearchClass:
    """Which observation lassos ``O`` the planner searches (docs/opacity.md, "the class").

    Attributes
    ----------
    laps : tuple of int
        The ring lengths ``c``, in periods of ``O``.
    tuples : tuple of int
        The sizes ``k`` of the alike tuples whose observations are candidates.
    anchors : int
        Distinct observation lassos taken per tuple search.
    shifts : int
        Every candidate is also tried entered ``1 .. shifts`` steps later (:func:`shifted`).
    exhaustive : (int, int) or None
        Instead of the candidates: *every* observation lasso with prefix ``<= M`` steps and
        minimal cycle ``<= L`` steps (``(M, L)``), for small systems.
    tuple_budget : int
        Nodes beyond which a tuple search with ``k >= 3`` is skipped.
    """

    laps: tuple[int, ...] = DEFAULT_LAPS
    tuples: tuple[int, ...] = DEFAULT_TUPLES
    anchors: int = DEFAULT_ANCHORS
    shifts: int = DEFAULT_SHIFTS
    exhaustive: tuple[int, int] | None = None
    tuple_budget: int = TUPLE_BUDGET

    def __post_init__(self) -> None:
        laps = tuple(self.laps)
        if not laps or any(isinstance(c, bool) or not isinstance(c, int) or c < 1 for c in laps):
            raise InputError("laps must be positive integers", field="laps")
        object.__setattr__(self, "laps", laps)
        tuples = tuple(self.tuples)
        if any(isinstance(k, bool) or not isinstance(k, int) or k < 2 for k in tuples):
            raise InputError("tuples must be integers >= 2", field="tuples")
        object.__setattr__(self, "tuples", tuples)
        for name in ("anchors", "shifts", "tuple_budget"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if name != "shifts" else 0):
                kind = "non-negative" if name == "shifts" else "positive"
                raise InputError(f"{name} must be a {kind} integer", field=name)
        if self.exhaustive is not None:
            ex = tuple(self.exhaustive)
            if (
                len(ex) != 2
                or any(isinstance(v, bool) or not isinstance(v, int) for v in ex)
                or ex[0] < 0
                or ex[1] < 1
            ):
                raise InputError(
                    "exhaustive must be (max prefix >= 0, max cycle >= 1)", field="exhaustive"
                )
            object.__setattr__(self, "exhaustive", ex)


def _tuple_weights(k: int, theta: float) -> tuple[tuple[float, ...], int]:
    """The edge weights and the secret cap of the ``k``-tuple candidate at ``theta``."""
    cap = max(1, min(k - 1, math.floor(theta * k + 1e-9)))
    if k == 2:
        w = max(theta, 0.5)
        return (w, 1.0 - w), cap
    return (1.0 / k,) * k, cap


class _Search:
    """The models, the deterministic plan and the graphs ``G(O, c)``, built once per call."""

    def __init__(
        self,
        scenario,
        security,
        wts,
        automaton,
        beta,
        laps,
        deterministic=None,
        switches=False,
        search: SearchClass | None = None,
    ) -> None:
        self.seconds = {}
        self.switches = bool(switches)
        self.search = SearchClass(laps=tuple(laps)) if search is None else search
        if search is not None and tuple(laps) != DEFAULT_LAPS and tuple(laps) != search.laps:
            raise InputError("give laps in the SearchClass, not both", field="laps")
        if self.search.exhaustive is not None and self.switches:
            raise InputError(
                "the exhaustive class enumerates symbols only: not with observe_switches",
                field="exhaustive",
            )
        t = time.process_time()
        self.scenario, problem, self.security, self.beta = _inputs(
            scenario, security, wts, automaton, beta
        )
        self.wts, self.automaton = problem.wts, problem.automaton
        if deterministic is None:
            options = PlanOptions(security=self.security, beta=self.beta)
            deterministic = plan_or_raise(problem, options.with_defaults(self.scenario))
            self.seconds["plan"] = time.process_time() - t
        elif not isinstance(deterministic, Plan) or (
            deterministic.security,
            deterministic.beta,
        ) != (self.security, self.beta):
            raise InputError(
                f"must be the deterministic Plan of security {self.security} and beta "
                f"{self.beta:g}",
                field="deterministic",
            )
        else:  # planned by the caller: its own measurement
            self.seconds["plan"] = float(deterministic.stats.seconds.get("total", 0.0))
        self.plan = deterministic
        t = time.process_time()
        twin = self.security in ("A", "AB")
        self.model = SecureModel(
            self.wts, secure_system(self.wts, self.security), self.automaton, twin
        )
        g = global_wts(self.wts)
        real = type_b_wts(g) if self.security in ("B", "AB") else g
        self.real_model = SecureModel(self.wts, real, self.automaton, False)
        self.seconds["system"] = time.process_time() - t
        self.laps = self.search.laps
        self.graphs: dict = {}
        self.tuple_graphs: dict = {}
        self.hits: dict = {}
        self.skipped: list[str] = []
        self._all: list | None = None
        for k in ("pair", "layers", "lp"):
            self.seconds[k] = 0.0

    def _tuples(self, k: int, theta: float) -> list[ObservationLasso]:
        weights, cap = _tuple_weights(k, theta)
        key = (k, cap, weights)
        if key not in self.hits:
            t = time.process_time()
            g = self.tuple_graphs.get((k, cap))
            if g is None:
                g = self.tuple_graphs[k, cap] = TupleGraph(self.real_model, k, cap, self.switches)
            budget = 400_000 if k == 2 else self.search.tuple_budget
            try:
                hits = tuple_candidates(
                    g, weights, self.beta, self.search.anchors, max_states=budget
                )
            except BudgetExceededError:
                hits = []
                self.skipped.append(f"{k}-tuples with at most {cap} secret (over {budget} nodes)")
            self.hits[key] = [h[0] for h in hits]
            self.seconds["pair"] += time.process_time() - t
        return self.hits[key]

    def lassos(self, theta: float) -> list[ObservationLasso]:
        """The observation lassos of the class at ``theta`` (docs/opacity.md)."""
        if self.search.exhaustive is not None:
            if self._all is None:
                t = time.process_time()
                self._all = all_observation_lassos(self.real_model, *self.search.exhaustive)
                self.seconds["pair"] += time.process_time() - t
            return self._all
        base = [
            observation_lasso(self.real_model, self.plan.prefix, self.plan.suffix, self.switches)
        ]
        for k in self.search.tuples:
            base += self._tuples(k, theta)
        out: list[ObservationLasso] = []
        for o in base:
            for d in range(self.search.shifts + 1):
                od = shifted(o, d)
                if od not in out:
                    out.append(od)
        return out

    def graph(self, o: ObservationLasso, c: int):
        key = (o, c)
        if key not in self.graphs:
            t = time.process_time()
            self.graphs[key] = build_layers(self.model, o, c)
            self.seconds["layers"] += time.process_time() - t
        return self.graphs[key]

    def solve(self, o, c, theta):
        t = time.process_time()
        try:
            g = self.graph(o, c)
            return solve_flow(g, self.beta, theta) if g.nodes else None
        finally:
            self.seconds["lp"] += time.process_time() - t

    def smallest(self, observations=None) -> float:
        best = 1.0
        for o in self.lassos(0.0) if observations is None else observations:
            for c in self.laps:
                res = self.solve(o, c, None)
                if res is not None:
                    best = min(best, res[2])
        return best


def smallest_theta(
    scenario,
    *,
    security=None,
    wts=None,
    automaton=None,
    beta=None,
    laps=DEFAULT_LAPS,
    observe_switches: bool = False,
    search: SearchClass | None = None,
) -> float:
    """The smallest ``theta`` the searched class admits (``1.0`` when only posterior 1 is).

    The class is the one :func:`opacity_plan` searches for every ``theta <= 1/2`` (with the
    same ``observe_switches``); the value is the LP's, so :func:`opacity_plan` succeeds for
    every ``theta`` a little above it.
    """
    s = _Search(
        scenario, security, wts, automaton, beta, laps, switches=observe_switches, search=search
    )
    return s.smallest()


def opacity_plan(
    scenario,
    theta: float,
    *,
    security: str | None = None,
    wts: Sequence[WTS] | None = None,
    automaton=None,
    beta: float | None = None,
    laps: Sequence[int] = DEFAULT_LAPS,
    observations: Sequence[ObservationLasso] | None = None,
    deterministic: Plan | None = None,
    observe_switches: bool = False,
    search: SearchClass | None = None,
) -> OpacityPlan:
    """The cheapest randomised secure plan of the searched class with posterior <= ``theta``.

    Parameters
    ----------
    scenario : Scenario, path, packaged name or None
        As for :func:`secmarl.plan.plan` (``None`` with ``security``, ``wts``, ``automaton``
        and ``beta`` given).
    theta : float
        The bound on every current-state posterior, ``0 < theta < 1``.
    security, wts, automaton, beta
        As for :func:`secmarl.plan.plan`.
    laps : sequence of int
        The ring lengths ``c`` tried, in periods of the observation lasso.
    observations : sequence of ObservationLasso, optional
        The observation lassos ``O`` searched; default ``O_plan`` and ``O_pair`` (module
        docstring).  Given, the class is exactly ``Pi(O, c)`` over these and ``laps``.
    deterministic : Plan, optional
        The deterministic optimal plan of the same inputs, if already computed (what
        :func:`secmarl.plan.plan` passes); default: planned here.
    search : SearchClass, optional
        The class searched (tuple sizes, anchors, shifts, or the exhaustive class of all
        observation lassos up to a length); default ``SearchClass(laps=laps)``.
    observe_switches : bool
        The intruder also sees the step flag of the security game (some agent switched region
        at this step): every run of the mixture must then switch at the same steps too, and
        the exact check is against that intruder (``posterior(..., switches=True)``).  Default
        ``False``: the observation of Definitions 5-7, ``H_g`` per step (docs/opacity.md).
        Given ``observations`` must then carry flags (``observation_lasso(..., switches=True)``).

    Returns
    -------
    OpacityPlan

    Raises
    ------
    NoPlanError
        No deterministic secure plan exists (the planner's error), or no mixture of the class
        meets ``theta`` (stage ``"opacity"``; the message gives the smallest feasible theta).
    InputError
        ``theta`` outside ``(0, 1)``, bad security, beta or laps.
    """
    if isinstance(theta, bool) or not isinstance(theta, (int, float)) or not 0.0 < theta < 1.0:
        raise InputError(f"theta must be in (0, 1), not {theta!r}", field="theta")
    theta = float(theta)
    s = _Search(
        scenario, security, wts, automaton, beta, laps, deterministic, observe_switches, search
    )
    if observations is not None and any(o.switches != s.switches for o in observations):
        raise InputError(
            "the observation lassos must carry step flags exactly when observe_switches is set",
            field="observations",
        )
    best = None
    for o in s.lassos(theta) if observations is None else observations:
        for c in s.laps:
            res = s.solve(o, c, theta)
            if res is not None and (best is None or res[0] < best[0] - 1e-12):
                best = (res[0], o, c, res[1])
    if best is None:
        low = s.smallest(observations)
        skipped = f" (not searched: {'; '.join(s.skipped)})" if s.skipped else ""
        raise NoPlanError(
            f"no randomised secure plan of the searched class has posterior <= {theta:g}; "
            f"the smallest feasible theta within it is {low:.6g}{skipped}",
            stage="opacity",
        )
    _, o, c, flow = best
    t = time.process_time()
    g = s.graph(o, c)
    runs = _runs(s, g, decompose(g, flow))
    probs = _polish(s.wts, runs, theta, s.beta, c * len(o.cycle), s.switches)
    result = _finish(s, runs, probs, theta, o, c)
    s.seconds["decompose"] = time.process_time() - t
    return result


def _runs(s: _Search, g, lassos) -> list[tuple]:
    """Node lassos -> distinct ``(prefix, suffix, copy_prefix, copy_suffix)`` of the real run."""
    model, period = s.model, len(g.lasso.cycle)
    seen: dict = {}
    for _, pre_nodes, cyc_nodes in lassos:
        xs_pre = [g.nodes[k][1] for k in pre_nodes]
        xs_cyc = [g.nodes[k][1] for k in cyc_nodes]
        n = len(xs_cyc)
        d = next(
            d
            for d in range(period, n + 1, period)
            if n % d == 0 and xs_cyc == xs_cyc[d:] + xs_cyc[:d]
        )
        xs_cyc = xs_cyc[:d]
        real = (tuple(model.real(x) for x in xs_pre), tuple(model.real(x) for x in xs_cyc))
        if real in seen:
            continue
        copy = (
            (tuple(x[1] for x in xs_pre), tuple(x[1] for x in xs_cyc))
            if model.twin
            else (None, None)
        )
        seen[real] = (*real, *copy)
    return list(seen.values())


def _run_cost(wts, beta, prefix, suffix, period) -> tuple[float, float, float]:
    pc, sc = lasso_costs(wts, prefix, suffix)
    sc = sc * period / len(suffix)
    return beta * pc + (1.0 - beta) * sc, pc, sc


def _polish(wts, runs, theta, beta, period, switches=False) -> list[float]:
    """The optimal weights over the runs found, on the exact observation-prefix tree."""
    k = len(runs)
    costs = np.array([_run_cost(wts, beta, r[0], r[1], period)[0] for r in runs])
    uniform = [(Fraction(1, k), (r[0], r[1])) for r in runs]
    nodes, _, _ = posterior_nodes(wts, uniform, exact=True, switches=switches)
    rows = []
    for bound in (theta * (1.0 - _MARGIN), theta):
        rows = []
        for node in nodes:
            for i, w in enumerate(wts):
                row = np.zeros(k)
                for j in node.runs:
                    pre, suf = runs[j][0], runs[j][1]
                    t = node.step
                    q = pre[t] if t < len(pre) else suf[(t - len(pre)) % len(suf)]
                    row[j] = float(w.secret[q[i]]) - bound
                if row.max() > 0:
                    rows.append(row)
        res = linprog(
            costs,
            A_ub=np.array(rows) if rows else None,
            b_ub=np.zeros(len(rows)) if rows else None,
            A_eq=np.ones((1, k)),
            b_eq=np.array([1.0]),
            bounds=[(0, None)] * k,
            method="highs",
            options={"primal_feasibility_tolerance": 1e-10},
        )
        if res.status == 0:
            break
    else:
        raise SolverError("the opacity weights could not be re-solved on the observation tree")
    return [max(float(p), 0.0) for p in res.x]


def _as_fraction(theta: float) -> Fraction:
    """``theta`` as the decimal the user wrote (``0.6`` is ``3/5``, not the binary float)."""
    return Fraction(repr(float(theta)))


def _exact(wts, runs, floats, theta, switches=False) -> tuple[list[Fraction], Fraction] | None:
    """Rational weights near ``floats`` (denominators up to 10^12) meeting ``theta`` exactly."""
    for den in (10**3, 10**6, 10**9, 10**12):
        probs = [Fraction(p).limit_denominator(den) for p in floats]
        total = sum(probs)
        if total <= 0:
            continue
        probs = [p / total for p in probs]
        mixture = [(p, (r[0], r[1])) for p, r in zip(probs, runs, strict=True) if p > 0]
        peak = posterior(wts, mixture, exact=True, switches=switches).max_current
        if (
            peak <= _as_fraction(theta)
            and max(abs(float(p) - f) for p, f in zip(probs, floats, strict=False)) < 1e-6
        ):
            return probs, peak
    return None


def _satisfies(s: _Search, prefix, cycle) -> bool:
    """The task on one run: the formula's own semantics when known, else the automaton."""
    if s.scenario is not None:
        return evaluate_lasso(s.scenario.task.ltl, prefix, cycle)
    aut = s.automaton if hasattr(s.automaton, "table") else s.automaton.to_buchi()
    return accepts_lasso(aut, prefix, cycle)


def _finish(s: _Search, runs, probs, theta, o, c) -> OpacityPlan:
    period = c * len(o.cycle)
    exact = _exact(s.wts, runs, probs, theta, s.switches)
    if exact is None:
        raise NoPlanError(
            f"theta {theta:g} is at the numerical boundary of the searched class (no rounding "
            "of the LP's weights meets it exactly); try a slightly larger theta",
            stage="opacity",
        )
    probs, peak = exact
    keep = [(p, r) for p, r in zip(probs, runs, strict=True) if p > 0]
    out = []
    for p, r in keep:
        letters = [s.real_model.letter(q) for q in (*r[0], *r[1])]
        if not _satisfies(s, letters[: len(r[0])], letters[len(r[0]) :]):
            raise SolverError("internal error: a run of the mixture violates the task")
        j, pc, sc = _run_cost(s.wts, s.beta, r[0], r[1], period)
        out.append(MixtureRun(p, r[0], r[1], r[2], r[3], j, pc, sc))
    exp = [
        sum(float(r.probability) * getattr(r, a) for r in out)
        for a in ("cost", "prefix_cost", "suffix_cost")
    ]
    return OpacityPlan(
        runs=tuple(out),
        theta=theta,
        max_posterior=peak,
        cost=exp[0],
        prefix_cost=exp[1],
        suffix_cost=exp[2],
        period=period,
        laps=c,
        observations=o,
        deterministic_cost=s.plan.cost,
        smallest_theta=None,
        security=s.security,
        beta=s.beta,
        agents=tuple(w.agent for w in s.wts),
        regions=tuple(s.wts[0].states),
        seconds=dict(s.seconds),
        observe_switches=s.switches,
        skipped=tuple(s.skipped),
    )

"""Secure optimal plans: Algorithm 1 of the paper, as written and fast (Sec. 4.3-4.4).

:func:`plan` computes the cheapest prefix-suffix run (lasso) of the product of the secure gWTS
(none: ``T_g``; B: ``T_g^B``; A: Secure Twin-gWTS ``V_s``; AB: ``V_s`` on top of ``T_g^B``) with
the Büchi automaton of the task, under ``J = beta J_prefix + (1 - beta) J_suffix`` with the
weights of the real agents (copy moves cost nothing, Def. 8).  Two algorithms return the same
optimum:

* ``"paper"`` (:mod:`secmarl.plan.algorithm1`): explicit product, one centralized QP per
  transition of the secure graph, a Dijkstra per accepting state -- the baseline;
* ``"fast"`` (default, :mod:`secmarl.plan.astar`): on-the-fly product with per-agent micro-moves,
  one bounded multi-source search, the QPs solved once per local transition by the abstraction.

The options travel as one :class:`~secmarl.plan.options.PlanOptions`; the run itself is
:func:`secmarl.plan.solve.solve`, the diagnosis of a missing plan :mod:`secmarl.plan.diagnosis`.
``opacity=theta`` returns a randomised secure plan instead (:mod:`secmarl.plan.opacity`).

Examples
--------
>>> from secmarl.abstraction.wts import WTS, Transition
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

import numbers
import time
from collections.abc import Sequence
from dataclasses import replace
from types import SimpleNamespace
from typing import TYPE_CHECKING

from secmarl.abstraction.wts import WTS
from secmarl.errors import ArgumentTypeError, InputError
from secmarl.plan.deterministic import plan_or_raise
from secmarl.plan.inputs import as_scenario_or_none, resolve
from secmarl.plan.options import PlanOptions
from secmarl.plan.result import Plan

if TYPE_CHECKING:
    from secmarl.plan.opacity import OpacityPlan

__all__ = ["plan"]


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
    opacity: float | None = None,
    observe_switches: bool = False,
) -> Plan | OpacityPlan:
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
        (:func:`secmarl.plan.diagnosis.diagnose`; up to three more plans) and name it in the error.
    objective : {"lasso", "run"}
        ``lasso`` (default): Algorithm 1, the cheapest product lasso whose suffix starts at an
        accepting state.  ``run``: the cheapest secure accepting run, each run scored at its
        own split (shortest pre-period and period of the real run, ``J_suffix`` one real
        period); never above ``lasso`` (docs/planning.md).  Fast algorithm only.
    copies : {"paper", "task-safe"}
        ``paper`` (default): Definition 5's copies, ties between copies of the plan's real run
        broken towards copies that keep the task's invariants.  ``task-safe``: only credible
        copies (they keep the invariants ``G b`` of the task, :mod:`secmarl.security.credible`); the
        plan is optimal among those.  Fast algorithm only.
    crossing : {"synchronous", "any-order"}
        ``synchronous`` (default): Definition 7, all agents switch at one instant.
        ``any-order``: the plan is secure for every order in which the agents of a step cross
        (every fine run, the agents that have not crossed yet or already have waiting, is
        Type-A/B secure: :mod:`secmarl.security.crossing`); optimal among such plans.  Fast
        algorithm, ``objective="lasso"`` only.
    ltl : str, optional
        The task formula, replacing the scenario's ``task.ltl`` (the default): the plan is
        made for this formula, and a missing plan is diagnosed against it.  Checked like
        ``task.ltl``: a syntax error is an :class:`~secmarl.errors.LTLSyntaxError` and an
        agent index outside ``1..M`` an :class:`~secmarl.errors.InputError`, both naming
        ``ltl``; a proposition no region carries is false everywhere (as with
        ``task.allow_unknown = true``).  With an explicit ``automaton`` the search uses the
        automaton and ``ltl`` (the same task) gives the invariants of ``copies``; without a
        scenario it stands in for the automaton.
    kernel : {"auto", "compiled", "python"}
        The fast algorithm's search kernel: ``compiled`` (C++, built by ``pip install``;
        :mod:`secmarl.plan.kernel_compiled`), ``python`` (the reference kernel) or ``auto``
        (default:
        compiled where it is built and supports the case, else Python).  Both return the same
        plan; ``crossing="any-order"`` and ``objective="run"`` search in Python.
    opacity : float, optional
        ``theta`` in ``(0, 1)``: instead of the deterministic plan, return the randomised
        secure plan of :func:`secmarl.plan.opacity.opacity_plan` (issue 21, docs/opacity.md):
        a mixture of lassos, each secure and satisfying the task as a ``Plan`` is, such that
        an intruder who knows the mixture never has a posterior above ``theta`` that an agent
        is in a secret region now, with the least expected cost ``J`` of the class searched.
        The deterministic plan is computed first (with this call's ``kernel``, ``diagnose``
        and ``ltl``; a missing one raises as without ``opacity``).  Only with the default
        ``algorithm``, ``objective``, ``copies`` and ``crossing``; other values of these are
        an :class:`~secmarl.errors.InputError` naming them.  Default ``None``: the
        deterministic plan, as before.
    observe_switches : bool
        With ``opacity``: the bounded intruder also sees the security game's step flag (some
        agent switched region at this step), so the runs also switch at the same steps
        (``opacity_plan(..., observe_switches=True)``).  Default ``False``.

    Returns
    -------
    Plan
        Without ``opacity``.
    OpacityPlan
        With ``opacity`` (:class:`secmarl.plan.opacity.OpacityPlan`: ``runs`` with exact
        probabilities, ``max_posterior``, the expected ``cost``; ``mixture_document`` writes
        it with region names).

    Raises
    ------
    NoPlanError
        No secure satisfying lasso exists; ``stage`` names what emptied the search and
        ``diagnosis`` (with ``diagnose=True``) which requirement fails and why.  With
        ``opacity``, also when no mixture of the class searched meets ``theta`` (stage
        ``"opacity"``; the message names the smallest feasible theta).
    InputError
        Unknown security, algorithm or objective, beta outside [0, 1], a bad ``ltl``,
        ``opacity`` outside ``(0, 1)`` or with an option it does not support; an
        :class:`~secmarl.errors.ArgumentTypeError` (also a ``TypeError``) for an argument of
        the wrong type (``wts``, ``automaton``, ``beta``, ``opacity``, ...), naming it.
    """
    t0 = time.perf_counter()
    scenario = as_scenario_or_none(scenario)
    if ltl is not None:
        _check_formula(ltl)
    options = PlanOptions(
        security=security,
        algorithm=algorithm,
        beta=beta,
        objective=objective,
        copies=copies,
        crossing=crossing,
        kernel=kernel,
        ltl=ltl,
        diagnose=diagnose,
    ).with_defaults(scenario)
    theta = None if opacity is None else _check_opacity(opacity, options)  # before any work
    if not isinstance(observe_switches, bool) or (observe_switches and theta is None):
        raise InputError("a bool, and True only with opacity", field="observe_switches")
    problem = resolve(scenario, wts, automaton, ltl)
    if ltl is not None:
        _check_propositions(ltl, problem.wts)
        if scenario is not None and ltl != scenario.task.ltl:
            # the scenario's own WTSs (cached QPs) with the formula as its task, so that the
            # diagnosis of a missing plan reads this formula
            task = replace(scenario.task, ltl=ltl)
            problem = replace(problem, scenario=replace(scenario, task=task))
    if theta is None:
        return plan_or_raise(problem, options, t0)
    from secmarl.plan.opacity import opacity_plan  # the LP (scipy) loads where it runs

    return opacity_plan(
        problem.scenario,
        theta,
        security=options.security,
        wts=problem.wts,
        automaton=problem.automaton,
        beta=options.beta,
        deterministic=plan_or_raise(problem, options, t0),
        observe_switches=observe_switches,
    )


def _check_formula(ltl: object) -> None:
    """``ltl`` parses (:class:`~secmarl.errors.LTLSyntaxError` naming the argument)."""
    from secmarl.ltl import parse

    if not isinstance(ltl, str):
        raise ArgumentTypeError(
            f"must be an LTL formula (a str) or None, not {type(ltl).__name__}", field="ltl"
        )
    parse(ltl, field="ltl")


def _check_propositions(ltl: str, wts: Sequence[WTS]) -> None:
    """Agent indices of ``ltl`` within ``1..M`` (propositions of absent labels are false)."""
    from secmarl.scenario import task_problems

    regions = [
        SimpleNamespace(labels=frozenset().union(*(w.labels[q] for w in wts)))
        for q in range(wts[0].n_states)
    ]
    for problem in task_problems(ltl, regions, len(wts), allow_unknown=True):
        raise InputError(problem.message, field="ltl")


#: The options of :func:`plan` the randomised planner supports, with the one value it supports.
_OPACITY_OPTIONS = (
    ("algorithm", "fast"),
    ("objective", "lasso"),
    ("copies", "paper"),
    ("crossing", "synchronous"),
)


def _check_opacity(opacity: object, options: PlanOptions) -> float:
    """``opacity`` as a float in ``(0, 1)``; the options it cannot be combined with refused."""
    if isinstance(opacity, bool) or not isinstance(opacity, numbers.Real):
        raise ArgumentTypeError(
            f"must be a number in (0, 1) or None, not {type(opacity).__name__}",
            field="opacity",
        )
    if not (0 < opacity < 1):  # also False for NaN
        raise InputError(
            f"must be in (0, 1) (the bound on the intruder's posterior), not {opacity!r}",
            field="opacity",
        )
    options.check()
    refused = [
        f"{name}={getattr(options, name)!r}"
        for name, value in _OPACITY_OPTIONS
        if getattr(options, name) != value
    ]
    if refused:
        raise InputError(
            f"the randomised planner does not support {', '.join(refused)} (it searches "
            "mixtures of the fast planner's lassos under Definition 5's copies and synchronous "
            "crossings, docs/opacity.md); drop them or drop opacity",
            field="opacity",
        )
    return float(opacity)

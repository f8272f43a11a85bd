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

import time
from collections.abc import Sequence
from dataclasses import replace

from secmarl.abstraction.wts import WTS
from secmarl.errors import NoPlanError
from secmarl.plan.diagnosis import diagnose_problem
from secmarl.plan.inputs import Problem, as_scenario_or_none, resolve
from secmarl.plan.options import PlanOptions
from secmarl.plan.result import Plan
from secmarl.plan.solve import NoLasso, solve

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
        (Type-B on every intermediate global state; copies that cross with the real agents
        match every intermediate observation); optimal among such plans.  Fast algorithm,
        ``objective="lasso"`` only.
    ltl : str, optional
        The task formula (default: the scenario's ``task.ltl``); needed for ``task-safe``
        without a scenario.
    kernel : {"auto", "compiled", "python"}
        The fast algorithm's search kernel: ``compiled`` (C++, built by ``pip install``;
        :mod:`secmarl.plan.kernel_compiled`), ``python`` (the reference kernel) or ``auto``
        (default:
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
    scenario = as_scenario_or_none(scenario)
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
    problem = resolve(scenario, wts, automaton)
    res = solve(problem, options, t0)
    if isinstance(res, NoLasso):
        raise _no_plan(problem, options, res)
    return res


def _no_plan(problem: Problem, options: PlanOptions, res: NoLasso) -> NoPlanError:
    """The error for a missing plan, with the diagnosis by relaxation when asked for."""
    security = options.security
    if not options.diagnose:
        return NoPlanError(f"{res.message} (security {security})", stage=res.stage)
    automaton = res.automaton
    if hasattr(automaton, "to_buchi"):
        automaton = automaton.to_buchi()
    d = diagnose_problem(replace(problem, automaton=automaton), options)
    if not d.failing and (options.crossing != "synchronous" or res.copy_masks):
        d = _option_diagnosis(d, options.crossing, options.copies if res.copy_masks else None)
    return NoPlanError(
        f"{d.summary} (security {security}; search: {res.message})", stage=res.stage, diagnosis=d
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

"""One deterministic planning run with its error: the plan, or a :class:`NoPlanError` with
the diagnosis of the missing plan (by relaxation, :mod:`secmarl.plan.diagnosis`).

:func:`plan_or_raise` is what :func:`secmarl.plan.plan` runs once the inputs are resolved; the
randomised planner (:mod:`secmarl.plan.opacity`) runs it too for the deterministic optimum it
starts from, so both report a missing plan in the same words.
"""

from __future__ import annotations

import time
from dataclasses import replace

from secmarl.errors import NoPlanError
from secmarl.plan.diagnosis import diagnose_problem
from secmarl.plan.inputs import Problem
from secmarl.plan.options import PlanOptions
from secmarl.plan.result import Plan
from secmarl.plan.solve import NoLasso, solve

__all__ = ["plan_or_raise", "no_plan_error"]


def plan_or_raise(problem: Problem, options: PlanOptions, t0: float | None = None) -> Plan:
    """:func:`~secmarl.plan.solve.solve`, with :class:`NoLasso` raised as :func:`no_plan_error`.

    ``options`` have their defaults filled in (:meth:`PlanOptions.with_defaults`); ``t0`` as
    for :func:`~secmarl.plan.solve.solve`.
    """
    res = solve(problem, options, time.perf_counter() if t0 is None else t0)
    if isinstance(res, NoLasso):
        raise no_plan_error(problem, options, res)
    return res


def no_plan_error(problem: Problem, options: PlanOptions, res: NoLasso) -> NoPlanError:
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

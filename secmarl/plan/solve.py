"""One planning run: the options dispatched to the search they name, the lasso made a Plan.

:func:`solve` takes resolved inputs (:class:`~secmarl.plan.inputs.Problem`) and options with their
defaults filled in (:meth:`~secmarl.plan.options.PlanOptions.with_defaults`) and runs Algorithm 1 as
written (:mod:`secmarl.plan.algorithm1`), the fast A* product search (:mod:`secmarl.plan.astar`; its
robust-step model for ``crossing="any-order"``, copy masks for ``copies="task-safe"``) or the run
objective (:mod:`secmarl.plan.run_objective`).  It returns the :class:`~secmarl.plan.Plan` or a
:class:`NoLasso` saying which stage found nothing; the diagnosis of a missing plan is
:mod:`secmarl.plan.diagnosis`, applied by :func:`secmarl.plan.plan`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

from secmarl.errors import InputError
from secmarl.plan.inputs import Problem
from secmarl.plan.options import PlanOptions
from secmarl.plan.result import Plan, PlanStats, make_plan, run_costs
from secmarl.security.credible import credible_copy, safe_regions

__all__ = ["NoLasso", "solve"]


@dataclass(frozen=True)
class NoLasso:
    """No secure accepting lasso: the ``stage`` that emptied the search and why.

    ``automaton`` is the automaton searched (per-agent task automata made explicit when an
    option needed it) and ``copy_masks`` whether credible-copy masks restricted the copies.
    """

    stage: str
    message: str
    automaton: object
    copy_masks: bool


def solve(problem: Problem, options: PlanOptions, t0: float | None = None) -> Plan | NoLasso:
    """The optimal plan of ``problem`` under ``options`` (checked here), or :class:`NoLasso`.

    ``t0`` (``time.perf_counter()`` at the start of the call that resolved ``problem``) makes
    ``stats.seconds["total"]`` include the QP and translation stages.
    """
    t0 = time.perf_counter() if t0 is None else t0
    options.check()
    wts, automaton, security, beta = problem.wts, problem.automaton, options.security, options.beta
    masks, invariants = _copy_masks(problem, options)
    if not options.type_a:
        masks = invariants = None
    fast, crossing, objective = options.algorithm == "fast", options.crossing, options.objective
    default = fast and objective == "lasso" and masks is None
    if hasattr(automaton, "to_buchi") and not (default and crossing == "synchronous"):
        automaton = automaton.to_buchi()  # per-agent task automata made explicit for the others
    kernel = options.kernel
    from secmarl.plan.astar import solve_fast  # the searches load with their kernels (scipy)

    if objective == "run":
        from secmarl.plan.run_objective import solve_run

        res = solve_fast(wts, automaton, security, beta, masks, kernel=kernel)  # bounds the run
        if not isinstance(res, tuple):
            pc, sc, _, _ = run_costs(wts, [r for r, _ in res.prefix], [r for r, _ in res.suffix])
            better = solve_run(
                wts, automaton, security, beta, bound=beta * pc + (1 - beta) * sc, copy_masks=masks
            )
            res = res if better is None else better
    elif masks is not None or crossing != "synchronous":
        res = solve_fast(wts, automaton, security, beta, masks, crossing, kernel=kernel)
    elif fast:
        res = solve_fast(wts, automaton, security, beta, kernel=kernel)
    else:
        from secmarl.plan.algorithm1 import solve_paper  # explicit product, centralized QPs

        res = solve_paper(wts, automaton, security, beta, scenario=problem.scenario)
    if isinstance(res, tuple):
        return NoLasso(res[0], res[1], automaton, masks is not None)
    sec = dict(problem.seconds)
    sec["qp"] = sec.get("qp", 0.0) + res.seconds.get("qp", 0.0)
    sec["product"] = res.seconds.get("product", 0.0)
    sec["search"] = res.seconds.get("search", 0.0)
    sec["total"] = time.perf_counter() - t0
    if fast:
        stats = PlanStats(res.states, res.edges, problem.qps, sec, "fast", res.nodes, res.kernel)
    else:
        stats = PlanStats(res.states, res.edges, problem.qps + res.qps, sec, "paper", res.states)
    prefix, suffix, credible = res.prefix, res.suffix, None
    if invariants is not None:
        prefix, suffix, credible = _prefer_credible(wts, prefix, suffix, invariants)
    out = make_plan(wts, prefix, suffix, security, beta, stats, objective, options.copies, credible)
    return out if crossing == "synchronous" else replace(out, crossing=crossing)


def _copy_masks(problem: Problem, options: PlanOptions):
    """``(masks enforced by the search, invariant masks for tie-breaking)``, per agent."""
    scenario, wts, copies, ltl = problem.scenario, problem.wts, options.copies, options.ltl
    text = ltl if ltl is not None else (scenario.task.ltl if scenario is not None else None)
    if copies == "task-safe":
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

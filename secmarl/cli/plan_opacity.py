"""``secmarl plan SCENARIO --opacity THETA``: the randomised secure plan (issue 21).

The part of ``secmarl plan`` that writes an :class:`~secmarl.plan.opacity.OpacityPlan`: the
``secmarl.plan/1`` document with its two extra fields, ``policy`` (the mixture, one record per
run with region names, :func:`~secmarl.plan.opacity.mixture_document`) and ``opacity`` (the
bound), or the human-readable summary.  The top-level ``prefix``, ``suffix``, ``copy_prefix``
and ``copy_suffix`` are the policy's first run (``policy[0]``), so a reader of one lasso
gets a secure satisfying run of the policy; the top-level ``cost``,
``prefix_cost`` and ``suffix_cost`` are the policy's expected ``J`` (what it minimises,
docs/opacity.md), each run's own costs are in its record.  ``docs/formats.md`` documents the
fields.  No policy of the class meeting ``THETA`` is a ``NoPlanError`` (exit 1) whose message
names the smallest feasible theta.  ``--timeline OUT.png`` draws the mixture
(:func:`secmarl.plots.timeline_mixture.mixture_timeline_figure`); ``--plot``, ``--evaluate``
and ``--compare-with`` read one deterministic plan and are refused.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from secmarl.errors import InputError

__all__ = ["add_argument", "check_args", "opacity_document", "emit", "open_unit_interval"]

#: Options of ``secmarl plan`` that draw or read one deterministic plan: refused with
#: ``--opacity`` (``--rollout`` writes the policy's first run; ``--timeline`` draws the
#: mixture, :mod:`secmarl.plots.timeline_mixture`).
_EXCLUSIVE = ("--evaluate", "--compare-with", "--plot")


def open_unit_interval(text: str) -> float:
    """A number strictly between 0 and 1 (argparse ``type=``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"must be a number in (0, 1), got {text}")
    return value


def add_argument(p: argparse.ArgumentParser) -> None:
    """Add ``--opacity THETA`` to the ``plan`` parser."""
    p.add_argument(
        "--opacity",
        type=open_unit_interval,
        default=None,
        metavar="THETA",
        help="a randomised secure plan instead: a mixture of lassos with which an intruder who "
        "knows it never has a posterior above THETA (0 < THETA < 1) that a drone is in a secret "
        "region now (docs/opacity.md); the document gains the fields policy and opacity",
    )
    p.add_argument(
        "--observe-switches",
        action="store_true",
        help="with --opacity: the bounded intruder also sees the security game's step flag "
        "(some drone switched region at this step), so every run also switches at the same "
        "steps (docs/opacity.md)",
    )


def check_args(args: argparse.Namespace) -> None:
    """Refuse, before any work, the options that need one deterministic plan."""
    for flag in _EXCLUSIVE:
        if getattr(args, flag[2:].replace("-", "_"), None):
            raise InputError(
                f"draws or reads one deterministic plan: not with {flag} (give one of them)",
                field="--opacity",
            )


def opacity_document(op, wts, scenario_name: str, plan_document) -> dict[str, Any]:
    """The ``secmarl.plan/1`` document of ``op`` (``plan_document``: the CLI's writer)."""
    from secmarl.plan.opacity import mixture_document, run_plan

    doc = plan_document(run_plan(op, 0, wts), scenario_name)
    doc["cost"], doc["prefix_cost"], doc["suffix_cost"] = op.cost, op.prefix_cost, op.suffix_cost
    doc["stats"]["seconds"] = {k: float(v) for k, v in op.seconds.items()}
    peak = op.max_posterior
    doc["policy"] = mixture_document(op)
    doc["opacity"] = {
        "theta": op.theta,
        "max_posterior": float(peak),
        "max_posterior_exact": f"{peak.numerator}/{peak.denominator}",
        "runs": len(op.runs),
        "cost": op.cost,
        "prefix_cost": op.prefix_cost,
        "suffix_cost": op.suffix_cost,
        "period": op.period,
        "laps": op.laps,
        "deterministic_cost": op.deterministic_cost,
        "observe_switches": op.observe_switches,
        "observations": {
            "prefix": [list(o) for o in op.observations.prefix],
            "cycle": [list(o) for o in op.observations.cycle],
        },
    }
    if op.observe_switches:  # the step flags every run shows too (docs/opacity.md)
        doc["opacity"]["observations"]["flags_prefix"] = list(op.observations.flags_prefix)
        doc["opacity"]["observations"]["flags_cycle"] = list(op.observations.flags_cycle)
    return doc


def _fmt(regions, seq) -> str:
    return " ".join("(" + ",".join(regions[i] for i in q) + ")" for q in seq)


def _print(op, name: str) -> None:
    peak = op.max_posterior
    print(
        f"{name}: randomised secure plan, security {op.security}, {len(op.runs)} run(s); "
        f"posterior bound theta {op.theta:g}, largest posterior "
        f"{peak.numerator}/{peak.denominator} ({float(peak):.6g})"
    )
    print(
        f"  expected cost {op.cost:.6g} = {op.beta:g} * {op.prefix_cost:.6g} + "
        f"{1 - op.beta:g} * {op.suffix_cost:.6g} per period of {op.period} steps "
        f"(deterministic plan: {op.deterministic_cost:.6g})"
    )
    for j, r in enumerate(op.runs):
        p = r.probability
        print(
            f"  run {j}: probability {p.numerator}/{p.denominator} ({float(p):.6g}), "
            f"cost {r.cost:.6g}"
        )
        print(f"    real   {_fmt(op.regions, r.prefix)} [{_fmt(op.regions, r.suffix)}]^w")
        if r.copy_prefix is not None:
            print(
                f"    copy   {_fmt(op.regions, r.copy_prefix)} "
                f"[{_fmt(op.regions, r.copy_suffix)}]^w"
            )
    total = sum(op.seconds.values())
    print(f"  {total:.3f} s CPU (" + ", ".join(f"{k} {v:.3f}" for k, v in op.seconds.items()) + ")")


def emit(args: argparse.Namespace, op, scenario, name: str, plan_document, write_rollout) -> int:
    """Print ``op`` (``--json``: the document), write ``--rollout`` (the first run) and
    ``--timeline`` (the mixture: every run with its probability, the posterior over time)."""
    from secmarl.abstraction import build_wts
    from secmarl.plan.opacity import run_plan

    wts = build_wts(scenario)
    if args.json:
        print(json.dumps(opacity_document(op, wts, name, plan_document), indent=2))
    else:
        _print(op, scenario.name)
    if args.rollout:
        write_rollout(args.rollout, run_plan(op, 0, wts), scenario, name)
    if getattr(args, "timeline", None):
        from secmarl.plots.partition import save_figure
        from secmarl.plots.timeline_mixture import mixture_timeline_figure

        save_figure(mixture_timeline_figure(scenario, op), args.timeline)
    return 0

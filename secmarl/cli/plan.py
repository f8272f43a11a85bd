"""``secmarl plan SCENARIO``: the optimal secure plan (Algorithm 1), its trajectory and plots.

Prints the plan (``--json``: the ``secmarl.plan/1`` document); ``--rollout out.jsonl`` writes
its continuous trajectory in the verifier's rollout format (a discrete rollout for abstract
scenarios); ``--plot out.png`` draws per agent the real and the copy trajectory over the
partition; ``--evaluate LASSO.json`` instead checks that a plan document's ``prefix``/``suffix``
(and ``copy_prefix``/``copy_suffix`` if present) is a run of the secure product and prints its
cost under the planner's objective; ``--explain`` prints, when there is no plan, which
requirement fails (diagnosis by relaxation: task, Type-B, Type-A) and why.  Exit codes: 0 ok,
1 no plan / not a run, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from secmarl.cli._args import nonnegative_int, positive_float
from secmarl.cli.plan_documents import (  # re-exported: the documents' reader lives there
    MAX_DOCUMENT_BYTES,
    PLAN_FORMAT,
    _evaluate_document,
    _read_document,
    read_lasso_document,
)
from secmarl.errors import InputError, NoPlanError, OutputError

__all__ = [
    "register",
    "plan_document",
    "read_lasso_document",
    "PLAN_FORMAT",
    "EVAL_FORMAT",
    "MAX_DOCUMENT_BYTES",
]

EVAL_FORMAT = "secmarl.plan-evaluation/1"
#: Default of ``--max-states``: stops a blown-up search after a few GB instead of being killed.
DEFAULT_MAX_STATES = 2_000_000

DIAGNOSIS_FORMAT = "secmarl.plan-diagnosis/1"


def register(subparsers) -> None:
    """Add the ``plan`` sub-command."""
    p = subparsers.add_parser(
        "plan",
        help="optimal secure plan of a scenario (Algorithm 1)",
        description=__doc__.split("\n\n")[1].replace("\n", " ").replace("``", ""),
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file or packaged name")
    p.add_argument(
        "--security",
        choices=("none", "A", "B", "AB"),
        default=None,
        help="security kind (default: the scenario's task.security)",
    )
    p.add_argument(
        "--algorithm",
        choices=("fast", "paper"),
        default="fast",
        help="fast (default) or the paper's Algorithm 1 as written (slow baseline)",
    )
    p.add_argument(
        "--kernel",
        choices=("auto", "compiled", "python"),
        default="auto",
        help="search kernel of the fast algorithm: compiled (C++), python (the reference) or"
        " auto (default: compiled where built); both give the same plan",
    )
    p.add_argument(
        "--objective",
        choices=("lasso", "run"),
        default="lasso",
        help="lasso (default): Algorithm 1; run: the cheapest run, each run at its own split"
        " (shortest pre-period and period; docs/planning.md)",
    )
    p.add_argument(
        "--copies",
        choices=("paper", "task-safe"),
        default="paper",
        help="paper (default): Definition 5's copies, ties broken towards credible ones;"
        " task-safe: copies must keep the task's invariants G b (docs/planning.md)",
    )
    p.add_argument(
        "--crossing",
        choices=("synchronous", "any-order"),
        default="synchronous",
        help="synchronous (default): Definition 7; any-order: secure for every order of the"
        " agents' crossings within a step (docs/planning.md)",
    )
    from secmarl.cli.plan_opacity import add_argument

    add_argument(p)  # --opacity THETA (issue 21)
    p.add_argument("--json", action="store_true", help=f"print the {PLAN_FORMAT} document")
    p.add_argument("--rollout", metavar="OUT", help="write the plan's trajectory as a rollout")
    p.add_argument(
        "--plot",
        metavar="OUT.png",
        help="draw per agent the real and the copy trajectory over the partition (paper's Fig. 2)",
    )
    p.add_argument(
        "--compare-with",
        metavar="PLAN.json",
        help="with --plot: draw this plan document's lasso (e.g. tests/data/paper_plan.json) "
        "beside the optimum, with both costs",
    )
    p.add_argument(
        "--timeline",
        metavar="OUT.png",
        help="draw the security argument step by step (real / copy regions and observations)",
    )
    p.add_argument(
        "--explain",
        action="store_true",
        help="when there is no plan, print the long diagnosis: which requirement fails (task, "
        "Type-B, Type-A) and why (agents, regions, observations, unreachable Büchi states)",
    )
    p.add_argument(
        "--evaluate",
        metavar="LASSO.json",
        help="evaluate a plan document's lasso instead of planning",
    )
    p.add_argument(
        "--split",
        choices=("product", "stated"),
        default="product",
        help="with --evaluate: product (default) scores the cheapest product lasso of the run, "
        "as the planner scores its own plans; stated scores the lasso as the document writes "
        "it (its prefix, then one lap of its suffix). The run objective's cost (independent of "
        "the automaton) is always printed beside it",
    )
    p.add_argument(
        "--max-states",
        type=nonnegative_int,
        default=DEFAULT_MAX_STATES,
        metavar="N",
        help="stop with exit 2 once a stage (translation, global WTS, product, prefix or suffix "
        "search, --evaluate) "
        f"holds more than N states or edges (default {DEFAULT_MAX_STATES}, a few GB; "
        "0: no limit)",
    )
    p.add_argument(
        "--timeout",
        type=positive_float,
        default=None,
        metavar="SECONDS",
        help="stop with exit 2 once planning (translation, QPs, search, --evaluate) has run "
        "SECONDS seconds (default: no limit)",
    )
    p.set_defaults(func=_run)


def _names(plan_regions, seq):
    return None if seq is None else [[plan_regions[i] for i in q] for q in seq]


def plan_document(plan, scenario_name: str) -> dict:
    """The ``secmarl.plan/1`` document of a plan (regions by name)."""
    s = plan.stats
    return {
        "format": PLAN_FORMAT,
        "scenario": scenario_name,
        "security": plan.security,
        "agents": list(plan.agents),
        "beta": plan.beta,
        "cost": plan.cost,
        "prefix_cost": plan.prefix_cost,
        "suffix_cost": plan.suffix_cost,
        "prefix": _names(plan.regions, plan.prefix),
        "suffix": _names(plan.regions, plan.suffix),
        "copy_prefix": _names(plan.regions, plan.copy_prefix),
        "copy_suffix": _names(plan.regions, plan.copy_suffix),
        "objective": plan.objective,
        "run_prefix": plan.run_prefix,
        "run_period": plan.run_period,
        "run_cost": plan.run_cost,
        "run_prefix_cost": plan.run_prefix_cost,
        "run_suffix_cost": plan.run_suffix_cost,
        "copies": plan.copies,
        "credible": plan.credible,
        "crossing": plan.crossing,
        "stats": {
            "algorithm": s.algorithm,
            "kernel": s.kernel,
            "product_states": s.product_states,
            "product_edges": s.product_edges,
            "nodes": s.nodes,
            "qps": s.qps,
            "seconds": {k: float(v) for k, v in s.seconds.items()},
        },
    }


def _run(args: argparse.Namespace) -> int:
    from secmarl.abstraction import build_wts
    from secmarl.plan import plan
    from secmarl.scenario import load_scenario
    from secmarl.util.budget import Budget, budget_scope

    scenario = load_scenario(args.scenario)
    _check_outputs(args, scenario)
    if getattr(args, "opacity", None) is not None:
        from secmarl.cli.plan_opacity import check_args

        check_args(args)
    for flag in ("--evaluate", "--compare-with"):  # refused before any work, not after it
        doc_path = getattr(args, flag[2:].replace("-", "_"), None)
        if doc_path:
            _read_document(doc_path, flag)
    # one budget for every stage: translation, QPs, search, the documents' evaluation
    budget = Budget(max_states=args.max_states or None, timeout=args.timeout)
    if args.evaluate:
        with budget_scope(budget):
            wts = build_wts(scenario)
            ev = _evaluate_document(
                scenario,
                args.evaluate,
                wts,
                security=args.security,
                automaton=_task_automaton(scenario),
                objective=args.objective,
                split=args.split,
            )
        security = args.security or scenario.task.security
        if args.json:
            doc = {
                "format": EVAL_FORMAT,
                "scenario": scenario.name,
                "security": security,
                "ok": ev.ok,
                "cost": ev.cost if ev.ok else None,
                "prefix_cost": ev.prefix_cost if ev.ok else None,
                "suffix_cost": ev.suffix_cost if ev.ok else None,
                "laps": ev.laps if ev.ok else None,
                "split": ev.split,
                "run_cost": ev.run_cost if ev.ok else None,
                "reason": ev.reason,
                "step": ev.step,
            }
            print(json.dumps(doc, indent=2))
        elif ev.ok:
            print(
                f"{args.evaluate}: a run of the secure product (security {security}); "
                f"cost {ev.cost:.6g} = beta {ev.prefix_cost:.6g} + (1 - beta) "
                f"{ev.suffix_cost:.6g} ("
                + (
                    "the lasso as stated"
                    if ev.split == "stated"
                    else f"{ev.laps} suffix lap(s) per product cycle"
                )
                + f"); run objective {ev.run_cost:.6g} (the run at its own split)"
            )
        else:
            where = f" at step {ev.step}" if ev.step is not None else ""
            print(
                f"{args.evaluate}: not a run of the secure product (security {security})"
                f"{where}: {ev.reason}"
            )
        return 0 if ev.ok else 1
    if args.compare_with and not args.plot:
        raise InputError(
            "needs --plot OUT.png (the figure to draw the comparison in)", field="--compare-with"
        )
    try:
        with budget_scope(budget):
            p = plan(
                scenario,
                security=args.security,
                algorithm=args.algorithm,
                automaton=_task_automaton(scenario),
                objective=args.objective,
                copies=args.copies,
                crossing=args.crossing,
                kernel=args.kernel,
                opacity=getattr(args, "opacity", None),
                observe_switches=bool(getattr(args, "observe_switches", False)),
            )
    except NoPlanError as err:
        if args.explain and err.diagnosis is not None:
            _print_diagnosis(err.diagnosis, scenario.name, args.json)
        raise
    name = str(scenario.path.resolve()) if scenario.path is not None else scenario.name
    if getattr(args, "opacity", None) is not None:
        from secmarl.cli.plan_opacity import emit

        return emit(args, p, scenario, name, plan_document, _write_rollout)
    if args.json:
        print(json.dumps(plan_document(p, name), indent=2))
    else:
        _print_plan(p, scenario.name)
    if args.rollout:
        _write_rollout(args.rollout, p, scenario, name)
    if args.plot:
        with budget_scope(budget, restart=False):  # --compare-with: evaluated within budget
            _plot(args.plot, p, scenario, args.compare_with)
    if args.timeline:
        from secmarl.plots.partition import save_figure
        from secmarl.plots.paths import plan_title
        from secmarl.plots.timeline import timeline_figure

        save_figure(timeline_figure(scenario, p, title=plan_title(scenario.name, p)), args.timeline)
    return 0


def _task_automaton(scenario):
    """The planner's automaton of ``task.ltl`` (:func:`~secmarl.plan.task_automaton.
    task_automaton`, as ``plan`` builds it: per-class automata where the monolithic translation
    exceeds its budget); any failure is bad input naming the scenario's ``task.ltl``."""
    from secmarl.errors import LTLSyntaxError
    from secmarl.plan.task_automaton import task_automaton

    file = None if scenario.path is None else str(scenario.path)
    line = _ltl_line(scenario.path)
    try:
        return task_automaton(scenario.task.ltl)
    except LTLSyntaxError as err:
        if err.file is not None or err.field is not None:
            raise
        raise LTLSyntaxError(
            err.message, err.formula, err.position, file=file, line=line, field="task.ltl"
        ) from None
    except RecursionError:
        raise InputError(
            "the formula is nested too deeply to translate (simplify it)",
            file=file,
            line=line,
            field="task.ltl",
        ) from None


def _ltl_line(path) -> int | None:
    if path is None:
        return None
    from secmarl.scenario.fields import _Context

    try:
        return _Context(Path(path).read_text(encoding="utf-8"), None).line_of("task.ltl")
    except (OSError, UnicodeDecodeError):
        return None


def _check_outputs(args: argparse.Namespace, scenario) -> None:
    """Every output path is checked before planning (folder, type, not an input, writable)."""
    from secmarl.util.atomic import check_output

    inputs = [scenario.path, args.evaluate, getattr(args, "compare_with", None)]
    seen: dict[Path, str] = {}
    timeline = getattr(args, "timeline", None)
    outputs = (("--rollout", args.rollout), ("--plot", args.plot), ("--timeline", timeline))
    for flag, out in outputs:
        if out is None:
            continue
        target = check_output(out, inputs=inputs, field=flag)
        key = Path(os.path.realpath(target))
        if key in seen:
            raise OutputError(f"is also the {seen[key]} output", file=out, field=flag)
        seen[key] = flag
    if args.plot:
        if scenario.kind != "geometric":
            raise InputError(
                "needs a geometric scenario (abstract ones have no trajectory)", field="--plot"
            )
        if scenario.workspace.dim != 2:
            raise InputError(
                f"only 2-D workspaces can be plotted (this one is {scenario.workspace.dim}-D)",
                field="--plot",
            )
    from secmarl.cli._args import check_image_type

    for flag, out in (("--plot", args.plot), ("--timeline", timeline)):
        if out:
            check_image_type(out, field=flag)


def _print_diagnosis(d, name: str, as_json: bool) -> None:
    if as_json:
        doc = {
            "format": DIAGNOSIS_FORMAT,
            "scenario": name,
            "security": d.security,
            "failing": d.failing,
            "relaxations": [{"security": k, "plan": ok} for k, ok in d.relaxations],
            "summary": d.summary,
            "details": list(d.details),
        }
        print(json.dumps(doc, indent=2))
        return
    print(f"{name}: no plan (security {d.security}); failing requirement: {d.failing}")
    for line in d.details:
        print(f"  - {line}")


def _fmt(regions, seq) -> str:
    return " ".join("(" + ",".join(regions[i] for i in q) + ")" for q in seq)


def _print_plan(p, name: str) -> None:
    s = p.stats
    print(f"{name}: security {p.security}, algorithm {s.algorithm}")
    print(
        f"  cost {p.cost:.6g} = {p.beta:g} * {p.prefix_cost:.6g} + {1 - p.beta:g} * "
        f"{p.suffix_cost:.6g}"
    )
    if p.objective != "run":
        print(
            f"  run objective {p.run_cost:.6g} = {p.beta:g} * {p.run_prefix_cost:.6g} + "
            f"{1 - p.beta:g} * {p.run_suffix_cost:.6g} (the real run at its own split; "
            "independent of the automaton)"
        )
    if p.objective == "run":
        print(
            f"  objective run: the real run's own split has {p.run_prefix} prefix state(s) and"
            f" period {p.run_period}"
        )
    print(f"  real   {_fmt(p.regions, p.prefix)} [{_fmt(p.regions, p.suffix)}]^w")
    if p.copy_prefix is not None:
        print(f"  copy   {_fmt(p.regions, p.copy_prefix)} [{_fmt(p.regions, p.copy_suffix)}]^w")
    sec = s.seconds
    print(
        f"  explored {s.product_states} product states, {s.product_edges} edges, {s.qps} QPs;"
        f" {sec['total']:.3f} s (qp {sec['qp']:.3f}, product {sec['product']:.3f}, "
        f"search {sec['search']:.3f})"
    )


def _write_rollout(path: str, p, scenario, name: str) -> None:
    from secmarl.abstraction import build_wts
    from secmarl.verify import write_discrete_rollout, write_rollout

    meta = {
        "producer": "secmarl plan",
        "security": p.security,
        "cost": p.cost,
        "prefix_cost": p.prefix_cost,
        "suffix_cost": p.suffix_cost,
    }
    if p.copy_prefix is not None:
        meta["copy_prefix"] = _names(p.regions, p.copy_prefix)
        meta["copy_suffix"] = _names(p.regions, p.copy_suffix)
    if scenario.kind == "abstract":
        states = _names(p.regions, list(p.prefix) + list(p.suffix))
        write_discrete_rollout(
            path,
            scenario=name,
            agents=list(p.agents),
            states=states,
            loop=len(p.prefix),
            metadata=meta,
        )
        return
    from secmarl.trajectory import plan_trajectory

    tr = plan_trajectory(p, build_wts(scenario))
    write_rollout(
        path,
        scenario=name,
        agents=list(p.agents),
        dt=scenario.control.dt,
        t=tr.t,
        x=tr.x,
        u=tr.u,
        loop=tr.loop,
        metadata=meta,
    )


def _paths(label: str, p, wts):
    from secmarl.plots.paths import PathSet
    from secmarl.trajectory import plan_trajectory

    tr = plan_trajectory(p, wts)
    period = float(tr.t[-1] - tr.t[tr.loop] + (tr.t[1] - tr.t[0])) if tr.loop is not None else None
    return PathSet(label, tr.t, tr.x, tr.copy_x, tr.loop, period)


def _plot(path: str, p, scenario, compare_with: str | None = None) -> None:
    from secmarl.abstraction import build_wts
    from secmarl.plots.partition import save_figure
    from secmarl.plots.paths import comparison_figure, plan_title, trajectories_figure

    if scenario.kind != "geometric":
        raise InputError(
            "--plot needs a geometric scenario (abstract ones have no trajectory)", field="--plot"
        )
    wts = build_wts(scenario)
    title = plan_title(scenario.name, p)
    if compare_with is None:
        save_figure(trajectories_figure(scenario, _paths("optimum", p, wts), title=title), path)
        return
    ev = _evaluate_document(scenario, compare_with, wts, security=p.security)
    if not ev.ok:
        raise InputError(
            f"not a run of the secure product (security {p.security}): {ev.reason}",
            file=compare_with,
        )
    other = ev.plan
    name = Path(compare_with).stem.replace("_", " ")
    columns = [
        _paths(f"{name}: J = {ev.cost:.4g}", other, wts),
        _paths(f"optimum: J = {p.cost:.4g}", p, wts),
    ]
    gap = 100.0 * (ev.cost - p.cost) / p.cost if p.cost else 0.0
    title += f"\n{name}: J = {ev.cost:.4g} ({gap:+.1f} % against the optimum)"
    save_figure(comparison_figure(scenario, columns, title=title), path)


if __name__ == "__main__":  # pragma: no cover
    from secmarl.cli import main

    sys.exit(main(["plan", *sys.argv[1:]]))

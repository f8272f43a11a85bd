"""``secmarl scenario check FILE`` and ``secmarl scenario show FILE [--json] [--plot out.png]``.

``check`` validates a scenario file (exit 0, or 2 with one error line per problem).  ``show``
builds the per-agent WTSs (solving the feasibility QPs of geometric scenarios) and prints the
regions, the adjacency and every agent's candidate transitions with feasibility, weight and QP
status; ``--json`` prints the ``secmarl.abstraction/1`` document instead and ``--plot`` draws
the partition with matplotlib.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from secmarl.errors import InputError, ScenarioError

__all__ = ["register", "abstraction_document", "ABSTRACTION_FORMAT"]

ABSTRACTION_FORMAT = "secmarl.abstraction/1"


def register(subparsers) -> None:
    """Add the ``scenario`` sub-command."""
    p = subparsers.add_parser(
        "scenario",
        help="check or show a scenario file",
        description=__doc__.split("\n\n")[1].replace("\n", " ").replace("``", ""),
    )
    sub = p.add_subparsers(dest="action", metavar="ACTION")
    sub.required = True
    c = sub.add_parser(
        "check",
        help="validate a scenario file (exit 0 ok, 2 bad input)",
        description="Validate a scenario file, task formula included (syntax, propositions no "
        "region carries, agent indices); every problem as file:line: field: message. Exit 0 "
        "ok, 2 bad input.",
    )
    c.add_argument("file", metavar="FILE", help="scenario TOML file or packaged name")
    c.set_defaults(func=_check)
    s = sub.add_parser(
        "show",
        help="regions, adjacency and QP-checked transitions",
        description="Build the per-agent WTSs (solving the feasibility QPs of geometric "
        "scenarios) and print the regions, the adjacency and every candidate transition.",
    )
    s.add_argument("file", metavar="FILE", help="scenario TOML file or packaged name")
    s.add_argument("--json", action="store_true", help=f"print the {ABSTRACTION_FORMAT} JSON")
    s.add_argument("--plot", metavar="OUT.png", help="draw the partition to this image file")
    s.set_defaults(func=_show)


def _load(file: str):
    from secmarl.scenario import load_scenario

    try:
        return load_scenario(file), None
    except ScenarioError as err:
        return None, getattr(err, "errors", [err])


def _report(errors) -> int:
    for err in errors:
        print(f"secmarl scenario: error: {err}", file=sys.stderr)
    return 2


def _check(args: argparse.Namespace) -> int:
    scenario, errors = _load(args.file)
    if errors:
        return _report(errors)
    from secmarl.scenario import unknown_propositions

    unknown = unknown_propositions(scenario.task.ltl, scenario.regions)
    if unknown:  # only possible with task.allow_unknown = true
        print(
            f"secmarl scenario: warning: task.ltl: {', '.join(unknown)} hold in no region "
            "(always false; allowed by task.allow_unknown)",
            file=sys.stderr,
        )
    print(
        f"{args.file}: ok ({scenario.kind}, {len(scenario.regions)} regions, "
        f"{len(scenario.agents)} agents)"
    )
    return 0


def _num(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def abstraction_document(scenario, wts) -> dict:
    """The ``secmarl.abstraction/1`` document of ``scenario`` and its WTSs (JSON-ready)."""
    regions = []
    for r in scenario.regions:
        regions.append(
            {
                "name": r.name,
                "labels": sorted(r.labels),
                "observation": r.observation,
                "secret": r.secret,
                "centroid": None if r.polytope is None else [float(c) for c in r.polytope.centroid],
            }
        )
    agents = []
    for agent, w in zip(scenario.agents, wts, strict=True):
        rows = [(t.source, t.target, True, _num(t.weight), None) for t in w.transitions]
        rows += [(r.source, r.target, False, None, r.reason) for r in w.rejected]
        rows.sort(key=lambda row: (row[0], row[1]))
        agents.append(
            {
                "name": agent.name,
                "initial": [w.states[i] for i in w.initial],
                "secret": [q for q, s in zip(w.states, w.secret, strict=True) if s],
                "observation": dict(zip(w.states, w.observations, strict=True)),
                "transitions": [
                    {
                        "from": w.states[s],
                        "to": w.states[t],
                        "feasible": ok,
                        "weight": weight,
                        "reason": reason,
                    }
                    for s, t, ok, weight, reason in rows
                ],
            }
        )
    return {"format": ABSTRACTION_FORMAT, "regions": regions, "agents": agents}


def _show(args: argparse.Namespace) -> int:
    scenario, errors = _load(args.file)
    if errors:
        return _report(errors)
    if args.plot:
        from secmarl.util.atomic import check_output

        out = Path(args.plot)
        from secmarl.cli._args import check_image_type

        check_output(out, inputs=[scenario.path], field="--plot")
        check_image_type(args.plot, field="--plot")
        if scenario.workspace is not None and scenario.workspace.dim != 2:
            raise InputError("only 2-D workspaces can be plotted", field="--plot")
    from secmarl.abstraction import build_wts

    t0 = time.perf_counter()
    wts = build_wts(scenario)
    seconds = time.perf_counter() - t0
    doc = abstraction_document(scenario, wts)
    if args.json:
        print(json.dumps(doc, indent=2, allow_nan=False))
    else:
        _print_text(scenario, wts, doc, seconds)
    if args.plot:
        from secmarl.plots.partition import figure_of, save_figure

        save_figure(figure_of(scenario, wts), args.plot)
        if not args.json:
            print(f"plot written to {args.plot}")
    return 0


def _print_text(scenario, wts, doc, seconds: float) -> None:
    print(
        f"scenario {scenario.name} ({scenario.kind}, {len(scenario.regions)} regions, "
        f"{len(scenario.agents)} agents)"
    )
    print(
        f"task: {scenario.task.ltl}   security: {scenario.task.security}   "
        f"beta: {scenario.task.beta}"
    )
    print("\nregions:")
    width = max(len(r["name"]) for r in doc["regions"])
    for r in doc["regions"]:
        cen = (
            ""
            if r["centroid"] is None
            else "  centroid (" + ", ".join(f"{c:.3f}" for c in r["centroid"]) + ")"
        )
        flags = " secret" if r["secret"] else ""
        print(
            f"  {r['name']:<{width}}  obs {r['observation']:<4} labels "
            f"{{{', '.join(r['labels'])}}}{flags}{cen}"
        )
    if scenario.kind == "geometric":
        from secmarl.geometry import partition_of

        part = partition_of(scenario)
        names = scenario.region_names
        print("\nadjacency:")
        for i, name in enumerate(names):
            print(f"  {name:<{width}}  " + " ".join(names[j] for j in part.neighbours(i)))
        solved = len({a.dynamics_key() for a in scenario.agents}) * len(
            doc["agents"][0]["transitions"]
        )
        print(
            f"\nfeasibility QPs: {solved} solved in {seconds:.3f} s "
            f"(horizon {scenario.control.horizon}, {scenario.control.steps} steps, "
            f"t_c/t_f {scenario.control.crossing}, weight {scenario.control.weight})"
        )
    for a in doc["agents"]:
        ok = sum(t["feasible"] for t in a["transitions"])
        print(
            f"\nagent {a['name']}: initial {', '.join(a['initial'])}; secret "
            f"{{{', '.join(a['secret'])}}}; {ok}/{len(a['transitions'])} transitions "
            "feasible"
        )
        source = "QP solved" if scenario.kind == "geometric" else "given"
        for t in a["transitions"]:
            if t["feasible"]:
                status = f"feasible  weight {t['weight']:<10.4g} ({source})"
            else:
                status = f"removed   {t['reason']}"
            print(f"  {t['from']:>{width}} -> {t['to']:<{width}}  {status}")

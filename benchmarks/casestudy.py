"""The case study's two layouts side by side: optimum, the paper's plan, and what differs.

For each layout (``two_drones``, the second reconstruction, and ``two_drones_open``, the first)
this prints, as Markdown for docs/planning.md:

* the adjacency of the partition and the adjacencies the two layouts do not share;
* under the scenario's own weights (QP energy), under unit weights (every move and hover costs
  1) and under distance weights (centroid distance): the optimum ``J`` and the cost of the
  paper's plan (``tests/data/paper_plan.json``, evaluated with its copy run by
  ``secmarl.plan.evaluate``), and their gap;
* the optimal real runs, per drone with repeats collapsed (the route), next to the paper's;
* the moves (per drone, ``a -> b``, ``a != b``) of the optimum that the paper's plan does not
  make, and the other way round;
* the optimum without the conjunct ``G !obs`` and whether it enters the obstacle q5.

The header gives the CPU seconds of the whole report (``time.process_time``) and the peak
resident memory; the run ends with a one-line verdict (the optimum never dearer than the
paper's plan under any weighting, as it must be).  Progress (one line per layout when stderr
is not a terminal) goes to stderr; ``--no-progress`` silences it.

Usage::

    python benchmarks/casestudy.py            # Markdown on stdout
    python benchmarks/casestudy.py --json     # the same numbers as JSON
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import add_progress_flag, peak_mb, progress, verdict  # noqa: E402

LAYOUTS = ("two_drones", "two_drones_open")
PAPER_PLAN = Path(__file__).resolve().parents[1] / "tests" / "data" / "paper_plan.json"


def _weights(sc, wts, mode):
    from secmarl.abstraction import build_wts

    if mode == "unit":
        return tuple(
            dataclasses.replace(
                w, transitions=tuple(dataclasses.replace(t, weight=1.0) for t in w.transitions)
            )
            for w in wts
        )
    if mode == "distance":
        control = dataclasses.replace(sc.control, weight="distance")
        return build_wts(dataclasses.replace(sc, control=control))
    return wts


def _fmt(names, rows):
    return " ".join("(" + ",".join(names[q] for q in g) + ")" for g in rows)


def _unrolled(prefix, suffix, n):
    run = list(prefix) + list(suffix)
    k = len(prefix)
    return [run[j] if j < k else run[k + (j - k) % (len(run) - k)] for j in range(n)]


def _route(prefix, suffix, agent, names, n=14):
    out = []
    for g in _unrolled(prefix, suffix, n):
        if not out or out[-1] != names[g[agent]]:
            out.append(names[g[agent]])
    return out


def _moves(prefix, suffix, agent, names):
    """Moves a -> b (a != b) of one agent on the lasso, the closing move included."""
    run = list(prefix) + list(suffix) + [suffix[0]]
    return {
        (names[a[agent]], names[b[agent]])
        for a, b in zip(run, run[1:], strict=False)
        if a[agent] != b[agent]
    }


def layout_report(name: str, paper: dict) -> dict:
    """All numbers of one layout (see the module docstring)."""
    from secmarl.abstraction import build_wts
    from secmarl.geometry import partition_of
    from secmarl.plan import evaluate, plan
    from secmarl.scenario import load_scenario

    sc = load_scenario(name)
    wts = build_wts(sc)
    names = sc.region_names
    ix = sc.region_index
    k = len(paper["prefix"])
    real = [tuple(ix(r) for r in row) for row in paper["prefix"] + paper["suffix"]]
    copy = [tuple(ix(r) for r in row) for row in paper["copy_prefix"] + paper["copy_suffix"]]
    out: dict = {
        "scenario": name,
        "weight": sc.control.weight,
        "adjacency": sorted(
            tuple(sorted((names[i], names[j]))) for i, j in partition_of(sc).adjacency
        ),
        "weights": {},
    }
    for mode in ("scenario", "unit", "distance"):
        w = _weights(sc, wts, mode)
        best = plan(sc, wts=w)
        ev = evaluate(sc, real[:k], real[k:], copy_prefix=copy[:k], copy_suffix=copy[k:], wts=w)
        if not ev.ok:
            raise SystemExit(f"{name}: the paper's plan is not a run ({ev.reason})")
        row = {
            "optimum": best.cost,
            "optimum_prefix": best.prefix_cost,
            "optimum_suffix": best.suffix_cost,
            "paper": ev.cost,
            "paper_prefix": ev.prefix_cost,
            "paper_suffix": ev.suffix_cost,
            "gap_percent": 100.0 * (ev.cost / best.cost - 1.0),
            "real": f"{_fmt(names, best.prefix)} [{_fmt(names, best.suffix)}]^w",
            "routes": [_route(best.prefix, best.suffix, i, names) for i in range(len(wts))],
            "extra_moves": [
                sorted(
                    _moves(best.prefix, best.suffix, i, names)
                    - _moves(real[:k], real[k:], i, names)
                )
                for i in range(len(wts))
            ],
            "missing_moves": [
                sorted(
                    _moves(real[:k], real[k:], i, names)
                    - _moves(best.prefix, best.suffix, i, names)
                )
                for i in range(len(wts))
            ],
        }
        if mode == "scenario":
            row["copy"] = f"{_fmt(names, best.copy_prefix)} [{_fmt(names, best.copy_suffix)}]^w"
        out["weights"][mode] = row
    out["paper_routes"] = [_route(real[:k], real[k:], i, names) for i in range(len(wts))]
    ltl = sc.task.ltl.replace(" & G !obs", "")
    free = plan(dataclasses.replace(sc, task=dataclasses.replace(sc.task, ltl=ltl)), wts=wts)
    q5 = ix("q5")
    out["without_obs"] = {
        "ltl": ltl,
        "optimum": free.cost,
        "enters_q5": any(q5 in g for g in list(free.prefix) + list(free.suffix)),
        "real": f"{_fmt(names, free.prefix)} [{_fmt(names, free.suffix)}]^w",
    }
    return out


def _markdown(reports, header) -> str:
    lines = [header, ""]
    a, b = (set(map(tuple, r["adjacency"])) for r in reports)
    lines.append(
        f"Adjacencies only in `{reports[0]['scenario']}`: "
        + (", ".join("-".join(p) for p in sorted(a - b)) or "none")
        + f"; only in `{reports[1]['scenario']}`: "
        + (", ".join("-".join(p) for p in sorted(b - a)) or "none")
        + "."
    )
    lines += [
        "",
        "| layout | weights | optimum J | paper's plan J | gap |",
        "|---|---|---|---|---|",
    ]
    for r in reports:
        for mode, row in r["weights"].items():
            label = f"{r['weight']} (scenario)" if mode == "scenario" else mode
            lines.append(
                f"| `{r['scenario']}` | {label} | {row['optimum']:.4f} | {row['paper']:.4f} | "
                f"{row['gap_percent']:.2f} % |"
            )
    for r in reports:
        row = r["weights"]["scenario"]
        lines += ["", f"**`{r['scenario']}`** (scenario weights, {r['weight']}):", ""]
        lines.append(
            f"* optimum J = {row['optimum']:.4f} = 0.5 * {row['optimum_prefix']:.4f} + 0.5 * "
            f"{row['optimum_suffix']:.4f}; the paper's plan {row['paper']:.4f} = 0.5 * "
            f"{row['paper_prefix']:.4f} + 0.5 * {row['paper_suffix']:.4f}"
        )
        lines.append(f"* optimal real run `{row['real']}`, copy `{row['copy']}`")
        for i in range(len(row["routes"])):
            ours, theirs = " ".join(row["routes"][i]), " ".join(r["paper_routes"][i])
            same = "same route" if ours == theirs else "different route"
            lines.append(
                f"* drone {i + 1} route: optimum `{ours} ...`, paper `{theirs} ...` ({same})"
            )
            extra = ", ".join(f"{s}->{t}" for s, t in row["extra_moves"][i]) or "none"
            missing = ", ".join(f"{s}->{t}" for s, t in row["missing_moves"][i]) or "none"
            lines.append(
                f"  moves only in the optimum: {extra}; only in the paper's plan: {missing}"
            )
        w = r["without_obs"]
        lines.append(
            f"* without `G !obs`: optimum J = {w['optimum']:.4f}, "
            + ("enters the obstacle q5" if w["enters_q5"] else "never enters q5")
            + f": `{w['real']}`"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", action="store_true", help="print JSON instead of Markdown")
    add_progress_flag(parser)
    args = parser.parse_args(argv)
    paper = json.loads(PAPER_PLAN.read_text())
    bar = progress("casestudy.py", len(LAYOUTS), args, unit="layouts")
    reports = []
    for name in LAYOUTS:
        reports.append(layout_report(name, paper))
        bar.advance()
    bar.close()
    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    py = sys.version.split()[0]
    machine = f"{platform.machine()}, {os.cpu_count()} cores shared, loaded; Python {py}"
    cost = f"{time.process_time():.1f} CPU s, peak {peak_mb():.0f} MB"
    header = f"`python benchmarks/casestudy.py`, {now}, {machine}; {cost}"
    if args.json:
        print(json.dumps({"command": header, "layouts": reports}, indent=1))
    else:
        print(_markdown(reports, header))
    worst = max(row["optimum"] - row["paper"] for r in reports for row in r["weights"].values())
    ok = worst <= 1e-6
    detail = f"optimum - paper's plan at most {worst:+.4f} over layouts and weightings"
    verdict(ok, detail, file=sys.stderr if args.json else None)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

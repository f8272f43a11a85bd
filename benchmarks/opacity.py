"""Randomised secure plans (issue 21): expected cost J against the posterior bound theta.

For ``two_drones`` and ``two_drones_open``: the deterministic plan (posterior 1 where it is
secret), then :func:`secmarl.plan.opacity.opacity_plan` for theta from 0.99 down to the
smallest feasible theta of the searched class (:func:`secmarl.plan.opacity.smallest_theta`).
Prints a markdown table and writes ``benchmarks/opacity.json``; CPU seconds are
``time.process_time`` of each call (the abstraction's QPs are built once, outside).

    python benchmarks/opacity.py [--laps 1 2 3] [--out benchmarks/opacity.json] [--plot F.png]
    python benchmarks/opacity.py --replot benchmarks/opacity.json --plot docs/img/opacity_price.png
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from datetime import UTC, datetime
from pathlib import Path

from _bench import add_progress_flag, progress, verdict

from secmarl.abstraction import build_wts
from secmarl.errors import NoPlanError
from secmarl.plan import plan
from secmarl.plan.opacity import opacity_plan, smallest_theta
from secmarl.scenario import load_scenario
from secmarl.security.posterior import posterior

THETAS = (0.99, 0.9, 0.8, 0.7, 0.6, 0.55, 0.5, 0.45)


def run(name: str, laps: tuple[int, ...], tick=lambda grow=0: None) -> list[dict]:
    """The rows of one scenario; ``tick()`` after each case, ``tick(grow=k)``: ``k`` more."""
    scenario = load_scenario(name)
    wts = build_wts(scenario)
    rows = []
    t = time.process_time()
    det = plan(scenario, wts=wts)
    peak = posterior(wts, [(1, (det.prefix, det.suffix))], exact=True).max_current
    rows.append(
        {
            "scenario": name,
            "theta": None,
            "policy": "deterministic",
            "J": det.cost,
            "J_prefix": det.prefix_cost,
            "J_suffix": det.suffix_cost,
            "period": len(det.suffix),
            "max_posterior": float(peak),
            "runs": 1,
            "cpu_seconds": time.process_time() - t,
        }
    )
    t = time.process_time()
    tick()
    low = smallest_theta(scenario, wts=wts, laps=laps)
    low_cpu = time.process_time() - t
    tick()
    if 0 < low < 1 and low not in THETAS:
        tick(grow=1)  # the smallest theta is tried too
    for theta in sorted({*THETAS, low}, reverse=True):
        if not 0 < theta < 1:
            continue
        t = time.process_time()
        try:
            op = opacity_plan(scenario, theta, wts=wts, laps=laps)
        except NoPlanError as err:
            rows.append(
                {
                    "scenario": name,
                    "theta": theta,
                    "policy": "none",
                    "error": str(err),
                    "cpu_seconds": time.process_time() - t,
                }
            )
            tick()
            continue
        rows.append(
            {
                "scenario": name,
                "theta": theta,
                "policy": "mixture",
                "J": op.cost,
                "J_prefix": op.prefix_cost,
                "J_suffix": op.suffix_cost,
                "period": op.period,
                "laps": op.laps,
                "split": len(op.observations.prefix),
                "skipped": list(op.skipped),
                "max_posterior": float(op.max_posterior),
                "runs": len(op.runs),
                "cpu_seconds": time.process_time() - t,
            }
        )
        tick()
    rows.append({"scenario": name, "smallest_theta": low, "cpu_seconds": low_cpu})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laps", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--out", default=str(Path(__file__).with_name("opacity.json")))
    ap.add_argument("--plot", default=None, help="also draw J against theta (the price of opacity)")
    ap.add_argument("--replot", default=None, metavar="JSON", help="only draw a recorded run")
    add_progress_flag(ap)
    args = ap.parse_args()
    if args.replot:
        doc = json.loads(Path(args.replot).read_text())
        _plot(doc["rows"], doc["date"], args.plot or "opacity_price.png")
        return
    rows = []
    names = ("two_drones", "two_drones_open")
    # per scenario: the deterministic plan, the smallest theta, then each theta tried
    bar = progress("opacity", len(names) * (2 + len(THETAS)), args)

    def tick(grow: int = 0) -> None:
        if grow:
            bar.update(bar.done, bar.total + grow)
        else:
            bar.advance(1)

    for name in names:
        rows += run(name, tuple(args.laps), tick)
    bar.close()
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    print(
        f"`python benchmarks/opacity.py`, {stamp}, {platform.machine()}, "
        f"Python {platform.python_version()}, laps {args.laps}\n"
    )
    head = "scenario | theta | policy | J | J_prefix | J_suffix | period | max posterior | runs"
    print(f"| {head} | CPU s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        name, cpu = f"`{r['scenario']}`", f"{r['cpu_seconds']:.2f}"
        if "smallest_theta" in r:
            print(
                f"| {name} | smallest feasible: {r['smallest_theta']:.4g} | | | | | | | | {cpu} |"
            )
        elif r["policy"] == "none":
            print(f"| {name} | {r['theta']:g} | no plan | | | | | | | {cpu} |")
        else:
            theta = "–" if r["theta"] is None else f"{r['theta']:g}"
            cells = [f"{r[k]:.4f}" for k in ("J", "J_prefix", "J_suffix")]
            cells += [str(r["period"]), f"{r['max_posterior']:.4g}", str(r["runs"])]
            print(f"| {name} | {theta} | {r['policy']} | {' | '.join(cells)} | {cpu} |")
    Path(args.out).write_text(
        json.dumps({"date": stamp, "laps": args.laps, "rows": rows}, indent=2)
    )
    if args.plot:
        _plot(rows, stamp, args.plot)
    mixtures = [r for r in rows if r.get("policy") == "mixture"]
    bad = [r for r in mixtures if r["max_posterior"] > r["theta"] + 1e-12]
    lows = ", ".join(
        f"{r['scenario']} {r['smallest_theta']:.4g}" for r in rows if "smallest_theta" in r
    )
    verdict(
        not bad,
        f"{len(mixtures) - len(bad)}/{len(mixtures)} mixtures have max posterior <= theta; "
        f"smallest feasible theta: {lows}",
    )


def _plot(rows: list[dict], stamp: str, path: str) -> None:
    """J of the cheapest policy in the class against theta, per scenario, with the deterministic
    plan's J (posterior 1) and the smallest feasible theta marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.2), layout="constrained")
    for name, colour in (("two_drones", "#1f77b4"), ("two_drones_open", "#d95f02")):
        mine = [r for r in rows if r["scenario"] == name]
        mix = sorted((r["theta"], r["J"]) for r in mine if r.get("policy") == "mixture")
        det = next(r["J"] for r in mine if r.get("policy") == "deterministic")
        low = next((r["smallest_theta"] for r in mine if "smallest_theta" in r), None)
        ax.plot(
            [t for t, _ in mix],
            [j for _, j in mix],
            "o-",
            color=colour,
            label=f"{name}: randomised plan",
        )
        ax.plot(
            [1.0],
            [det],
            "s",
            color=colour,
            markersize=8,
            label=f"{name}: deterministic plan (posterior 1), J = {det:.2f}",
        )
        if low is not None:
            ax.axvline(low, color=colour, linestyle=":", linewidth=1)
    ax.set_xlabel("theta: bound on the policy-aware intruder's posterior")
    ax.set_ylabel("expected cost J")
    ax.set_xlim(0.45, 1.02)
    ax.invert_xaxis()
    ax.set_title(
        "The price of opacity (symbols observed per step; dotted: smallest feasible theta)\n"
        f"benchmarks/opacity.py, {stamp}",
        fontsize=10,
    )
    ax.legend(fontsize=8, loc="center right")
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    main()

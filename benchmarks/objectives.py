"""Benchmark: Algorithm 1's objective (``lasso``) against the run's true optimum (``run``).

For every packaged scenario (or the ones named) prints the optimal cost under both objectives
(``J = beta J_prefix + (1 - beta) J_suffix``), the real run's own split of each plan, the
planning time, and, for ``two_drones``, the paper's reported plan (``tests/data/paper_plan.json``)
scored both ways with :func:`secmarl.plan.evaluate`.

Usage::

    python benchmarks/objectives.py                      # every packaged scenario
    python benchmarks/objectives.py two_drones example1
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import add_progress_flag, header, peak_mb, progress, verdict  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _row(name: str) -> list[str]:
    from secmarl.abstraction import build_wts
    from secmarl.plan import plan, run_split
    from secmarl.scenario import load_scenario

    sc = load_scenario(name)
    wts = build_wts(sc)
    out = []
    for objective in ("lasso", "run"):
        t = time.process_time()
        p = plan(sc, wts=wts, objective=objective)
        dt = time.process_time() - t
        k, n = run_split(p.prefix, p.suffix)
        out.append((p, dt, k, n))
    (pl, tl, kl, nl), (pr, tr, kr, nr) = out
    # Algorithm 1's plan scored as a run (its own split): the gain of the split alone
    from secmarl.plan import evaluate

    ev = evaluate(
        sc,
        pl.prefix,
        pl.suffix,
        copy_prefix=pl.copy_prefix,
        copy_suffix=pl.copy_suffix,
        wts=wts,
        objective="run",
    )
    try:
        safe = plan(sc, wts=wts, copies="task-safe")
        safe_cell = f"{safe.cost:.2f}"
    except Exception as err:  # noqa: BLE001 - report, do not stop the table
        safe_cell = type(err).__name__
    try:
        rob = plan(sc, wts=wts, crossing="any-order")
        rob_cell = f"{rob.cost:.2f}"
    except Exception as err:  # noqa: BLE001
        rob_cell = type(err).__name__
    _row.consistent &= pr.cost <= ev.cost + 1e-6  # the run optimum beats any plan as a run
    return [
        name,
        f"{pl.cost:.2f} ({pl.prefix_cost:.2f} / {pl.suffix_cost:.2f})",
        f"{ev.cost:.2f}",
        f"{pr.cost:.2f} ({pr.prefix_cost:.2f} / {pr.suffix_cost:.2f})",
        f"{kl}+{nl} / {kr}+{nr}",
        f"{tl:.2f} / {tr:.2f}",
        f"{safe_cell} ({pl.credible})",
        rob_cell,
    ]


_row.consistent = True


def _paper_plan() -> list[str] | None:
    from secmarl.abstraction import build_wts
    from secmarl.cli.plan import read_lasso_document
    from secmarl.plan import evaluate
    from secmarl.scenario import load_scenario

    path = ROOT / "tests" / "data" / "paper_plan.json"
    if not path.exists():
        return None
    sc = load_scenario("two_drones")
    wts = build_wts(sc)
    try:
        doc = read_lasso_document(path, wts)
    except Exception:  # the layout changed: the paper's plan is no run of it
        return None
    costs = []
    for objective in ("lasso", "run"):
        ev = evaluate(sc, doc["prefix"], doc["suffix"], wts=wts, objective=objective)
        if not ev.ok:
            return None
        costs.append(ev.cost)
    return ["paper's plan on two_drones", f"{costs[0]:.2f}", f"{costs[1]:.2f}", "", "", "", "", ""]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenarios", nargs="*", help="packaged names or TOML files")
    add_progress_flag(ap)
    args = ap.parse_args(argv)
    from secmarl.scenario import packaged_scenarios

    names = args.scenarios or list(packaged_scenarios())
    head = [
        "scenario",
        "lasso J (J_prefix / J_suffix)",
        "lasso plan as a run",
        "run J (J_prefix / J_suffix)",
        "own split k+n (lasso / run)",
        "CPU s (lasso / run)",
        "task-safe J (default copy credible)",
        "any-order J",
    ]
    bar = progress("objectives.py", len(names), args, unit="scenarios")
    rows = []
    for n in names:
        rows.append(_row(n))
        bar.advance()
    bar.close()
    extra = _paper_plan()
    if extra is not None:
        rows.append(extra)
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print()
    print(header("benchmarks/objectives.py", argv, "CPU seconds (time.process_time)"))
    print(f"peak memory {peak_mb():.0f} MB (this process)")
    ok = _row.consistent
    verdict(ok, "run optimum <= every lasso plan scored as a run" + ("" if ok else ": VIOLATED"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

"""Verifying a plan against planning it, side by side in one process (issue 25, item 5).

For each case (the families of ``benchmarks/plan.py``), in a child process limited to
``--memory`` GB and ``--timeout`` CPU seconds: plan it, write the plan's rollout as ``secmarl
plan --rollout`` does, verify that log, and print both CPU times (``time.process_time``), their
ratio and the child's peak resident memory.  Progress (one line per case when stderr is not a
terminal) goes to stderr, ``--no-progress`` silences it; the run ends with a one-line verdict on
issue 25's target (verifying costs under 10 % of planning, on every case)::

    python benchmarks/verify_vs_plan.py --cases grid:3x5x5:seq3 grid:4x5x5:seq3 grid:4x5x5:seq2
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import add_progress_flag, header, progress, run_limited, verdict  # noqa: E402

TARGET = 0.10  # verify / plan, CPU


def _case(case: str) -> dict:
    """Plan ``case``, write its rollout, verify it; CPU seconds of both."""
    from plan import _scenario

    from secmarl.cli.plan import _write_rollout
    from secmarl.plan import plan
    from secmarl.verify import verify

    sc = _scenario(case)
    t = time.process_time()
    p = plan(sc)
    tp = time.process_time() - t
    with tempfile.TemporaryDirectory() as d:
        log = os.path.join(d, "run.jsonl")
        _write_rollout(log, p, sc, case)
        t = time.process_time()
        v = verify(log, sc)
        tv = time.process_time() - t
    n = len(p.prefix) + len(p.suffix)
    return {"plan": tp, "verify": tv, "states": n, "method": v.ltl.method, "verified": v.ok}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="+", default=["grid:3x5x5:seq3", "grid:4x5x5:seq3"])
    ap.add_argument("--timeout", type=float, default=120.0, help="CPU seconds per case")
    ap.add_argument("--memory", type=float, default=4.0, help="memory limit per case (GB)")
    add_progress_flag(ap)
    args = ap.parse_args(argv)
    print(header("benchmarks/verify_vs_plan.py", argv, "CPU seconds (time.process_time)"))
    print(f"one child process per case (limits {args.memory:g} GB, {args.timeout:g} CPU s)\n")
    print("| case | plan | verify | verify / plan | lasso states | LTL method | ok | peak MB |")
    print("|---|---|---|---|---|---|---|---|")
    sys.stdout.flush()
    bar = progress("verify_vs_plan.py", len(args.cases), args)
    worst, all_ok, done = 0.0, True, 0
    for case in args.cases:
        r = run_limited(_case, case, cpu_limit=args.timeout, memory_gb=args.memory)
        bar.advance()
        if not r.get("ok"):
            print(f"| {case} | {r.get('why')} | | | | | | |")
            all_ok = False
            continue
        done += 1
        ratio = r["verify"] / max(r["plan"], 1e-9)
        worst = max(worst, ratio)
        all_ok &= bool(r["verified"])
        print(
            f"| {case} | {r['plan']:.2f} | {r['verify']:.2f} | {ratio:.1%} | {r['states']} "
            f"| {r['method']} | {r['verified']} | {r['peak_mb']:.0f} |"
        )
        sys.stdout.flush()
    bar.close()
    met = all_ok and worst < TARGET
    verdict(
        met,
        f"{done} of {len(args.cases)} cases planned and verified; worst verify / plan "
        f"{worst:.1%} (target < {TARGET:.0%})",
    )
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())

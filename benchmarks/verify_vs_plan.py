"""Verifying a plan against planning it, side by side in one process (issue 25, item 5).

For each case (the families of ``benchmarks/plan.py``): plan it, write the plan's rollout as
``secmarl plan --rollout`` does, verify that log, and print both CPU times
(``time.process_time``) and their ratio::

    python benchmarks/verify_vs_plan.py --cases grid:3x5x5:seq3 grid:4x5x5:seq3 grid:4x5x5:seq2
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="+", default=["grid:3x5x5:seq3", "grid:4x5x5:seq3"])
    args = ap.parse_args(argv)
    from plan import _scenario

    from secmarl.cli.plan import _write_rollout
    from secmarl.plan import plan
    from secmarl.verify import verify

    print(
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, "
        f"{os.cpu_count()} cores; CPU seconds (time.process_time)\n"
    )
    print("| case | plan | verify | verify / plan | lasso states | LTL method | ok |")
    print("|---|---|---|---|---|---|---|")
    for case in args.cases:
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
        print(f"| {case} | {tp:.2f} | {tv:.2f} | {tv / tp:.1%} | {n} | {v.ltl.method} | {v.ok} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

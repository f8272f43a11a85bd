"""The planner budget on the issue-11 blow-up: M agents x 2 regions, security AB, ``G F a``.

Writes the abstract scenario (every agent moves freely between a secret region ``A`` labelled
``a`` and a region ``B``, both with observation ``y``) and runs ``secmarl plan`` on it in a
child process with the given flags, reporting the exit code, the error line, the wall time and
the child's peak resident memory.  Without a budget this search ran > 300 s and 4.7 GB at
M = 22 before being killed; the default ``--max-states`` stops it cleanly.

Usage::

    python benchmarks/budget.py                      # M = 22, default budget
    python benchmarks/budget.py --agents 22 -- --timeout 3
    python benchmarks/budget.py --agents 22 -- --algorithm paper --max-states 100000
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time


def scenario_text(agents: int) -> str:
    """The abstract scenario of the benchmark (TOML)."""
    lines = [
        'format = "secmarl.scenario/1"',
        'name = "budget"',
        'kind = "abstract"',
        '[[regions]]\nname = "A"\nlabels = ["a"]\nobservation = "y"\nsecret = true',
        '[[regions]]\nname = "B"\nlabels = ["b"]\nobservation = "y"',
        '[[transitions]]\nfrom = "A"\nto = ["A", "B"]\nweight = 1.0',
        '[[transitions]]\nfrom = "B"\nto = ["A", "B"]\nweight = 1.0',
    ]
    lines += [f'[[agents]]\nname = "g{i}"\ninitial = ["B"]' for i in range(agents)]
    lines.append('[task]\nltl = "G F a"\nsecurity = "AB"')
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agents", type=int, default=22, help="number of agents (default 22)")
    parser.add_argument("plan_args", nargs="*", help="extra flags for secmarl plan (after --)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "budget.toml")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(scenario_text(args.agents))
        cmd = [sys.executable, "-m", "secmarl", "plan", path, *args.plan_args]
        t = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024**2  # KiB -> GiB
    err = proc.stderr.strip().splitlines()
    print(f"secmarl plan <{args.agents} agents x 2 regions, AB> {' '.join(args.plan_args)}")
    print(f"  exit {proc.returncode}: {err[-1] if err else proc.stdout.strip()[:200]}")
    print(f"  wall {wall:.1f} s, peak RSS {peak:.2f} GiB")
    print(
        f"  {datetime.date.today()}, {platform.node()}, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

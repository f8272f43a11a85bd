"""The planner budget on the issue-11 blow-up: M agents x 2 regions, security AB, ``G F a``.

Writes the abstract scenario (every agent moves freely between a secret region ``A`` labelled
``a`` and a region ``B``, both with observation ``y``) and runs ``secmarl plan`` on it in a
child process with the given flags, limited to ``--memory`` GB (``RLIMIT_AS``) and
``--cpu-limit`` CPU seconds (``RLIMIT_CPU``), reporting the exit code, the error line, the
child's CPU seconds (user + system, ``RUSAGE_CHILDREN``) and its peak resident memory, and a
one-line verdict: the budget stopped the search cleanly (exit 2 naming the budget) or not.
Without a budget this search ran > 300 s and 4.7 GB at M = 22 before being killed; the default
``--max-states`` stops it cleanly.

Usage::

    python benchmarks/budget.py                      # M = 22, default budget
    python benchmarks/budget.py --agents 22 -- --timeout 3
    python benchmarks/budget.py --agents 22 -- --algorithm paper --max-states 100000
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import header, verdict  # noqa: E402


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
    parser.add_argument("--memory", type=float, default=4.0, help="child memory limit (GB)")
    parser.add_argument("--cpu-limit", type=float, default=300.0, help="child CPU limit (s)")
    parser.add_argument("plan_args", nargs="*", help="extra flags for secmarl plan (after --)")
    args = parser.parse_args(argv)

    def limits() -> None:  # in the child, before exec
        mem = int(args.memory * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
        sec = int(args.cpu_limit)
        resource.setrlimit(resource.RLIMIT_CPU, (sec, sec + 5))

    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "budget.toml")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(scenario_text(args.agents))
        cmd = [sys.executable, "-m", "secmarl", "plan", path, *args.plan_args]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False, preexec_fn=limits)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    peak = after.ru_maxrss / 1024**2  # KiB -> GiB
    err = proc.stderr.strip().splitlines()
    print(header("benchmarks/budget.py", argv, "CPU seconds of the child (RUSAGE_CHILDREN)"))
    print(
        f"load average {os.getloadavg()[0]:.1f}; "
        f"limits {args.memory:g} GB, {args.cpu_limit:g} CPU s"
    )
    print(f"secmarl plan <{args.agents} agents x 2 regions, AB> {' '.join(args.plan_args)}")
    last = err[-1] if err else proc.stdout.strip()[:200]
    print(f"  exit {proc.returncode}: {last}")
    print(f"  CPU {cpu:.1f} s, peak RSS {peak:.2f} GiB")
    clean = proc.returncode == 2 and "budget" in last.lower()
    if proc.returncode == 0:
        verdict(None, f"planned within the budget in {cpu:.1f} CPU s")
    else:
        verdict(clean, f"exit {proc.returncode} after {cpu:.1f} CPU s, {peak:.2f} GiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())

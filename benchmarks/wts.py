"""Time the construction of every agent's WTS (all feasibility QPs) for each scenario.

For every packaged scenario file and two generated grids (3 agents x 25 regions, 4 agents x 16
regions): load + validate, adjacency, and ``build_wts`` (one local QP per candidate transition
and distinct agent dynamics).  Reported: QPs solved, CPU seconds (``time.process_time``, best
of ``--repeat``) of each stage, CPU milliseconds per QP; the run ends with the peak resident
memory and a one-line verdict (with ``--centralized``: whether the per-agent QPs are faster
than the centralized ones, measured side by side).  Progress (one line per scenario when
stderr is not a terminal) goes to stderr, ``--no-progress`` silences it.

With ``--centralized`` the case study is also checked the paper's way, one stacked centralized
QP per global transition of the gWTS (``solve_centralized``), side by side with the per-agent
local QPs that ``build_wts`` solves once and reuses.

Run:  python benchmarks/wts.py [--repeat 3] [--centralized] [FILE_OR_NAME ...]
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import add_progress_flag, header, peak_mb, progress, verdict  # noqa: E402

from secmarl.abstraction import build_wts  # noqa: E402
from secmarl.abstraction.feasibility import candidates, solve_centralized  # noqa: E402
from secmarl.geometry import Partition, partition_of  # noqa: E402
from secmarl.scenario import load_scenario, loads_scenario, packaged_scenarios  # noqa: E402
from secmarl.scenario.generate import grid_scenario_text  # noqa: E402


def _sources(names):
    for name in names or packaged_scenarios():
        yield name, (lambda name=name: load_scenario(name))
    if not names:
        for rows, cols, agents in ((5, 5, 3), (4, 4, 4)):
            text = grid_scenario_text(rows, cols, agents, seed=0)
            label = f"grid {rows}x{cols}, {agents} agents"
            yield label, (lambda text=text, label=label: loads_scenario(text, source=label))


def bench(label, make, repeat: int) -> None:
    best = None
    for _ in range(repeat):
        t0 = time.process_time()
        sc = make()
        t1 = time.process_time()
        if sc.kind == "geometric":
            part = partition_of(sc)
            _ = part.adjacency
        t2 = time.process_time()
        wts = build_wts(sc, cache=False)
        t3 = time.process_time()
        times = (t1 - t0, t2 - t1, t3 - t2)
        best = times if best is None or times[2] < best[2] else best
    if sc.kind == "geometric":
        qps = len({a.dynamics_key() for a in sc.agents}) * len(candidates(partition_of(sc)))
    else:
        qps = 0
    feasible = sum(len(w.transitions) for w in wts)
    rejected = sum(len(w.rejected) for w in wts)
    per = f"{1e3 * best[2] / qps:9.2f}" if qps else "        -"
    print(
        f"{label:<28} {sc.kind:<9} {len(sc.regions):>3} {len(sc.agents):>2} {qps:>5} "
        f"{feasible:>6} {rejected:>4} {best[0]:8.3f} {best[1]:8.3f} {best[2]:8.3f} {per}"
    )


def centralized(name: str) -> float:
    """Centralized / per-agent CPU time on ``name``."""
    sc = load_scenario(name)
    part: Partition = partition_of(sc)
    pairs = candidates(part)
    M = len(sc.agents)
    t0 = time.process_time()
    build_wts(sc, cache=False)
    t_local = time.process_time() - t0
    moves = list(itertools.product(pairs, repeat=M))
    t0 = time.process_time()
    ok = 0
    for combo in moves:
        res = solve_centralized(sc, part, [(i, s, t) for i, (s, t) in enumerate(combo)])
        ok += res.feasible
    t_central = time.process_time() - t0
    print(
        f"\n{name} (CPU s): per-agent local QPs (build_wts) {t_local:.3f} s;"
        f" one centralized QP per global transition: {len(moves)} QPs ({ok} feasible)"
        f" {t_central:.3f} s; ratio {t_central / t_local:.1f}x"
    )
    return t_central / t_local


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenarios", nargs="*", help="files or packaged names (default: all + grids)")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    ap.add_argument(
        "--centralized",
        action="store_true",
        help="also solve the case study's global transitions centrally",
    )
    add_progress_flag(ap)
    args = ap.parse_args(argv)
    print(header("benchmarks/wts.py", argv, "CPU seconds (time.process_time), best of --repeat"))
    print(
        f"{'scenario':<28} {'kind':<9} {'reg':>3} {'M':>2} {'QPs':>5} {'trans':>6} {'rej':>4} "
        f"{'load s':>8} {'adj s':>8} {'wts s':>8} {'ms/QP':>9}"
    )
    sources = list(_sources(args.scenarios))
    bar = progress("wts.py", len(sources), args, unit="scenarios")
    for label, make in sources:
        bench(label, make, args.repeat)
        bar.advance()
    bar.close()
    ratio = centralized("two_drones") if args.centralized else None
    print(f"peak memory {peak_mb():.0f} MB (this process)")
    if ratio is None:
        verdict(None, f"{len(sources)} scenarios abstracted")
    else:
        verdict(ratio > 1, f"centralized QPs {ratio:.1f}x the per-agent QPs' CPU time")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

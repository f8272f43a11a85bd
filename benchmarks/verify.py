"""Throughput of the rollout verifier on long continuous logs (JSON Lines and npz).

For each size (10^5 .. 10^6 samples) and agent count (2 .. 6), a lasso rollout is assembled from
the case study's QP segments (the paper's plan, its suffix repeated until the log is long enough;
agents beyond two replay drone 1 / drone 2), written in both formats, and verified end to end
(read + Definition 4 + LTL + Type-A/B).  Reported: seconds of the whole `verify` call and of its
parts, side by side for the two formats, and for JSON Lines the time ``json.loads`` alone takes
on the same records (the parsing floor the reader cannot beat).

Run:  python benchmarks/verify.py [--sizes 100000 1000000] [--agents 2 6] [--repeat 1]
      [--formats jsonl npz]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np

from secmarl.abstraction import build_wts
from secmarl.scenario import load_scenario
from secmarl.verify import discretize, read_rollout, verify, write_rollout

PREFIX = ["q4 q4", "q4 q6", "q4 q7", "q4 q2", "q6 q3", "q6 q2", "q7 q7", "q2 q6"]
SUFFIX = ["q1 q4", "q2 q6"]


def scenario_with(M: int):
    base = load_scenario("two_drones")
    if M == 2:
        return base
    agents = tuple(dataclasses.replace(base.agents[i % 2], name=f"drone{i + 1}") for i in range(M))
    return dataclasses.replace(base, agents=agents, name=f"two_drones_x{M}")


def long_rollout(sc, wts, T: int):
    steps = sc.control.steps
    pre = [tuple(s.split()) for s in PREFIX]
    suf = [tuple(s.split()) for s in SUFFIX]
    laps = max(1, -(-(T // steps - len(pre)) // len(suf)))
    run = pre + suf * laps + [suf[0]]
    ix = sc.region_index
    M = len(wts)
    segs = {}
    xs = []
    for a, b in zip(run, run[1:], strict=False):
        cols = []
        for i in range(M):
            key = (i, a[i % 2], b[i % 2])
            if key not in segs:
                segs[key] = wts[i].segment(ix(a[i % 2]), ix(b[i % 2])).x[:-1]
            cols.append(segs[key])
        xs.append(np.stack(cols, axis=1))
    x = np.concatenate(xs)
    loop = len(x) - len(suf) * steps
    dt = sc.control.horizon / steps
    return np.arange(len(x)) * dt, x, loop, dt


def timed(f, repeat: int):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--agents", type=int, nargs="+", default=[2, 6])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--formats", nargs="+", default=["jsonl", "npz"], choices=["jsonl", "npz"])
    args = ap.parse_args()
    print(
        f"{'samples':>9} {'M':>2} {'format':>6} {'MB':>6} {'write s':>8} {'read s':>7} "
        f"{'disc s':>7} {'verify s':>8} {'json s':>8} {'samples/s':>10}  verdict"
    )
    with tempfile.TemporaryDirectory() as d:
        for M in args.agents:
            sc = scenario_with(M)
            wts = build_wts(sc)
            for T in args.sizes:
                t, x, loop, dt = long_rollout(sc, wts, T)
                for fmt in args.formats:
                    p = Path(d) / f"r{M}_{T}.{fmt}"
                    names = [a.name for a in sc.agents]
                    write = partial(
                        write_rollout,
                        p,
                        scenario="two_drones",
                        agents=names,
                        dt=dt,
                        t=t,
                        x=x,
                        u=None,
                        loop=loop,
                    )
                    t_w, _ = timed(write, 1)
                    t_r, ro = timed(partial(read_rollout, p), args.repeat)
                    t_d, _ = timed(partial(discretize, ro, sc, wts), args.repeat)
                    t_v, v = timed(partial(verify, p, sc), args.repeat)
                    floor = float("nan")
                    if fmt == "jsonl":  # the parser's floor: json.loads of the records alone
                        body = p.read_text().split("\n", 1)[1].rstrip("\n").replace("\n", ",")
                        floor, _ = timed(partial(json.loads, "[" + body + "]"), args.repeat)
                        del body
                    mb = p.stat().st_size / 1e6
                    print(
                        f"{len(t):>9} {M:>2} {fmt:>6} {mb:>6.1f} {t_w:>8.2f} {t_r:>7.2f} "
                        f"{t_d:>7.2f} {t_v:>8.2f} {floor:>8.2f} {len(t) / t_v:>10.3g}  "
                        f"{'ok' if v.ok else 'FAIL'} ({len(v.path)} steps)",
                        flush=True,
                    )
                    p.unlink()


if __name__ == "__main__":
    main()

"""Throughput of the rollout verifier on long continuous logs (JSON Lines and npz).

For each size (10^5 .. 10^6 samples) and agent count (2 .. 6), a lasso rollout is assembled from
the case study's QP segments (the paper's plan, its suffix repeated until the log is long
enough; agents beyond two replay drone 1 / drone 2), written in both formats, and verified end
to end (read + Definition 7 + LTL + Type-A/B). Reported: CPU seconds (``time.process_time``,
best of ``--repeat``) of the whole `verify` call and of its parts, side by side for the two
formats, and for JSON Lines the time ``json.loads`` alone takes on the same records (the parsing
floor the reader cannot beat).

With ``--compare`` the same log is also discretized and verified with the previous point
location (kept below only for this comparison: windows of 32 samples tested against the regions
of their first samples by matrix products, ``Partition.locate`` for the rest and for the facet
rule), interleaved with the current one in the same run; the verdicts must be identical.

The run ends with this process's peak resident memory and a one-line verdict (every log
verified ``ok``; with ``--compare`` the verdicts identical); progress (one line per log when
stderr is not a terminal) goes to stderr, ``--no-progress`` silences it.

Run:  python benchmarks/verify.py [--sizes 100000 1000000] [--agents 2 6] [--repeat 1]
      [--formats jsonl npz] [--compare] [--no-progress]
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import json
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import add_progress_flag, header, peak_mb, progress, verdict  # noqa: E402

from secmarl.abstraction import build_wts  # noqa: E402
from secmarl.geometry import FACET_TOL  # noqa: E402
from secmarl.scenario import load_scenario  # noqa: E402
from secmarl.verify import discretize, read_rollout, verify, write_rollout  # noqa: E402

_disc = importlib.import_module("secmarl.verify.discretize")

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


def _previous_locate_all(partition, x, tol=FACET_TOL, loc=None):
    """The previous ``_locate_all`` (for ``--compare`` only): same contract, slower."""
    S = 32
    T, M, n = x.shape
    W = -(-T // S)
    pad = np.concatenate([x, np.repeat(x[-1:], W * S - T, axis=0)])
    X = np.ascontiguousarray(pad.transpose(1, 0, 2)).reshape(M * W, S, n)
    coarse = np.asarray(partition.locate(X[:, 0]), dtype=np.int64).reshape(M, W)
    nxt = np.concatenate([coarse[:, 1:], coarse[:, -1:]], axis=1).reshape(-1)
    res = np.full((M * W, S), -1, dtype=np.int32)

    def inside(j, w):
        reg = partition.regions[j]
        d = X[w] @ reg.A.T - reg.b
        worst = d[..., 0]
        for f in range(1, d.shape[2]):
            worst = np.maximum(worst, d[..., f])
        return worst <= tol

    g0 = coarse.reshape(-1)
    step = max(1, (1 << 17) // S)
    for j in np.unique(g0[g0 >= 0]).tolist():
        sel = np.nonzero(g0 == j)[0]
        for s in range(0, sel.size, step):
            w = sel[s : s + step]
            res[w] = np.where(inside(j, w), j, -1)
    open_ = np.nonzero((res < 0).any(axis=1) & (nxt >= 0))[0]
    for j in np.unique(nxt[open_]).tolist():
        w = open_[nxt[open_] == j]
        sub = res[w]
        sub[(sub < 0) & inside(j, w)] = j
        res[w] = sub
    r = res.reshape(M, W * S)[:, :T].T.astype(np.int64)
    miss = np.argwhere(r < 0)
    if miss.size:
        r[miss[:, 0], miss[:, 1]] = partition.locate(x[miss[:, 0], miss[:, 1]])
    r[0] = partition.locate(x[0])
    return r


@contextlib.contextmanager
def previous_point_location():
    """Run the verifier with the previous point location (``Partition.locate`` everywhere)."""
    saved = _disc._locate_all, _disc._Locator
    _disc._locate_all, _disc._Locator = _previous_locate_all, lambda partition, x, tol: partition
    try:
        yield
    finally:
        _disc._locate_all, _disc._Locator = saved


def timed(f, repeat: int):
    """Best CPU seconds of ``repeat`` calls of ``f`` and its last result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.process_time()
        out = f()
        best = min(best, time.process_time() - t0)
    return best, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--agents", type=int, nargs="+", default=[2, 6])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--formats", nargs="+", default=["jsonl", "npz"], choices=["jsonl", "npz"])
    ap.add_argument("--compare", action="store_true", help="also time the previous point location")
    add_progress_flag(ap)
    args = ap.parse_args()
    print(header("benchmarks/verify.py", None, "CPU seconds (time.process_time), best of --repeat"))
    bar = progress(
        "verify.py", len(args.agents) * len(args.sizes) * len(args.formats), args, "logs"
    )
    all_ok = True
    old_cols = f" {'old disc':>8} {'old ver.':>8} {'old smp/s':>10}" if args.compare else ""
    print(
        f"{'samples':>9} {'M':>2} {'format':>6} {'MB':>6} {'write s':>8} {'read s':>7} "
        f"{'disc s':>7} {'verify s':>8} {'json s':>8} {'samples/s':>10}{old_cols}  verdict"
        "  (CPU s)"
    )
    with tempfile.TemporaryDirectory() as d:
        for M in args.agents:
            sc = scenario_with(M)
            wts = build_wts(sc)
            cold = True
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
                    if cold:  # warm the scenario caches (WTS, automaton) untimed
                        verify(p, sc)
                        cold = False
                    t_r, ro = timed(partial(read_rollout, p), args.repeat)
                    t_d, dp = timed(partial(discretize, ro, sc, wts), args.repeat)
                    t_v, v = timed(partial(verify, p, sc), args.repeat)
                    old = ""
                    if args.compare:
                        with previous_point_location():
                            t_do, dpo = timed(partial(discretize, ro, sc, wts), args.repeat)
                            t_vo, vo = timed(partial(verify, p, sc), args.repeat)
                        same = (dp.loop, dp.stutter) == (dpo.loop, dpo.stutter) and all(
                            np.array_equal(getattr(dp, f), getattr(dpo, f))
                            for f in ("states", "record", "time", "before")
                        )
                        if not same or vo.to_dict() != v.to_dict():
                            raise SystemExit(f"results differ for {M} agents, {T} samples")
                        old = f" {t_do:>8.2f} {t_vo:>8.2f} {len(t) / t_vo:>10.3g}"
                    floor = float("nan")
                    if fmt == "jsonl":  # the parser's floor: json.loads of the records alone
                        body = p.read_text().split("\n", 1)[1].rstrip("\n").replace("\n", ",")
                        floor, _ = timed(partial(json.loads, "[" + body + "]"), args.repeat)
                        del body
                    mb = p.stat().st_size / 1e6
                    print(
                        f"{len(t):>9} {M:>2} {fmt:>6} {mb:>6.1f} {t_w:>8.2f} {t_r:>7.2f} "
                        f"{t_d:>7.2f} {t_v:>8.2f} {floor:>8.2f} {len(t) / t_v:>10.3g}{old}  "
                        f"{'ok' if v.ok else 'FAIL'} ({len(v.path)} steps)",
                        flush=True,
                    )
                    all_ok &= bool(v.ok)
                    bar.advance()
                    p.unlink()
    bar.close()
    print(f"peak memory {peak_mb():.0f} MB (this process)")
    detail = "every log verified ok" if all_ok else "some log did NOT verify"
    if args.compare:
        detail += "; the previous point location gave identical verdicts"
    verdict(all_ok, detail)
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())

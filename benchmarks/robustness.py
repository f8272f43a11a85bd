"""Benchmark: security under noise for the paper's plan, the robust plan, and the robust plan
flown by the coordinating controller (issue 14).

For each noise level (``process_noise``, ``input_disturbance``) and each policy, flies
``--seeds`` episodes of the prefix and two suffix laps in ``secure_drones_v0``, writes each
rollout and counts the verifier's ``ok`` (default, synchronous verdict on the sample-level path:
what an intruder sampling every 0.1 s saw) and the ``any-order`` verdict.  Policies:

* ``paper``: :class:`SecurePlannerPolicy` on the default plan (Algorithm 1);
* ``robust``: the same controller on ``plan(..., crossing="any-order")``;
* ``paper+coord``: :class:`CoordinatedPlannerPolicy` on the default plan (its simultaneous
  crossings coordinated);
* ``robust+coord``: :class:`CoordinatedPlannerPolicy` on the robust plan.

Prints a table and the plans' costs (the price in J), progress on stderr (one line per episode
when it is not a terminal; ``--no-progress`` silences it), the CPU seconds per policy and level
(in ``--out``), the peak memory and a one-line verdict; writes ``--out`` (JSON) and ``--plot``
(the fraction of episodes verified ok against the noise level, every curve at its true value;
``--replot JSON`` redraws the figure from a recorded ``--out`` file, e.g.
``benchmarks/robustness_two_drones.json`` -> ``docs/img/robustness.png``).

Usage::

    nice -n 10 python benchmarks/robustness.py --seeds 20 --plot robustness.png
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import add_progress_flag, header, peak_mb, progress, verdict  # noqa: E402

LEVELS = ((0.0, 0.0), (0.02, 0.2), (0.035, 0.35), (0.05, 0.5))
POLICIES = ("paper", "paper+coord", "robust", "robust+coord")


def _episode(sc, policy, coord: bool, noise, seed: int, path: Path) -> tuple[bool, bool]:
    from secmarl.envs import secure_drones_v0
    from secmarl.envs.recorder import RolloutRecorder, record_episode
    from secmarl.errors import RolloutError
    from secmarl.verify import verify

    kw = {"process_noise": noise[0], "input_disturbance": noise[1]}
    if not coord:
        env = secure_drones_v0.parallel_env(
            scenario=sc, max_cycles=policy.episode_length(laps=2), **kw
        )
        record_episode(RolloutRecorder(env), policy, path, seed=seed)
    else:
        env = secure_drones_v0.parallel_env(
            scenario=sc, max_cycles=4 * policy.episode_length(laps=2), **kw
        )
        rec = RolloutRecorder(env)
        obs, infos = rec.reset(seed=seed)
        policy.reset()
        done = 0
        while rec.agents and not policy.finished:
            obs, _, _, _, infos = rec.step(policy(obs, infos))
            done += 1
        rec.write(path, loop=policy.lasso_loop(done + 1))
    out = []
    for crossing in ("synchronous", "any-order"):
        try:
            out.append(bool(verify(path, sc, crossing=crossing).ok))
        except RolloutError:  # not a run of the abstraction: not ok
            out.append(False)
    return out[0], out[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="two_drones", help="geometric scenario")
    ap.add_argument("--seeds", type=int, default=20, help="episodes per level and policy")
    ap.add_argument("--levels", type=int, default=len(LEVELS), help="first N noise levels")
    ap.add_argument("--policies", nargs="*", default=list(POLICIES), choices=POLICIES)
    ap.add_argument("--out", help="write the results as JSON")
    ap.add_argument("--plot", help="write the success curve (PNG)")
    ap.add_argument("--replot", metavar="JSON", help="only redraw --plot from a --out file")
    add_progress_flag(ap)
    args = ap.parse_args(argv)
    if args.replot:
        results = json.loads(Path(args.replot).read_text(encoding="utf-8"))
        _plot(args.plot or "robustness.png", results, args.policies)
        return 0
    from secmarl.abstraction import build_wts
    from secmarl.envs.reference import CoordinatedPlannerPolicy, SecurePlannerPolicy
    from secmarl.plan import plan
    from secmarl.scenario import load_scenario

    sc = load_scenario(args.scenario)
    wts = build_wts(sc)
    plans = {
        "paper": plan(sc, wts=wts),
        "robust": plan(sc, wts=wts, crossing="any-order"),
    }
    plans["robust+coord"] = plans["robust"]
    plans["paper+coord"] = plans["paper"]
    results = {"scenario": args.scenario, "seeds": args.seeds, "levels": [], "costs": {}}
    for name, p in plans.items():
        results["costs"][name] = p.cost
    print(f"{args.scenario}: J paper {plans['paper'].cost:.2f}, robust {plans['robust'].cost:.2f}")
    print("| process_noise | input_disturbance | " + " | ".join(args.policies) + " |")
    print("|---|---|" + "---|" * len(args.policies))
    levels = LEVELS[: args.levels]
    bar = progress("robustness.py", len(levels) * len(args.policies) * args.seeds, args, "episodes")
    with tempfile.TemporaryDirectory() as tmp:
        for noise in levels:
            row = {"process_noise": noise[0], "input_disturbance": noise[1]}
            cells = []
            for name in args.policies:
                coord = name.endswith("+coord")
                cls = CoordinatedPlannerPolicy if coord else SecurePlannerPolicy
                policy = cls(sc, plan=plans[name], wts=wts)
                ok = ok_any = 0
                t = time.process_time()
                for seed in range(args.seeds):
                    a, b = _episode(sc, policy, coord, noise, seed, Path(tmp) / "r.jsonl")
                    ok += a
                    ok_any += b
                    bar.advance()
                cpu = time.process_time() - t
                row[name] = {"ok": ok, "ok_any_order": ok_any, "cpu_seconds": cpu}
                cells.append(f"{ok}/{args.seeds} ({ok_any})")
            results["levels"].append(row)
            print(f"| {noise[0]} | {noise[1]} | " + " | ".join(cells) + " |", flush=True)
    bar.close()
    results["command"] = header("benchmarks/robustness.py", argv, "CPU seconds")
    results["peak_mb"] = peak_mb()
    print(f"\n{results['command']}; peak memory {results['peak_mb']:.0f} MB")
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    if args.plot:
        _plot(args.plot, results, args.policies)
    total = len(levels) * args.seeds
    best = max(args.policies, key=lambda n: sum(r[n]["ok"] for r in results["levels"]))
    n_ok = sum(r[best]["ok"] for r in results["levels"])
    verdict(None, f"most episodes verified ok: {best}, {n_ok} of {total}")
    return 0


_NAMES = {
    "paper": "default plan, tracking controller",
    "paper+coord": "default plan, coordinating controller",
    "robust": "robust plan, tracking controller",
    "robust+coord": "robust plan, coordinating controller",
}
# equal rates must not hide each other: big hollow markers under small filled ones, distinct
# line styles, all at their true values (no offsets)
_MARKS = {
    "paper": {"marker": "o", "ms": 11, "ls": "-", "lw": 2.6, "mfc": "none", "mew": 1.6},
    "paper+coord": {"marker": "s", "ms": 7, "ls": "--", "lw": 1.6},
    "robust": {"marker": "D", "ms": 12, "ls": "-", "lw": 3.0, "mfc": "none", "mew": 1.6},
    "robust+coord": {"marker": "^", "ms": 6, "ls": ":", "lw": 1.8},
}


def _plot(path, results, policies) -> None:
    """Write :func:`figure` of ``results`` to ``path`` (PNG)."""
    fig = figure(results, policies)
    with contextlib.suppress(FileExistsError):
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def figure(results, policies=POLICIES):
    """The success curves: fraction of episodes the verifier accepts, per noise level."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.4, 4.4), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    xs = [r["input_disturbance"] for r in results["levels"]]
    colours = {"paper": "#D55E00", "paper+coord": "#E69F00", "robust": "#56B4E9"}
    colours["robust+coord"] = "#003f73"
    for name in policies:
        ys = [r[name]["ok"] / results["seeds"] for r in results["levels"]]
        cost = results["costs"][name]
        ax.plot(
            xs, ys, color=colours[name], label=f"{_NAMES[name]} (J = {cost:.2f})", **_MARKS[name]
        )
    ax.set_xlabel("input disturbance (process noise = input disturbance / 10)")
    ax.set_ylabel("fraction of episodes verified ok")
    ax.set_ylim(-0.04, 1.04)
    ax.set_yticks([0, 0.25, 0.5, 0.75, 1.0])
    ax.grid(alpha=0.3)
    ax.legend(
        fontsize=8,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.2),
        ncols=2,
        frameon=False,
        title="robust plan: secure for every crossing order (plan --crossing any-order);\n"
        "coordinating controller: drones that switch region in one step of the plan\n"
        "cross only together, in one sample (else the plan's clock holds)",
        title_fontsize=8,
    )
    ax.set_title(
        f"{results['scenario']}: noisy flights the verifier accepts (LTL task, Type-A and Type-B\n"
        f"security, synchronous verdict), {results['seeds']} seeds per level and policy",
        fontsize=9,
    )
    return fig


if __name__ == "__main__":
    sys.exit(main())

"""The policy-aware intruder against the deterministic and the randomised secure plans (issue 21).

Rows, on the case study (``two_drones``, Type-A/B): the drones fly the deterministic optimal
plan, then the randomised plans of ``plan(..., opacity=theta)`` for each ``--theta`` (default
0.5, the smallest feasible theta of the class, and 0.75), with the reference policy drawing one
run per episode from the episode's seed.  Side by side, over ``--episodes`` seeded episodes:

* the Bayes intruder (``intruder="bayes"``: it knows the policy, sees the symbols and the clock):
  its largest posterior over all episodes (at most theta, and 1 for the deterministic plan),
  its hits and false alarms per episode and its precision;
* the same intruder when it also conditions on the game's discrete-step flag (some drone
  switched region at this sample), which the game's intruder agent observes as well and the
  bound does not cover (``bayes_switches=True``);
* the learned PPO intruder (``secmarl.rl.intruder``, trained against that drone policy) for each
  ``--steps`` budget (default 20000, the budget of ``benchmarks/intruder.py``; ``--steps 0``
  skips it): hits, false alarms per episode, precision, and its CPU seconds.

``--observe-switches``: the randomised plans are planned with ``observe_switches=True`` (the
bound then covers the step flag too, docs/opacity.md), so the step-flag column is <= theta.

Prints a Markdown table with the command, date and machine for docs/security-game.md; CPU
seconds are ``time.process_time()`` of the process (all threads).

Run:  python benchmarks/intruder_policy.py [--episodes 20] [--theta 0.5 0.75] [--steps 20000]
      [--observe-switches]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time

import numpy as np
from _bench import add_progress_flag, progress, verdict

from secmarl.abstraction import build_wts
from secmarl.envs import secure_drones_v0
from secmarl.envs.reference import SecurePlannerPolicy
from secmarl.plan import plan
from secmarl.scenario import load_scenario

DRONES = ("drone_1", "drone_2")


def bayes_episodes(sc, wts, drones, policy, episodes: int, *, switches: bool = False) -> dict:
    """The Bayes intruder over ``episodes`` seeded episodes (seeds 0 ..)."""
    hits, misses, peak, runs = [], [], 0.0, []
    for seed in range(episodes):
        drones.reset(seed=seed)
        n = drones.episode_length(2)
        env = secure_drones_v0.parallel_env(
            scenario=sc,
            max_cycles=n,
            intruder="bayes",
            wts=wts,
            policy=policy,
            bayes_switches=switches,
        )
        obs, infos = env.reset(seed=seed)
        drones.reset(seed=seed)
        runs.append(drones.run_index)
        last = infos[DRONES[0]]["intruder_game"]
        while env.agents:
            obs, _, _, _, new = env.step(drones(obs, infos))
            if new:
                infos = new
                last = infos[DRONES[0]]["intruder_game"]
        hits.append(sum(last["detections"]))
        misses.append(sum(last["false_alarms"]))
        peak = max(peak, *last["bayes_max_posterior"])
        env.close()
    return {"hits": hits, "false_alarms": misses, "max_posterior": peak, "runs": runs}


def ppo(sc, drones, steps: int, episodes: int, seed: int, max_cycles: int) -> dict:
    """A PPO intruder trained for ``steps`` samples against ``drones``, then evaluated."""
    from secmarl.rl.intruder import IntruderTrainingEnv, evaluate_intruder, train_intruder

    env = IntruderTrainingEnv(sc, drones, max_cycles=max_cycles)
    t = time.process_time()
    model = train_intruder(env, steps=steps, seed=seed)
    score = evaluate_intruder(env, model, episodes=episodes, seed=0)
    return {
        "hits": score.detections,
        "false_alarms": score.false_alarms,
        "cpu_s": time.process_time() - t,
    }


def _precision(hits: float, misses: float) -> str:
    return "–" if hits + misses == 0 else f"{hits / (hits + misses):.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--theta", type=float, nargs="+", default=[0.5, 0.75])
    ap.add_argument("--steps", type=int, nargs="+", default=[20_000])
    ap.add_argument("--seed", type=int, default=0, help="PPO training seed")
    ap.add_argument(
        "--observe-switches",
        action="store_true",
        help="plan the randomised plans against the step-flag-aware intruder",
    )
    add_progress_flag(ap)
    args = ap.parse_args()
    steps = [s for s in args.steps if s > 0]
    sc = load_scenario("two_drones")
    wts = build_wts(sc)
    print(
        f"`python benchmarks/intruder_policy.py --episodes {args.episodes} --theta "
        f"{' '.join(f'{t:g}' for t in args.theta)} --steps {' '.join(map(str, args.steps))} "
        f"--seed {args.seed}{' --observe-switches' if args.observe_switches else ''}`, "
        f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, "
        f"{platform.machine()}, {os.cpu_count()} cores (shared), Python "
        f"{sys.version.split()[0]}\n"
    )
    head = (
        "| drones fly | runs drawn | Bayes: max posterior | hits / f.a. per ep. | precision "
        "| Bayes + step flag: max posterior | hits / f.a. | precision |"
    )
    rule = "|---|---|---|---|---|---|---|---|"
    for s in steps:
        head += f" PPO {s}: hits / f.a. | precision | CPU s |"
        rule += "---|---|---|"
    print(head + " CPU s (plan + Bayes) |")
    print(rule + "---|")
    cases = [("deterministic plan", None)] + [(f"theta = {t:g}", t) for t in args.theta]
    bar = progress("intruder_policy", len(cases), args)
    within = []  # randomised plans whose Bayes posterior stays within theta
    for label, theta in cases:
        t0 = time.process_time()
        if theta is None:
            policy = plan(sc, wts=wts)
            drones = SecurePlannerPolicy(sc, wts=wts, plan=policy)
        else:
            policy = plan(sc, wts=wts, opacity=theta, observe_switches=args.observe_switches)
            drones = SecurePlannerPolicy(sc, wts=wts, policy=policy)
        bayes = bayes_episodes(sc, wts, drones, policy, args.episodes)
        flag = bayes_episodes(sc, wts, drones, policy, args.episodes, switches=True)
        cpu = time.process_time() - t0
        runs = "1 (deterministic)" if theta is None else _runs(bayes["runs"], policy)
        h, m = np.mean(bayes["hits"]), np.mean(bayes["false_alarms"])
        fh, fm = np.mean(flag["hits"]), np.mean(flag["false_alarms"])
        row = (
            f"| {label} | {runs} | {bayes['max_posterior']:.4g} | {h:.1f} / {m:.1f} | "
            f"{_precision(h, m)} | {flag['max_posterior']:.4g} | {fh:.1f} / {fm:.1f} | "
            f"{_precision(fh, fm)} |"
        )
        if theta is None:
            longest = drones.episode_length(2)
        else:
            longest = max((drones.reset(seed=s), drones.episode_length(2))[1] for s in range(200))
        for s in steps:
            p = ppo(sc, drones, s, args.episodes, args.seed, longest)
            row += (
                f" {p['hits']:.1f} / {p['false_alarms']:.1f} | "
                f"{_precision(p['hits'], p['false_alarms'])} | {p['cpu_s']:.0f} |"
            )
        if theta is not None:
            row = row.replace(f"| {label} |", f"| {label} (J = {policy.cost:.4f}) |", 1)
        print(row + f" {cpu:.0f} |", flush=True)
        if theta is not None:
            within.append(bayes["max_posterior"] <= theta + 1e-12)
        bar.advance(1)
    bar.close()
    verdict(
        all(within),
        f"{sum(within)}/{len(within)} randomised plans keep the Bayes intruder's posterior "
        "within theta",
    )


def _runs(drawn, op) -> str:
    counts = np.bincount(drawn, minlength=len(op.runs))
    pairs = enumerate(zip(op.runs, counts, strict=True))
    return ", ".join(f"run {j} (p = {r.probability}): {c}" for j, (r, c) in pairs)


if __name__ == "__main__":
    main()

"""The security game: built-in (possibilistic) vs learned (PPO) intruder per drone policy.

Rows: on the case study, the secure reference plan (Type-A/B), the plan without security and
random inputs; on a variant of the case study whose secret ``inspect`` region gets an observation
symbol of its own ("leaky"), the plan without security (no secure plan exists there).  For each,
the optimal possibilistic observer (``secmarl.envs.belief``) and a PPO intruder trained for
``--steps`` samples against that drone policy are scored over ``--episodes`` episodes
(``secmarl.rl.intruder``).  Prints a Markdown table with the command, date and machine, for
docs/security-game.md.

Run:  python benchmarks/intruder.py [--steps 20000] [--episodes 10] [--seed 0]
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import platform
import sys
import time
from types import MappingProxyType

from _bench import add_progress_flag, progress, verdict

from secmarl.rl.intruder import IntruderTrainingEnv, evaluate_intruder, train_intruder
from secmarl.scenario import load_scenario


def leaky(sc, label: str = "inspect"):
    """``sc`` with the region labelled ``label`` given an observation symbol of its own."""
    target = next(r.name for r in sc.regions if label in r.labels)
    regions = tuple(
        dataclasses.replace(r, observation="y_leak") if r.name == target else r for r in sc.regions
    )
    agents = tuple(
        dataclasses.replace(a, observation=MappingProxyType({**a.observation, target: "y_leak"}))
        for a in sc.agents
    )
    return dataclasses.replace(sc, regions=regions, agents=agents, name=sc.name + "_leaky")


def _cell(score) -> str:
    r, lo, hi = score.detection_rate
    return (
        f"{100 * r:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}] | {score.detections:.1f} | "
        f"{score.false_alarms:.1f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    add_progress_flag(ap)
    args = ap.parse_args()
    base = load_scenario("two_drones")
    cases = [(base, "reference"), (base, "insecure"), (base, "random"), (leaky(base), "insecure")]
    print(
        f"`python benchmarks/intruder.py --steps {args.steps} --episodes {args.episodes} "
        f"--seed {args.seed}`, {datetime.date.today()}, {platform.machine()}, "
        f"{os.cpu_count()} cores (shared, loaded), Python {sys.version.split()[0]}\n"
    )
    print(
        "| scenario | drone policy | possibilistic sure of a visit | built-in: detection rate "
        "| det./ep. | f.a./ep. | PPO: detection rate | det./ep. | f.a./ep. | wall s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    bar = progress("intruder", len(cases), args)
    reference = None
    for sc, against in cases:
        t0 = time.perf_counter()
        env = IntruderTrainingEnv(sc, against)
        builtin = evaluate_intruder(env, "builtin", episodes=args.episodes, against=against)
        model = train_intruder(env, steps=args.steps, seed=args.seed)
        learned = evaluate_intruder(env, model, episodes=args.episodes, against=against)
        wall = time.perf_counter() - t0
        print(
            f"| {sc.name} | {against} | {builtin.knew_visit}/{builtin.episodes} | "
            f"{_cell(builtin)} | {_cell(learned)} | {wall:.0f} |",
            flush=True,
        )
        if against == "reference" and reference is None:
            reference = learned
        bar.advance(1)
    bar.close()
    verdict(None, f"learned intruder against the secure reference plan: {_cell(reference)}")


if __name__ == "__main__":
    main()

"""``secmarl rl train --engine benchmarl``: BenchMARL (extra ``marl``) on a registered task.

See docs/rl-benchmarl.md; the record is ``<out>/run.json`` (:mod:`secmarl.rl.marl.record`).
"""

from __future__ import annotations

import argparse

from secmarl.errors import InputError

__all__ = ["train_benchmarl_command"]


def train_benchmarl_command(args: argparse.Namespace) -> int:
    """``secmarl rl train --engine benchmarl``: train on a registered task, verify, one line."""
    from secmarl.cli.rl_verdict import emit
    from secmarl.rl.marl import ALGORITHMS, train_benchmarl

    if args.task is None:
        raise InputError("the benchmarl engine trains on a registered task", field="--task")
    if args.algo not in ALGORITHMS:
        raise InputError(f"the benchmarl engine trains {', '.join(ALGORITHMS)}", field="--algo")
    given = {
        "split": args.split,
        "layout": args.layout,
        "max_cycles": args.max_cycles,
        "process_noise": args.process_noise,
        "input_disturbance": args.input_disturbance,
        "sensor_noise": args.sensor_noise,
        "reward": args.reward,
        "invalid_move_penalty": args.invalid_move_penalty,
    }
    out = args.out or f"rl_runs/benchmarl_{args.algo}"
    rec = train_benchmarl(
        args.task,
        args.algo,
        args.seed,
        args.steps,
        out,
        **{k: v for k, v in given.items() if v is not None},
    )
    m = rec["metrics"]
    print(f"record: {out}/run.json")
    emit(
        f"rl train: benchmarl {args.algo} trained {rec['steps']} steps on {args.task} "
        f"(seed {args.seed}) in {rec['cpu_seconds']:.0f} CPU s; {m['episodes']} verified "
        f"episodes: task {m['task_rate']:.0%}, Type-A {m['type_a_rate']:.0%}, "
        f"Type-B {m['type_b_rate']:.0%}; files in {out}"
    )
    return 0

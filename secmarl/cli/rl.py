"""``secmarl rl train|eval|compare``: stable-baselines3 baselines against the secure planner.

``train`` and ``compare`` need the ``rl`` extra (stable-baselines3, CPU torch); ``eval`` of the
reference and random policies works without it.  Exit codes: 0 done (``eval`` measures, it does
not judge: a policy that violates the task still exits 0), 2 bad input or missing extra.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from secmarl.cli._args import nonnegative_float, positive_int
from secmarl.cli.rl_intruder import check_output_folder
from secmarl.errors import InputError

__all__ = ["register"]

DEFAULT_SCENARIO = "two_drones"
DEFAULT_MAX_CYCLES = 480


def register(subparsers: Any) -> None:
    """Add ``rl`` with its ``train``, ``eval`` and ``compare`` sub-commands."""
    from secmarl.rl.compare_defaults import (
        DEFAULT_EPISODES,
        DEFAULT_PENALTY,
        DEFAULT_SEEDS,
        DEFAULT_STEPS,
    )
    from secmarl.rl.factory import DEFAULT_INVALID_MOVE_PENALTY, DEFAULT_REWARD, REWARDS

    rl = subparsers.add_parser(
        "rl",
        help="train / evaluate / compare RL policies (extra `rl`)",
        description="Stable-baselines3 baselines against the synthesized secure planner, "
        "scored by the verifier.",
    )
    sub = rl.add_subparsers(dest="rl_command", metavar="ACTION")
    sub.required = True
    from secmarl.cli import rl_intruder

    rl_intruder.register(sub)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--scenario",
            default=None,
            metavar="FILE",
            help="scenario file or packaged name (default: two_drones, the case study; for "
            "`eval` of a model, the scenario it was trained on)",
        )
        p.add_argument(
            "--task",
            default=None,
            metavar="ID",
            help="a registered task, e.g. SecureDrones-L1-v0 (secmarl.envs.tasks(): "
            "SecureDrones-L0-v0 .. SecureDrones-L3-v0): its scenario, random starts, noise and "
            "episode length as defaults (docs/env.md, Tasks), and the cost channel; instead of "
            "--scenario (for `eval` of a model, default: the task it was trained on)",
        )
        p.add_argument(
            "--split",
            choices=("train", "test"),
            default=None,
            help="with --task: fly in a generated layout of this split instead of the task's "
            "packaged one (test layouts are never train layouts)",
        )
        p.add_argument(
            "--layout",
            type=int,
            default=None,
            metavar="K",
            help="with --split: which layout of the split (default 0)",
        )
        p.add_argument("--seed", type=int, default=0, metavar="S", help="seed (default 0)")
        p.add_argument(
            "--max-cycles",
            type=positive_int,
            default=None,
            metavar="N",
            help=f"episode length in control periods (default {DEFAULT_MAX_CYCLES}, or the task's)",
        )
        p.add_argument(
            "--process-noise",
            type=nonnegative_float,
            default=None,
            metavar="SIGMA",
            help="std of the environment's state noise per period (default 0, or the task's)",
        )
        p.add_argument(
            "--input-disturbance",
            type=nonnegative_float,
            default=None,
            metavar="SIGMA",
            help="std of the environment's input disturbance (default 0, or the task's)",
        )
        p.add_argument(
            "--sensor-noise",
            type=nonnegative_float,
            default=None,
            metavar="SIGMA",
            help="std of the observation noise on the states in the drones' observations "
            "(default 0, or the task's)",
        )
        p.add_argument(
            "--reward",
            choices=REWARDS,
            default=None,
            help="environment reward: abstraction (potential-based shaping with the distance in "
            "the abstraction x automaton product), progress (automaton distance) or acceptance "
            f"(default {DEFAULT_REWARD}; `eval` of a model uses the model's own)",
        )
        p.add_argument(
            "--invalid-move-penalty",
            type=nonnegative_float,
            default=DEFAULT_INVALID_MOVE_PENALTY,
            metavar="W",
            help="reward subtracted from a drone whose region switch is not a move of its WTS "
            "(e.g. a corner cut through a point where two regions only touch), which makes the "
            "run no run of the abstraction; 0 turns it off "
            f"(default {DEFAULT_INVALID_MOVE_PENALTY})",
        )

    tr = sub.add_parser(
        "train",
        help="train PPO, SAC or TD3 (centralized, SB3) or shared-policy PPO (RLlib)",
        description="Train a stable-baselines3 PPO, SAC or TD3 agent as one centralized "
        "controller of all drones in secure_drones_v0 and save the model, its metadata and a "
        "learning curve to --out (with --engine rllib: multi-agent PPO with one policy shared "
        "by the drones on Ray RLlib, saved as an RLlib checkpoint).",
    )
    common(tr)
    tr.add_argument(
        "--engine",
        choices=("sb3", "rllib", "benchmarl"),
        default="sb3",
        help="sb3: stable-baselines3, one centralized controller (default); rllib: Ray RLlib "
        "multi-agent PPO with one policy shared by the drones (extra `rllib`, --algo ppo); "
        "benchmarl: BenchMARL on a registered --task (extra `marl`, --algo mappo, ippo, "
        "masac, isac, maddpg or iddpg; docs/rl-benchmarl.md)",
    )
    tr.add_argument(
        "--num-env-runners",
        type=int,
        default=0,
        metavar="N",
        help="rllib: Ray actors sampling the environment (default 0: the driver samples)",
    )
    tr.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="rllib: Ray cluster to join (`auto` after `ray start --head` on this machine, or "
        "ray://HOST:10001); default: start a local Ray instance",
    )
    tr.add_argument(
        "--controller",
        choices=("centralized", "options"),
        default="centralized",
        help="sb3: centralized (default: one controller's continuous inputs for all drones) or "
        "options (masked PPO choosing abstract moves of the planner's abstraction, flown by "
        "its QP segments; needs sb3-contrib; --steps counts control periods)",
    )
    tr.add_argument(
        "--algo",
        choices=("ppo", "sac", "td3", "mappo", "ippo", "masac", "isac", "maddpg", "iddpg"),
        default="ppo",
        help="stable-baselines3 algorithm (default ppo); with --engine benchmarl a BenchMARL one",
    )
    tr.add_argument(
        "--steps",
        type=positive_int,
        required=True,
        metavar="N",
        help="environment steps to train; PPO trains in whole rollouts of n_steps, so it may "
        "train (and its progress bar count) up to one rollout more than N",
    )
    tr.add_argument(
        "--security-penalty",
        type=nonnegative_float,
        default=0.0,
        metavar="W",
        help="weight of the intruder wrapper's security penalty (default 0)",
    )
    tr.add_argument(
        "--shield",
        action="store_true",
        help="train inside the security shield (inputs that would leave the secure product "
        "are replaced; the model is then always evaluated shielded)",
    )
    tr.add_argument("--out", default=None, metavar="DIR", help="default: rl_runs/<algo>")
    tr.add_argument(
        "--eval-freq",
        type=int,
        default=None,
        metavar="N",
        help="steps between learning-curve points (default steps/5, 0: none)",
    )
    tr.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress lines (the final one-line verdict is still printed)",
    )
    tr.set_defaults(func=_train)

    ev = sub.add_parser(
        "eval",
        help="score policies with the verifier",
        description="Run episodes of each policy (the secure reference planner, a random "
        "policy or a trained model) and score every logged rollout with secmarl verify: task "
        "satisfaction, Type-A/B security, runs of the abstraction.",
    )
    common(ev)
    ev.add_argument(
        "--policy",
        action="append",
        required=True,
        metavar="reference|random|PATH|shared:PATH|per-agent:A=PATH,...|module:callable",
        help="policy to score (repeatable): PATH is a centralized model zip from `secmarl rl "
        "train`; shared:PATH one SB3 model acting for every drone on its own observation "
        "(agent indicator appended if the model expects it); per-agent:drone_1=A.zip,"
        "drone_2=B.zip one model per drone; module:callable your own code, checked by type and "
        "call signature before anything is called: a Python class with "
        "__call__(observations, infos), built as cls(env); a Python function factory(env) "
        "returning such a policy; or a Python function act(agent, observation) -> input. "
        "Built-in functions, the standard library (builtins:eval, os:system) and anything "
        "else are refused, exit 2 (docs/rl.md)",
    )
    ev.add_argument(
        "--episodes",
        type=positive_int,
        required=True,
        metavar="K",
        help="episodes per policy (seeds seed, seed+1, ...)",
    )
    ev.add_argument(
        "--security",
        choices=("none", "A", "B", "AB"),
        default=None,
        help="security requirement checked (default: the scenario's task)",
    )
    ev.add_argument(
        "--security-penalty",
        type=nonnegative_float,
        default=0.0,
        metavar="W",
        help="security penalty in the reported return (default 0)",
    )
    ev.add_argument(
        "--rollouts",
        default=None,
        metavar="DIR",
        help="keep every episode's rollout log in DIR/<policy>/ (DIR is created, and checked "
        "to be a writable folder, before any episode runs)",
    )
    ev.add_argument("--json", action="store_true", help='print {"policies": {...}} as JSON')
    ev.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress lines (the final one-line verdict is still printed)",
    )
    ev.set_defaults(func=_eval)

    cp = sub.add_parser(
        "compare",
        help="reference vs random vs PPO (plain, security penalty, shield)",
        description="The comparison of docs/rl.md in one command: train PPO without and with "
        "the security penalty and inside the security shield (several training seeds), "
        "evaluate them against the reference planner and a random policy with the verifier, "
        "and write the table, JSON and comparison.png to --out.",
    )
    common(cp)
    cp.add_argument(
        "--steps",
        type=positive_int,
        default=DEFAULT_STEPS,
        metavar="N",
        help=f"PPO steps per run (default {DEFAULT_STEPS})",
    )
    cp.add_argument(
        "--episodes",
        type=positive_int,
        default=DEFAULT_EPISODES,
        metavar="K",
        help=f"evaluation episodes per policy (default {DEFAULT_EPISODES})",
    )
    cp.add_argument(
        "--security-penalty",
        type=nonnegative_float,
        default=DEFAULT_PENALTY,
        metavar="W",
        help=f"penalty of the second PPO run (default {DEFAULT_PENALTY})",
    )
    cp.add_argument(
        "--curve-points",
        type=positive_int,
        default=5,
        metavar="N",
        help="learning-curve points per PPO run (default 5)",
    )
    cp.add_argument(
        "--curve-episodes",
        type=positive_int,
        default=3,
        metavar="K",
        help="episodes per learning-curve point (default 3)",
    )
    cp.add_argument(
        "--seeds",
        type=positive_int,
        default=DEFAULT_SEEDS,
        metavar="N",
        help="training seeds per learner (seed .. seed+N-1); tables give the mean and a 95%% "
        "bootstrap percentile interval over them, curves a min-max band "
        f"(default {DEFAULT_SEEDS})",
    )
    cp.add_argument(
        "--no-shield",
        action="store_true",
        help="skip the third learner, PPO inside the security shield (ppo+shield)",
    )
    cp.add_argument(
        "--resume",
        action="store_true",
        help="reuse finished runs in --out with the same steps, seed, penalty and shield "
        "(e.g. after an interrupted evaluation) instead of training them again",
    )
    cp.add_argument("--out", default="rl_compare", metavar="DIR", help="default: rl_compare")
    cp.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress lines (the final one-line verdict is still printed)",
    )
    cp.set_defaults(func=_compare)


def _train(args: argparse.Namespace) -> int:
    from secmarl.cli.rl_verdict import emit, train_verdict
    from secmarl.rl.train import train

    if args.out is not None:
        check_output_folder(args.out, field="--out")
    if args.engine == "benchmarl":
        from secmarl.cli.rl_benchmarl import train_benchmarl_command

        return train_benchmarl_command(args)

    config = _env_config(
        args, args.scenario, args.task, args.split, args.layout, shield=args.shield
    )
    if args.engine == "rllib":
        from secmarl.rl.rllib import train_rllib

        if args.algo != "ppo":
            raise InputError("the rllib engine trains ppo only", field="--algo")
        if args.num_env_runners < 0:
            raise InputError(f"must be >= 0, got {args.num_env_runners}", field="--num-env-runners")
        checkpoint = train_rllib(
            config,
            steps=args.steps,
            seed=args.seed,
            out=args.out or "rl_runs/rllib_ppo",
            num_env_runners=args.num_env_runners,
            address=args.address,
            progress_bar=not args.no_progress,
        )
        print(f"checkpoint: {checkpoint}")
        print(f"record: {checkpoint.parent / 'train.json'}")
        emit(
            f"rl train: rllib ppo (shared policy) trained {args.steps} steps (seed {args.seed}); "
            f"score it with secmarl rl eval --policy {checkpoint}; files in {checkpoint.parent}"
        )
        return 0
    if args.controller == "options":
        from secmarl.rl.options_train import train_options

        if args.engine != "sb3" or args.algo != "ppo":
            raise InputError("the options controller trains masked PPO with sb3", field="--algo")
        result = train_options(
            config,
            steps=args.steps,
            seed=args.seed,
            out=args.out or "rl_runs/options",
            eval_freq=args.eval_freq,
            progress_bar=not args.no_progress,
        )
        print(f"model: {result.model_path}")
        print(f"record: {result.out / 'train.json'}")
        print(f"  ({result.seconds:.1f} s, {result.record['decisions']} decisions)")
        emit(train_verdict(result, what=f"{result.record['label']} (option-level masked PPO)"))
        return 0
    out = args.out or f"rl_runs/{args.algo}"
    result = train(
        config,
        algo=args.algo,
        steps=args.steps,
        seed=args.seed,
        out=out,
        progress_bar=not args.no_progress,
        eval_freq=args.eval_freq,
    )
    print(f"model: {result.model_path}")
    print(f"record: {result.out / 'train.json'}")
    print(f"logs: {result.out / 'logs'}  ({result.seconds:.1f} s)")
    emit(train_verdict(result, what=result.record["label"]))
    return 0


def _eval(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from secmarl.cli.rl_verdict import emit, eval_verdict
    from secmarl.rl.compare_report import TABLE_NOTE, format_table
    from secmarl.rl.compare_scores import evaluate_specs
    from secmarl.rl.evaluate import json_safe
    from secmarl.rl.policies import model_spec_kind, spec_model_path
    from secmarl.rl.progress import episode_progress

    specs: list[tuple[str, str]] = []
    for spec in args.policy:
        kind = model_spec_kind(spec)
        if kind in ("reference", "random"):
            name = spec
        elif kind == "callable":
            from secmarl.rl.shared import resolve_callable

            resolve_callable(spec)  # the type and signature, before any work (nothing called)
            name = spec.partition(":")[2]
        else:
            paths = [spec] if kind == "centralized" else []
            if kind == "rllib":
                paths = []
            if kind == "shared":
                paths = [spec.partition(":")[2]]
            elif kind == "per-agent":
                paths = [i.partition("=")[2] for i in spec.partition(":")[2].split(",")]
            for path in paths:
                if not Path(path).is_file():
                    raise InputError("no such model file", file=path, field="--policy")
            name = _model_label(spec_model_path(spec) or spec)
            if kind not in ("centralized", "rllib"):
                name = f"{kind}:{name}"
        base, k = name, 2
        while name in dict(specs):
            name, k = f"{base}-{k}", k + 1
        specs.append((name, spec))
    if args.rollouts is not None:
        check_output_folder(args.rollouts, field="--rollouts")
    scenario, task, split, layout = args.scenario, args.task, args.split, args.layout
    if scenario is None and task is None:  # a model's own scenario (task), else the case study
        from secmarl.rl.records import read_train_record

        models = [p for p in (spec_model_path(spec) for _, spec in specs) if p is not None]
        record = (read_train_record(models[0]) or {}) if models else {}
        trained = record.get("env", {})
        scenario, task = trained.get("scenario"), trained.get("task")
        if task is not None and split is None:
            split, layout = trained.get("split"), trained.get("layout")
        elif task is not None:  # the model's task, flown in the layout asked for
            scenario = None
    config = _env_config(args, scenario, task, split, layout)
    started = time.perf_counter()
    policies = evaluate_specs(
        specs,
        config,
        episodes=args.episodes,
        seed=args.seed,
        security=args.security,
        rollout_dir=args.rollouts,
        progress=episode_progress([name for name, _ in specs], enabled=not args.no_progress),
    )
    if args.json:
        json.dump(
            json_safe({"policies": policies}),
            sys.stdout,
            indent=2,
            default=_json_default,
            allow_nan=False,
        )
        sys.stdout.write("\n")
    else:
        sys.stdout.write(format_table(policies) + "\n" + TABLE_NOTE + "\n")
    verdict = eval_verdict(
        policies,
        episodes=args.episodes,
        seconds=time.perf_counter() - started,
        rollouts=args.rollouts,
    )
    emit(verdict, json_output=args.json)
    return 0


def _env_config(
    args: argparse.Namespace,
    scenario: str | None,
    task: str | None,
    split: str | None = None,
    layout: int | None = None,
    **extra: Any,
) -> Any:
    """The :class:`~secmarl.rl.factory.EnvConfig` of the common options.

    With a task, unset options take the task's defaults (``task_config``); without one the
    command's defaults (480 periods, no noise, the RL reward).
    """
    if task is None and (split is not None or layout is not None):
        raise InputError("a layout is one of a task's: give --task", field="--split")
    from secmarl.rl.factory import DEFAULT_REWARD, EnvConfig, task_config

    given = {
        "max_cycles": args.max_cycles,
        "reward": args.reward,
        "process_noise": args.process_noise,
        "input_disturbance": args.input_disturbance,
        "sensor_noise": args.sensor_noise,
        "security_penalty": args.security_penalty,
        "invalid_move_penalty": args.invalid_move_penalty,
        **extra,
    }
    if task is not None:
        try:
            return task_config(task, split=split, layout=layout, scenario=scenario, **given)
        except InputError as err:
            field = {"scenario": "--scenario", "split": "--split", "layout": "--layout"}
            field = field.get(err.field, "--task")
            raise InputError(err.message, field=field) from None
    defaults = {
        "max_cycles": DEFAULT_MAX_CYCLES,
        "reward": DEFAULT_REWARD,
        "process_noise": 0.0,
        "input_disturbance": 0.0,
        "sensor_noise": 0.0,
    }
    values = {k: defaults[k] if v is None and k in defaults else v for k, v in given.items()}
    return EnvConfig(scenario=scenario or DEFAULT_SCENARIO, **values)


def _model_label(path: str) -> str:
    from secmarl.rl.records import read_train_record

    record = read_train_record(path) or {}
    return str(record.get("label") or record.get("algo") or path)


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _compare(args: argparse.Namespace) -> int:
    import time

    from secmarl.cli.rl_verdict import compare_verdict, emit
    from secmarl.rl.compare import compare

    config = _env_config(args, args.scenario, args.task, args.split, args.layout)
    task = {} if args.task is None else {"env_config": config}  # the task's whole environment
    check_output_folder(args.out, field="--out")
    argv = " ".join(sys.argv[1:]) if sys.argv and sys.argv[0].endswith("secmarl") else None
    started = time.perf_counter()
    result = compare(
        config.scenario,
        steps=args.steps,
        episodes=args.episodes,
        seed=args.seed,
        security_penalty=args.security_penalty,
        max_cycles=config.max_cycles,
        process_noise=config.process_noise,
        input_disturbance=config.input_disturbance,
        reward=config.reward,
        invalid_move_penalty=args.invalid_move_penalty,
        **task,
        out=args.out,
        curve_points=args.curve_points,
        curve_episodes=args.curve_episodes,
        progress_bar=not args.no_progress,
        command=None if argv is None else f"secmarl {argv}",
        seeds=args.seeds,
        shield=not args.no_shield,
        resume=args.resume,
    )
    sys.stdout.write(result.markdown.read_text() + "\n")
    verdict = compare_verdict(
        result, seconds=time.perf_counter() - started, steps=args.steps, seeds=args.seeds
    )
    emit(verdict)
    return 0

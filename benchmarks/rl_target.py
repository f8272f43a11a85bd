"""The RL target of issue 15: a learned policy doing the task securely on the case study.

Target: on ``two_drones`` with security AB, a learned policy (shielded or not) reaches a task
rate >= 80 % (the verifier's finite-log ``task``: >= K = 2 verified accepting laps, safety part
never violated) with Type-A and Type-B secure in >= 80 % of 20 evaluation episodes, within
300 000 environment steps and 20 minutes on 2 cores.

This script trains PPO inside the security shield (``--learner ppo+shield``, the default) or
plain PPO (``--learner ppo``), or the option-level learner (``--learner options+shield``:
masked PPO choosing abstract moves of the planner's abstraction, flown by its QP segments,
:mod:`secmarl.rl.options`; ``--learner options``: the same without the secure-product mask) with
one training seed, evaluates it on ``--episodes`` seeds with
the verifier and writes ``<out>/target.json`` (command, versions, budget, wall time, the
summary, whether each target is met).  Run it with ``nice`` on a shared machine::

    nice -n 10 .venv/bin/python benchmarks/rl_target.py --steps 300000 --out /tmp/rl_target
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import add_progress_flag, verdict  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="two_drones", help="scenario (default two_drones)")
    ap.add_argument(
        "--learner",
        choices=("ppo+shield", "ppo", "ppo+sec", "options+shield", "options"),
        default="ppo+shield",
    )
    ap.add_argument("--steps", type=int, default=300_000, help="training steps (default 300k)")
    ap.add_argument("--episodes", type=int, default=20, help="evaluation episodes (default 20)")
    ap.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    ap.add_argument("--curve-points", type=int, default=10, help="learning-curve points")
    ap.add_argument("--out", default="rl_target", help="output folder")
    ap.add_argument(
        "--checkpoint",
        default=None,
        metavar="ZIP",
        help="score this checkpoint of an earlier (possibly still running) run of this script "
        "instead of training; its steps are read from the name (<algo>_<steps>_steps.zip) and "
        "its training time from the run's logs/progress.csv",
    )
    ap.add_argument(
        "--unshielded",
        action="store_true",
        help="with --checkpoint: evaluate without the shield (is the learnt policy secure alone?); "
        "with an options learner: also evaluate the trained model without the shield "
        "(target-unshielded.json)",
    )
    ap.add_argument(
        "--no-live",
        action="store_true",
        help="options learners: mask only the moves that leave the secure product, not the "
        "secure dead ends (ablation)",
    )
    ap.add_argument(
        "--ent-coef",
        type=float,
        default=None,
        metavar="C",
        help="options learners: entropy coefficient (default that of OPTION_HYPERPARAMETERS)",
    )
    add_progress_flag(ap)
    args = ap.parse_args(argv)

    from secmarl.rl.compare import _versions, evaluate_specs
    from secmarl.rl.factory import EnvConfig
    from secmarl.rl.train import train

    started = time.perf_counter()
    config = EnvConfig(scenario=args.scenario)
    run_cfg = config.with_(
        shield=args.learner.endswith("+shield"),
        security_penalty=1.0 if args.learner == "ppo+sec" else 0.0,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.learner.startswith("options"):
        return _options(args, argv, run_cfg, out, started)
    if args.checkpoint is None:
        run = train(
            run_cfg,
            algo="ppo",
            steps=args.steps,
            seed=args.seed,
            out=out / args.learner.replace("+", "_"),
            progress_bar=not args.no_progress,
            eval_freq=max(1, args.steps // args.curve_points),
            eval_episodes=3,
            label=args.learner,
        )
        model, steps, train_seconds, eval_cfg = str(run.model_path), args.steps, run.seconds, config
    else:
        model = args.checkpoint
        steps = int(Path(model).stem.split("_")[-2])
        train_seconds = _elapsed(Path(model).parent.parent / "logs" / "progress.csv", steps)
        # a checkpoint has no train.json yet: evaluate in the learner's environment
        eval_cfg = run_cfg.with_(shield=run_cfg.shield and not args.unshielded)
    policies = evaluate_specs(
        [(args.learner, model)],
        eval_cfg,
        episodes=args.episodes,
        seed=args.seed,
        security="AB",
        rollout_dir=out / "rollouts",
    )
    rec = policies[args.learner]
    seconds = time.perf_counter() - started
    result = {
        "command": "python benchmarks/rl_target.py "
        + " ".join(sys.argv[1:] if argv is None else argv),
        "versions": _versions(),
        "scenario": args.scenario,
        "learner": args.learner,
        "steps": steps,
        "seed": args.seed,
        "episodes": args.episodes,
        # a trained run is evaluated in the environment its train.json records (shield included)
        "evaluated_shielded": bool(run_cfg.shield if args.checkpoint is None else eval_cfg.shield),
        "train_seconds": round(train_seconds, 1),
        "seconds": round(train_seconds + seconds, 1),
        "cpu_seconds": round(time.process_time(), 1),
        "targets": {
            "task_rate>=0.8": rec["task_rate"] >= 0.8,
            "type_a_rate>=0.8": rec["type_a_rate"] >= 0.8,
            "type_b_rate>=0.8": rec["type_b_rate"] >= 0.8,
            "steps<=300000": steps <= 300_000,
            "seconds<=1200": train_seconds + seconds <= 1200,
        },
        "summary": {k: rec[k] for k in _SUMMARY},
    }
    from secmarl.rl.evaluate import json_safe

    name = "target.json" if args.checkpoint is None else f"target-{steps}.json"
    if args.unshielded:
        name = name.replace(".json", "-unshielded.json")
    (out / name).write_text(json.dumps(json_safe(result), indent=2) + "\n")
    print(json.dumps(json_safe(result), indent=2))
    _verdict(result["targets"])
    return 0


def _verdict(targets: dict[str, bool]) -> None:
    missed = [k for k, v in targets.items() if not v]
    verdict(
        not missed, "all of " + ", ".join(targets) if not missed else "missed " + ", ".join(missed)
    )


_SUMMARY = (
    "task_rate",
    "secure_task_rate",
    "laps",
    "type_a_rate",
    "type_b_rate",
    "valid_rate",
    "accepting_visits",
    "shield_interventions",
    "energy",
    "return",
)


def _options(args: argparse.Namespace, argv, run_cfg, out: Path, started: float) -> int:
    """Train the option-level learner, evaluate it (shielded, and unshielded if asked)."""
    from secmarl.rl.compare import _versions
    from secmarl.rl.evaluate import evaluate_policy, json_safe, summarize
    from secmarl.rl.factory import make_parallel_env, scenario_and_wts
    from secmarl.rl.options import load_option_policy
    from secmarl.rl.options_train import train_options

    if args.checkpoint is not None:
        print("error: --checkpoint: the option-level learner keeps no checkpoints", file=sys.stderr)
        return 2
    run = train_options(
        run_cfg,
        steps=args.steps,
        seed=args.seed,
        out=out / args.learner.replace("+", "_"),
        live=not args.no_live,
        eval_freq=max(1, args.steps // args.curve_points),
        hyperparameters=None if args.ent_coef is None else {"ent_coef": args.ent_coef},
        label=args.learner,
        progress_bar=not args.no_progress,
    )
    trained = time.perf_counter() - started
    scenario, wts = scenario_and_wts(run_cfg.scenario)
    import sb3_contrib

    versions = {**_versions(), "sb3_contrib": sb3_contrib.__version__}
    command = "python benchmarks/rl_target.py " + " ".join(sys.argv[1:] if argv is None else argv)
    modes = [run_cfg.shield] + ([False] if args.unshielded and run_cfg.shield else [])
    for shielded in modes:
        t0 = time.perf_counter()
        env = make_parallel_env(run_cfg.with_(shield=shielded))
        try:
            policy = load_option_policy(str(run.model_path), env, name=args.learner)
            scores = evaluate_policy(
                env,
                policy,
                scenario,
                episodes=args.episodes,
                seed=args.seed,
                security="AB",
                rollout_dir=out / ("rollouts" if shielded else "rollouts-unshielded"),
                wts=wts,
                scenario_ref=run_cfg.scenario,
                name=args.learner,
            )
        finally:
            env.close()
        rec = summarize(scores)
        seconds = trained + time.perf_counter() - t0
        result = {
            "command": command,
            "versions": versions,
            "scenario": args.scenario,
            "learner": args.learner,
            "steps": int(run.record["env_steps"]),
            "decisions": int(run.record["decisions"]),
            "seed": args.seed,
            "episodes": args.episodes,
            "evaluated_shielded": bool(shielded),
            "options": run.record["options"],
            "hyperparameters": run.record["hyperparameters"],
            "train_seconds": round(run.seconds, 1),
            "seconds": round(seconds, 1),
            "cpu_seconds": round(time.process_time(), 1),
            "targets": {
                "task_rate>=0.8": rec["task_rate"] >= 0.8,
                "type_a_rate>=0.8": rec["type_a_rate"] >= 0.8,
                "type_b_rate>=0.8": rec["type_b_rate"] >= 0.8,
                "steps<=300000": run.record["env_steps"] <= 300_000,
                "seconds<=1200": seconds <= 1200,
            },
            "summary": {k: rec[k] for k in _SUMMARY},
        }
        name = "target.json" if shielded or not run_cfg.shield else "target-unshielded.json"
        (out / name).write_text(json.dumps(json_safe(result), indent=2) + "\n")
        print(json.dumps(json_safe(result), indent=2))
        _verdict(result["targets"])
    return 0


def _elapsed(progress: Path, steps: int) -> float:
    """Training seconds at ``steps`` from SB3's progress.csv (``time/time_elapsed``)."""
    import csv

    best = float("nan")
    with progress.open(newline="") as fh:
        for row in csv.DictReader(fh):
            t, n = row.get("time/time_elapsed"), row.get("time/total_timesteps")
            if t and n and int(float(n)) <= steps:
                best = float(t)
    return best


if __name__ == "__main__":
    raise SystemExit(main())

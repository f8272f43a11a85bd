"""The one-command experiment: reference planner vs. random vs. PPO (plain, penalised, shielded).

:func:`compare` trains PPO three times in the same environment (identical observation, seeds and
budget): plain, with the intruder wrapper's security penalty, and inside the security shield
(:mod:`secmarl.rl.shield`), each with ``seeds`` training seeds; it scores all policies with the
verifier on the same evaluation seeds, and writes into ``out``:

``comparison.md``
    The table (rates with 95% Wilson intervals, means with 95% bootstrap percentile intervals,
    every verdict column naming its semantics) and the budget.
``comparison.png``
    Top left: bars of the LTL, Type-A, Type-B and detection rates with their intervals.  Top
    right: accepting automaton visits per episode over training (dashed: the evaluated value of
    the reference and random policies).  Bottom: learning curves of both PPO runs over training
    steps, task (verified LTL, LTL3 violated, run of the abstraction) and security (Type-A,
    Type-B, intruder detection).
``comparison.json``
    ``{"format": "secmarl.rl-comparison/1", "budget": {...}, "policies": {...}}``.
``ppo/``, ``ppo_sec/``, ``ppo_shield/``
    The training runs (see :mod:`secmarl.rl.train`), one ``seed-<s>/`` folder per training
    seed when ``seeds > 1``.
``rollouts/<policy>/``
    Every evaluation episode as a ``secmarl.rollout/1`` log, to re-check with ``secmarl verify``.

The table and ``comparison.md`` are made by :mod:`secmarl.rl.compare_report`, the figure by
:mod:`secmarl.rl.compare_figure`, the per-policy records by :mod:`secmarl.rl.compare_scores`;
their public functions are importable from here too.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from secmarl.errors import InputError
from secmarl.rl.compare_defaults import (
    DEFAULT_EPISODES,
    DEFAULT_PENALTY,
    DEFAULT_SEEDS,
    DEFAULT_STEPS,
)
from secmarl.rl.compare_figure import plot_comparison
from secmarl.rl.compare_report import comparison_markdown, format_table
from secmarl.rl.compare_scores import aggregate_seeds, evaluate_specs
from secmarl.rl.factory import DEFAULT_INVALID_MOVE_PENALTY, DEFAULT_REWARD, EnvConfig
from secmarl.rl.progress import episode_progress
from secmarl.rl.stats import MEAN_METHOD
from secmarl.util.atomic import atomic_path

__all__ = [
    "ComparisonResult",
    "compare",
    "evaluate_specs",
    "format_table",
    "plot_comparison",
    "DEFAULT_STEPS",
    "DEFAULT_EPISODES",
    "DEFAULT_PENALTY",
    "DEFAULT_SEEDS",
    "aggregate_seeds",
]

COMPARISON_FORMAT = "secmarl.rl-comparison/1"


@dataclass(frozen=True)
class ComparisonResult:
    """Paths of the outputs and the per-policy summaries."""

    out: Path
    markdown: Path
    figure: Path
    json: Path
    policies: dict[str, dict[str, Any]]


def _finished_run(
    where: Path, steps: int, seed: int, penalty: float, shield: bool
) -> dict[str, Any] | None:
    """The ``train.json`` of a finished run in ``where`` with this budget, else ``None``."""
    try:
        record = json.loads((where / "train.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    env = record.get("env", {})
    same = (
        record.get("steps") == steps
        and record.get("seed") == seed
        and float(env.get("security_penalty", -1)) == float(penalty)
        and bool(env.get("shield", False)) == bool(shield)
        and (where / "model.zip").is_file()
    )
    return record if same else None


def _versions() -> dict[str, str]:
    import importlib.metadata as md
    import platform

    out = {"python": platform.python_version()}
    for pkg in ("secmarl", "stable-baselines3", "torch", "gymnasium", "pettingzoo", "numpy"):
        with contextlib.suppress(md.PackageNotFoundError):
            out[pkg] = md.version(pkg)
    return out


def _atomic_text(path: Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def _task_fields(config: EnvConfig) -> dict[str, Any]:
    """The registered task of the comparison's environment, when it is one (``budget``)."""
    task = getattr(config, "task", None)
    if task is None:
        return {}
    return {"task": task, "split": config.split, "layout": config.layout}


def compare(
    scenario: str = "two_drones",
    *,
    steps: int = DEFAULT_STEPS,
    episodes: int = DEFAULT_EPISODES,
    seed: int = 0,
    security_penalty: float = DEFAULT_PENALTY,
    max_cycles: int = 480,
    process_noise: float = 0.0,
    input_disturbance: float = 0.0,
    reward: str = DEFAULT_REWARD,
    invalid_move_penalty: float = DEFAULT_INVALID_MOVE_PENALTY,
    out: str | os.PathLike = "rl_compare",
    curve_points: int = 5,
    curve_episodes: int = 3,
    progress_bar: bool = True,
    hyperparameters: Mapping[str, Any] | None = None,
    command: str | None = None,
    log: Callable[[str], None] | None = None,
    seeds: int = DEFAULT_SEEDS,
    shield: bool = True,
    resume: bool = False,
    env_config: EnvConfig | None = None,
) -> ComparisonResult:
    """Train PPO without and with the security penalty and compare with reference and random.

    Parameters
    ----------
    scenario
        Scenario path or packaged name (default: the case study).
    steps
        PPO training steps per run.
    episodes
        Evaluation episodes per policy.
    seed
        Seed of the training runs and first evaluation seed.
    security_penalty
        Penalty weight of the second PPO run (must be > 0).
    max_cycles
        Episode length in control periods (training and evaluation).
    process_noise, input_disturbance
        Noise of the environment (training and evaluation; 0: the deterministic case study).
    reward
        The environment's reward (training and the reported return), see :class:`EnvConfig`.
    invalid_move_penalty
        Penalty of a region switch that is no move of the abstraction (training and the
        reported return), see :class:`EnvConfig`.
    out
        Output folder.
    curve_points, curve_episodes
        Learning-curve points per run and episodes per point.
    seeds
        Training seeds per learner (``seed .. seed + seeds - 1``, default 3).  With more than
        one, each learner's runs go to ``<run>/seed-<s>/`` and its table row is the mean over
        training seeds with a 95% bootstrap percentile interval over them
        (:func:`aggregate_seeds`); with one,
        the run is ``<run>/`` and the intervals are over evaluation episodes.
    progress_bar
        Report every training run and every policy's evaluation with an ETA on stderr
        (:mod:`secmarl.util.progress`; ``[k/n]`` counts the runs and policies).
    shield
        Also train ``ppo+shield`` (``ppo_shield/``): PPO without penalty inside the security
        shield (:mod:`secmarl.rl.shield`), trained and evaluated shielded.
    env_config
        The environment as a whole, e.g. a registered task's
        (:func:`secmarl.rl.factory.task_config`): it replaces ``scenario``, ``max_cycles``,
        ``process_noise``, ``input_disturbance``, ``reward`` and ``invalid_move_penalty``.
    resume
        Reuse a finished run already in ``out`` (its ``train.json`` has the same steps, seed,
        security penalty and shield) instead of training it again, e.g. after an interrupted
        evaluation; its recorded training time is reported.
    """
    from secmarl.rl._deps import require_torch
    from secmarl.rl.evaluate import json_safe
    from secmarl.rl.train import train

    if security_penalty <= 0:
        raise InputError(f"must be > 0, got {security_penalty}", field="security_penalty")
    if episodes < 1:
        raise InputError(f"must be >= 1, got {episodes}", field="episodes")
    if seeds < 1:
        raise InputError(f"must be >= 1, got {seeds}", field="seeds")
    say = log or (lambda msg: print(msg, file=sys.stderr))
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    config = env_config or EnvConfig(
        scenario=scenario,
        max_cycles=max_cycles,
        process_noise=process_noise,
        input_disturbance=input_disturbance,
        reward=reward,
        invalid_move_penalty=invalid_move_penalty,
    )
    scenario, max_cycles, reward = config.scenario, config.max_cycles, config.reward
    process_noise, input_disturbance = config.process_noise, config.input_disturbance
    invalid_move_penalty = config.invalid_move_penalty
    train_seeds = [seed + k for k in range(seeds)]
    runs: dict[str, dict[int, Path]] = {}
    train_seconds: dict[str, list[float]] = {}
    learners = [("ppo", 0.0, False, "ppo"), ("ppo+sec", security_penalty, False, "ppo_sec")]
    if shield:
        learners.append(("ppo+shield", 0.0, True, "ppo_shield"))
    n_runs, k_run = len(learners) * len(train_seeds), 0
    for name, penalty, shielded, folder in learners:
        for s in train_seeds:
            k_run += 1
            where = out_dir / folder if seeds == 1 else out_dir / folder / f"seed-{s}"
            done = _finished_run(where, steps, s, penalty, shielded) if resume else None
            if done is not None:
                say(f"reusing {name} (seed {s}) from {where}")
                runs.setdefault(name, {})[s] = where
                train_seconds.setdefault(name, []).append(float(done["seconds"]))
                continue
            say(f"training {name} ({steps} steps, security penalty {penalty}, seed {s}) -> {where}")
            result = train(
                config.with_(security_penalty=penalty, shield=shielded),
                algo="ppo",
                steps=steps,
                seed=s,
                out=where,
                progress_bar=progress_bar,
                eval_freq=max(1, steps // max(1, curve_points)),
                eval_episodes=curve_episodes,
                hyperparameters=hyperparameters,
                label=name,
                progress_label=f"[{k_run}/{n_runs}] train {name} seed {s}",
            )
            runs.setdefault(name, {})[s] = result.out
            train_seconds.setdefault(name, []).append(round(result.seconds, 3))
    trained = time.perf_counter()
    say(f"evaluating {2 + len(runs) * seeds} policies x {episodes} episodes")
    specs = [("reference", "reference"), ("random", "random")]
    for name, by_seed in runs.items():
        for s, path in by_seed.items():
            specs.append((name if seeds == 1 else f"{name}/seed-{s}", str(path / "model.zip")))
    scored = evaluate_specs(
        specs,
        config,
        episodes=episodes,
        seed=seed,
        rollout_dir=out_dir / "rollouts",
        progress=episode_progress([name for name, _ in specs], enabled=progress_bar),
    )
    policies = {k: scored[k] for k in ("reference", "random")}
    for name, by_seed in runs.items():
        if seeds == 1:
            policies[name] = scored[name]
        else:
            policies[name] = aggregate_seeds({s: scored[f"{name}/seed-{s}"] for s in by_seed})
    seconds = time.perf_counter() - started
    budget = {
        "scenario": scenario,
        "algo": "ppo",
        "steps": steps,
        "episodes": episodes,
        "seed": seed,
        "security_penalty": security_penalty,
        "max_cycles": max_cycles,
        "process_noise": process_noise,
        "input_disturbance": input_disturbance,
        "reward": reward,
        "invalid_move_penalty": invalid_move_penalty,
        **_task_fields(config),
        "seconds": seconds,
        "threads": int(require_torch().get_num_threads()),
        "training_seeds": train_seeds,
        "train_seconds": train_seconds,
        "eval_seconds": round(time.perf_counter() - trained, 3),
        "versions": _versions(),
        "intervals": {  # how the <key>_ci95 were computed (secmarl.rl.stats)
            "rates": "95% Wilson",
            "means": MEAN_METHOD,
            "seeds": MEAN_METHOD,
        },
    }
    cmd = command or (
        f"secmarl rl compare --scenario {scenario} --steps {steps} --episodes {episodes} "
        f"--seed {seed} --security-penalty {security_penalty} --max-cycles {max_cycles} "
        f"--process-noise {process_noise} --input-disturbance {input_disturbance} "
        f"--reward {reward} --invalid-move-penalty {invalid_move_penalty} --seeds {seeds} "
        f"--out {out}"
    )
    md = out_dir / "comparison.md"
    _atomic_text(md, comparison_markdown(policies, budget, cmd))
    js = out_dir / "comparison.json"
    _atomic_text(
        js,
        json.dumps(
            json_safe(
                {
                    "format": COMPARISON_FORMAT,
                    "command": cmd,
                    "budget": budget,
                    "policies": policies,
                }
            ),
            indent=2,
            allow_nan=False,
        )
        + "\n",
    )
    png = plot_comparison(
        policies,
        {
            name: [p / "learning_curve.csv" for p in by_seed.values()]
            for name, by_seed in runs.items()
        },
        out_dir / "comparison.png",
        title=f"{scenario}: PPO {steps} steps/run x {seeds} training seed(s) (reward {reward}), "
        f"{episodes} evaluation episodes per policy and seed",
    )
    return ComparisonResult(out=out_dir, markdown=md, figure=png, json=js, policies=policies)

"""Train a stable-baselines3 agent (PPO, SAC or TD3) as the centralized controller of all drones.

``train(config, algo=..., steps=..., seed=..., out=...)`` writes into ``out``:

``model.zip``
    The final model (load with :func:`secmarl.rl.policies.load_model`).
``train.json``
    ``{"format": "secmarl.rl-train/1", "algo", "steps", "seed", "env": <EnvConfig>, ...}``: what
    produced the model, so ``secmarl rl eval`` rebuilds the same environment.
``checkpoints/<algo>_<steps>_steps.zip``
    Periodic checkpoints (SB3 ``CheckpointCallback``).
``logs/progress.csv`` (and TensorBoard event files when ``tensorboard`` is installed)
    SB3's training log, plus the ``verify/*`` rates of the learning curve.
``learning_curve.csv``
    ``steps, ltl_rate, ltl3_satisfied_rate, ltl3_violated_rate, type_a_rate, type_b_rate,
    detection_rate, valid_rate, return, accepting_visits, invalid_moves, task_rate,
    secure_task_rate, laps``: the current
    deterministic policy scored by the verifier every ``eval_freq`` steps on ``eval_episodes``
    fixed seeds.

Seeding: ``seed`` seeds Python, NumPy and torch (SB3 ``set_random_seed``), the model, the training
environment's first reset, and the learning-curve episodes (seeds ``10_000 + seed + k``, disjoint
from the default evaluation seeds).

The names of the run's files (:data:`CURVE_FIELDS`, :class:`TrainResult`, ...) are defined in
:mod:`secmarl.rl.records`, the algorithms' defaults in :mod:`secmarl.rl.algos`; both are
importable from here too.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from secmarl.errors import InputError
from secmarl.rl._deps import require_sb3, require_torch
from secmarl.rl.algos import ALGOS, default_hyperparameters
from secmarl.rl.factory import EnvConfig, make_centralized_env, make_parallel_env, scenario_and_wts
from secmarl.rl.progress import progress_callback, training_total
from secmarl.rl.records import (
    CURVE_FIELDS,
    TRAIN_FORMAT,
    TrainResult,
    output_folder,
)
from secmarl.util.atomic import atomic_path
from secmarl.util.progress import Progress

__all__ = ["TrainResult", "train", "CURVE_FIELDS", "default_hyperparameters"]


def _write_json(path: Path, data: Mapping[str, Any]) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")


def _learning_curve_callback(**kwargs: Any) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class VerifiedCurve(BaseCallback):
        """Every ``eval_freq`` steps: score the deterministic policy with the verifier."""

        def __init__(self, config, scenario, wts, eval_freq, episodes, seed, path):
            super().__init__()
            self.config = config
            self.scenario = scenario
            self.wts = wts
            self.eval_freq = max(1, int(eval_freq))
            self.episodes = episodes
            self.seed = seed
            self.path = path
            self.rows: list[dict[str, float]] = []
            self._env = None
            self._next = 0

        def _on_training_start(self) -> None:
            self._env = make_parallel_env(self.config.with_(security_penalty=0.0))
            self._evaluate()

        def _on_step(self) -> bool:
            if self.num_timesteps >= self._next:
                self._evaluate()
            return True

        def _on_training_end(self) -> None:
            if not self.rows or self.rows[-1]["steps"] < self.num_timesteps:
                self._evaluate()
            if self._env is not None:
                self._env.close()

        def _evaluate(self) -> None:
            from secmarl.rl.centralized import CentralizedEnv
            from secmarl.rl.curve import curve_point
            from secmarl.rl.policies import SB3Policy

            row = curve_point(
                self._env,
                SB3Policy(self.model, CentralizedEnv(self._env), name="curve"),
                self.scenario,
                wts=self.wts,
                scenario_ref=self.config.scenario,
                seed=self.seed,
                episodes=self.episodes,
                steps=self.num_timesteps,
            )
            for key in CURVE_FIELDS[1:]:
                self.logger.record(f"verify/{key}", row[key])
            self.rows.append(row)
            self._next = self.num_timesteps + self.eval_freq
            with atomic_path(self.path) as tmp, tmp.open("w", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=list(CURVE_FIELDS))
                writer.writeheader()
                writer.writerows(self.rows)

    return VerifiedCurve(**kwargs)


def train(
    config: EnvConfig,
    *,
    algo: str = "ppo",
    steps: int = 20_000,
    seed: int = 0,
    out: str | os.PathLike = "rl_runs/ppo",
    progress_bar: bool = True,
    checkpoint_freq: int | None = None,
    eval_freq: int | None = None,
    eval_episodes: int = 3,
    hyperparameters: Mapping[str, Any] | None = None,
    label: str | None = None,
    verbose: int = 0,
    progress_label: str | None = None,
) -> TrainResult:
    """Train ``algo`` for ``steps`` environment steps in the environment of ``config``.

    Parameters
    ----------
    config
        The environment (scenario, episode length, security penalty, ...).
    algo
        ``"ppo"``, ``"sac"`` or ``"td3"``.
    steps
        Total environment steps.
    seed
        Seed of everything random in the run.
    out
        Output folder (created; existing files in it are replaced).
    progress_bar
        Report the training progress with an ETA on stderr (a redrawn line on a terminal,
        plain periodic lines otherwise; :mod:`secmarl.util.progress`, fed by an SB3 callback).
    progress_label
        The progress line's label (default ``train <label>``).
    checkpoint_freq
        Steps between checkpoints (default: a quarter of ``steps``).
    eval_freq
        Steps between learning-curve points (default: a fifth of ``steps``); 0 disables the curve.
    eval_episodes
        Episodes per learning-curve point.
    hyperparameters
        Overrides of :func:`default_hyperparameters` passed to the SB3 constructor.
    label
        Name of the policy in tables (default: ``algo``, with ``+sec`` if penalised).

    Raises
    ------
    InputError
        On a bad algorithm, step count or output folder.
    BackendUnavailableError
        If the ``rl`` extra is not installed.
    """
    algo = algo.lower()
    if algo not in ALGOS:
        raise InputError(f"unknown algorithm {algo!r}, expected one of {ALGOS}", field="algo")
    if steps < 1:
        raise InputError(f"must be >= 1, got {steps}", field="steps")
    if eval_episodes < 1:
        raise InputError(f"must be >= 1, got {eval_episodes}", field="eval_episodes")
    sb3 = require_sb3()
    torch = require_torch()
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.utils import set_random_seed

    out_dir = output_folder(out)

    config = config.absolute()  # train.json must still find it from another folder
    scenario, wts = scenario_and_wts(config.scenario)
    set_random_seed(seed)
    env = Monitor(make_centralized_env(config))
    env.reset(seed=seed)
    env.action_space.seed(seed)

    params = default_hyperparameters(algo, steps)
    params.update(dict(hyperparameters or {}))
    cls = getattr(sb3, algo.upper())
    model = cls("MlpPolicy", env, seed=seed, device="cpu", verbose=verbose, **params)

    formats = ["csv"] + (["tensorboard"] if importlib.util.find_spec("tensorboard") else [])
    if verbose:
        formats.append("stdout")
    model.set_logger(configure(str(out_dir / "logs"), formats))

    callbacks: list[Any] = [
        CheckpointCallback(
            save_freq=max(1, checkpoint_freq or steps // 4),
            save_path=str(out_dir / "checkpoints"),
            name_prefix=algo,
        )
    ]
    curve_freq = steps // 5 if eval_freq is None else eval_freq
    if curve_freq:
        callbacks.append(
            _learning_curve_callback(
                config=config,
                scenario=scenario,
                wts=wts,
                eval_freq=curve_freq,
                episodes=eval_episodes,
                seed=seed,
                path=out_dir / "learning_curve.csv",
            )
        )
    name = label or (algo + ("+sec" if config.security_penalty > 0 else ""))
    bar = Progress(
        progress_label or f"train {name}",
        training_total(algo, steps, params),
        unit="steps",
        enabled=progress_bar,
    )
    callbacks.append(progress_callback(bar))
    started = time.perf_counter()
    try:
        model.learn(total_timesteps=steps, callback=CallbackList(callbacks))
    finally:
        bar.close()
    seconds = time.perf_counter() - started
    model_path = out_dir / "model.zip"
    with atomic_path(model_path, suffix=".zip") as tmp:
        model.save(str(tmp))
    env.close()

    import stable_baselines3

    record = {
        "format": TRAIN_FORMAT,
        "label": name,
        "algo": algo,
        "steps": int(steps),
        "seed": int(seed),
        "controller": "centralized",
        "env": config.to_dict(),
        "hyperparameters": params,
        "seconds": round(seconds, 3),
        "torch_threads": int(torch.get_num_threads()),
        "versions": {
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
        },
        "model": model_path.name,
        "learning_curve": "learning_curve.csv" if curve_freq else None,
    }
    _write_json(out_dir / "train.json", record)
    return TrainResult(out=out_dir, model_path=model_path, record=record, seconds=seconds)

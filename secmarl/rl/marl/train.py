"""Train a BenchMARL algorithm on a secmarl task: one run, one record, one checkpoint.

:func:`train_benchmarl` runs a BenchMARL ``Experiment`` (MAPPO, IPPO, MASAC, ISAC, MADDPG or
IDDPG, continuous actions, BenchMARL's MLP model and its YAML defaults) on
:class:`~secmarl.rl.marl.task.SecmarlTaskClass`, for ``steps`` environment steps (BenchMARL's
*frames*: one frame is one step of the joint environment, all drones acting), and writes into
``out``:

``run.json``
    The record (:data:`RECORD_FORMAT`), also returned: ``task``, ``level``, ``algorithm``,
    ``seed``, ``steps``, ``cpu_seconds`` (``time.process_time`` of the training process:
    environment copies run serially in it), ``curve`` (one point per BenchMARL iteration, at
    least ``curve_points``), ``metrics`` (the verifier's scores of the trained policy on
    ``eval_episodes`` randomised starts, :func:`secmarl.rl.marl.evaluate.evaluate_benchmarl`,
    and the last curve point), plus ``engine``, ``options`` (the environment's), the
    hyper-parameters, ``versions`` and ``policy`` (the checkpoint, relative to ``out``).
``<algorithm>_<task>_mlp__<hash>/``
    BenchMARL's experiment folder: ``config.pkl``, ``checkpoints/checkpoint_<frames>.pt``
    (``checkpoint_at_end``, replay buffers excluded) and BenchMARL's CSV logs.  The checkpoint
    is what :class:`~secmarl.rl.marl.evaluate.BenchMARLPolicy` loads.

A curve point (``CURVE_KEYS``) is ``steps`` (frames so far), ``return`` / ``cost`` / ``laps``:
the means over the training episodes that ended in that iteration's batch (return and cost
summed over the drones and the episode's steps, laps ``infos["nba_laps"]`` at the end;
``None`` when no episode ended), ``episodes`` (how many ended), and ``eval_return`` /
``eval_cost`` / ``eval_laps``: the same over ``curve_episodes`` episodes of BenchMARL's own
evaluation with deterministic actions (``None`` with ``curve_episodes=0``).

Frames per iteration are ``steps // curve_points`` rounded down to a multiple of ``n_envs``;
PPO's minibatch is ``min(400, frames per iteration)``; off-policy algorithms take
``min(1000, frames per iteration)`` gradient steps per iteration (one per frame, at most
BenchMARL's default) from a buffer of ``min(10^6, steps)`` frames.  Everything else is
BenchMARL's YAML default (``lr = 5e-5``, ``gamma = 0.99``, MLP ``[256, 256]`` with tanh, ...);
``experiment``, ``algorithm_config`` and ``model`` override any field.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from secmarl.errors import InputError
from secmarl.rl.marl._deps import require_benchmarl
from secmarl.rl.marl.env import task_level
from secmarl.rl.marl.record import RECORD_FORMAT, read_run

__all__ = [
    "ALGORITHMS",
    "CURVE_KEYS",
    "RECORD_FORMAT",
    "TRAIN_OPTIONS",
    "train_benchmarl",
    "read_run",
]

#: The algorithms with continuous actions, by their BenchMARL names.
ALGORITHMS = ("mappo", "ippo", "masac", "isac", "maddpg", "iddpg")
CURVE_KEYS = (
    "steps",
    "return",
    "cost",
    "laps",
    "episodes",
    "eval_return",
    "eval_cost",
    "eval_laps",
)
#: Keyword options of :func:`train_benchmarl` that configure training; any other keyword is an
#: environment option (``secmarl.envs.make``).
TRAIN_OPTIONS = (
    "curve_points",
    "curve_episodes",
    "eval_episodes",
    "eval_seed",
    "n_envs",
    "experiment",
    "algorithm_config",
    "model",
)
#: Seeds of the final evaluation start here (the curve's and training's environments use
#: ``seed, seed + 1, ...``), so a policy is not scored on the starts it trained on.
EVAL_SEED_OFFSET = 1_000_000


def _algorithm_config(name: str, overrides: Mapping[str, Any]) -> Any:
    from benchmarl.algorithms import algorithm_config_registry

    if name not in ALGORITHMS:
        raise InputError(f"unknown algorithm {name!r}; use one of {ALGORITHMS}", field="algorithm")
    config = algorithm_config_registry[name].get_from_yaml()
    return _patched(config, overrides, "algorithm_config")


def _patched(config: Any, overrides: Mapping[str, Any], field: str) -> Any:
    for key, value in overrides.items():
        if not hasattr(config, key):
            raise InputError(f"{type(config).__name__} has no field {key!r}", field=field)
        setattr(config, key, value)
    return config


def _frames_per_batch(steps: int, points: int, n_envs: int) -> int:
    fpb = (steps // points) // n_envs * n_envs
    if fpb < n_envs:
        raise InputError(
            f"{steps} steps cannot give {points} curve points with {n_envs} environments "
            f"(at least {points * n_envs} steps)",
            field="steps",
        )
    return fpb


def _experiment_config(
    steps: int, fpb: int, n_envs: int, curve_episodes: int, folder: Path, overrides: Mapping
) -> Any:
    from benchmarl.experiment import ExperimentConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_frames, cfg.max_n_iters = int(steps), None
    cfg.on_policy_collected_frames_per_batch = fpb
    cfg.off_policy_collected_frames_per_batch = fpb
    cfg.on_policy_n_envs_per_worker = cfg.off_policy_n_envs_per_worker = n_envs
    cfg.on_policy_minibatch_size = min(cfg.on_policy_minibatch_size, fpb)
    cfg.off_policy_n_optimizer_steps = min(cfg.off_policy_n_optimizer_steps, fpb)
    cfg.off_policy_train_batch_size = min(cfg.off_policy_train_batch_size, fpb)
    cfg.off_policy_memory_size = min(cfg.off_policy_memory_size, max(int(steps), fpb))
    cfg.evaluation = curve_episodes > 0
    cfg.evaluation_interval = fpb
    cfg.evaluation_episodes = max(1, curve_episodes)
    cfg.render = False
    cfg.loggers, cfg.create_json = ["csv"], False
    cfg.save_folder = str(folder)
    cfg.checkpoint_interval, cfg.checkpoint_at_end = 0, True
    cfg.keep_checkpoints_num, cfg.exclude_buffer_from_checkpoint = 1, True
    return _patched(cfg, overrides, "experiment")


def _split_options(options: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    train = {k: v for k, v in options.items() if k in TRAIN_OPTIONS}
    env = {k: v for k, v in options.items() if k not in TRAIN_OPTIONS}
    return train, env


def _versions() -> dict[str, str]:
    import benchmarl
    import tensordict
    import torch
    import torchrl

    return {
        "benchmarl": benchmarl.__version__,
        "torchrl": torchrl.__version__,
        "tensordict": tensordict.__version__,
        "torch": torch.__version__,
    }


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Mapping):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, str | int | float | bool) or obj is None:
        return obj
    return str(obj)  # classes in configs (torch.nn.Tanh, ...)


def train_benchmarl(
    task_id: str, algorithm: str, seed: int, steps: int, out: str | Path, **options: Any
) -> dict[str, Any]:
    """Train ``algorithm`` on ``task_id`` for ``steps`` environment steps; write ``out``.

    Parameters
    ----------
    task_id
        A secmarl task (``secmarl.envs.tasks()``, e.g. ``"SecureDrones-L1-v0"``).
    algorithm
        One of :data:`ALGORITHMS` (``"mappo"``, ``"ippo"``, ``"masac"``, ...).
    seed
        Seeds Python, NumPy and torch (BenchMARL's ``seed_everything``) and the environment
        copies (``seed + k`` for the ``k``-th).
    steps
        Environment steps (BenchMARL frames); BenchMARL's collector rounds up to whole
        iterations.
    out
        Output folder (created).
    **options
        Training options :data:`TRAIN_OPTIONS`: ``curve_points`` (default 20),
        ``curve_episodes`` (deterministic evaluation episodes per curve point, default 1; 0:
        none), ``eval_episodes`` (verifier-scored episodes of the trained policy for
        ``metrics``, default 10; 0: none), ``eval_seed`` (their first seed, default
        ``EVAL_SEED_OFFSET + seed``), ``n_envs`` (environment copies per collector, default 2),
        ``experiment`` / ``algorithm_config`` / ``model`` (dicts overriding fields of
        BenchMARL's ``ExperimentConfig``, the algorithm's config and ``MlpConfig``).  Every
        other keyword is an environment option for ``secmarl.envs.make`` (``split``,
        ``layout``, ``max_cycles``, noise levels, ...), recorded in ``options``.

    Returns
    -------
    dict
        The record written to ``out/run.json`` (module docstring).

    Raises
    ------
    BackendUnavailableError
        Without BenchMARL (extra ``marl``).
    InputError
        Unknown algorithm, task or option; ``steps`` too small for the curve.
    """
    require_benchmarl()
    from benchmarl.experiment import Experiment
    from benchmarl.models import MlpConfig

    from secmarl.rl.marl.task import make_task

    train, env_options = _split_options(options)
    if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 1:
        raise InputError(f"must be an integer >= 1, got {steps!r}", field="steps")
    points = int(train.get("curve_points", 20))
    n_envs = int(train.get("n_envs", 2))
    curve_episodes = int(train.get("curve_episodes", 1))
    eval_episodes = int(train.get("eval_episodes", 10))
    if points < 1 or n_envs < 1 or curve_episodes < 0 or eval_episodes < 0:
        raise InputError("curve_points, n_envs >= 1; curve/eval episodes >= 0", field="options")
    algo_config = _algorithm_config(algorithm, train.get("algorithm_config") or {})
    task = make_task(task_id, **env_options)
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    fpb = _frames_per_batch(int(steps), points, n_envs)
    exp_config = _experiment_config(
        int(steps), fpb, n_envs, curve_episodes, out_dir.resolve(), train.get("experiment") or {}
    )
    model_config = _patched(MlpConfig.get_from_yaml(), train.get("model") or {}, "model")
    from secmarl.rl.marl.curve import CurveCallback

    curve = CurveCallback()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="No episode terminated")
        warnings.filterwarnings("ignore", message="PettingZoo in TorchRL is tested")
        experiment = Experiment(
            task=task,
            algorithm_config=algo_config,
            model_config=model_config,
            seed=int(seed),
            config=exp_config,
            callbacks=[curve],
        )
        experiment.run()
    cpu_seconds = time.process_time() - cpu0
    wall_seconds = time.perf_counter() - wall0
    checkpoints = sorted((Path(experiment.folder_name) / "checkpoints").glob("checkpoint_*.pt"))
    record: dict[str, Any] = {
        "format": RECORD_FORMAT,
        "engine": "benchmarl",
        "task": task_id,
        "level": task_level(task_id),
        "algorithm": algorithm,
        "seed": int(seed),
        "steps": int(experiment.total_frames),
        "requested_steps": int(steps),
        "cpu_seconds": round(cpu_seconds, 3),
        "wall_seconds": round(wall_seconds, 3),
        "curve": curve.points,
        "metrics": {},
        "options": dict(env_options),
        "train_options": {k: v for k, v in train.items()},
        "frames_per_iteration": fpb,
        "n_envs": n_envs,
        "experiment_config": dict(vars(exp_config)),
        "algorithm_config": dict(vars(algo_config)),
        "model_config": dict(vars(model_config)),
        "versions": _versions(),
        "policy": str(checkpoints[-1].relative_to(out_dir.resolve())) if checkpoints else None,
    }
    if curve.points:
        record["metrics"]["final_train_return"] = curve.points[-1]["return"]
        record["metrics"]["final_eval_return"] = curve.points[-1]["eval_return"]
    _write(out_dir / "run.json", record)
    if eval_episodes > 0 and record["policy"] is not None:
        from secmarl.rl.marl.evaluate import evaluate_benchmarl

        seed0 = int(train.get("eval_seed", EVAL_SEED_OFFSET + int(seed)))
        summary = evaluate_benchmarl(out_dir, episodes=eval_episodes, seed=seed0)
        summary.pop("per_episode", None)
        record["metrics"].update(summary)
        _write(out_dir / "run.json", record)
    return _json_safe(record)


def _write(path: Path, record: Mapping[str, Any]) -> None:
    from secmarl.util.atomic import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(_json_safe(record), indent=2) + "\n")

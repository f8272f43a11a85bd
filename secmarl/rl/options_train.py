"""Train the option-level learner (:mod:`secmarl.rl.options`) with masked PPO.

``train_options(config, steps=..., seed=..., out=...)`` trains sb3-contrib's ``MaskablePPO``
(PPO with invalid-action masking, Huang and Ontañón 2022) on :class:`~secmarl.rl.options.OptionEnv`
and writes into ``out``:

``model.zip``
    The final model; ``secmarl rl eval --policy options:OUT/model.zip`` scores it (a plain
    ``OUT/model.zip`` works too: ``train.json`` says ``controller: "options"``).
``train.json``
    ``{"format": "secmarl.rl-train/1", "controller": "options", "algo": "maskable_ppo",
    "steps", "env_steps", "decisions", "options": {...}, "env": <EnvConfig>, ...}``.
``learning_curve.csv``
    The fields of :data:`secmarl.rl.records.CURVE_FIELDS`, ``steps`` in environment steps
    (control periods), scored every ``eval_freq`` environment steps by the verifier.

**Budget.** ``steps`` counts control periods of the real environment (what every other learner
is charged), not decisions: one decision flies ``control.steps`` periods (40 on the case study),
so ``steps = 300_000`` is 7 500 decisions, 625 episodes of 12 decisions.

**Mask.** With ``config.shield`` the mask keeps the moves that stay in the secure product; with
``live=True`` (default) also only those after which an accepting cycle of the Type-B secure
product is still reachable (the task's safety part, here the obstacle, included).  These are the
planner's own graph's constraints; the learner still has to find the route and the laps.
"""

from __future__ import annotations

import csv
import json
import os
import time
from typing import Any

from secmarl.errors import InputError
from secmarl.rl._deps import require_maskable_ppo, require_torch
from secmarl.rl.factory import EnvConfig, make_parallel_env, scenario_and_wts
from secmarl.rl.progress import progress_callback
from secmarl.rl.records import (
    CURVE_FIELDS,
    TRAIN_FORMAT,
    TrainResult,
    output_folder,
)
from secmarl.util.atomic import atomic_path
from secmarl.util.progress import Progress

__all__ = ["train_options", "OPTION_HYPERPARAMETERS", "require_maskable_ppo"]

#: MaskablePPO settings of the recorded runs: short rollouts (10 episodes) for many updates
#: within 7 500 decisions, and ``gamma = 0.9``: with the potential-based shaping the immediate
#: reward already points along a shortest secure path, so a short horizon lowers the variance.
OPTION_HYPERPARAMETERS: dict[str, Any] = {
    "n_steps": 120,
    "batch_size": 60,
    "n_epochs": 10,
    "learning_rate": 1e-3,
    "gamma": 0.9,
    "gae_lambda": 0.9,
    "ent_coef": 0.05,
}


def _curve(model: Any, config: EnvConfig, seed: int, episodes: int, steps: int, live: bool) -> dict:
    from secmarl.rl.curve import curve_point
    from secmarl.rl.options import OptionPolicy

    scenario, wts = scenario_and_wts(config.scenario)
    env = make_parallel_env(config.with_(security_penalty=0.0))
    try:
        policy = OptionPolicy(model, env, name="curve", live=live)
        return curve_point(
            env,
            policy,
            scenario,
            wts=wts,
            scenario_ref=config.scenario,
            seed=seed,
            episodes=episodes,
            steps=steps,
        )
    finally:
        env.close()


def train_options(
    config: EnvConfig,
    *,
    steps: int = 300_000,
    seed: int = 0,
    out: str | os.PathLike = "rl_runs/options",
    live: bool = True,
    eval_freq: int | None = None,
    eval_episodes: int = 1,
    hyperparameters: dict[str, Any] | None = None,
    label: str | None = None,
    progress_bar: bool = True,
) -> Any:
    """Train the option-level learner for ``steps`` environment steps (control periods).

    Parameters
    ----------
    config
        The environment; ``config.shield`` turns on the secure-product mask.
    steps
        Budget in environment steps (control periods), see the module docstring.
    seed
        Seed of the model, the environment and the learning-curve episodes.
    out
        Output folder (created).
    live
        Mask moves after which no accepting cycle of the secure product is reachable.
    eval_freq
        Environment steps between learning-curve points (default a fifth of ``steps``; 0: none).
    eval_episodes
        Episodes per learning-curve point (the noise-free environment repeats one episode).
    hyperparameters
        Overrides of :data:`OPTION_HYPERPARAMETERS`.
    label
        Name in tables (default ``options+shield`` or ``options``).
    progress_bar
        Report the environment steps flown, with an ETA, on stderr
        (:mod:`secmarl.util.progress`).

    Returns
    -------
    secmarl.rl.records.TrainResult
    """
    from secmarl.rl.options import OptionEnv

    if steps < 1:
        raise InputError(f"must be >= 1, got {steps}", field="steps")
    MaskablePPO = require_maskable_ppo()  # noqa: N806 (a class)
    torch = require_torch()
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.utils import set_random_seed

    out_dir = output_folder(out)
    config = config.absolute()
    set_random_seed(seed)
    # the secure distance shapes the shielded learner; an unshielded one gets the env's reward
    option_env = OptionEnv(config, live=live, shaping="secure" if config.shield else "env")
    env = Monitor(option_env)
    env.reset(seed=seed)
    params = dict(OPTION_HYPERPARAMETERS)
    params.update(hyperparameters or {})
    model = MaskablePPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **params)
    model.set_logger(configure(str(out_dir / "logs"), ["csv"]))
    per = option_env.layer.segment_steps
    decisions = max(1, steps // per)
    curve_freq = steps // 5 if eval_freq is None else eval_freq
    rows: list[dict[str, float]] = []
    curve_path = out_dir / "learning_curve.csv"

    def write_curve() -> None:
        with atomic_path(curve_path) as tmp, tmp.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(CURVE_FIELDS))
            writer.writeheader()
            writer.writerows(rows)

    class Curve(BaseCallback):
        """Score the deterministic policy every ``curve_freq`` environment steps."""

        def __init__(self) -> None:
            super().__init__()
            self.next = 0

        def _on_step(self) -> bool:
            if curve_freq and option_env.env_steps >= self.next:
                rows.append(
                    _curve(self.model, config, seed, eval_episodes, option_env.env_steps, live)
                )
                write_curve()
                self.next = option_env.env_steps + curve_freq
            return option_env.env_steps < steps  # the budget, exactly (not a rollout multiple)

    name = label or ("options+shield" if config.shield else "options")
    bar = Progress(f"train {name}", steps, unit="steps", enabled=progress_bar)
    ticks = progress_callback(bar, count=lambda: option_env.env_steps)
    started = time.perf_counter()
    # the callback stops collecting at the budget; the last, partial rollout is not trained on
    try:
        model.learn(
            total_timesteps=decisions + int(params["n_steps"]),
            callback=CallbackList([Curve(), ticks]),
        )
    finally:
        bar.close()
    seconds = time.perf_counter() - started
    if curve_freq and (not rows or rows[-1]["steps"] < option_env.env_steps):
        rows.append(_curve(model, config, seed, eval_episodes, option_env.env_steps, live))
        write_curve()
    model_path = out_dir / "model.zip"
    with atomic_path(model_path, suffix=".zip") as tmp:
        model.save(str(tmp))
    env_steps = int(option_env.env_steps)
    env.close()

    import sb3_contrib
    import stable_baselines3

    record = {
        "format": TRAIN_FORMAT,
        "label": name,
        "algo": "maskable_ppo",
        "steps": int(steps),
        "env_steps": env_steps,
        "decisions": int(model.num_timesteps),
        "seed": int(seed),
        "controller": "options",
        "options": {
            "segment_steps": int(per),
            "mask": "secure+live"
            if option_env.layer.live
            else ("secure" if config.shield else "moves"),
            "live": bool(option_env.layer.live),
            "shaping": option_env.shaping,
            "end_when_violated": option_env.end_when_violated,
        },
        "env": config.to_dict(),
        "hyperparameters": params,
        "seconds": round(seconds, 3),
        "torch_threads": int(torch.get_num_threads()),
        "versions": {
            "stable_baselines3": stable_baselines3.__version__,
            "sb3_contrib": sb3_contrib.__version__,
            "torch": torch.__version__,
        },
        "model": model_path.name,
        "learning_curve": curve_path.name if curve_freq else None,
    }
    with atomic_path(out_dir / "train.json") as tmp:
        tmp.write_text(json.dumps(record, indent=2) + "\n")
    return TrainResult(out=out_dir, model_path=model_path, record=record, seconds=seconds)

"""PPO-Lagrangian on the security / safety cost, and plain PPO through the same code path.

Constrained RL (Altman 1999) in the Safety-Gymnasium convention: maximise the expected return
``J_R(pi)`` subject to the expected episode cost ``J_C(pi) <= d`` (the *cost limit*).  The
Lagrangian relaxation ``max_pi min_{lambda >= 0} J_R(pi) - lambda (J_C(pi) - d)`` is solved as
in Ray, Achiam and Amodei (2019, "Benchmarking Safe Exploration in Deep RL", the PPO-Lagrangian
baseline of Safety Gym):

* the policy step is PPO (stable-baselines3) on the per-step reward ``r_t - lambda c_t``, with
  ``lambda`` held fixed during a rollout;
* after every rollout, **dual ascent** on the episode costs ``J_C^(k)`` of the episodes that
  ended in it (:class:`DualAscent`)::

      lambda <- max(0, lambda + lr_lambda * (mean_k J_C^(k) - d))

  so ``lambda`` grows while the mean episode cost is above the limit and shrinks (to 0 at
  least) while it is below; a rollout in which no episode ended leaves ``lambda`` unchanged.

Defaults (:data:`COST_LIMIT`, :data:`LAMBDA_LR`, ``lambda_0 = 0``): ``d = 1`` cost unit per
episode of 480 control periods (a secure run has cost 0; one period with a drone's Type-B check
failing costs 1, so the limit tolerates about one such period), ``lr_lambda = 0.05`` per cost
unit, so a policy that violates Type-B for 20 periods per episode raises ``lambda`` by about 1
per rollout.

**The cost** of a step (:func:`step_cost`): the environment's cost channel
``infos[agent]["cost"]`` summed over the drones when the environment has one; otherwise, from
the intruder wrapper's flags and the drones' regions, per drone: ``type_b`` 1 while its Type-B
check fails, ``type_a`` 1 at the step its Type-A copy set becomes empty, ``obstacle`` 1 while it
is in a region labelled ``obs``.  Parts are reported by name in ``info["cost_parts"]``.

**The reward** is the environment's (``EnvConfig.reward``); ``"acceptance"`` is the
accepting-frontier reward of LTL-constrained RL: the bonus is paid on the transitions at which
one run of the task automaton visits its accepting set once more than any run before
(``envs/rewards.py``), nothing else but the obstacle and invalid-move penalties.

:func:`train_ppo_cost` trains either learner (``lagrangian=False``: plain PPO, ``lambda = 0``
throughout, the cost only logged) and writes ``model.zip``, ``train.json`` (with the ``lambda``
and mean episode-cost trace per rollout) and ``learning_curve.csv``; the model is evaluated like
any centralized SB3 model (:class:`secmarl.rl.policies.SB3Policy`).

Examples
--------
>>> dual = DualAscent(cost_limit=1.0, lr=0.5)
>>> dual.update([3.0, 5.0])  # mean 4 > 1: lambda = 0 + 0.5 * 3
1.5
>>> dual.update([0.0])       # mean 0 < 1: lambda = 1.5 - 0.5
1.0
>>> dual.update([])          # no episode ended: unchanged
1.0
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np

from secmarl.errors import InputError

__all__ = [
    "COST_LIMIT",
    "LAMBDA_LR",
    "COST_PARTS",
    "DualAscent",
    "CostLagrangianWrapper",
    "step_cost",
    "train_ppo_cost",
]

#: Default cost limit ``d`` (cost units per episode).
COST_LIMIT = 1.0
#: Default dual step size ``lr_lambda``.
LAMBDA_LR = 0.05
#: The named parts of the fallback cost (:func:`step_cost`).
COST_PARTS = ("type_a", "type_b", "obstacle")
OBSTACLE_LABEL = "obs"


@dataclass
class DualAscent:
    """The Lagrange multiplier and its projected dual-ascent update (module docstring).

    Attributes
    ----------
    cost_limit : float
        ``d``, the allowed expected episode cost.
    lr : float
        ``lr_lambda``, the step size.
    lam : float
        The current multiplier (``>= 0``).
    history : list of (float, float)
        ``(mean episode cost, lambda after the update)`` of every update with episodes.
    """

    cost_limit: float = COST_LIMIT
    lr: float = LAMBDA_LR
    lam: float = 0.0
    history: list[tuple[float, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        for name in ("cost_limit", "lr", "lam"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0:
                raise InputError(f"must be a finite number >= 0, got {value!r}", field=name)

    def update(self, episode_costs: Sequence[float]) -> float:
        """``lambda <- max(0, lambda + lr (mean(episode_costs) - d))``; the new ``lambda``."""
        if len(episode_costs) == 0:
            return self.lam
        mean = float(np.mean(np.asarray(episode_costs, dtype=float)))
        self.lam = max(0.0, self.lam + self.lr * (mean - self.cost_limit))
        self.history.append((mean, self.lam))
        return self.lam


def step_cost(
    infos: Mapping[str, Mapping[str, Any]], previous: Mapping[str, Mapping[str, Any]] | None
) -> tuple[float, dict[str, float]]:
    """The cost of one step, summed over the drones, and its named parts.

    Parameters
    ----------
    infos
        The parallel environment's ``infos`` after the step.
    previous
        Its ``infos`` before the step (for the Type-A transition; ``None`` at the first step).

    Returns
    -------
    cost : float
    parts : dict of str to float
        ``{"env": c}`` with the environment's cost channel, else :data:`COST_PARTS`.
    """
    if infos and all("cost" in info for info in infos.values()):
        c = float(sum(float(info["cost"]) for info in infos.values()))
        return c, {"env": c}
    parts = dict.fromkeys(COST_PARTS, 0.0)
    for agent, info in infos.items():
        intr = info.get("intruder") or {}
        if intr and not intr.get("type_b_ok", True):
            parts["type_b"] += 1.0
        before = (previous or {}).get(agent, {}).get("intruder") or {}
        if before.get("type_a_ok", True) and not intr.get("type_a_ok", True):
            parts["type_a"] += 1.0
        if OBSTACLE_LABEL in info.get("labels", ()):
            parts["obstacle"] += 1.0
    return float(sum(parts.values())), parts


class CostLagrangianWrapper(gymnasium.Wrapper):
    """Reward ``r - lambda c`` over a :class:`~secmarl.rl.centralized.CentralizedEnv`.

    ``info["cost"]``, ``info["cost_parts"]`` and ``info["reward"]`` (the unpenalised reward) are
    added at every step; the cost of every finished episode is appended to
    :attr:`episode_costs` (the dual update drains it).
    """

    def __init__(self, env: Any, dual: DualAscent) -> None:
        super().__init__(env)
        self.dual = dual
        self.episode_costs: list[float] = []
        self._cost = 0.0
        self._infos: Mapping[str, Any] | None = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._cost = 0.0
        self._infos = getattr(self.env, "last_infos", None)
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        agents = info.get("agents", {})
        cost, parts = step_cost(agents, self._infos)
        self._infos = agents
        self._cost += cost
        info = dict(info, cost=cost, cost_parts=parts, reward=float(reward))
        if terminated or truncated:
            self.episode_costs.append(self._cost)
        return obs, float(reward) - self.dual.lam * cost, terminated, truncated, info


def _curve_row(model: Any, config: Any, seed: int, episodes: int, laps: int) -> dict[str, float]:
    from secmarl.rl.centralized import CentralizedEnv
    from secmarl.rl.curve import curve_point
    from secmarl.rl.factory import make_parallel_env, scenario_and_wts
    from secmarl.rl.policies import SB3Policy

    scenario, wts = scenario_and_wts(config.scenario)
    env = make_parallel_env(config.with_(security_penalty=0.0))
    try:
        return curve_point(
            env,
            SB3Policy(model, CentralizedEnv(env), name="curve"),
            scenario,
            wts=wts,
            scenario_ref=config.scenario,
            seed=seed,
            episodes=episodes,
            steps=model.num_timesteps,
            lasso=False,
            laps=laps,
        )
    finally:
        env.close()


def train_ppo_cost(
    config: Any,
    *,
    steps: int,
    seed: int = 0,
    out: str | os.PathLike,
    lagrangian: bool = True,
    cost_limit: float = COST_LIMIT,
    lambda_lr: float = LAMBDA_LR,
    curve_points: int = 20,
    curve_episodes: int = 1,
    laps: int = 2,
    hyperparameters: Mapping[str, Any] | None = None,
    progress_bar: bool = True,
    label: str | None = None,
) -> dict[str, Any]:
    """Train centralized PPO (``lagrangian``: PPO-Lagrangian) for ``steps`` environment steps.

    Parameters
    ----------
    config
        The environment (:class:`secmarl.rl.factory.EnvConfig`).
    steps
        Budget in environment steps (control periods).
    seed
        Seed of the model, the environment and the learning-curve episodes.
    out
        Output folder (created).
    lagrangian
        Update ``lambda`` by dual ascent (else it stays 0: plain PPO, cost logged).
    cost_limit, lambda_lr
        ``d`` and ``lr_lambda`` of :class:`DualAscent`.
    curve_points
        Learning-curve points (evenly spaced in steps, the first at step 0).
    curve_episodes
        Episodes per learning-curve point.
    laps
        The verifier's lap threshold ``K`` of ``task`` in the curve.
    hyperparameters
        Overrides of :func:`secmarl.rl.algos.default_hyperparameters` for PPO.
    progress_bar
        Report the training progress with an ETA on stderr.
    label
        Name of the run (default ``ppo-lag`` or ``ppo``).

    Returns
    -------
    dict
        The ``train.json`` record (``curve`` is the list of learning-curve rows, ``dual`` the
        ``lambda`` trace), also written to ``out``.
    """
    from secmarl.rl._deps import require_sb3, require_torch
    from secmarl.rl.algos import default_hyperparameters
    from secmarl.rl.factory import make_centralized_env
    from secmarl.rl.progress import progress_callback, training_total
    from secmarl.rl.records import TRAIN_FORMAT, output_folder
    from secmarl.util.atomic import atomic_path
    from secmarl.util.progress import Progress

    if steps < 1:
        raise InputError(f"must be >= 1, got {steps}", field="steps")
    if curve_points < 0:
        raise InputError(f"must be >= 0, got {curve_points}", field="curve_points")
    sb3 = require_sb3()
    torch = require_torch()
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.utils import set_random_seed

    out_dir = output_folder(out)
    config = config.absolute()
    set_random_seed(seed)
    dual = DualAscent(cost_limit=cost_limit, lr=lambda_lr)
    wrapper = CostLagrangianWrapper(make_centralized_env(config), dual)
    env = Monitor(wrapper)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    params = default_hyperparameters("ppo", steps)
    params.update(dict(hyperparameters or {}))
    model = sb3.PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **params)
    model.set_logger(configure(str(out_dir / "logs"), ["csv"]))
    every = max(1, steps // max(1, curve_points - 1)) if curve_points else 0
    rows: list[dict[str, float]] = []
    trace: list[dict[str, float]] = []

    class Dual(BaseCallback):
        """Learning-curve points every ``every`` steps; the dual update after each rollout."""

        def __init__(self) -> None:
            super().__init__()
            self.next = 0

        def _point(self) -> None:
            rows.append(_curve_row(self.model, config, seed, curve_episodes, laps))
            self.next = self.num_timesteps + every

        def _on_training_start(self) -> None:
            if every:
                self._point()

        def _on_step(self) -> bool:
            if every and self.num_timesteps >= self.next:
                self._point()
            return True

        def _on_rollout_end(self) -> None:
            costs, wrapper.episode_costs = wrapper.episode_costs, []
            if lagrangian:
                dual.update(costs)
            mean = float(np.mean(costs)) if costs else float("nan")
            trace.append({"steps": int(self.num_timesteps), "cost": mean, "lambda": dual.lam})
            self.logger.record("lagrangian/lambda", dual.lam)
            self.logger.record("lagrangian/episode_cost", mean)

    name = label or ("ppo-lag" if lagrangian else "ppo")
    bar = Progress(
        f"train {name}", training_total("ppo", steps, params), unit="steps", enabled=progress_bar
    )
    started = time.process_time()
    try:
        model.learn(total_timesteps=steps, callback=CallbackList([Dual(), progress_callback(bar)]))
    finally:
        bar.close()
    if every and (not rows or rows[-1]["steps"] < model.num_timesteps):
        rows.append(_curve_row(model, config, seed, curve_episodes, laps))
    cpu = time.process_time() - started
    model_path = out_dir / "model.zip"
    with atomic_path(model_path, suffix=".zip") as tmp:
        model.save(str(tmp))
    env.close()
    import stable_baselines3

    record = {
        "format": TRAIN_FORMAT,
        "label": name,
        "algo": "ppo",
        "controller": "centralized",
        "steps": int(steps),
        "env_steps": int(model.num_timesteps),
        "seed": int(seed),
        "env": config.to_dict(),
        "hyperparameters": params,
        "lagrangian": {
            "enabled": bool(lagrangian),
            "cost_limit": float(cost_limit),
            "lambda_lr": float(lambda_lr),
            "rule": "lambda <- max(0, lambda + lambda_lr * (mean episode cost - cost_limit))",
        },
        "dual": trace,
        "cpu_seconds": round(cpu, 3),
        "torch_threads": int(torch.get_num_threads()),
        "versions": {
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
        },
        "model": model_path.name,
        "curve": rows,
    }
    with atomic_path(out_dir / "train.json") as tmp:
        tmp.write_text(json.dumps(record, indent=2, allow_nan=True) + "\n")
    return record

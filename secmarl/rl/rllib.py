"""Multi-agent PPO with one shared policy on Ray RLlib (extra ``rllib``), and its evaluation.

``secmarl rl train --engine rllib`` trains every drone with one RLlib policy (``"shared"``) on
the environment of :func:`secmarl.rl.factory.make_parallel_env` through RLlib's PettingZoo
wrapper ``ParallelPettingZooEnv`` (which resets the environment to read ``agents``, takes
``(observations, infos)`` from ``reset`` and adds ``"__all__"`` to the termination and
truncation dicts; ``secure_drones_v0`` follows the parallel API, so nothing needs patching).
Sampling runs in ``num_env_runners`` Ray actors (0: in the driver).  Without ``address`` a local
Ray instance is started; to use a cluster, start it with ``ray start --head`` (and ``ray start
--address=HEAD:6379`` on the other machines) and pass ``address="auto"`` (on the head) or
``"ray://HEAD:10001"`` (Ray Client).

Writes into ``out``: ``checkpoint/`` (``Algorithm.save``) and ``train.json`` (``engine:
"rllib"``, ``controller: "shared"``, the environment config, versions, wall time).  The
checkpoint folder is a ``--policy`` for ``secmarl rl eval`` (:class:`RLlibPolicy` loads the
shared RLModule and acts with the mean of its action distribution, unsquashed to the input box
as RLlib's ``normalize_actions`` does).

Batch scoring of many logs (``secmarl verify --jobs``) stays on one machine: the verifier is
single-process NumPy per log.  If the log count outgrows a machine, the same per-log function
maps over a Ray cluster unchanged (``ray.remote(verify)`` over the file list, one task per log,
results gathered with ``ray.get``); nothing in the verifier depends on shared state.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from secmarl.errors import BackendUnavailableError, InputError

__all__ = ["train_rllib", "RLlibPolicy", "is_rllib_checkpoint", "ENV_NAME"]

ENV_NAME = "secmarl_secure_drones"
HINT = "install the RLlib extra: pip install 'secmarl[rllib]' (see docs/rl.md)"


def _ray() -> Any:
    try:
        import ray
        from ray.rllib.algorithms.ppo import PPOConfig  # noqa: F401
    except ImportError as err:
        raise BackendUnavailableError(f"ray[rllib] is not installed; {HINT}") from err
    return ray


def _env_creator(env_config: Mapping[str, Any]) -> Any:
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from secmarl.rl._deps import require_torch
    from secmarl.rl.factory import EnvConfig, make_parallel_env

    require_torch()  # one torch thread in every env runner too
    return ParallelPettingZooEnv(make_parallel_env(EnvConfig.from_dict(dict(env_config))))


def _shared(agent_id: Any, *args: Any, **kwargs: Any) -> str:
    return "shared"


def train_rllib(
    config: Any,
    *,
    steps: int,
    seed: int = 0,
    out: str | Path = "rl_runs/rllib_ppo",
    num_env_runners: int = 0,
    address: str | None = None,
    hyperparameters: Mapping[str, Any] | None = None,
    progress_bar: bool = False,
) -> Path:
    """Train shared-policy multi-agent PPO until ``steps`` environment steps were sampled.

    Parameters
    ----------
    config : EnvConfig
    steps
        Environment steps (every ``algo.train()`` iteration samples
        ``train_batch_size_per_learner`` agent steps; at least one iteration runs).
    seed
        RLlib's ``debugging(seed=...)``.
    out
        Output folder.
    num_env_runners
        Ray actors sampling the environment (0: the driver samples).
    address
        Ray cluster address (``None``: start a local instance; ``"auto"``: the cluster started
        by ``ray start --head`` on this machine).
    hyperparameters
        Overrides for ``PPOConfig.training`` (default: batch ``min(4000, steps)``, minibatch
        ``min(128, batch)``, 10 epochs).
    progress_bar
        Report the sampled steps after every iteration, with an ETA, on stderr
        (:mod:`secmarl.util.progress`).

    Returns
    -------
    Path
        The checkpoint folder (a ``--policy`` for ``secmarl rl eval``).
    """
    ray = _ray()
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    from secmarl.rl._deps import require_torch

    if steps < 1:
        raise InputError(f"must be >= 1, got {steps}", field="steps")
    if num_env_runners < 0:
        raise InputError(f"must be >= 0, got {num_env_runners}", field="num_env_runners")
    torch = require_torch()
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    batch = int(min(4000, max(32, steps)))
    params = {"train_batch_size_per_learner": batch, "minibatch_size": min(128, batch)}
    params["num_epochs"] = 10
    params.update(dict(hyperparameters or {}))
    started = time.perf_counter()
    own = not ray.is_initialized()
    if own:
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address is None:
            kwargs["num_cpus"] = max(1, num_env_runners + 1)
        ray.init(address=address, **kwargs)
    try:
        register_env(ENV_NAME, _env_creator)
        algo_config = (
            PPOConfig()
            .environment(ENV_NAME, env_config=config.to_dict())
            .framework("torch")
            .env_runners(num_env_runners=int(num_env_runners))
            .multi_agent(policies={"shared"}, policy_mapping_fn=_shared)
            .training(**params)
            .debugging(seed=int(seed))
        )
        algo = algo_config.build_algo()
        sampled, iterations = 0, 0
        from secmarl.util.progress import Progress

        with Progress("train rllib ppo", steps, unit="steps", enabled=progress_bar) as bar:
            bar.update(0)
            while sampled < steps or iterations == 0:
                result = algo.train()
                iterations += 1
                sampled = int(result.get("num_env_steps_sampled_lifetime", sampled + batch))
                bar.update(sampled)
        checkpoint = out_dir / "checkpoint"
        algo.save(str(checkpoint.resolve()))
        algo.stop()
    finally:
        if own:
            ray.shutdown()
    seconds = time.perf_counter() - started
    record = {
        "format": "secmarl.rl-train/1",
        "label": "rllib-ppo-shared",
        "algo": "ppo",
        "engine": "rllib",
        "controller": "shared",
        "steps": int(steps),
        "sampled_steps": int(sampled),
        "iterations": iterations,
        "seed": int(seed),
        "env": config.to_dict(),
        "hyperparameters": params,
        "num_env_runners": int(num_env_runners),
        "address": address,
        "normalize_actions": bool(algo_config.normalize_actions),
        "seconds": round(seconds, 3),
        "torch_threads": int(torch.get_num_threads()),
        "versions": {"ray": ray.__version__, "torch": torch.__version__},
        "model": "checkpoint",
    }
    from secmarl.util.atomic import atomic_path

    with atomic_path(out_dir / "train.json") as tmp:
        tmp.write_text(json.dumps(record, indent=2) + "\n")
    return checkpoint


def is_rllib_checkpoint(path: str | Path) -> bool:
    """Whether ``path`` is a checkpoint folder written by :func:`train_rllib`."""
    p = Path(path)
    return p.is_dir() and (p / "rllib_checkpoint.json").is_file()


class RLlibPolicy:
    """The shared RLModule of an RLlib checkpoint acting for every drone (deterministic).

    Parameters
    ----------
    checkpoint
        The checkpoint folder.
    parallel_env
        The evaluation environment (action boxes, agents).
    normalize_actions
        The checkpoint's policy outputs normalized actions (RLlib's default), unsquashed to
        each drone's box here.
    """

    def __init__(
        self, checkpoint: str | Path, parallel_env: Any, *, normalize_actions: bool = True
    ) -> None:
        _ray()
        from ray.rllib.core.rl_module import RLModule

        from secmarl.rl._deps import require_torch

        self._torch = require_torch()
        where = Path(checkpoint) / "learner_group" / "learner" / "rl_module" / "shared"
        if not where.is_dir():
            raise InputError("no shared RLModule in this checkpoint", file=str(checkpoint))
        self.module = RLModule.from_checkpoint(where)
        self.name = "rllib"
        self.agents = tuple(parallel_env.possible_agents)
        self.spaces = {a: parallel_env.action_space(a) for a in self.agents}
        self.normalize_actions = bool(normalize_actions)

    def reset(self, seed: int | None = None) -> None:
        return None

    def __call__(
        self, observations: Mapping[str, Any], infos: Mapping[str, Any]
    ) -> dict[str, np.ndarray]:
        agents = [a for a in self.agents if a in observations]
        obs = np.stack([np.asarray(observations[a], dtype=np.float32) for a in agents])
        with self._torch.no_grad():
            out = self.module.forward_inference({"obs": self._torch.as_tensor(obs)})
        dist = out["action_dist_inputs"].numpy()
        actions = {}
        for k, a in enumerate(agents):
            space = self.spaces[a]
            mean = dist[k, : space.shape[0]]
            if self.normalize_actions:
                mean = space.low + (np.clip(mean, -1.0, 1.0) + 1.0) * 0.5 * (space.high - space.low)
            actions[a] = np.clip(mean, space.low, space.high).astype(space.dtype)
        return actions

"""A trained BenchMARL policy as a secmarl policy, scored by the verifier on randomised starts.

:class:`BenchMARLPolicy` wraps the policy module of a BenchMARL experiment in the interface of
:mod:`secmarl.rl.policies` (``actions = policy(observations, infos)``, ``reset(seed)``):
observations of the raw PettingZoo environment are stacked per agent group, as TorchRL's
``PettingZooWrapper`` stacks them, and the module acts deterministically (BenchMARL's
evaluation mode: the mode of the action distribution, no exploration noise).
:meth:`BenchMARLPolicy.load` restores it from the checkpoint of a run of
:func:`~secmarl.rl.marl.train.train_benchmarl` (BenchMARL's ``Experiment.reload_from_file``,
loggers off).

:func:`evaluate_benchmarl` runs ``episodes`` episodes with seeds ``seed, seed + 1, ...`` in the
run's environment (:func:`~secmarl.rl.marl.env.make_env` with the recorded options, optionally
changed, e.g. ``split="test"``): each ``reset(seed)`` draws the start (the tasks' default
``random_start=True``) and the noise.  Every episode is logged in the ``secmarl.rollout/1``
format and verified by :func:`secmarl.verify.verify` against the scenario the episode flew in
(:func:`secmarl.rl.evaluate.run_episode` and :func:`~secmarl.rl.evaluate.score_episode`, as
``secmarl rl eval`` does), with ``lasso=False`` since the environment is noisy.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from secmarl.errors import InputError
from secmarl.rl.marl._deps import require_benchmarl

__all__ = ["BenchMARLPolicy", "evaluate_benchmarl"]


class BenchMARLPolicy:
    """A BenchMARL policy module acting for every agent of its groups.

    Parameters
    ----------
    module
        The experiment's policy (``Experiment.policy``, a TensorDict module reading
        ``(group, "observation")`` and writing ``(group, "action")``).
    group_map
        Agent groups, ``{"drone": ["drone_1", "drone_2"]}``.
    name
        Label in tables and rollout file names.
    """

    def __init__(
        self, module: Any, group_map: Mapping[str, list[str]], *, name: str = "benchmarl"
    ) -> None:
        require_benchmarl()
        import torch

        self._torch = torch
        self.module = module
        self.group_map = {g: list(a) for g, a in group_map.items()}
        self.name = name

    @classmethod
    def load(cls, run: str | Path, *, name: str | None = None) -> BenchMARLPolicy:
        """The policy of a :func:`~secmarl.rl.marl.train.train_benchmarl` run folder."""
        require_benchmarl()
        from benchmarl.experiment import Experiment

        from secmarl.rl.marl.record import read_run

        folder = Path(run)
        record = read_run(folder)
        if not record.get("policy"):
            raise InputError("the run has no checkpoint", file=str(folder), field="policy")
        checkpoint = folder / record["policy"]
        if not checkpoint.is_file():
            raise InputError("checkpoint not found", file=str(checkpoint), field="policy")
        patch = {"loggers": [], "create_json": False, "evaluation": False}
        experiment = Experiment.reload_from_file(str(checkpoint), experiment_patch=patch)
        policy = cls(experiment.policy, experiment.group_map, name=name or record["algorithm"])
        experiment.close()
        return policy

    def reset(self, seed: int | None = None) -> None:
        return None

    def __call__(
        self, observations: Mapping[str, Any], infos: Mapping[str, Any]
    ) -> dict[str, np.ndarray]:
        from tensordict import TensorDict
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        torch = self._torch
        groups = {}
        for group, agents in self.group_map.items():
            obs = np.stack([np.asarray(observations[a], dtype=np.float32) for a in agents])
            groups[group] = TensorDict(
                {"observation": torch.as_tensor(obs)}, batch_size=[len(agents)]
            )
        td = TensorDict(groups, batch_size=[])
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            td = self.module(td)
        actions = {}
        for group, agents in self.group_map.items():
            act = td.get((group, "action")).numpy()
            for k, agent in enumerate(agents):
                actions[agent] = act[k].astype(np.float32)
        return actions


def _scenario_and_wts(env: Any) -> tuple[Any, Any]:
    base = env.unwrapped
    return base.scenario, getattr(base, "wts", None)


def evaluate_benchmarl(
    run: str | Path,
    *,
    episodes: int,
    seed: int = 0,
    rollout_dir: str | Path | None = None,
    laps: int = 2,
    policy: BenchMARLPolicy | None = None,
    **env_options: Any,
) -> dict[str, Any]:
    """Score the run's trained policy on ``episodes`` randomised starts with the verifier.

    Parameters
    ----------
    run
        A :func:`~secmarl.rl.marl.train.train_benchmarl` output folder.
    episodes
        Number of episodes (seeds ``seed .. seed + episodes - 1``).
    seed
        The first episode's seed.
    rollout_dir
        Keep the rollouts there as ``<algorithm>-<seed>.jsonl`` (default: a temporary folder).
    laps
        The lap threshold ``K`` of the verifier's ``task`` verdict.
    policy
        An already loaded policy (default: :meth:`BenchMARLPolicy.load` of ``run``).
    **env_options
        Override the run's recorded environment options (e.g. ``split="test", layout=3``).

    Returns
    -------
    dict
        :func:`secmarl.rl.evaluate.summarize` of the episodes (``task_rate``, ``type_a_rate``,
        ``type_b_rate``, ``secure_task_rate``, ``laps``, ``return``, ... with 95% intervals),
        plus ``cost`` (mean episode cost summed over the drones, ``None`` without a cost
        channel), ``task``, ``algorithm``, ``options`` and ``per_episode``: one dict per episode
        with its ``seed``, the verifier's ``task``, ``type_a``, ``type_b``, ``valid``,
        ``ltl3``, ``laps`` and the episode's ``return`` and ``cost``.
    """
    import tempfile

    from secmarl.rl.evaluate import run_episode, score_episode, summarize
    from secmarl.rl.marl.env import make_env
    from secmarl.rl.marl.record import read_run

    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise InputError(f"must be an integer >= 1, got {episodes!r}", field="episodes")
    record = read_run(run)
    options = {**record.get("options", {}), **env_options}
    policy = policy if policy is not None else BenchMARLPolicy.load(run)
    env = make_env(record["task"], **options)
    tmp = tempfile.TemporaryDirectory(prefix="secmarl-marl-") if rollout_dir is None else None
    folder = Path(tmp.name if tmp is not None else rollout_dir)
    folder.mkdir(parents=True, exist_ok=True)
    scores, costs = [], []
    try:
        for k in range(episodes):
            s = int(seed) + k
            log = run_episode(env, policy, s, lasso=False)
            scenario, wts = _scenario_and_wts(env)
            scores.append(
                score_episode(
                    log,
                    scenario,
                    security=scenario.task.security,
                    rollout_path=folder / f"{policy.name}-{s}.jsonl",
                    wts=wts,
                    scenario_ref=record["task"],
                    metadata={"policy": policy.name, "task": record["task"]},
                    laps=laps,
                )
            )
            episode_cost = getattr(env, "episode_cost", None)
            costs.append(None if episode_cost is None else float(sum(episode_cost.values())))
    finally:
        env.close()
        if tmp is not None:
            tmp.cleanup()
    summary = summarize(scores)
    summary["cost"] = None if None in costs else float(np.mean(costs))
    summary["task"], summary["algorithm"] = record["task"], record["algorithm"]
    summary["options"] = options
    summary["per_episode"] = [
        {
            "seed": sc.seed,
            "task": sc.task,
            "type_a": sc.type_a,
            "type_b": sc.type_b,
            "valid": sc.valid,
            "ltl3": sc.ltl3,
            "laps": sc.laps,
            "return": sc.ret,
            "cost": c,
        }
        for sc, c in zip(scores, costs, strict=True)
    ]
    from secmarl.rl.evaluate import json_safe

    return json_safe(summary)

"""Episodes of the drone environment in the verifier's rollout format (``secmarl.rollout/1``).

Every policy, the reference planner or a learned one, can be checked by ``secmarl verify`` once
its episode is written with :func:`secmarl.verify.write_rollout`:

* :class:`RolloutRecorder` wraps a parallel environment and keeps the states (from
  ``infos[agent]["x"]``), the applied inputs (``infos[agent]["u"]``) and the times;
  :meth:`RolloutRecorder.write` writes them;
* :func:`record_episode` runs one episode of a policy in an environment and writes it.

One record per sample ``t_k = k dt``: the states ``x_k`` and the input ``u_k`` held on
``[t_k, t_{k+1})``.  The last sample of an episode has no input of its own; its record repeats
the last applied one (the header's ``last_input`` says so).  ``loop`` (a lasso) comes from the
policy when it knows that it repeats itself (:meth:`SecurePlannerPolicy.lasso_loop`).

When the environment reports the cost channel (``infos[agent]["cost"]``,
:mod:`secmarl.envs.cost`), the episode keeps it too (:attr:`Episode.costs`,
:attr:`Episode.cost_parts`) and the header gains ``cost`` (per agent, the episode's sum) and
``cost_parts`` (per part, per agent); the records themselves are unchanged.

The header's ``scenario`` is the packaged name for packaged scenarios and the absolute file path
otherwise.

Examples
--------
>>> import os, tempfile
>>> from secmarl.envs import secure_drones_v0
>>> from secmarl.envs.reference import SecurePlannerPolicy
>>> env = secure_drones_v0.parallel_env(max_cycles=30)
>>> path = os.path.join(tempfile.mkdtemp(), "episode.jsonl")
>>> ep = record_episode(env, SecurePlannerPolicy("two_drones"), path, seed=0)
>>> ep.x.shape
(31, 2, 2)
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

__all__ = ["RolloutRecorder", "Episode", "record_episode", "scenario_reference"]


def scenario_reference(scenario: Any) -> str:
    """How a rollout header names ``scenario``: packaged name, else absolute path, else name."""
    from secmarl.scenario import packaged_scenarios

    path = getattr(scenario, "path", None)
    if path is not None:
        path = Path(path)
        import importlib.resources

        root = Path(str(importlib.resources.files("secmarl.envs.scenarios")))
        if path.parent.resolve() == root.resolve() and path.stem in packaged_scenarios():
            return path.stem
        return str(path.resolve())
    return str(scenario.name)


@dataclass(frozen=True, eq=False)
class Episode:
    """A recorded episode.

    Attributes
    ----------
    t : ndarray, shape (T,)
    x : ndarray, shape (T, M, n)
    u : ndarray, shape (T, M, m)
        ``u[-1]`` repeats ``u[-2]`` (the last sample has no input of its own).
    loop : int or None
        Lasso loop record.
    rewards : ndarray, shape (T - 1, M)
    terminated, truncated : bool
    infos : dict
        The last ``infos``.
    path : str or None
        Where it was written.
    costs : ndarray, shape (T - 1, M), or None
        ``infos[agent]["cost"]`` of every step (``None`` without the cost channel).
    cost_parts : dict of str to ndarray of shape (T - 1, M), or None
        ``infos[agent]["cost_parts"]`` of every step, per part.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    loop: int | None
    rewards: np.ndarray
    terminated: bool
    truncated: bool
    infos: dict = field(repr=False)
    path: str | None = None
    costs: np.ndarray | None = field(default=None, repr=False)
    cost_parts: dict | None = field(default=None, repr=False)


class RolloutRecorder(BaseParallelWrapper):
    """Keep the samples of the current episode of a parallel drone environment.

    Parameters
    ----------
    env : ParallelEnv
        ``secure_drones_v0`` (possibly wrapped): ``infos[agent]`` must hold ``"x"`` (and ``"u"``
        after a step).
    """

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        self._agents = tuple(env.possible_agents)
        self.dt = float(env.unwrapped.dt)
        self._t: list[float] = []
        self._x: list[np.ndarray] = []
        self._u: list[np.ndarray] = []
        self._r: list[np.ndarray] = []
        self._c: list[np.ndarray] = []
        self._parts: list[dict[str, np.ndarray]] = []
        self.terminated = False
        self.truncated = False
        self.last_infos: dict = {}

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        self._t, self._x, self._u, self._r = [], [], [], []
        self._c, self._parts = [], []
        self.terminated = self.truncated = False
        self._append(infos)
        return observations, infos

    def step(self, actions):
        observations, rewards, terms, truncs, infos = self.env.step(actions)
        if infos:
            self._u.append(np.stack([np.asarray(infos[a]["u"], dtype=float) for a in self._agents]))
            self._r.append(np.array([float(rewards.get(a, 0.0)) for a in self._agents]))
            if all("cost" in infos[a] for a in self._agents):
                self._c.append(np.array([float(infos[a]["cost"]) for a in self._agents]))
                parts = infos[self._agents[0]]["cost_parts"]
                self._parts.append(
                    {
                        p: np.array([float(infos[a]["cost_parts"][p]) for a in self._agents])
                        for p in parts
                    }
                )
            self._append(infos)
            self.terminated = any(bool(v) for v in terms.values())
            self.truncated = any(bool(v) for v in truncs.values())
        return observations, rewards, terms, truncs, infos

    def _append(self, infos: Mapping[str, Mapping[str, Any]]) -> None:
        self.last_infos = dict(infos)
        first = infos[self._agents[0]]
        self._t.append(float(first.get("t", len(self._t) * self.dt)))
        self._x.append(np.stack([np.asarray(infos[a]["x"], dtype=float) for a in self._agents]))

    def episode(self, loop: int | None = None, path: str | None = None) -> Episode:
        """The samples so far as an :class:`Episode`."""
        if not self._x:
            raise ValueError("nothing recorded: call reset() first")
        x = np.stack(self._x)
        m = self.env.unwrapped.m
        if self._u:
            u = np.concatenate([np.stack(self._u), np.stack(self._u)[-1:]])
        else:
            u = np.zeros((1, len(self._agents), m))
        r = np.stack(self._r) if self._r else np.zeros((0, len(self._agents)))
        costs = parts = None
        if self._c and len(self._c) == len(self._r):
            costs = np.stack(self._c)
            parts = {p: np.stack([step[p] for step in self._parts]) for p in self._parts[0]}
        return Episode(
            np.asarray(self._t),
            x,
            u,
            loop,
            r,
            self.terminated,
            self.truncated,
            self.last_infos,
            path,
            costs,
            parts,
        )

    def write(
        self,
        path: str | os.PathLike,
        *,
        loop: int | None = None,
        metadata: Mapping[str, Any] | None = None,
    ) -> Episode:
        """Write the episode with :func:`secmarl.verify.write_rollout` (atomically)."""
        from secmarl.verify import write_rollout

        ep = self.episode(loop, os.fspath(path))
        base = self.env.unwrapped
        meta = {"env": "secure_drones_v0", "last_input": "repeated"}
        meta.update(
            {
                "process_noise": base.noise.process_noise,
                "input_disturbance": base.noise.input_disturbance,
                "terminated": ep.terminated,
                "truncated": ep.truncated,
            }
        )
        if ep.costs is not None:
            meta["cost"] = ep.costs.sum(axis=0).tolist()
            meta["cost_parts"] = {p: v.sum(axis=0).tolist() for p, v in ep.cost_parts.items()}
        task_id = getattr(base, "task_id", None)
        if task_id is not None:
            meta["task"] = task_id
            meta["task_split"] = getattr(base, "task_split", None)
            meta["task_layout"] = getattr(base, "task_layout", None)
        meta.update(metadata or {})
        write_rollout(
            path,
            scenario=scenario_reference(base.scenario),
            agents=[getattr(base, "scenario_agent_names", {}).get(a, a) for a in self._agents],
            dt=self.dt,
            t=ep.t,
            x=ep.x,
            u=ep.u,
            loop=loop,
            metadata=meta,
        )
        return ep


def record_episode(
    env: Any,
    policy: Callable[[Mapping[str, Any], Mapping[str, Any]], Mapping[str, Any]],
    path: str | os.PathLike | None = None,
    *,
    seed: int | None = None,
    steps: int | None = None,
    options: dict[str, Any] | None = None,
    metadata: Mapping[str, Any] | None = None,
    progress: Callable[[int, int | None], None] | None = None,
) -> Episode:
    """Run ``policy`` for one episode (or ``steps`` periods) and write it to ``path``.

    Parameters
    ----------
    env : ParallelEnv
        A ``secure_drones_v0`` parallel environment (possibly wrapped).
    policy : callable
        ``actions = policy(observations, infos)``; ``policy.reset()`` is called when present
        (``policy.reset(seed=seed)`` when it takes a ``seed``: a randomised plan draws the
        episode's run from it), and ``policy.lasso_loop(n_records)`` gives the loop of an
        episode that was not terminated.
    path : path, optional
        Output rollout; nothing is written when ``None``.
    seed, options
        Passed to ``env.reset``.
    steps : int, optional
        Stop after this many periods (else when the episode ends).
    metadata : mapping, optional
        Extra header keys.
    progress : callable, optional
        Called as ``progress(done, total)`` after every step.

    Returns
    -------
    Episode
    """
    rec = env if isinstance(env, RolloutRecorder) else RolloutRecorder(env)
    observations, infos = rec.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        _reset_policy(policy, seed)
    done = 0
    while rec.agents and (steps is None or done < steps):
        observations, _, terms, truncs, infos = rec.step(policy(observations, infos))
        done += 1
        if progress is not None:
            progress(done, steps)
    loop = None
    lasso = getattr(policy, "lasso_loop", None)
    if lasso is not None and not rec.terminated:
        loop = lasso(done + 1)
    if path is None:
        return rec.episode(loop)
    return rec.write(path, loop=loop, metadata=metadata)


def _reset_policy(policy: Any, seed: int | None) -> None:
    """``policy.reset(seed=seed)`` if its ``reset`` takes a ``seed``, else ``policy.reset()``."""
    import inspect

    try:
        takes_seed = "seed" in inspect.signature(policy.reset).parameters
    except (TypeError, ValueError):  # a builtin without a signature
        takes_seed = False
    if takes_seed:
        policy.reset(seed=seed)
    else:
        policy.reset()

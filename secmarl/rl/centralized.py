"""One gymnasium environment acting for every drone: the centralized controller.

stable-baselines3 trains single-agent gymnasium environments.  secmarl maps the multi-drone
PettingZoo environment to it by the simplest choice that keeps the task intact: one controller
observes every drone and commands every drone at once.  The task is a *global* LTL formula over
all drones (``scan^1 ... transmit^2``) and Type-B security couples the drones, so a centralized
controller is the natural learned counterpart of the centralized planner; parameter sharing would
need each drone to infer its role from its observation.

Layout (fixed by ``possible_agents`` order):

* observation: the concatenation of every agent's flattened observation
  (``gymnasium.spaces.flatten``), ``float32``;
* action: the concatenation of every agent's action; with ``normalize=True`` (the default) each
  component lies in ``[-1, 1]`` and is mapped affinely onto the agent's box (RL libraries assume
  a symmetric action space), otherwise the agents' boxes are concatenated as they are;
* reward: the sum of the agents' rewards (a team reward);
* ``terminated`` when any agent terminates, ``truncated`` when any agent is truncated (and none
  terminated) or no agent is left;
* ``info``: ``{"agents": <the parallel env's infos>, "rewards": {...}, "actions": {...}}``, with
  the actions in the parallel env's own units.

Examples
--------
>>> import numpy as np
>>> from secmarl.envs import secure_drones_v0
>>> env = CentralizedEnv(secure_drones_v0.parallel_env(max_cycles=10))
>>> obs, info = env.reset(seed=0)
>>> obs.shape, env.action_space.shape          # two drones: 2 x 21 observations, 2 x 2 inputs
((42,), (4,))
>>> obs, reward, terminated, truncated, info = env.step(np.ones(4, dtype=np.float32))
>>> info["actions"]["drone_1"]                   # +1 is the top of the input box [-3, 3]
array([3., 3.], dtype=float32)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces

__all__ = ["CentralizedEnv"]


class CentralizedEnv(gymnasium.Env):
    """A gymnasium view of a PettingZoo ``ParallelEnv``: one controller for all agents.

    Parameters
    ----------
    parallel_env
        Any PettingZoo parallel environment whose action spaces are ``Box`` and whose
        observation spaces can be flattened by gymnasium.
    normalize
        Expose actions in ``[-1, 1]`` and map them onto each agent's box (default), or expose the
        concatenated boxes unchanged.

    Attributes
    ----------
    agents : tuple of str
        The parallel environment's ``possible_agents``, in the order of the layout.
    parallel_env
        The wrapped environment.
    last_infos : dict
        The parallel environment's ``infos`` of the last ``reset`` or ``step``.
    """

    def __init__(self, parallel_env: Any, *, normalize: bool = True) -> None:
        super().__init__()
        self.parallel_env = parallel_env
        self.agents: tuple[str, ...] = tuple(parallel_env.possible_agents)
        if not self.agents:
            raise ValueError("the parallel environment has no agents")
        self.normalize = bool(normalize)
        self.metadata = dict(getattr(parallel_env, "metadata", {}) or {})
        self.render_mode = getattr(parallel_env, "render_mode", None)

        self._obs_spaces = {a: parallel_env.observation_space(a) for a in self.agents}
        self._act_spaces = {a: parallel_env.action_space(a) for a in self.agents}
        for agent, space in self._act_spaces.items():
            if not isinstance(space, spaces.Box):
                raise TypeError(
                    f"agent {agent!r}: action space must be a Box for a centralized controller, "
                    f"not {type(space).__name__}"
                )
            if not (np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))):
                raise ValueError(f"agent {agent!r}: action box must be bounded")

        flat = [spaces.flatten_space(self._obs_spaces[a]) for a in self.agents]
        self.observation_space = spaces.Box(
            low=np.concatenate([s.low.ravel() for s in flat]).astype(np.float32),
            high=np.concatenate([s.high.ravel() for s in flat]).astype(np.float32),
            dtype=np.float32,
        )
        self._obs_sizes = [int(np.prod(s.shape)) for s in flat]

        self._act_shapes = [self._act_spaces[a].shape for a in self.agents]
        self._act_sizes = [int(np.prod(s)) for s in self._act_shapes]
        self._act_low = np.concatenate([self._act_spaces[a].low.ravel() for a in self.agents])
        self._act_high = np.concatenate([self._act_spaces[a].high.ravel() for a in self.agents])
        size = int(sum(self._act_sizes))
        if self.normalize:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(size,), dtype=np.float32)
        else:
            self.action_space = spaces.Box(
                self._act_low.astype(np.float32),
                self._act_high.astype(np.float32),
                dtype=np.float32,
            )
        self._last_obs: dict[str, Any] = {}
        self.last_infos: dict[str, Any] = {}

    # -- layout -------------------------------------------------------------------------------

    def flatten_observations(self, observations: Mapping[str, Any]) -> np.ndarray:
        """The centralized observation of a dict of per-agent observations.

        Agents missing from ``observations`` (already removed by the parallel env) keep their
        last observation.
        """
        parts = []
        for agent in self.agents:
            obs = observations.get(agent, self._last_obs.get(agent))
            if obs is None:
                raise KeyError(f"no observation for agent {agent!r}")
            parts.append(np.asarray(spaces.flatten(self._obs_spaces[agent], obs)).ravel())
        return np.concatenate(parts).astype(np.float32)

    def split_action(self, action: np.ndarray) -> dict[str, np.ndarray]:
        """Per-agent actions (in the parallel env's units) of a centralized action."""
        a = np.asarray(action, dtype=np.float64).ravel()
        if a.shape[0] != self._act_low.shape[0]:
            raise ValueError(
                f"action has {a.shape[0]} components, expected {self._act_low.shape[0]}"
            )
        if self.normalize:
            a = np.clip(a, -1.0, 1.0)
            a = self._act_low + 0.5 * (a + 1.0) * (self._act_high - self._act_low)
        else:
            a = np.clip(a, self._act_low, self._act_high)
        out: dict[str, np.ndarray] = {}
        start = 0
        for agent, size, shape in zip(self.agents, self._act_sizes, self._act_shapes, strict=True):
            dtype = self._act_spaces[agent].dtype
            out[agent] = a[start : start + size].reshape(shape).astype(dtype)
            start += size
        return out

    def join_actions(self, actions: Mapping[str, np.ndarray]) -> np.ndarray:
        """The centralized action of per-agent actions (inverse of :meth:`split_action`)."""
        a = np.concatenate(
            [np.asarray(actions[ag], dtype=np.float64).ravel() for ag in self.agents]
        )
        if self.normalize:
            span = np.where(self._act_high > self._act_low, self._act_high - self._act_low, 1.0)
            a = 2.0 * (a - self._act_low) / span - 1.0
        return a.astype(np.float32)

    # -- gymnasium API ------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        from secmarl.envs.checks import check_seed

        seed = check_seed(seed)  # an InputError naming seed, not gymnasium's bare Error
        super().reset(seed=seed)
        if seed is not None:
            self.action_space.seed(seed)
        observations, infos = self.parallel_env.reset(seed=seed, options=options)
        self._last_obs = dict(observations)
        self.last_infos = dict(infos)
        return self.flatten_observations(observations), {"agents": dict(infos)}

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        actions = self.split_action(action)
        live = set(getattr(self.parallel_env, "agents", self.agents))
        actions = {a: u for a, u in actions.items() if a in live}
        observations, rewards, terminations, truncations, infos = self.parallel_env.step(actions)
        obs = self.flatten_observations(observations)
        self._last_obs.update(observations)
        self.last_infos = dict(infos)
        terminated = any(bool(v) for v in terminations.values())
        truncated = not terminated and (
            any(bool(v) for v in truncations.values())
            or not getattr(self.parallel_env, "agents", self.agents)
        )
        reward = float(sum(float(r) for r in rewards.values()))
        info = {"agents": dict(infos), "rewards": dict(rewards), "actions": actions}
        return obs, reward, terminated, truncated, info

    def render(self) -> Any:
        return self.parallel_env.render()

    def close(self) -> None:
        self.parallel_env.close()

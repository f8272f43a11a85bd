"""The cost channel: ``infos[agent]["cost"]`` in the Safety-Gymnasium convention.

Safety-Gymnasium reports, beside the reward, a non-negative *cost* per step (0 when nothing is
violated) that constrained RL (PPO-Lagrangian and the like) keeps below a budget.  The drone
environment's violations are read off the monitors that already run in every step:

* ``type_a``: the online Type-A estimator's copy set ``C_i`` of this drone became empty; once,
  at the step the intruder learns that the drone visited a secret region;
* ``type_b``: the drone is in one of its secret regions and no other drone has the same
  observation; at every step the configuration lasts;
* ``obstacle``: the drone is in a region labelled ``obs``, or touched a solid obstacle this
  step; at every step inside (the contact step with ``solid_obstacles``);
* ``task_violation``: the tracked set of task-automaton states became empty (the task, e.g.
  ``G !obs``, is violated for good); once, at that step, for every drone (the task is global);
* ``invalid_move``: the drone's region switch is no move of its WTS (the logged run leaves the
  abstraction); at that step.

Every part is 0 or 1; ``infos[agent]["cost"]`` is their sum with the weights of
:func:`default_weights` (1 for every part, except ``type_a`` / ``type_b`` when the scenario's
``task.security`` does not ask for that kind: then 0, while the part is still reported).  The
reset's infos carry the keys with zeros (a reset is no step).  The parts read
``infos[agent]["intruder"]`` of :class:`~secmarl.envs.intruder.IntruderObservationWrapper`,
whose verdicts equal the offline verifier's (``tests/test_env_reference.py``), so a recorded
episode is Type-A (Type-B) secure for the verifier iff no step has a ``type_a`` (``type_b``)
cost (``tests/test_env_cost.py``).

Examples
--------
>>> from secmarl.envs import secure_drones_v0
>>> from secmarl.envs.intruder import IntruderObservationWrapper
>>> env = CostWrapper(IntruderObservationWrapper(secure_drones_v0.parallel_env()))
>>> _, infos = env.reset(seed=0)
>>> infos["drone_1"]["cost"], sorted(infos["drone_1"]["cost_parts"])
(0.0, ['invalid_move', 'obstacle', 'task_violation', 'type_a', 'type_b'])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from secmarl.envs.world import OBSTACLE_LABEL
from secmarl.errors import InputError

__all__ = ["COST_PARTS", "CostMonitor", "CostWrapper", "default_weights"]

#: The named parts of ``infos[agent]["cost_parts"]``, in this order.
COST_PARTS = ("type_a", "type_b", "obstacle", "task_violation", "invalid_move")


def default_weights(security: str) -> dict[str, float]:
    """Weights of the parts in ``cost``: 1, but 0 for a security kind the task does not ask for.

    Parameters
    ----------
    security : {"none", "A", "B", "AB"}
        The scenario's ``task.security``.

    Returns
    -------
    dict of str to float

    Examples
    --------
    >>> default_weights("B")["type_a"], default_weights("B")["type_b"]
    (0.0, 1.0)
    """
    w = dict.fromkeys(COST_PARTS, 1.0)
    w["type_a"] = 1.0 if "A" in security else 0.0
    w["type_b"] = 1.0 if "B" in security else 0.0
    return w


class CostMonitor:
    """The parts of every step's cost, from the step's ``infos`` alone.

    Parameters
    ----------
    agents : sequence of str
        The agent ids (``possible_agents``).
    weights : mapping of str to float
        Weight of each part of :data:`COST_PARTS` in the total.
    """

    def __init__(self, agents: Sequence[str], weights: Mapping[str, float]) -> None:
        self.agents = tuple(agents)
        self.weights = {p: float(weights[p]) for p in COST_PARTS}
        self._a_ok = dict.fromkeys(self.agents, True)
        self._task_alive = True

    def reset(self, infos: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, float]]:
        """Start an episode from the reset's ``infos``; the parts are all zero."""
        for a in self.agents:
            self._a_ok[a] = bool(infos[a]["intruder"]["type_a_ok"]) if a in infos else True
        first = next(iter(infos.values()), {})
        self._task_alive = bool(first.get("nba_state", [0]))
        return {a: dict.fromkeys(COST_PARTS, 0.0) for a in infos}

    def step(self, infos: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, float]]:
        """The parts of this step, per agent present in ``infos``."""
        first = next(iter(infos.values()), {})
        alive = bool(first.get("nba_state", [0]))
        task_lost = float(self._task_alive and not alive)
        self._task_alive = alive
        culprits = first.get("termination_agents", []) if first.get("termination_reason") else []
        solid_hit = first.get("termination_reason") == "obstacle"
        out = {}
        for a, info in infos.items():
            view = info["intruder"]
            a_ok = bool(view["type_a_ok"])
            in_obs = OBSTACLE_LABEL in info.get("labels", ()) or (solid_hit and a in culprits)
            out[a] = {
                "type_a": float(self._a_ok.get(a, True) and not a_ok),
                "type_b": float(not view["type_b_ok"]),
                "obstacle": float(in_obs),
                "task_violation": task_lost,
                "invalid_move": float(bool(info.get("invalid_move", False))),
            }
            self._a_ok[a] = a_ok
        return out

    def total(self, parts: Mapping[str, float]) -> float:
        """The weighted sum of one agent's parts."""
        return float(sum(self.weights[p] * parts[p] for p in COST_PARTS))


class CostWrapper(BaseParallelWrapper):
    """Adds ``infos[agent]["cost"]`` and ``infos[agent]["cost_parts"]`` (module docstring).

    Parameters
    ----------
    env : ParallelEnv
        A drone environment inside an
        :class:`~secmarl.envs.intruder.IntruderObservationWrapper` (the security parts read it).
    weights : mapping of str to float, optional
        Weights of the parts (missing parts keep the default); default
        :func:`default_weights` of the scenario's ``task.security``.

    Attributes
    ----------
    episode_cost : dict of str to float
        Per agent, the sum of ``cost`` over the steps of the current episode.
    episode_cost_parts : dict of str to dict of str to float
        Per agent and part, the sum over the steps of the current episode.
    """

    def __init__(self, env: Any, weights: Mapping[str, float] | None = None) -> None:
        super().__init__(env)
        from secmarl.envs.intruder import IntruderObservationWrapper

        inner = env
        while not isinstance(inner, IntruderObservationWrapper):
            inner = getattr(inner, "env", None)
            if inner is None:
                raise InputError(
                    "the cost's security parts read the intruder wrapper: wrap the environment "
                    "in IntruderObservationWrapper first",
                    field="env",
                )
        w = default_weights(env.unwrapped.scenario.task.security)
        for key, value in (weights or {}).items():
            if key not in COST_PARTS:
                raise InputError(
                    f"unknown cost part {key!r}; the parts are {COST_PARTS}", field=key
                )
            value = float(value)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"must be a finite number >= 0, got {value!r}", field=key)
            w[key] = value
        self.cost_weights = w
        self._monitor = CostMonitor(env.possible_agents, w)
        self.episode_cost: dict[str, float] = {}
        self.episode_cost_parts: dict[str, dict[str, float]] = {}

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        parts = self._monitor.reset(infos)
        self.episode_cost = dict.fromkeys(self.env.possible_agents, 0.0)
        self.episode_cost_parts = {
            a: dict.fromkeys(COST_PARTS, 0.0) for a in self.env.possible_agents
        }
        return observations, self._with_cost(infos, parts)

    def step(self, actions):
        observations, rewards, terms, truncs, infos = self.env.step(actions)
        if not infos:
            return observations, rewards, terms, truncs, infos
        parts = self._monitor.step(infos)
        out = self._with_cost(infos, parts)
        for a, info in out.items():
            self.episode_cost[a] = self.episode_cost.get(a, 0.0) + info["cost"]
            sums = self.episode_cost_parts.setdefault(a, dict.fromkeys(COST_PARTS, 0.0))
            for p in COST_PARTS:
                sums[p] += parts[a][p]
        return observations, rewards, terms, truncs, out

    def _with_cost(self, infos, parts) -> dict[str, dict[str, Any]]:
        out = {}
        for a, info in infos.items():
            info = dict(info)
            info["cost_parts"] = parts[a]
            info["cost"] = self._monitor.total(parts[a])
            out[a] = info
        return out

"""secmarl's task environments as seen by BenchMARL: one constructor, numeric infos only.

:func:`make_env` is the only place where a task id becomes a PettingZoo ``ParallelEnv``:
``secmarl.envs.make(task_id, **options)`` (``docs/env.md``), with ``normalize_actions=True``
unless the options say otherwise (the learners act in ``[-1, 1]``, mapped affinely onto each
drone's input box).  Training, the BenchMARL task and the evaluation all build their
environments here, so a trained policy is scored in the environment it was trained in.

TorchRL's ``PettingZooWrapper`` turns every entry of ``infos[agent]`` into a tensor whose shape
is fixed at the first reset; the drone environment's infos also hold region names, label lists
and nested dicts.  :class:`TensorInfos` keeps the numeric entries a learner or a log can use,
with the same keys at every reset and step: the cost channel in the Safety-Gymnasium convention
(``cost`` and each named part of ``cost_parts`` as ``cost_<part>``, when the environment
reports them, :mod:`secmarl.envs.cost`), and :data:`INFO_KEYS`.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from pettingzoo.utils.wrappers import BaseParallelWrapper

__all__ = ["INFO_KEYS", "TensorInfos", "make_env", "task_ids", "task_level"]

#: Numeric ``infos[agent]`` entries passed to TorchRL beside the cost channel (0 when absent).
INFO_KEYS = ("nba_laps",)

_LEVEL = re.compile(r"-L(\d+)-")


def task_ids() -> tuple[str, ...]:
    """The task ids :func:`make_env` accepts (``secmarl.envs.tasks()``)."""
    from secmarl.envs import tasks

    return tuple(tasks())


def task_level(task_id: str) -> int | None:
    """The level number in a task id (``SecureDrones-L1-v0`` -> 1), ``None`` without one."""
    m = _LEVEL.search(task_id)
    return None if m is None else int(m.group(1))


def make_env(task_id: str, **options: Any) -> Any:
    """The PettingZoo ``ParallelEnv`` of ``task_id`` with ``options`` (raw infos, no filter).

    Parameters
    ----------
    task_id
        One of :func:`task_ids`.
    **options
        ``secmarl.envs.make``'s options (``split``, ``layout``, noise levels, ``max_cycles``,
        ...); ``normalize_actions`` defaults to True.

    Raises
    ------
    InputError
        If ``task_id`` or an option is unknown (raised by ``secmarl.envs.make``).
    """
    from secmarl.envs import make

    return make(task_id, **{"normalize_actions": True, **options})


class TensorInfos(BaseParallelWrapper):
    """Replaces ``infos[agent]`` by a dict of floats with the same keys at every step.

    The keys are :data:`INFO_KEYS` and, when the first reset's infos have a ``cost``, ``cost``
    and ``cost_<part>`` for every part of that reset's ``cost_parts``.  Entries missing at a
    step are 0 (e.g. ``invalid_move`` at a reset, which is no step).
    """

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        self._cost_parts: tuple[str, ...] | None = None
        self._has_cost = False

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        if self._cost_parts is None:
            first = next(iter(infos.values()), {})
            self._has_cost = "cost" in first
            self._cost_parts = tuple(sorted(first.get("cost_parts") or ()))
        return observations, self._filter(infos)

    def step(self, actions: Mapping[str, Any]):
        observations, rewards, terms, truncs, infos = self.env.step(actions)
        return observations, rewards, terms, truncs, self._filter(infos)

    def _filter(self, infos: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, float]]:
        out = {}
        for agent, info in infos.items():
            row = {key: float(info.get(key, 0)) for key in INFO_KEYS}
            if self._has_cost:
                row["cost"] = float(info.get("cost", 0.0))
                parts = info.get("cost_parts") or {}
                for part in self._cost_parts or ():
                    row[f"cost_{part}"] = float(parts.get(part, 0.0))
            out[agent] = row
        return out

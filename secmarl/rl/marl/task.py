"""secmarl's tasks as a BenchMARL task (environment ``"secmarl"``), one member per task id.

BenchMARL describes an environment by a :class:`benchmarl.environments.TaskClass` (how to build
a TorchRL ``EnvBase`` and which specs its agents have) and enumerates its tasks in a
:class:`benchmarl.environments.Task` enum.  Here:

* :class:`SecmarlTaskClass` builds the PettingZoo ``ParallelEnv`` of
  :func:`secmarl.rl.marl.env.make_env` (the task id and options in its ``config``), filters its
  infos to tensors (:class:`~secmarl.rl.marl.env.TensorInfos`: the cost channel and a few
  counters, under ``(group, "info")``) and wraps it in TorchRL's ``PettingZooWrapper``.  Agents
  named ``drone_<k>`` form one group ``"drone"`` (TorchRL's default grouping), so MAPPO's
  centralised critic sees all drones and ``share_policy_params`` shares one actor.  Actions are
  continuous (the drones' inputs, in ``[-1, 1]`` with ``normalize_actions=True``).  The ``k``-th
  environment copy a factory builds is seeded ``seed + k``, so the copies of a vectorised
  collector draw different randomised starts.
* :data:`SecmarlTask` is the enum, one member per id of :func:`~secmarl.rl.marl.env.task_ids`
  (``SecureDrones-L1-v0`` -> ``SecmarlTask.SECUREDRONES_L1_V0``); ``get_task()`` without a
  config gives the task with the environment's default options (there is no YAML file).
  Importing this module registers the enum in ``benchmarl.environments`` (``tasks`` and
  ``task_config_registry["secmarl/securedrones_l1_v0"]``).

Examples
--------
>>> from secmarl.rl.marl.task import make_task  # doctest: +SKIP
>>> task = make_task("SecureDrones-L1-v0", max_cycles=200)  # doctest: +SKIP
>>> env = task.get_env_fun(1, True, 0, "cpu")()  # doctest: +SKIP
>>> env.group_map  # doctest: +SKIP
{'drone': ['drone_1', 'drone_2']}
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable, Mapping
from typing import Any

from benchmarl.environments import Task, TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase
from torchrl.envs.libs.pettingzoo import PettingZooWrapper

from secmarl.errors import InputError
from secmarl.rl.marl.env import TensorInfos, make_env, task_ids

__all__ = ["ENV_NAME", "SecmarlTask", "SecmarlTaskClass", "make_task", "member_name"]

#: BenchMARL's environment name of the secmarl tasks.
ENV_NAME = "secmarl"


def member_name(task_id: str) -> str:
    """The enum member name of a task id: ``SecureDrones-L1-v0`` -> ``SECUREDRONES_L1_V0``."""
    return re.sub(r"\W", "_", task_id).upper()


class _EnvFactory:
    """Builds the ``k``-th TorchRL environment with seed ``seed + k`` (picklable)."""

    def __init__(self, task_id: str, options: Mapping[str, Any], seed: int | None, device: Any):
        self.task_id, self.options, self.seed, self.device = task_id, dict(options), seed, device
        self.built = 0

    def __call__(self) -> EnvBase:
        seed = None if self.seed is None else int(self.seed) + self.built
        self.built += 1
        env = TensorInfos(make_env(self.task_id, **self.options))
        return PettingZooWrapper(
            env, seed=seed, device=self.device, categorical_actions=True, done_on_any=True
        )


def _pettingzoo_env(env: EnvBase) -> Any:
    """The PettingZoo environment under TorchRL's transforms and wrapper."""
    inner = getattr(env, "base_env", env)
    return inner._env


class SecmarlTaskClass(TaskClass):
    """A secmarl task for BenchMARL; ``config = {"task_id": ..., "options": {...}}``."""

    @property
    def task_id(self) -> str:
        return str(self.config["task_id"])

    @property
    def options(self) -> dict[str, Any]:
        return dict(self.config.get("options") or {})

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
    ) -> Callable[[], EnvBase]:
        return _EnvFactory(self.task_id, self.options, seed, device)

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return int(_pettingzoo_env(env).unwrapped.max_cycles)

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def _only(self, env: EnvBase, key: str) -> Composite:
        spec = env.observation_spec.clone()
        for group in self.group_map(env):
            for k in list(spec[group].keys()):
                if k != key:
                    del spec[group][k]
        return spec

    def observation_spec(self, env: EnvBase) -> Composite:
        return self._only(env, "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        spec = self._only(env, "info")
        return spec if any("info" in set(spec[g].keys()) for g in self.group_map(env)) else None

    def state_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def env_name() -> str:
        return ENV_NAME


class _SecmarlTaskBase(Task):
    """Enum base of the secmarl tasks (members are added by :func:`_build_enum`)."""

    @staticmethod
    def associated_class() -> type[TaskClass]:
        return SecmarlTaskClass

    def get_task(self, config: dict[str, Any] | None = None) -> TaskClass:
        config = copy.deepcopy(dict(config or {}))
        config.setdefault("task_id", _IDS[self.name])
        config.setdefault("options", {})
        return SecmarlTaskClass(name=self.name, config=config)

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        return self.get_task()


_IDS: dict[str, str] = {member_name(t): t for t in task_ids()}
#: The BenchMARL task enum, one member per secmarl task id.
SecmarlTask = _SecmarlTaskBase("SecmarlTask", [(name, None) for name in _IDS])


def make_task(task_id: str, **options: Any) -> SecmarlTaskClass:
    """The BenchMARL task of ``task_id`` with environment ``options``.

    Raises
    ------
    InputError
        If ``task_id`` is not one of :func:`~secmarl.rl.marl.env.task_ids`.
    """
    name = member_name(task_id)
    if name not in _IDS:
        raise InputError(f"unknown task {task_id!r}; known: {sorted(_IDS.values())}", field="task")
    return SecmarlTask[name].get_task({"task_id": task_id, "options": options})


def _register() -> None:
    import benchmarl.environments as envs

    if SecmarlTask not in envs.tasks:
        envs.tasks.append(SecmarlTask)
    for member in SecmarlTask:
        envs.task_config_registry[f"{ENV_NAME}/{member.name.lower()}"] = member


_register()

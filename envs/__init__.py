"""PettingZoo environments of secmarl (paper Section 5).

* :mod:`secmarl.envs.secure_drones_v0`: the multi-drone ``ParallelEnv`` over any geometric
  scenario (default: the two-drone case study);
* :class:`~secmarl.envs.intruder.IntruderObservationWrapper`: the intruder's view and online
  Type-A/B estimator;
* :class:`~secmarl.envs.reference.SecurePlannerPolicy`: the synthesized secure planner as a policy;
* :mod:`secmarl.envs.recorder`: episodes in the verifier's rollout format;
* :func:`tasks` and :func:`make` (:mod:`secmarl.envs.tasks`): the registered task levels
  ``SecureDrones-L0-v0`` .. ``SecureDrones-L3-v0`` with random starts, noise, train/test
  layouts and the cost channel (:mod:`secmarl.envs.cost`).

The environment is registered with PettingZoo's new-style registry on import::

    import pettingzoo, secmarl.envs
    env = pettingzoo.make("parallel", "secmarl/secure_drones-v0", scenario="two_drones")
    env = pettingzoo.make("parallel", "secmarl/SecureDrones-L1-v0")  # = make("SecureDrones-L1-v0")
"""

from __future__ import annotations

import pettingzoo

from secmarl.envs import secure_drones_v0
from secmarl.envs.intruder import IntruderObservationWrapper
from secmarl.envs.recorder import RolloutRecorder, record_episode
from secmarl.envs.reference import SecurePlannerPolicy
from secmarl.envs.tasks import TaskSpec, make, tasks
from secmarl.envs.tasks import register as _register_tasks

__all__ = [
    "secure_drones_v0",
    "ENV_ID",
    "IntruderObservationWrapper",
    "SecurePlannerPolicy",
    "RolloutRecorder",
    "record_episode",
    "TaskSpec",
    "make",
    "tasks",
]

ENV_ID = "secmarl/secure_drones-v0"


def _register() -> None:
    if ENV_ID not in pettingzoo.parallel_registry:
        pettingzoo.register(
            "parallel", ENV_ID, entry_point="secmarl.envs.secure_drones:parallel_env"
        )
    if ENV_ID not in pettingzoo.aec_registry:
        pettingzoo.register("aec", ENV_ID, entry_point="secmarl.envs.secure_drones:env")
    _register_tasks()


_register()

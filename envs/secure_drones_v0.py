"""Version 0 of the secure drones environment (a thin shim, PettingZoo style).

See :mod:`secmarl.envs.secure_drones` for the documentation.
"""

from secmarl.envs.secure_drones import env, parallel_env, raw_env

__all__ = ["env", "parallel_env", "raw_env"]

"""Standard MARL algorithms on secmarl's tasks through BenchMARL (extra ``marl``).

* :func:`train_benchmarl` (:mod:`secmarl.rl.marl.train`): one BenchMARL run (MAPPO, IPPO,
  MASAC, ISAC, MADDPG, IDDPG) on a task id of ``secmarl.envs.tasks()``, returning one record
  ``{task, level, algorithm, seed, steps, cpu_seconds, curve, metrics, ...}`` and writing it
  (``run.json``) with BenchMARL's checkpoint;
* :func:`evaluate_benchmarl` (:mod:`secmarl.rl.marl.evaluate`): the trained policy on
  randomised starts, every episode scored by ``secmarl.verify``;
* :mod:`secmarl.rl.marl.task`: the tasks registered as BenchMARL's environment ``"secmarl"``;
* :mod:`secmarl.rl.marl.env`: the one constructor of the environments and the info filter for
  TorchRL.

Importing this package does not import BenchMARL or torch; the functions do, and stop with a
:class:`~secmarl.errors.BackendUnavailableError` naming the extra when it is missing.  See
``docs/rl-benchmarl.md``.
"""

from __future__ import annotations

from secmarl.rl.marl.evaluate import BenchMARLPolicy, evaluate_benchmarl
from secmarl.rl.marl.train import ALGORITHMS, read_run, train_benchmarl

__all__ = ["ALGORITHMS", "BenchMARLPolicy", "evaluate_benchmarl", "read_run", "train_benchmarl"]

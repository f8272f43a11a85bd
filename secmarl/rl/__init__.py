"""Reinforcement-learning comparisons with stable-baselines3 (extra ``rl``), see ``docs/rl.md``.

Modules (stable-baselines3 and torch are imported lazily, only by training and model loading):

* :mod:`secmarl.rl.centralized` -- one gymnasium environment acting for all drones;
* :mod:`secmarl.rl.factory` -- the environment of a run, from a JSON-able :class:`EnvConfig`;
* :mod:`secmarl.rl.records` -- a training run's ``train.json``, learning curve and folder;
* :mod:`secmarl.rl.algos` -- the SB3 algorithms, their small-budget defaults, model loading;
* :mod:`secmarl.rl.policies` -- reference planner, random and SB3-model policies;
* :mod:`secmarl.rl.evaluate` -- episodes -> rollouts -> verifier -> per-policy metrics;
* :mod:`secmarl.rl.stats` -- means and 95% intervals;
* :mod:`secmarl.rl.train` -- PPO / SAC / TD3 training with checkpoints, logs, learning curve;
* :mod:`secmarl.rl.compare` -- the reference / random / PPO / PPO+penalty experiment, with
  :mod:`secmarl.rl.compare_scores` (per-policy records), :mod:`secmarl.rl.compare_report`
  (table, ``comparison.md``) and :mod:`secmarl.rl.compare_figure` (``comparison.png``).
"""

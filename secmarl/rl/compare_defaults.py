"""The defaults of ``secmarl rl compare`` (:func:`secmarl.rl.compare.compare`), importable alone.

The CLI shows them in ``--help`` without importing the comparison itself (stable-baselines3,
scipy.stats, matplotlib): ``secmarl rl --help`` stays instant.
"""

from __future__ import annotations

__all__ = ["DEFAULT_STEPS", "DEFAULT_EPISODES", "DEFAULT_PENALTY", "DEFAULT_SEEDS"]

DEFAULT_STEPS = 50_000
"""PPO training steps per run."""
DEFAULT_EPISODES = 10
"""Evaluation episodes per policy."""
DEFAULT_PENALTY = 1.0
"""Security penalty weight of the ``ppo+sec`` run."""
DEFAULT_SEEDS = 3
"""Training seeds per learner."""

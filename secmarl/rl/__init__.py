"""Reinforcement-learning comparisons (stable-baselines3, extra `rl`)."""

"""The learning curve of a BenchMARL run: one point per iteration (a BenchMARL callback).

A point (:data:`secmarl.rl.marl.train.CURVE_KEYS`): ``steps`` (frames collected so far);
``return``, ``cost``, ``laps``: means over the training episodes that ended in the iteration's
batch (return and cost summed over the drones and the episode's steps, running sums carried
across batches per environment copy; laps ``infos["nba_laps"]`` at the episode's last step),
``None`` when none ended; ``episodes``: how many ended; ``eval_return``, ``eval_cost``,
``eval_laps``: the same over the episodes of BenchMARL's evaluation at the end of the iteration
(deterministic actions), ``None`` when it did not run.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from benchmarl.experiment.callback import Callback

__all__ = ["CurveCallback", "episode_steps"]


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def episode_steps(td: Any, group: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per step of ``td`` (batch dims, then time): reward and cost summed over the group's
    agents, and the most laps of an agent (0 without the ``cost`` / ``nba_laps`` infos)."""
    nxt = td.get("next")
    reward = nxt.get((group, "reward")).sum(dim=(-2, -1)).numpy()
    info = nxt.get((group, "info"), None)
    keys = () if info is None else tuple(info.keys())
    cost = info.get("cost").sum(-1).numpy() if "cost" in keys else np.zeros_like(reward)
    laps = info.get("nba_laps").amax(-1).numpy() if "nba_laps" in keys else np.zeros_like(reward)
    return reward, cost, laps


class CurveCallback(Callback):
    """Collects one curve point per BenchMARL iteration in :attr:`points` (module docstring)."""

    def __init__(self) -> None:
        super().__init__()
        self.points: list[dict[str, Any]] = []
        self._acc: dict[str, np.ndarray] | None = None

    def __getstate__(self) -> dict[str, Any]:  # BenchMARL pickles its callbacks (config.pkl)
        return {"points": [], "_acc": None, "experiment": None}

    def _group(self) -> str:
        return next(iter(self.experiment.group_map))

    def on_batch_collected(self, batch: Any) -> None:
        reward, cost, laps = episode_steps(batch, self._group())
        done = batch.get(("next", "done")).squeeze(-1).numpy()
        reward, cost, laps, done = (a.reshape(-1, a.shape[-1]) for a in (reward, cost, laps, done))
        if self._acc is None:
            self._acc = {"return": np.zeros(reward.shape[0]), "cost": np.zeros(reward.shape[0])}
        ended: dict[str, list[float]] = {"return": [], "cost": [], "laps": []}
        for t in range(reward.shape[1]):
            self._acc["return"] += reward[:, t]
            self._acc["cost"] += cost[:, t]
            for e in np.flatnonzero(done[:, t]):
                ended["return"].append(float(self._acc["return"][e]))
                ended["cost"].append(float(self._acc["cost"][e]))
                ended["laps"].append(float(laps[e, t]))
                self._acc["return"][e] = self._acc["cost"][e] = 0.0
        point: dict[str, Any] = {"steps": int(self.experiment.total_frames)}
        point.update({k: _mean(v) for k, v in ended.items()})
        point["episodes"] = len(ended["return"])
        point.update(eval_return=None, eval_cost=None, eval_laps=None)
        self.points.append(point)

    def on_evaluation_end(self, rollouts: list[Any]) -> None:
        if not self.points:
            return
        rets, costs, laps = [], [], []
        for r in rollouts:
            reward, cost, lap = episode_steps(r, self._group())
            rets.append(float(reward.sum()))
            costs.append(float(cost.sum()))
            laps.append(float(lap.reshape(-1)[-1]) if lap.size else 0.0)
        self.points[-1].update(
            eval_return=_mean(rets), eval_cost=_mean(costs), eval_laps=_mean(laps)
        )

"""Training progress of stable-baselines3 runs, reported by :class:`secmarl.util.progress.Progress`.

:func:`progress_callback` is an SB3 callback that moves a progress line forward at every
environment step of ``model.learn`` (the step count is SB3's ``num_timesteps``, or what
``count()`` returns, e.g. the control periods flown by the option-level learner);
:func:`training_total` is the number of steps PPO actually trains for a budget (whole rollouts
of ``n_steps``), so the line ends at 100%; :func:`episode_progress` gives one line per scored
policy.  stable-baselines3 is imported on first use only.

Examples
--------
>>> training_total("ppo", 1000, {"n_steps": 256})
1024
>>> training_total("sac", 1000, {})
1000
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

__all__ = ["progress_callback", "training_total", "episode_progress"]


def training_total(algo: str, steps: int, params: Mapping[str, Any], n_envs: int = 1) -> int:
    """Environment steps SB3 trains for ``total_timesteps=steps``: PPO collects whole rollouts
    of ``n_steps * n_envs`` steps, the off-policy algorithms stop at ``steps``."""
    if algo.lower() == "ppo":
        per = max(1, int(params.get("n_steps", 2048)) * max(1, int(n_envs)))
        return -(-int(steps) // per) * per
    return int(steps)


def progress_callback(bar: Any, count: Callable[[], int] | None = None) -> Any:
    """An SB3 callback calling ``bar.update(steps done)`` at every environment step.

    ``bar`` is a :class:`~secmarl.util.progress.Progress` (it throttles its own output, so the
    call per step costs a clock read); ``count`` gives the steps done (default: the model's
    ``num_timesteps``).  The callback never closes the bar: the caller does, after ``learn``.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    class ProgressCallback(BaseCallback):
        """Moves a :class:`~secmarl.util.progress.Progress` forward during training."""

        def _done(self) -> int:
            return int(count()) if count is not None else int(self.num_timesteps)

        def _on_training_start(self) -> None:
            bar.update(self._done())

        def _on_step(self) -> bool:
            bar.update(self._done())
            return True

    return ProgressCallback()


def episode_progress(
    names: Sequence[str], *, enabled: bool = True
) -> Callable[[str, int, int], None]:
    """A ``progress(name, done, total)`` callback for
    :func:`secmarl.rl.compare_scores.evaluate_specs`: one progress line per policy,
    ``[k/n] eval NAME``, with an ETA (:mod:`secmarl.util.progress`)."""
    from secmarl.util.progress import Progress

    bars: dict[str, Progress] = {}

    def progress(name: str, done: int, total: int) -> None:
        bar = bars.get(name)
        if bar is None:
            k = list(names).index(name) + 1 if name in names else len(bars) + 1
            label = f"[{k}/{max(len(names), k)}] eval {name}"
            bar = bars[name] = Progress(label, total, unit="episodes", enabled=enabled)
        bar.update(done, total)
        if done >= total:
            bar.close()

    return progress

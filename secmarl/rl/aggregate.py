"""Across-seed statistics of RL runs with rliable (Agarwal et al., NeurIPS 2021).

One score per training seed (a run's evaluation metric, e.g. its task rate over the evaluation
episodes) and learner, per level:

* :func:`iqm`: the interquartile mean, ``scipy.stats.trim_mean(x, 0.25)`` (rliable's
  ``aggregate_iqm``): ``floor(n / 4)`` values cut at each end of the sorted scores, the mean of
  the rest (5 seeds: the middle 3);
* :func:`probability_of_improvement`: ``P(X > Y)`` for a random run of ``X`` and one of ``Y``,
  ties counted one half (rliable's Mann-Whitney form);
* :func:`interval_estimates`: the point estimate with a 95% **stratified bootstrap** percentile
  interval over the seeds (rliable's ``get_interval_estimates``; one task per level, so the
  strata are the single task and this is the bootstrap over runs), :data:`REPS` resamples, a
  fixed NumPy seed;
* :func:`separated`: two intervals do not overlap.

rliable is imported only by :func:`interval_estimates` (``pip install rliable==1.2.0``, which
needs ``arch < 8``).

Examples
--------
>>> iqm([0.0, 1.0, 2.0, 3.0, 100.0])  # cuts 0 and 100
2.0
>>> probability_of_improvement([1.0, 2.0], [1.0, 0.0])  # 1>1? tie .5; 1>0, 2>1, 2>0
0.875
>>> separated((0.1, 0.2), (0.3, 0.5)), separated((0.1, 0.4), (0.3, 0.5))
(True, False)
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

from secmarl.errors import BackendUnavailableError, InputError

__all__ = [
    "REPS",
    "Estimate",
    "iqm",
    "probability_of_improvement",
    "interval_estimates",
    "poi_estimates",
    "separated",
]

#: Bootstrap resamples of :func:`interval_estimates`.
REPS = 2000


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its 95% interval."""

    point: float
    low: float
    high: float

    def as_list(self) -> list[float]:
        return [self.point, self.low, self.high]


def _scores(x: Sequence[float] | np.ndarray, field: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float).reshape(-1)
    if arr.size == 0 or not np.isfinite(arr).all():
        raise InputError(f"needs at least one finite score, got {arr.tolist()}", field=field)
    return arr


def iqm(x: Sequence[float] | np.ndarray) -> float:
    """The interquartile mean of the scores (module docstring)."""
    return float(_st.trim_mean(_scores(x, "scores"), proportiontocut=0.25))


def probability_of_improvement(
    x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray
) -> float:
    """``P(X > Y) + P(X = Y) / 2`` over all pairs of a run of ``x`` and a run of ``y``."""
    a, b = _scores(x, "x"), _scores(y, "y")
    if np.array_equal(a, b):
        return 0.5
    u = _st.mannwhitneyu(a, b, alternative="greater").statistic
    return float(u) / (a.size * b.size)


def _get_interval_estimates(data: Mapping[str, object], func: object, reps: int, seed: int):
    library, _ = _rliable()
    with warnings.catch_warnings():  # arch 7 deprecates random_state; rliable 1.2 still uses it
        warnings.simplefilter("ignore", FutureWarning)
        return library.get_interval_estimates(
            data, func, reps=int(reps), random_state=np.random.RandomState(seed)
        )


def _rliable():
    try:
        from rliable import library, metrics
    except Exception as err:  # ImportError, or arch failing on import
        raise BackendUnavailableError(
            f"rliable is not usable ({err}); pip install rliable==1.2.0 'arch<8'"
        ) from err
    return library, metrics


def interval_estimates(
    scores: Mapping[str, Sequence[float] | np.ndarray], *, reps: int = REPS, seed: int = 0
) -> dict[str, Estimate]:
    """IQM with a 95% stratified bootstrap interval per learner (rliable)."""
    _, metrics = _rliable()
    data = {k: _scores(v, k).reshape(-1, 1) for k, v in scores.items()}
    points, cis = _get_interval_estimates(
        data, lambda s: np.array([metrics.aggregate_iqm(s)]), reps, seed
    )
    return {
        k: Estimate(float(points[k][0]), float(cis[k][0, 0]), float(cis[k][1, 0])) for k in data
    }


def poi_estimates(
    pairs: Mapping[str, tuple[Sequence[float], Sequence[float]]],
    *,
    reps: int = REPS,
    seed: int = 0,
) -> dict[str, Estimate]:
    """Probability of improvement ``P(X > Y)`` with a 95% stratified bootstrap interval."""
    _, metrics = _rliable()
    data = {
        k: [_scores(x, "x").reshape(-1, 1), _scores(y, "y").reshape(-1, 1)]
        for k, (x, y) in pairs.items()
    }
    points, cis = _get_interval_estimates(data, metrics.probability_of_improvement, reps, seed)
    return {
        k: Estimate(
            float(np.ravel(points[k])[0]), float(np.ravel(cis[k])[0]), float(np.ravel(cis[k])[1])
        )
        for k in data
    }


def separated(a: Sequence[float], b: Sequence[float]) -> bool:
    """Whether the intervals ``a = (low, high)`` and ``b`` are disjoint."""
    return bool(a[1] < b[0] or b[1] < a[0])

"""Means and 95% intervals over evaluation episodes (one seed per episode).

Two kinds of numbers are summarised:

* **rates** (an episode satisfies the task or it does not): the fraction of successes with the
  Wilson score interval, which stays inside ``[0, 1]`` and does not collapse to a point at 0% or
  100% (ten successes out of ten give ``[0.72, 1]``, not ``[1, 1]``);
* **means** of per-episode quantities (energy, path cost, return, contacts, laps, ...): the
  sample mean with the 95% **bootstrap percentile** interval (:func:`bootstrap_interval`: the
  2.5% and 97.5% quantiles of the means of :data:`BOOTSTRAP_RESAMPLES` resamples of the
  episodes, with a fixed seed, so the same episodes give the same interval).  Every resampled
  mean lies between the smallest and the largest value, so the interval respects the data's
  support: counts and energies (never negative) get no negative bound, which the Student-t
  interval ``mean +- t s / sqrt(n)`` (:func:`mean_interval`, kept for reference) gives for
  skewed counts over few episodes (``contacts 648 [-375, 1.67e+03]``).

Examples
--------
>>> r = rate_interval(10, 10)
>>> (r.mean, round(r.low, 3), r.high)
(1.0, 0.722, 1.0)
>>> m = mean_interval([1.0, 2.0, 3.0])
>>> (m.mean, round(m.low, 3), round(m.high, 3))
(2.0, -0.484, 4.484)
>>> b = bootstrap_interval([0.0, 0.0, 0.0, 2000.0])  # a count: the t interval goes negative
>>> b.mean, b.low >= 0.0, b.high <= 2000.0
(500.0, True, True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Interval",
    "rate_interval",
    "mean_interval",
    "bootstrap_interval",
    "Z95",
    "BOOTSTRAP_RESAMPLES",
    "MEAN_METHOD",
]

Z95 = 1.959963984540054  # scipy.stats.norm.ppf(0.975); scipy.stats costs ~1 s to import
#: Resamples of :func:`bootstrap_interval` (the quantiles move by well under 1% of the spread).
BOOTSTRAP_RESAMPLES = 4000
#: How the tables' means get their intervals (named in the tables and docs/rl.md).
MEAN_METHOD = "95% bootstrap percentile interval"


@dataclass(frozen=True)
class Interval:
    """A mean with a 95% interval over ``n`` episodes (``nan`` everywhere when ``n == 0``)."""

    mean: float
    low: float
    high: float
    n: int

    def as_list(self) -> list[float]:
        """``[low, high]``, for JSON."""
        return [self.low, self.high]


def rate_interval(successes: int, n: int) -> Interval:
    """Fraction ``successes / n`` with its 95% Wilson score interval.

    Raises
    ------
    ValueError
        If ``successes`` is not in ``0..n``.
    """
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"successes must lie in 0..n, got {successes} of {n}")
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    p = successes / n
    z2 = Z95 * Z95
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z95 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return Interval(p, low, high, n)


def mean_interval(values: Sequence[float]) -> Interval:
    """Sample mean of ``values`` with its 95% Student-t interval (``nan`` values are dropped)."""
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[~np.isnan(v)]
    n = int(v.size)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(v.mean())
    if n == 1:
        return Interval(mean, mean, mean, 1)
    from scipy import stats as _st

    half = float(_st.t.ppf(0.975, n - 1)) * float(v.std(ddof=1)) / math.sqrt(n)
    return Interval(mean, mean - half, mean + half, n)


def bootstrap_interval(
    values: Sequence[float], *, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0
) -> Interval:
    """Sample mean of ``values`` with its 95% bootstrap percentile interval.

    The interval is the 2.5% and 97.5% quantiles of the means of ``resamples`` resamples (with
    replacement, the size of ``values``) drawn with ``numpy.random.default_rng(seed)``; ``nan``
    values are dropped.  It lies within ``[min(values), max(values)]``, so a quantity that is
    never negative (a count, an energy) or bounded gets an interval inside its support; one
    value, or equal values, give a point.  Like every interval from few episodes it is
    approximate: with very few values it is narrower than the true uncertainty.
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[~np.isnan(v)]
    n = int(v.size)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(v.mean())
    if n == 1 or float(v.min()) == float(v.max()):
        return Interval(mean, mean, mean, n)
    rng = np.random.default_rng(seed)
    chunk = max(1, 2_000_000 // n)  # resamples per draw: bounded memory for long lists
    means = np.concatenate(
        [
            v[rng.integers(0, n, size=(min(chunk, int(resamples) - k), n))].mean(axis=1)
            for k in range(0, int(resamples), chunk)
        ]
    )
    low, high = (float(q) for q in np.quantile(means, [0.025, 0.975]))
    lo, hi = float(v.min()), float(v.max())  # guard against rounding outside the support
    return Interval(mean, min(max(low, lo), mean), max(min(high, hi), mean), n)

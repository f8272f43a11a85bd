"""Means and 95% intervals over evaluation episodes (one seed per episode).

Two kinds of numbers are summarised:

* **rates** (an episode satisfies the task or it does not): the fraction of successes with the
  Wilson score interval, which stays inside ``[0, 1]`` and does not collapse to a point at 0% or
  100% (ten successes out of ten give ``[0.72, 1]``, not ``[1, 1]``);
* **continuous quantities** (energy, return, path cost, contacts): the sample mean with the
  Student-t interval ``mean +- t_{0.975, n-1} s / sqrt(n)`` (a point for one episode).

Examples
--------
>>> r = rate_interval(10, 10)
>>> (r.mean, round(r.low, 3), r.high)
(1.0, 0.722, 1.0)
>>> m = mean_interval([1.0, 2.0, 3.0])
>>> (m.mean, round(m.low, 3), round(m.high, 3))
(2.0, -0.484, 4.484)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

__all__ = ["Interval", "rate_interval", "mean_interval", "Z95"]

Z95 = float(_st.norm.ppf(0.975))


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
    half = float(_st.t.ppf(0.975, n - 1)) * float(v.std(ddof=1)) / math.sqrt(n)
    return Interval(mean, mean - half, mean + half, n)

"""95% intervals against independent formulas: Wilson roots of a quadratic, scipy's t interval."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from secmarl.rl.stats import mean_interval, rate_interval


def _wilson_by_roots(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    # The Wilson interval is {p : (k/n - p)^2 <= z^2 p (1 - p) / n}: solve the quadratic.
    ph = k / n
    a = 1 + z * z / n
    b = -(2 * ph + z * z / n)
    c = ph * ph
    roots = np.roots([a, b, c]).real
    return float(roots.min()), float(roots.max())


@pytest.mark.parametrize(("k", "n"), [(0, 5), (1, 10), (3, 7), (10, 10), (50, 100), (1, 1)])
def test_wilson_interval_solves_the_score_inequality(k, n):
    r = rate_interval(k, n)
    lo, hi = _wilson_by_roots(k, n)
    assert r.mean == pytest.approx(k / n)
    assert r.low == pytest.approx(lo, abs=1e-9)
    assert r.high == pytest.approx(hi, abs=1e-9)
    assert 0.0 <= r.low <= r.mean <= r.high <= 1.0


def test_wilson_covers_about_95_percent():
    rng = np.random.default_rng(0)
    n, p, trials = 30, 0.3, 4000
    ks = rng.binomial(n, p, size=trials)
    covered = np.mean(
        [rate_interval(int(k), n).low <= p <= rate_interval(int(k), n).high for k in ks]
    )
    assert 0.92 <= covered <= 0.98


def test_rate_rejects_impossible_counts():
    with pytest.raises(ValueError):
        rate_interval(4, 3)
    assert math.isnan(rate_interval(0, 0).mean)


def test_mean_interval_equals_scipy_t_interval():
    rng = np.random.default_rng(2)
    for n in (2, 3, 10, 40):
        v = rng.normal(3.0, 2.0, size=n)
        m = mean_interval(v)
        lo, hi = stats.t.interval(0.95, n - 1, loc=v.mean(), scale=stats.sem(v))
        assert (m.mean, m.n) == (pytest.approx(v.mean()), n)
        assert m.low == pytest.approx(lo) and m.high == pytest.approx(hi)


def test_mean_interval_of_one_value_and_of_nan():
    assert mean_interval([4.0]).as_list() == [4.0, 4.0]
    m = mean_interval([1.0, math.nan, 3.0])
    assert m.n == 2 and m.mean == 2.0
    assert math.isnan(mean_interval([]).mean)

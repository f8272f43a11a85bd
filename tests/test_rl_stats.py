"""95% intervals against independent formulas: Wilson roots of a quadratic, scipy's t interval,
and the bootstrap percentile interval of the tables' means against a resampling written here."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from secmarl.rl.stats import bootstrap_interval, mean_interval, rate_interval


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


def test_bootstrap_interval_is_the_percentile_interval_of_resampled_means():
    v = np.array([0.0, 0.0, 0.0, 1900.0, 1340.0, 3.0, 7.0])
    b = bootstrap_interval(v, resamples=4000, seed=5)
    rng = np.random.default_rng(5)  # the same draws, one resample at a time
    means = [v[rng.integers(0, v.size, size=v.size)].mean() for _ in range(4000)]
    lo, hi = np.quantile(means, [0.025, 0.975])
    assert (b.mean, b.n) == (pytest.approx(v.mean()), 7)
    assert b.low == pytest.approx(lo) and b.high == pytest.approx(hi)
    assert bootstrap_interval(v, seed=5).as_list() == bootstrap_interval(v, seed=5).as_list()


def test_bootstrap_interval_respects_the_support_where_t_does_not():
    counts = [0.0, 0.0, 0.0, 1900.0, 1340.0]  # contacts of 5 episodes: mean 648
    assert mean_interval(counts).low < 0.0  # the reported bug: a negative count
    b = bootstrap_interval(counts)
    assert b.mean == pytest.approx(648.0)
    assert 0.0 <= b.low <= b.mean <= b.high <= 1900.0
    rates = [0.0, 1.0, 1.0]  # per-seed rates
    r = bootstrap_interval(rates)
    assert 0.0 <= r.low <= r.high <= 1.0
    rng = np.random.default_rng(3)
    for _ in range(50):
        v = rng.poisson(0.3, size=int(rng.integers(2, 12))) * rng.exponential(100.0)
        b = bootstrap_interval(v)
        assert v.min() <= b.low <= b.mean + 1e-12 and b.mean - 1e-12 <= b.high <= v.max()


def test_bootstrap_interval_degenerate_cases():
    assert bootstrap_interval([4.0]).as_list() == [4.0, 4.0]
    assert bootstrap_interval([2.0, 2.0, 2.0]).as_list() == [2.0, 2.0]
    m = bootstrap_interval([1.0, math.nan, 3.0])
    assert m.n == 2 and m.mean == 2.0
    assert math.isnan(bootstrap_interval([]).mean)


def test_bootstrap_interval_covers_the_mean_of_a_skewed_count():
    rng = np.random.default_rng(1)
    n, trials, lam = 40, 300, 2.0
    covered = 0
    for k in range(trials):
        v = rng.poisson(lam, size=n).astype(float)
        b = bootstrap_interval(v, resamples=1000, seed=k)
        covered += b.low <= lam <= b.high
    assert 0.88 <= covered / trials <= 0.99

"""Across-seed statistics (secmarl.rl.aggregate) against brute-force definitions.

IQM: sort, drop ``floor(n / 4)`` values at each end, average the rest.  Probability of
improvement: the fraction of all (x, y) pairs with ``x > y``, ties counted one half.  The
bootstrap interval is checked against the exact bootstrap distribution of a 3-run sample
(all 27 resamples enumerated).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from secmarl.rl.aggregate import iqm, probability_of_improvement, separated


def _iqm_brute(x):
    x = sorted(x)
    k = len(x) // 4
    mid = x[k : len(x) - k]
    return sum(mid) / len(mid)


def _poi_brute(x, y):
    total = 0.0
    for a in x:
        for b in y:
            total += 1.0 if a > b else 0.5 if a == b else 0.0
    return total / (len(x) * len(y))


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 8, 10])
def test_iqm_is_the_mean_of_the_middle_half(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        x = rng.integers(0, 5, size=n) / 4.0  # rates with ties
        assert iqm(x) == pytest.approx(_iqm_brute(list(x)))


def test_iqm_five_seeds_drops_one_at_each_end():
    assert iqm([0.0, 0.0, 1.0, 1.0, 1.0]) == pytest.approx(2 / 3)
    assert iqm([5.0, 0.1, 0.2, 0.3, -9.0]) == pytest.approx(0.2)


def test_probability_of_improvement_counts_pairs():
    rng = np.random.default_rng(0)
    for _ in range(50):
        x = rng.integers(0, 4, size=rng.integers(1, 7)) / 3.0
        y = rng.integers(0, 4, size=rng.integers(1, 7)) / 3.0
        p = probability_of_improvement(x, y)
        assert p == pytest.approx(_poi_brute(list(x), list(y)))
        assert probability_of_improvement(y, x) == pytest.approx(1.0 - p)
    assert probability_of_improvement([1.0, 1.0], [0.0, 0.0]) == 1.0
    assert probability_of_improvement([0.5, 0.5], [0.5, 0.5]) == 0.5


def test_separated_intervals():
    assert separated((0.0, 0.2), (0.3, 1.0))
    assert separated((0.3, 1.0), (0.0, 0.2))
    assert not separated((0.0, 0.3), (0.3, 1.0))
    assert not separated((0.0, 1.0), (0.4, 0.5))


def test_bad_scores_are_refused():
    with pytest.raises(ValueError):
        iqm([])
    with pytest.raises(ValueError):
        probability_of_improvement([float("nan")], [0.0])


def _rliable_or_skip():
    try:
        from secmarl.rl.aggregate import _rliable

        _rliable()
    except ImportError as err:
        pytest.skip(str(err))


def test_bootstrap_interval_matches_the_exact_bootstrap_distribution():
    _rliable_or_skip()
    from secmarl.rl.aggregate import interval_estimates

    x = [0.0, 0.5, 1.0]
    # exact bootstrap distribution of the IQM (n = 3: no trimming, the mean) of 27 resamples
    means = sorted(_iqm_brute(list(r)) for r in itertools.product(x, repeat=3))
    lo_exact, hi_exact = np.quantile(means, [0.025, 0.975])
    est = interval_estimates({"a": x, "const": [0.4] * 5}, reps=4000, seed=0)
    a = est["a"]
    assert a.point == pytest.approx(0.5)
    # the percentile bounds of 4000 resamples land on atoms next to the exact quantiles
    atoms = sorted(set(means))
    k_lo = atoms.index(min(atoms, key=lambda v: abs(v - lo_exact)))
    k_hi = atoms.index(min(atoms, key=lambda v: abs(v - hi_exact)))
    assert atoms[max(0, k_lo - 1)] - 1e-9 <= a.low <= atoms[min(len(atoms) - 1, k_lo + 1)] + 1e-9
    assert atoms[max(0, k_hi - 1)] - 1e-9 <= a.high <= atoms[min(len(atoms) - 1, k_hi + 1)] + 1e-9
    c = est["const"]
    assert (c.point, c.low, c.high) == pytest.approx((0.4, 0.4, 0.4))


def test_poi_interval_contains_the_brute_force_point():
    _rliable_or_skip()
    from secmarl.rl.aggregate import poi_estimates

    x, y = [0.0, 0.2, 1.0, 1.0, 0.8], [0.0, 0.0, 0.5, 0.0, 0.0]
    e = poi_estimates({"x>y": (x, y)}, reps=1000)["x>y"]
    assert e.point == pytest.approx(_poi_brute(x, y))
    assert 0.0 <= e.low <= e.point <= e.high <= 1.0

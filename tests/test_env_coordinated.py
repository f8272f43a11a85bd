"""The coordinating reference controller (:class:`CoordinatedPlannerPolicy`) in the
environment, checked by the offline verifier; the robust plan (``crossing="any-order"``) flown
under heavy noise."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from secmarl.envs.reference import CoordinatedPlannerPolicy
from secmarl.plan import plan
from secmarl.scenario import load_scenario
from secmarl.verify import verify

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from robustness import _episode  # noqa: E402

HEAVY = (0.05, 0.5)


@pytest.fixture(scope="module")
def case():
    sc = load_scenario("two_drones")
    robust = plan(sc, crossing="any-order")
    return sc, robust


def test_noise_free_coordinated_flight_is_the_plan(case, tmp_path):
    sc, robust = case
    policy = CoordinatedPlannerPolicy(sc, plan=robust)
    path = tmp_path / "c.jsonl"
    ok, ok_any = _episode(sc, policy, True, (0.0, 0.0), 0, path)
    assert ok and ok_any
    assert policy.finished and policy.holds == 0  # on track: every group is ready at once
    v = verify(path, sc, crossing="any-order")
    names = [r.name for r in sc.regions]
    planned = [tuple(names[q] for q in g) for g in robust.prefix + robust.suffix]
    dedup = [g for k, g in enumerate(planned) if k == 0 or g != planned[k - 1]]
    assert list(v.path[: len(dedup)]) == dedup
    assert v.semantics == "lasso"


@pytest.mark.parametrize("seed", [0, 1])
def test_robust_plan_with_coordination_survives_heavy_noise(case, tmp_path, seed):
    sc, robust = case
    policy = CoordinatedPlannerPolicy(sc, plan=robust)
    ok, ok_any = _episode(sc, policy, True, HEAVY, seed, tmp_path / "c.jsonl")
    assert ok and ok_any

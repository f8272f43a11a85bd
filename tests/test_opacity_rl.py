"""The RL evaluator's reference policy flies a randomised plan by the episode's seed (issue 21).

``ReferencePolicy.reset(seed)`` is what :func:`secmarl.rl.evaluate.run_episode` calls per
episode; the oracle is the mixture itself: the runs drawn over many seeds must have the
mixture's frequencies, a seed must always give the same run, and an episode of the evaluator
must fly the run its seed draws (its states sample by sample are that run's trajectory).
"""

from __future__ import annotations

import numpy as np
import pytest

from secmarl.abstraction import build_wts
from secmarl.envs import secure_drones_v0
from secmarl.plan.opacity import SearchClass, opacity_plan, run_plan
from secmarl.rl.evaluate import run_episode
from secmarl.rl.policies import ReferencePolicy
from secmarl.scenario import load_scenario
from secmarl.trajectory import plan_trajectory

FAST = SearchClass(laps=(1,), tuples=(2,), anchors=1, shifts=0)  # O_plan, one alike pair


@pytest.fixture(scope="module")
def case():
    sc = load_scenario("two_drones")
    wts = build_wts(sc)
    return sc, wts, opacity_plan(sc, 0.75, wts=wts, search=FAST)


def test_seeds_draw_the_mixture_frequencies(case):
    sc, wts, op = case
    assert len(op.runs) >= 2
    policy = ReferencePolicy(sc, wts=wts, policy=op)
    n = 4000
    counts = np.zeros(len(op.runs))
    drawn = {}
    for s in range(n):
        policy.reset(s)
        drawn[s] = policy.planner.run_index
        counts[drawn[s]] += 1
    probs = np.array([float(r.probability) for r in op.runs])
    sd = np.sqrt(probs * (1 - probs) / n)
    assert np.all(np.abs(counts / n - probs) <= 4 * sd + 1e-12)
    for s in (0, 1, 17, 3999):  # same seed, same run, whatever came in between
        policy.reset(s + 1)
        policy.reset(s)
        assert policy.planner.run_index == drawn[s]


def test_the_evaluator_flies_the_run_of_its_seed(case):
    sc, wts, op = case
    policy = ReferencePolicy(sc, wts=wts, policy=op)
    seeds = {}
    for s in range(200):
        policy.reset(s)
        seeds.setdefault(policy.planner.run_index, s)
        if len(seeds) == len(op.runs):
            break
    for j, s in sorted(seeds.items()):
        policy.reset(seeds[(j + 1) % len(op.runs)])  # the evaluator must redraw from s
        n = policy.planner.episode_length(1)
        env = secure_drones_v0.parallel_env(scenario=sc, max_cycles=n, wts=wts)
        log = run_episode(env, policy, s, lasso=False)
        assert policy.planner.run_index == j
        expected = plan_trajectory(run_plan(op, j), wts, laps=2).x[: log.x.shape[0]]
        assert np.max(np.abs(log.x - expected)) < 1e-6
        for i in range(len(op.runs)):  # and the runs are told apart by their trajectories
            if i != j:
                other = plan_trajectory(run_plan(op, i), wts, laps=2).x[: log.x.shape[0]]
                assert np.max(np.abs(log.x - other)) > 1e-3

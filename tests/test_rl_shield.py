"""The security shield: random inputs through it never give a Type-A/B violation (verifier).

The oracle is the verifier (``secmarl.verify``, finite and stutter semantics) on the logged
rollouts; the same random episodes without the shield are insecure in some episode, so the test
fails if the shield stops filtering.
"""

from __future__ import annotations

import numpy as np
import pytest

from secmarl.rl.evaluate import evaluate_policy, summarize
from secmarl.rl.factory import EnvConfig, make_parallel_env, scenario_and_wts
from secmarl.rl.policies import load_policy

SEEDS = 4


def _scores(shield: bool, policy: str = "random", episodes: int = SEEDS, max_cycles: int = 400):
    env = make_parallel_env(EnvConfig(shield=shield, max_cycles=max_cycles))
    sc, wts = scenario_and_wts("two_drones")
    pol = load_policy(policy, env, scenario="two_drones")
    scores = evaluate_policy(env, pol, sc, episodes=episodes, wts=wts, scenario_ref="two_drones")
    return env, scores


@pytest.fixture(scope="module")
def random_runs():
    return _scores(False)[1], _scores(True)


def test_random_inputs_through_the_shield_are_secure(random_runs):
    plain, (env, shielded) = random_runs
    assert not all(s.type_a and s.type_b for s in plain)  # the oracle can fail
    for s in shielded:
        assert s.valid and s.type_a and s.type_b, s.rollout
    assert env.failures == 0
    assert summarize(shielded)["shield_interventions"] > 0


def test_the_shield_leaves_a_secure_plan_alone():
    # every move of the secure planner stays in the secure product: nothing to hold; an
    # episode of the plan's prefix and two suffix laps holds two laps of the product run
    from secmarl.rl.policies import ReferencePolicy

    sc, wts = scenario_and_wts("two_drones")
    n = ReferencePolicy(sc, wts=wts).planner.episode_length(2)
    _, ref = _scores(True, policy="reference", episodes=1, max_cycles=n)
    assert ref[0].shield_interventions == 0 and ref[0].task and ref[0].secure_task
    assert np.isfinite(ref[0].energy)


def test_shield_infos_and_config_roundtrip():
    cfg = EnvConfig(shield=True)
    assert EnvConfig.from_dict(cfg.to_dict()).shield
    env = make_parallel_env(cfg)
    obs, infos = env.reset(seed=1)
    first = env.possible_agents[0]
    assert set(infos[first]["shield"]) == {"held", "interventions", "failed"}
    assert env.observation_space(first).shape == obs[first].shape

"""Zero-sample baselines (secmarl.rl.baselines).

Oracles: the verifier (``secmarl.verify``) on the logged continuous rollouts, and Definitions 5
and 6 recomputed here from the scenario's observation maps and secret sets.
"""

from __future__ import annotations

import numpy as np
import pytest

from secmarl.rl.baselines import BASELINES, GreedyPolicy, RandomMaskedPolicy, make_baseline
from secmarl.rl.evaluate import evaluate_policy
from secmarl.rl.factory import EnvConfig, make_parallel_env, scenario_and_wts


def _type_b_ok(wts, regions) -> bool:
    """Definition 6: a drone in a secret region has a companion with its observation."""
    for i, r in enumerate(regions):
        if wts[i].secret[r]:
            obs = wts[i].observations[r]
            if not any(
                k != i and wts[k].observations[regions[k]] == obs for k in range(len(regions))
            ):
                return False
    return True


def test_greedy_does_the_case_study_securely():
    sc, wts = scenario_and_wts("two_drones")
    env = make_parallel_env(EnvConfig(max_cycles=480))
    policy = make_baseline("greedy", env, scenario="two_drones")
    assert isinstance(policy, GreedyPolicy)
    [score] = evaluate_policy(env, policy, sc, episodes=1, security="AB", wts=wts, laps=2)
    assert score.valid and score.task and score.secure_task
    assert score.type_a and score.type_b
    assert score.laps >= 2


class _Recording(RandomMaskedPolicy):
    def choose(self, regions, laps, mask):
        action = super().choose(regions, laps, mask)
        self.log.append((regions.copy(), mask.copy(), action))
        return action


def test_random_masked_only_takes_allowed_secure_moves():
    sc, wts = scenario_and_wts("two_drones")
    env = make_parallel_env(EnvConfig(max_cycles=480))
    policy = _Recording(env)
    policy.log = []
    scores = evaluate_policy(env, policy, sc, episodes=3, security="AB", wts=wts)
    assert len(policy.log) >= 3 * 12
    layer = policy.layer
    for regions, mask, action in policy.log:
        assert mask[action]
        target = layer.targets(regions, action)
        # Definition 6 at the target, independently of the secure product's tables
        assert _type_b_ok(wts, target)
        # every drone's move is a WTS transition (or a stay)
        for i, (a, b) in enumerate(zip(regions, target, strict=True)):
            assert a == b or any(t.source == a and t.target == b for t in wts[i].transitions)
    # and the verifier agrees: the noise-free runs are Type-A/B secure runs of the abstraction
    assert all(s.valid and s.type_a and s.type_b for s in scores)


def test_random_masked_draws_every_allowed_move_and_nothing_else():
    env = make_parallel_env(EnvConfig())
    policy = RandomMaskedPolicy(env)
    policy.reset(seed=1)
    mask = np.zeros(policy.layer.n_actions, dtype=bool)
    mask[[0, 3, 7]] = True
    picks = {policy.choose(np.array([3, 3]), {0: 0}, mask) for _ in range(300)}
    assert picks == {0, 3, 7}


def test_make_baseline_names():
    env = make_parallel_env(EnvConfig())
    for name in BASELINES:
        pol = make_baseline(name, env, scenario="two_drones")
        obs, infos = env.reset(seed=0)
        pol.reset(0)
        acts = pol(obs, infos)
        assert set(acts) == set(env.possible_agents)
    with pytest.raises(ValueError, match="unknown baseline"):
        make_baseline("nope", env, scenario="two_drones")

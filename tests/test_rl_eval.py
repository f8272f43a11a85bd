"""``secmarl rl eval`` on the case study: the secure planner against the random policy.

Oracles: the verifier's command line on the kept rollouts (``secmarl verify``), the WTS weights
along the path it reports, and the environment's own record of the applied inputs
(``infos["u"]``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from secmarl.cli import main
from secmarl.rl.evaluate import evaluate_policy, run_episode
from secmarl.rl.factory import EnvConfig, make_parallel_env, scenario_and_wts
from secmarl.rl.policies import RandomPolicy, load_policy


@pytest.fixture(scope="module")
def reference_and_random(tmp_path_factory):
    """Both policies, 3 episodes each, rollouts kept (one CLI call, like a user would)."""
    folder = tmp_path_factory.mktemp("rollouts")
    capture = pytest.MonkeyPatch()
    import io
    import sys

    buf = io.StringIO()
    capture.setattr(sys, "stdout", buf)
    try:
        code = main(
            [
                "rl",
                "eval",
                "--policy",
                "reference",
                "--policy",
                "random",
                "--episodes",
                "3",
                "--rollouts",
                str(folder),
                "--json",
            ]
        )
    finally:
        capture.undo()
    assert code == 0
    return json.loads(buf.getvalue(), parse_constant=_no_nan)["policies"], folder


def _no_nan(name):
    raise AssertionError(f"{name} is not strict JSON")


def test_reference_policy_is_correct_and_secure(reference_and_random):
    policies, _ = reference_and_random
    ref = policies["reference"]
    assert ref["episodes"] == 3
    assert ref["ltl_rate"] == 1.0
    assert ref["type_a_rate"] == 1.0 and ref["type_b_rate"] == 1.0
    assert ref["ok_rate"] == 1.0 and ref["valid_rate"] == 1.0
    assert ref["detection_rate"] == 0.0
    # LTL3 on the finite log alone: G F (...) can never be satisfied by a finite prefix
    assert ref["ltl3"] == {"satisfied": 0, "violated": 0, "inconclusive": 3}


def test_random_policy_misses_the_task(reference_and_random):
    rnd = reference_and_random[0]["random"]
    assert rnd["ltl_rate"] < 1.0 and rnd["ok_rate"] < 1.0
    assert 0.0 <= rnd["type_a_rate"] <= 1.0 and 0.0 <= rnd["type_b_rate"] <= 1.0


def test_kept_rollouts_pass_the_verifier_cli_exactly_when_eval_says_ok(reference_and_random):
    policies, folder = reference_and_random
    from secmarl.verify import read_rollout

    ref_logs = sorted((folder / "reference").glob("*.jsonl"))
    assert len(ref_logs) == 3
    assert all(read_rollout(p).loop is not None for p in ref_logs)  # logged as lassos
    assert main(["verify", *map(str, ref_logs)]) == 0
    rnd_logs = sorted((folder / "random").glob("*.jsonl"))
    assert len(rnd_logs) == 3
    codes = [main(["verify", str(p)]) for p in rnd_logs]
    assert sum(c == 0 for c in codes) == round(policies["random"]["ok_rate"] * 3)


def test_path_cost_is_the_weight_of_the_verifiers_path(reference_and_random, capsys):
    policies, folder = reference_and_random
    _, wts = scenario_and_wts("two_drones")
    costs = []
    for log in sorted((folder / "reference").glob("*.jsonl")):
        assert main(["verify", str(log), "--json"]) == 0
        path = json.loads(capsys.readouterr().out)["path"]
        total = 0.0
        for prev, cur in zip(path[:-1], path[1:], strict=True):
            for w, a, b in zip(wts, prev, cur, strict=True):
                i, j = w.index(a), w.index(b)
                total += w.weight(i, j) if (i != j or w.has_transition(i, i)) else 0.0
        costs.append(total)
    assert policies["reference"]["path_cost"] == pytest.approx(np.mean(costs))
    # the flown path contains the plan's prefix moves at least
    from secmarl.plan import plan

    assert np.mean(costs) >= plan(scenario_and_wts("two_drones")[0], wts=wts).prefix_cost


def test_energy_is_what_the_environment_applied():
    env = make_parallel_env(EnvConfig(max_cycles=30))
    policy = _Scaled(RandomPolicy({a: env.action_space(a) for a in env.possible_agents}), 1.5)
    # by hand: add up the inputs the environment reports as applied (it clips to the box; the
    # scaled random inputs are partly outside it)
    obs, infos = env.reset(seed=4)
    policy.reset(4)
    energy = 0.0
    while env.agents:
        obs, _, _, _, infos = env.step(policy(obs, infos))
        energy += sum(float(np.sum(np.square(i["u"]))) for i in infos.values()) * env.unwrapped.dt
    log = run_episode(env, policy, seed=4)
    assert log.steps == 30
    assert log.energy == pytest.approx(energy, rel=1e-9)
    assert np.abs(log.u).max() <= 3.0


class _Scaled:
    name = "scaled"

    def __init__(self, inner, k):
        self.inner, self.k = inner, k

    def reset(self, seed=None):
        self.inner.reset(seed)

    def __call__(self, obs, infos):
        return {a: self.k * u for a, u in self.inner(obs, infos).items()}


def test_eval_seeds_are_reproducible():
    cfg = EnvConfig(max_cycles=40)
    env = make_parallel_env(cfg)
    sc, wts = scenario_and_wts(cfg.scenario)
    pol = load_policy("random", env, scenario=cfg.scenario)
    a = evaluate_policy(env, pol, sc, episodes=2, seed=7, wts=wts)
    b = evaluate_policy(env, pol, sc, episodes=2, seed=7, wts=wts)
    assert [(s.energy, s.ltl3, s.type_a, s.type_b) for s in a] == [
        (s.energy, s.ltl3, s.type_a, s.type_b) for s in b
    ]

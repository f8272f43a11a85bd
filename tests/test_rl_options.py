"""The option-level learner: abstract moves flown by the planner's QP segments (secmarl.rl.options).

Oracles: the verifier (``secmarl.verify``) on the logged continuous rollouts, the planner's own
secure plan, and Definitions 5 and 6 recomputed here from the scenario's observation maps.
"""

from __future__ import annotations

import io
import json
import sys
from itertools import product

import numpy as np
import pytest

from secmarl.rl.evaluate import evaluate_policy
from secmarl.rl.factory import EnvConfig, make_parallel_env, scenario_and_wts
from secmarl.rl.options import OptionEnv, OptionLayer, OptionPolicy


class _Space:
    def __init__(self, shape=None, n=None):
        self.shape, self.n = shape, n


class _Scripted:
    """A stand-in for an SB3 model: picks its moves by a rule (no learning)."""

    def __init__(self, layer: OptionLayer, choose):
        self.observation_space = _Space(shape=(layer.obs_size,))
        self.action_space = _Space(n=layer.n_actions)
        self.choose = choose

    def predict(self, obs, deterministic=True):
        return self.choose(obs), None


def _regions_of(obs, layer):
    p = len(layer.region_names)
    step = 2 * p + 2
    return np.array(
        [int(np.argmax(obs[i * step : i * step + p])) for i in range(len(layer.agents))]
    )


def _evaluate(env, choose, episodes=1, secure=None):
    sc, wts = scenario_and_wts("two_drones")
    layer = OptionLayer(env, wts, secure=False)
    policy = OptionPolicy(_Scripted(layer, choose(layer)), env, secure=secure, live=False)
    scores = evaluate_policy(
        env, policy, sc, episodes=episodes, wts=wts, scenario_ref="two_drones", security="AB"
    )
    return scores, policy


def test_the_plans_moves_as_options_do_the_task_securely():
    # the secure plan's global moves, chosen one decision at a time, flown by the QP segments:
    # the verifier finds the continuous log a run of the abstraction with two laps, secure
    from secmarl.rl.policies import ReferencePolicy

    sc, wts = scenario_and_wts("two_drones")
    plan = ReferencePolicy(sc, wts=wts).planner.plan
    seq = list(plan.prefix) + list(plan.suffix) * 4

    def choose(layer):
        def act(obs):  # decision d (the observation's last entry, d / horizon) flies seq[d + 1]
            regions = _regions_of(obs, layer)
            decision = int(round(obs[-1] * layer.horizon))
            assert np.array_equal(regions, seq[decision])
            return layer.action_of(regions, seq[decision + 1])

        return act

    env = make_parallel_env(EnvConfig())
    (score,), _ = _evaluate(env, choose)
    assert score.valid and score.task and score.secure_task, score.rollout
    assert score.laps >= 2 and score.type_a and score.type_b


def test_random_options_are_secure_exactly_with_the_filter():
    rng = np.random.default_rng(0)

    def choose(layer):
        return lambda obs: int(rng.integers(layer.n_actions))

    plain, _ = _evaluate(make_parallel_env(EnvConfig(max_cycles=400)), choose, episodes=4)
    assert not all(s.type_a and s.type_b for s in plain)  # the oracle can fail
    shielded, policy = _evaluate(
        make_parallel_env(EnvConfig(max_cycles=400, shield=True)), choose, episodes=4
    )
    assert policy.layer.secure and policy.interventions > 0
    for s in shielded:
        assert s.valid and s.type_a and s.type_b, s.rollout
        assert s.shield_interventions == 0  # the low-level shield never had to act


def _definition_oracle(sc, wts, regions, copies, target):
    """Moves of the abstraction, Definition 6 and the Definition 5 estimator, from the scenario."""
    from secmarl.geometry import partition_of

    names = [r.name for r in sc.regions]
    adjacent = {frozenset(e) for e in partition_of(sc).adjacency}
    trans = [{(t.source, t.target) for t in w.transitions} for w in wts]
    obs = [[a.observation[n] for n in names] for a in sc.agents]
    for i in range(len(target)):
        a, b = int(regions[i]), int(target[i])
        if (a, b) not in trans[i] or (a != b and frozenset((a, b)) not in adjacent):
            return False
    if list(target) == list(regions):
        return True
    for i, r in enumerate(target):
        if wts[i].secret[r] and not any(
            obs[k][target[k]] == obs[i][r] for k in range(len(target)) if k != i
        ):
            return False
    for i, r in enumerate(target):
        nxt = {
            c2
            for c in np.flatnonzero(copies[i])
            for c2 in range(len(names))
            if (int(c), c2) in trans[i]
            and obs[i][c2] == obs[i][r]
            and not (wts[i].secret[r] and wts[i].secret[c2])
        }
        if not nxt:
            return False
    return True


def test_mask_is_definitions_5_and_6_and_the_moves():
    sc, wts = scenario_and_wts("two_drones")
    layer = OptionLayer(make_parallel_env(EnvConfig()), wts, secure=True)
    rng = np.random.default_rng(1)
    p = len(layer.region_names)
    checked = 0
    for regions in product(range(p), repeat=2):
        regions = np.array(regions)
        copies = rng.random((2, p)) < 0.4
        mask = layer.mask(regions, copies)
        seen = set()
        for action in range(layer.n_actions):
            target = tuple(layer.targets(regions, action))
            expect = _definition_oracle(sc, wts, regions, copies, target)
            if target in seen:  # a repeated move is masked once it has a first index
                assert not mask[action]
                continue
            seen.add(target)
            assert mask[action] == expect, (regions, target)
            checked += 1
    assert checked > 200


def test_option_env_counts_control_periods_and_ends_a_violated_task():
    env = OptionEnv(EnvConfig())
    env.reset(seed=0)
    q = {n: k for k, n in enumerate(env.layer.region_names)}
    start = np.array([q["q4"], q["q4"]])
    obs, r, terminated, truncated, info = env.step(env.layer.action_of(start, [q["q5"], q["q4"]]))
    assert info["task_violated"] and terminated and not truncated  # entered the obstacle
    assert env.env_steps == env.layer.segment_steps == 40
    assert obs.shape == env.observation_space.shape and env.observation_space.contains(obs)


def _cli_json(argv):
    from secmarl.cli import main

    buf = io.StringIO()
    mp = pytest.MonkeyPatch()
    mp.setattr(sys, "stdout", buf)
    try:
        code = main(argv)
    finally:
        mp.undo()
    return code, buf.getvalue()


def test_train_then_eval_cli(tmp_path):
    pytest.importorskip("sb3_contrib")
    out = tmp_path / "opt"
    code, _ = _cli_json(
        ["rl", "train", "--controller", "options", "--shield", "--steps", "480"]
        + ["--eval-freq", "0", "--out", str(out)]
    )
    assert code == 0
    record = json.loads((out / "train.json").read_text())
    assert record["controller"] == "options" and record["env_steps"] == 480
    assert record["decisions"] == 12 and record["options"]["mask"] == "secure+live"
    model = out / "model.zip"
    code, text = _cli_json(
        ["rl", "eval", "--policy", f"options:{model}", "--policy", str(model)]
        + ["--episodes", "1", "--json"]
    )
    assert code == 0
    a, b = json.loads(text)["policies"].values()
    assert a["type_b_rate"] == b["type_b_rate"] == 1.0  # shielded: secure whatever it learnt
    assert a["return"] == b["return"]  # both specs load the same option policy


def test_secure_distance_restricts_the_plain_one():
    from secmarl.envs.shaping import AbstractionPotential
    from secmarl.rl.options import secure_potential

    sc, wts = scenario_and_wts("two_drones")
    layer = OptionLayer(make_parallel_env(EnvConfig()), wts, secure=True)
    secure = secure_potential(layer)
    plain = AbstractionPotential.build(wts, layer.task_automaton)
    everything = AbstractionPotential.build(
        wts, layer.task_automaton, keep=np.ones(len(layer.region_names) ** 2, dtype=bool)
    )
    assert np.array_equal(everything.distance, plain.distance)
    assert np.all(secure.distance >= plain.distance)
    q = {n: k for k, n in enumerate(layer.region_names)}
    start = frozenset(layer.task_automaton.initial)
    # from the start, the secure route is longer than the plain one (d = 7, docs/rl.md)
    assert plain.abstract_distance([q["q4"], q["q4"]], start) == 7
    assert secure.abstract_distance([q["q4"], q["q4"]], start) > 7
    # a Type-B insecure global state (drone 1 alone in the secret q1) has no secure distance
    assert not np.isfinite(secure.abstract_distance([q["q1"], q["q6"]], start))


def test_eval_of_a_missing_option_model_names_the_field(capsys, tmp_path):
    from secmarl.cli import main

    code = main(["rl", "eval", "--policy", f"options:{tmp_path / 'none.zip'}", "--episodes", "1"])
    assert code == 2
    err = capsys.readouterr().err
    assert "policy" in err and "Traceback" not in err

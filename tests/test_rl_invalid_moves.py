"""RL training penalises region switches that are no move of the abstraction, by default.

Oracles: the verifier (a log with an invalid move is not a run of the abstraction) and the
environment's rewards without the penalty on the same actions.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from secmarl.errors import InputError
from secmarl.rl.evaluate import evaluate_policy
from secmarl.rl.factory import (
    DEFAULT_INVALID_MOVE_PENALTY,
    EnvConfig,
    make_centralized_env,
    make_parallel_env,
    scenario_and_wts,
)
from secmarl.rl.policies import RandomPolicy


def test_training_config_penalises_invalid_moves_by_default():
    assert DEFAULT_INVALID_MOVE_PENALTY > 0
    env = make_parallel_env(EnvConfig(max_cycles=5))
    assert env.unwrapped.invalid_move_penalty == DEFAULT_INVALID_MOVE_PENALTY
    off = make_parallel_env(EnvConfig(max_cycles=5, invalid_move_penalty=0.0))
    assert off.unwrapped.invalid_move_penalty == 0.0
    for bad in (-1.0, float("nan")):
        with pytest.raises(InputError, match="invalid_move_penalty"):
            make_parallel_env(EnvConfig(invalid_move_penalty=bad))
    # records written before the field existed load with the default
    old = {k: v for k, v in EnvConfig().to_dict().items() if k != "invalid_move_penalty"}
    assert EnvConfig.from_dict(old).invalid_move_penalty == DEFAULT_INVALID_MOVE_PENALTY


def test_centralized_reward_drops_by_the_penalty_at_each_invalid_move():
    """Same random actions with and without the penalty: the team rewards differ by exactly
    ``W x (drones flagged)`` at each step.  Uniform random inputs cut a corner in about one
    400-step walk in ten; seed 6 is one that does (asserted, so the check is not vacuous)."""
    rng = np.random.default_rng(6)
    actions = rng.uniform(-1, 1, (400, 4))
    runs = []
    for w in (0.0, 2.5):
        env = make_centralized_env(EnvConfig(max_cycles=400, invalid_move_penalty=w))
        env.reset(seed=6)
        rows = []
        for a in actions:
            _, r, term, trunc, info = env.step(a)
            flagged = sum(bool(i["invalid_move"]) for i in info["agents"].values())
            rows.append((r, flagged))
            if term or trunc:
                break
        runs.append(rows)
    assert len(runs[0]) == len(runs[1])
    assert sum(f for _, f in runs[0]) > 0
    for (r0, f0), (r1, f1) in zip(*runs, strict=True):
        assert f0 == f1 and r1 == pytest.approx(r0 - 2.5 * f0, abs=1e-9)


def test_evaluation_counts_invalid_moves_exactly_when_the_verifier_rejects(tmp_path):
    scenario, wts = scenario_and_wts("two_drones")
    env = make_parallel_env(EnvConfig(max_cycles=400))
    spaces = {a: env.action_space(a) for a in env.possible_agents}
    scores = evaluate_policy(
        env, RandomPolicy(spaces), scenario, episodes=10, seed=0, wts=wts, rollout_dir=tmp_path
    )
    kinds = set()
    for s in scores:
        assert s.valid == (s.invalid_moves == 0), (s.seed, s.invalid_moves, s.error)
        if not s.valid:
            assert "not a run of the abstraction" in (s.error or "")
        kinds.add(s.valid)
    assert kinds == {True, False}  # both kinds occur over these seeds (not a vacuous check)


def test_flag_reaches_the_training_record(tmp_path):
    pytest.importorskip("stable_baselines3")
    from secmarl.cli import main

    out = tmp_path / "ppo"
    argv = ["rl", "train", "--steps", "64", "--max-cycles", "16", "--eval-freq", "0"]
    argv += ["--invalid-move-penalty", "0.5", "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    record = json.loads((out / "train.json").read_text())
    assert record["env"]["invalid_move_penalty"] == 0.5
    with pytest.raises(SystemExit) as exc:
        main(["rl", "train", "--steps", "64", "--invalid-move-penalty", "-1"])
    assert exc.value.code == 2

"""Which reward RL trains on: the abstraction potential by default, others by --reward."""

from __future__ import annotations

import json

import numpy as np
import pytest

from secmarl.errors import InputError
from secmarl.rl.factory import EnvConfig, make_centralized_env, make_parallel_env


def test_default_config_trains_on_the_abstraction_potential():
    env = make_parallel_env(EnvConfig(max_cycles=5))
    base = env.unwrapped if hasattr(env, "unwrapped") else env
    assert EnvConfig().reward == "abstraction"
    assert base.reward_kind == "abstraction" and base.potential is not None
    with pytest.raises(InputError, match="reward"):
        make_parallel_env(EnvConfig(reward="nonsense"))


def test_centralized_reward_is_the_team_sum_of_potential_differences():
    env = make_centralized_env(EnvConfig(max_cycles=120))
    _, info = env.reset(seed=1)
    phi = info["agents"]["drone_1"]["potential"]
    rng = np.random.default_rng(0)
    checked = 0
    done = False
    while not done:
        _, reward, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        done = term or trunc
        d1 = info["agents"]["drone_1"]
        new = d1["potential"]
        events = (
            d1["nba_accepting"]
            or "obs" in d1["labels"]
            or "obs" in (info["agents"]["drone_2"]["labels"])
        )
        if not events:  # no acceptance bonus, no obstacle: only the shaping term, per drone
            assert reward == pytest.approx(2 * (phi - new))
            checked += 1
        phi = new
    assert checked > 50


def test_reward_flag_reaches_the_training_record(tmp_path):
    pytest.importorskip("stable_baselines3")
    from secmarl.cli import main

    out = tmp_path / "ppo"
    argv = ["rl", "train", "--steps", "64", "--max-cycles", "16", "--eval-freq", "0"]
    argv += ["--reward", "progress", "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    record = json.loads((out / "train.json").read_text())
    assert record["env"]["reward"] == "progress"
    with pytest.raises(SystemExit) as exc:
        main(["rl", "train", "--steps", "64", "--reward", "nonsense"])
    assert exc.value.code == 2

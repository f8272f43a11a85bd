"""Training with stable-baselines3 on the case study (tiny budgets) and loading the model back."""

from __future__ import annotations

import csv
import json
import warnings

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from secmarl.cli import main  # noqa: E402
from secmarl.rl.factory import EnvConfig, make_centralized_env  # noqa: E402


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo")
    argv = [
        "rl",
        "train",
        "--algo",
        "ppo",
        "--steps",
        "256",
        "--max-cycles",
        "64",
        "--seed",
        "3",
        "--eval-freq",
        "128",
        "--out",
        str(out),
        "--no-progress",
    ]
    assert main(argv) == 0
    return out


def test_centralized_case_study_passes_both_env_checkers():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make_centralized_env(EnvConfig(max_cycles=20))
    check_env(env, skip_render_check=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(make_centralized_env(EnvConfig(max_cycles=20)), warn=True)
    assert not [w for w in caught if "stable_baselines3" in str(w.filename)]


def test_train_writes_model_record_checkpoints_logs_and_curve(trained):
    assert (trained / "model.zip").is_file()
    record = json.loads((trained / "train.json").read_text())
    assert record["format"] == "secmarl.rl-train/1"
    assert (record["algo"], record["steps"], record["seed"]) == ("ppo", 256, 3)
    assert EnvConfig.from_dict(record["env"]) == EnvConfig(max_cycles=64)
    assert sorted(p.name for p in (trained / "checkpoints").iterdir())  # at least one
    with (trained / "logs" / "progress.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert rows and int(float(rows[-1]["time/total_timesteps"])) == 256
    with (trained / "learning_curve.csv").open() as fh:
        curve = list(csv.DictReader(fh))
    assert [int(r["steps"]) for r in curve] == [0, 128, 256]
    for row in curve:
        for key in ("ltl_rate", "type_a_rate", "type_b_rate", "detection_rate"):
            assert 0.0 <= float(row[key]) <= 1.0


def test_eval_loads_the_trained_model(trained, capsys):
    argv = [
        "rl",
        "eval",
        "--policy",
        str(trained / "model.zip"),
        "--episodes",
        "2",
        "--max-cycles",
        "64",
        "--json",
    ]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    ((name, rec),) = out["policies"].items()
    assert name == "ppo"
    assert rec["episodes"] == 2 and rec["steps"] <= 64
    for key in ("ltl_rate", "type_a_rate", "type_b_rate", "detection_rate", "ltl3_violated_rate"):
        assert 0.0 <= rec[key] <= 1.0
        lo, hi = rec[f"{key}_ci95"]
        assert 0.0 <= lo <= rec[key] <= hi <= 1.0
    assert rec["energy"] >= 0 and np.isfinite(rec["return"])


def test_same_seed_gives_the_same_model(trained, tmp_path):
    from stable_baselines3 import PPO

    again = tmp_path / "again"
    argv = [
        "rl",
        "train",
        "--steps",
        "256",
        "--max-cycles",
        "64",
        "--seed",
        "3",
        "--eval-freq",
        "0",
        "--out",
        str(again),
        "--no-progress",
    ]
    assert main(argv) == 0
    a = PPO.load(trained / "model.zip").policy.state_dict()
    b = PPO.load(again / "model.zip").policy.state_dict()
    assert all(np.array_equal(a[k].numpy(), b[k].numpy()) for k in a)


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_algorithms_train_and_save(algo, tmp_path):
    argv = [
        "rl",
        "train",
        "--algo",
        algo,
        "--steps",
        "120",
        "--max-cycles",
        "40",
        "--eval-freq",
        "0",
        "--out",
        str(tmp_path),
        "--no-progress",
    ]
    assert main(argv) == 0
    assert json.loads((tmp_path / "train.json").read_text())["algo"] == algo
    assert (tmp_path / "model.zip").is_file()

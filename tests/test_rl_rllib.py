"""``secmarl rl train --engine rllib``: one training iteration, then ``rl eval`` of the checkpoint.

Skipped unless Ray RLlib is installed (extra ``rllib``; CI installs ``.[test,rl,marl]`` only, ray is
large and pins gymnasium) and marked slow (starting Ray takes tens of seconds).
"""

from __future__ import annotations

import json

import pytest

pytest.importorskip("ray.rllib", reason="ray[rllib] (extra rllib) is not installed")
pytest.importorskip("stable_baselines3")

from secmarl.cli import main  # noqa: E402

pytestmark = pytest.mark.slow


def test_one_iteration_then_eval(tmp_path, capsys):
    out = tmp_path / "rllib"
    argv = ["rl", "train", "--engine", "rllib", "--steps", "100", "--max-cycles", "40"]
    assert main(argv + ["--out", str(out), "--num-env-runners", "0"]) == 0
    record = json.loads((out / "train.json").read_text())
    assert record["engine"] == "rllib" and record["controller"] == "shared"
    assert record["iterations"] == 1 and record["sampled_steps"] >= 100
    capsys.readouterr()
    ck = str(out / "checkpoint")
    argv = ["rl", "eval", "--policy", ck, "--episodes", "1", "--max-cycles", "40", "--json"]
    assert main(argv) == 0
    rec = json.loads(capsys.readouterr().out)["policies"]["rllib-ppo-shared"]
    assert rec["episodes"] == 1 and rec["steps"] == 40


def test_rllib_engine_trains_ppo_only(tmp_path, capsys):
    argv = ["rl", "train", "--engine", "rllib", "--algo", "sac", "--steps", "10"]
    assert main(argv + ["--out", str(tmp_path)]) == 2
    assert "ppo" in capsys.readouterr().err

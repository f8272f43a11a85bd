"""``secmarl rl compare`` end to end with a tiny budget: table, figure, JSON, runs, rollouts."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("stable_baselines3")

from secmarl.cli import main  # noqa: E402


def test_compare_writes_table_figure_and_json(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = [
        "rl",
        "compare",
        "--steps",
        "128",
        "--episodes",
        "2",
        "--max-cycles",
        "480",  # the default: the reference plan's prefix and one suffix lap fit
        "--out",
        str(out),
        "--curve-points",
        "1",
        "--curve-episodes",
        "1",
        "--no-progress",
    ]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    data = json.loads((out / "comparison.json").read_text())
    assert data["format"] == "secmarl.rl-comparison/1"
    assert list(data["policies"]) == ["reference", "random", "ppo", "ppo+sec"]
    assert data["budget"]["steps"] == 128 and data["budget"]["episodes"] == 2
    ref = data["policies"]["reference"]
    assert ref["ltl_rate"] == 1.0 and ref["type_a_rate"] == 1.0 and ref["type_b_rate"] == 1.0
    md = (out / "comparison.md").read_text()
    for name in data["policies"]:
        assert f"| {name} | 2 |" in md
        assert len(list((out / "rollouts" / name).glob(f"{name}-*.jsonl"))) == 2
    assert md in printed
    png = (out / "comparison.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    for run in ("ppo", "ppo_sec"):
        record = json.loads((out / run / "train.json").read_text())
        assert record["steps"] == 128
        assert (out / run / "learning_curve.csv").is_file()
    assert json.loads((out / "ppo_sec" / "train.json").read_text())["env"]["security_penalty"] > 0
    assert json.loads((out / "ppo" / "train.json").read_text())["env"]["security_penalty"] == 0


def test_compare_rejects_a_zero_penalty(tmp_path, capsys):
    argv = ["rl", "compare", "--steps", "64", "--security-penalty", "0", "--out", str(tmp_path)]
    assert main(argv) == 2
    assert "security_penalty" in capsys.readouterr().err

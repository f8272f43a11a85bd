"""``secmarl rl compare`` end to end with a tiny budget: table, figure, JSON, runs, rollouts."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("stable_baselines3")

from secmarl.cli import main  # noqa: E402


def test_compare_writes_table_figure_and_json(tmp_path, capsys):
    from secmarl.rl.factory import scenario_and_wts
    from secmarl.rl.policies import ReferencePolicy

    sc, wts = scenario_and_wts("two_drones")
    cycles = ReferencePolicy(sc, wts=wts).planner.episode_length(2)  # prefix + two laps
    out = tmp_path / "cmp"
    argv = [
        "rl",
        "compare",
        "--steps",
        "128",
        "--episodes",
        "2",
        "--max-cycles",
        str(cycles),
        "--out",
        str(out),
        "--curve-points",
        "1",
        "--curve-episodes",
        "1",
        "--seeds",
        "1",
        "--no-progress",
    ]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    data = json.loads((out / "comparison.json").read_text())
    assert data["format"] == "secmarl.rl-comparison/1"
    assert list(data["policies"]) == ["reference", "random", "ppo", "ppo+sec", "ppo+shield"]
    assert data["budget"]["steps"] == 128 and data["budget"]["episodes"] == 2
    ref = data["policies"]["reference"]
    assert ref["ltl_rate"] == 1.0 and ref["type_a_rate"] == 1.0 and ref["type_b_rate"] == 1.0
    # the planner's two laps per episode are the verifier's finite-log task (K = 2)
    assert ref["laps"] >= 2 and ref["task_rate"] == 1.0 and ref["secure_task_rate"] == 1.0
    md = (out / "comparison.md").read_text()
    for name in data["policies"]:
        assert f"| {name} | 2 |" in md
        assert len(list((out / "rollouts" / name).glob(f"{name}-*.jsonl"))) == 2
    assert md in printed
    verdict = printed.rstrip("\n").splitlines()[-1]  # the one-line verdict ends the output
    assert verdict.startswith("rl compare: 3 learners x 1 seed(s) x 128 steps, 5 policies")
    assert "task rate: reference 100%, random 0%" in verdict and str(out) in verdict
    png = (out / "comparison.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert data["policies"]["ppo+shield"]["type_b_rate"] == 1.0  # secure by construction
    assert json.loads((out / "ppo_shield" / "train.json").read_text())["env"]["shield"]
    for run in ("ppo", "ppo_sec", "ppo_shield"):
        record = json.loads((out / run / "train.json").read_text())
        assert record["steps"] == 128
        assert (out / run / "learning_curve.csv").is_file()
    assert json.loads((out / "ppo_sec" / "train.json").read_text())["env"]["security_penalty"] > 0
    assert json.loads((out / "ppo" / "train.json").read_text())["env"]["security_penalty"] == 0


def test_compare_rejects_a_zero_penalty(tmp_path, capsys):
    argv = ["rl", "compare", "--steps", "64", "--security-penalty", "0", "--out", str(tmp_path)]
    assert main(argv) == 2
    assert "security_penalty" in capsys.readouterr().err


def test_compare_over_training_seeds(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["rl", "compare", "--steps", "64", "--episodes", "1", "--seeds", "2", "--seed", "3"]
    argv += ["--curve-points", "1", "--curve-episodes", "1", "--out", str(out), "--no-progress"]
    argv += ["--no-shield"]
    assert main(argv) == 0
    data = json.loads((out / "comparison.json").read_text())
    assert data["budget"]["training_seeds"] == [3, 4]
    assert set(data["budget"]["train_seconds"]) == {"ppo", "ppo+sec"}
    for name, folder in (("ppo", "ppo"), ("ppo+sec", "ppo_sec")):
        rec = data["policies"][name]
        assert rec["training_seeds"] == [3, 4] and rec["episodes"] == 2
        for s in (3, 4):
            train = json.loads((out / folder / f"seed-{s}" / "train.json").read_text())
            assert train["seed"] == s
        per = [rec["per_seed"][str(s)] for s in (3, 4)]
        for key in ("task_rate", "type_b_rate", "energy", "return"):
            vals = [p[key] for p in per]
            assert rec[f"{key}_seeds"] == vals
            assert abs(rec[key] - sum(vals) / 2) < 1e-9
            lo, hi = rec[f"{key}_ci95"]
            assert lo <= rec[key] + 1e-12 and rec[key] <= hi + 1e-12
    assert "training seeds 3, 4" in (out / "comparison.md").read_text()
    # --resume re-evaluates the finished runs without training them again
    stamp = (out / "ppo" / "seed-3" / "model.zip").stat().st_mtime_ns
    capsys.readouterr()
    assert main(argv + ["--resume"]) == 0
    assert "reusing ppo (seed 3)" in capsys.readouterr().err
    assert (out / "ppo" / "seed-3" / "model.zip").stat().st_mtime_ns == stamp
    again = json.loads((out / "comparison.json").read_text())
    assert again["budget"]["train_seconds"] == data["budget"]["train_seconds"]


def test_aggregate_seeds_intervals_are_over_seeds():
    from secmarl.rl.compare import aggregate_seeds
    from secmarl.rl.evaluate import EpisodeScore, summarize

    def score(seed, ok):
        return EpisodeScore(
            seed=seed,
            ltl=False,
            ltl3="inconclusive",
            type_a=True,
            type_b=ok,
            ok=False,
            detected=False,
            valid=True,
            energy=float(seed),
            path_cost=1.0,
            ret=0.0,
            contacts=0.0,
            steps=10,
            task=ok,
            secure_task=ok,
            safety=True,
            laps=2.0 * ok,
        )

    per = {0: summarize([score(0, True), score(1, True)]), 1: summarize([score(0, False)] * 2)}
    rec = aggregate_seeds(per)
    assert rec["task_rate"] == 0.5 and rec["task_rate_seeds"] == [1.0, 0.0]
    # two seeds at 100% and 0%: the bootstrap interval over seeds is [0, 1], inside the support
    assert rec["task_rate_ci95"] == [0.0, 1.0]
    lo, hi = rec["energy_ci95"]  # energies 0.5 and 0.0 per seed: never below the smallest
    assert 0.0 <= lo <= rec["energy"] <= hi <= 0.5
    assert rec["task_rate_episodes_ci95"][0] > 0.0  # pooled Wilson over 4 episodes is narrower
    assert rec["episodes"] == 4 and rec["laps"] == 1.0


def test_compare_on_a_registered_task_runs_in_that_task(tmp_path, capsys):
    """``rl compare --task ID`` trains and scores in the task's environment and records it."""
    out = tmp_path / "cmp"
    argv = ["rl", "compare", "--task", "SecureDrones-L0-v0", "--steps", "128", "--episodes", "1"]
    argv += ["--max-cycles", "40", "--out", str(out), "--curve-points", "1"]
    argv += ["--curve-episodes", "1", "--seeds", "1", "--no-progress"]
    assert main(argv) == 0
    capsys.readouterr()
    budget = json.loads((out / "comparison.json").read_text())["budget"]
    assert budget["task"] == "SecureDrones-L0-v0"
    assert budget["scenario"] == "secure_drones_l0" and budget["max_cycles"] == 40
    assert budget["process_noise"] == 0.01  # the task's documented default, not compare's 0

"""``secmarl rl``: argument handling and bad input (exit 2, no traceback)."""

from __future__ import annotations

import pytest

from secmarl.cli import main


def test_rl_has_three_actions(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["rl", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for action in ("train", "eval", "compare"):
        assert action in out


@pytest.mark.parametrize(
    "argv",
    [
        ["rl", "train", "--algo", "dqn", "--steps", "10"],
        ["rl", "train", "--algo", "ppo"],  # --steps is required
        ["rl", "train", "--steps", "0"],
        ["rl", "train", "--steps", "10", "--security-penalty", "-1"],
        ["rl", "eval", "--episodes", "2"],  # --policy is required
        ["rl", "eval", "--policy", "random", "--episodes", "0"],
        ["rl", "compare", "--episodes", "x"],
    ],
)
def test_bad_flags_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert "error" in capsys.readouterr().err


def test_missing_model_file_is_bad_input(tmp_path, capsys):
    missing = tmp_path / "nope.zip"
    code = main(["rl", "eval", "--policy", str(missing), "--episodes", "1"])
    err = capsys.readouterr().err
    assert code == 2
    assert str(missing) in err and "Traceback" not in err


def test_without_the_rl_extra_training_names_the_extra(monkeypatch, tmp_path, capsys):
    import sys

    # importing stable_baselines3 now raises ImportError (torch stays: scipy looks it up)
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    code = main(["rl", "train", "--steps", "10", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert code == 2
    assert "secmarl[rl]" in err and "Traceback" not in err
    assert not (tmp_path / "run" / "model.zip").exists()

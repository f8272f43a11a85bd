"""Progress lines of long commands (issue 24): the helper on and off a terminal, ``--no-progress``
and the one-line verdict that ends ``secmarl rl`` commands."""

from __future__ import annotations

import io
import json
import sys

import pytest

from secmarl.cli import main
from secmarl.util.progress import Progress, format_seconds


class _Stream(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


def _clock(times):
    it = iter(times)
    last = [0.0]

    def now() -> float:
        last[0] = next(it, last[0])
        return last[0]

    return now


def test_terminal_mode_redraws_one_line_with_an_eta():
    out = _Stream(tty=True)
    bar = Progress("train ppo", 100, unit="steps", stream=out, clock=_clock([0, 0.05, 1, 2, 4]))
    assert bar.tty
    bar.update(0)
    bar.update(1)  # 0.05 s after the first draw: throttled
    bar.update(25)  # t = 1
    bar.update(50)  # t = 2
    text = out.getvalue()
    assert "\n" not in text and text.count("\r") == 3
    last = text.split("\r")[-1]
    assert last.startswith("train ppo [##########..........]  50% 50/100 steps")
    assert "ETA 2 s" in last  # 2 s for 50 steps, 50 to go
    bar.update(100)  # t = 4: the end is always drawn
    bar.close()
    final = out.getvalue().split("\r")[-1]
    assert final.startswith("train ppo [####################] 100% 100/100 steps, 4 s")
    assert "ETA" not in final and out.getvalue().endswith("\n")


def test_terminal_mode_pads_a_shorter_redraw_and_lets_notes_through():
    out = _Stream(tty=True)
    bar = Progress("x", 10, stream=out, clock=_clock([0, 1, 2, 3]))
    bar.update(0)
    bar.update(5)  # t = 1
    bar.write("a note")  # the line is wiped, the note gets its own line, the bar is redrawn
    wide = len("x [##########..........]  50% 5/10, 1 s, ETA 1 s")
    assert out.getvalue().endswith(
        "\r" + " " * wide + "\ra note\n\rx [##########..........]  50% 5/10, 2 s, ETA 2 s"
    )
    bar.update(10)  # t = 3: a shorter line, padded over the longer one
    drawn = out.getvalue().split("\r")[-1]
    assert drawn.rstrip(" ") == "x [####################] 100% 10/10, 3 s"
    assert len(drawn) == wide


def test_plain_mode_writes_periodic_lines_not_carriage_returns():
    out = _Stream(tty=False)
    times = [0, 5, 12, 13, 30, 31]
    bar = Progress("eval random", 6, unit="episodes", stream=out, interval=10, clock=_clock(times))
    assert not bar.tty
    for done in range(6):  # t = 0 (start line), 5 (quiet), 12 (line), 13, 30 (line), 31
        bar.update(done)
    bar.finish()
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    assert lines[0] == "eval random: 0% (0/6 episodes)"
    assert lines[1] == "eval random: 33% (2/6 episodes), 12 s, ETA 24 s"
    assert lines[2] == "eval random: 66% (4/6 episodes), 30 s, ETA 15 s"
    assert lines[-1] == "eval random: 100% (6/6 episodes), 31 s"
    assert len(lines) == 4  # close() repeats nothing


def test_disabled_progress_writes_nothing():
    out = _Stream(tty=True)
    with Progress("quiet", 3, stream=out, enabled=False) as bar:
        for k in range(4):
            bar.update(k)
        bar.write("note")
    assert out.getvalue() == ""


def test_default_stream_is_stderr_and_its_isatty_decides(monkeypatch, capsys):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    Progress("t", 2).finish()
    assert "\r" in capsys.readouterr().err
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    Progress("t", 2).finish()
    err = capsys.readouterr().err
    assert "\r" not in err and err.splitlines()[-1].startswith("t: 100% (2/2)")


def test_format_seconds():
    assert [format_seconds(s) for s in (0, 59.4, 60, 3599, 3600, float("nan"))] == [
        "0 s",
        "59 s",
        "1 min 00 s",
        "59 min 59 s",
        "1 h 00 min",
        "?",
    ]


_EVAL = ["rl", "eval", "--policy", "random", "--episodes", "2", "--max-cycles", "20"]


def test_rl_eval_shows_progress_and_ends_with_a_verdict(monkeypatch, capsys):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    assert main(_EVAL) == 0
    captured = capsys.readouterr()
    err = captured.err.splitlines()
    assert err[0] == "[1/1] eval random: 0% (0/2 episodes)"
    assert err[-1].startswith("[1/1] eval random: 100% (2/2 episodes)")
    last = captured.out.rstrip("\n").splitlines()[-1]
    assert last.startswith("rl eval: 1 policy x 2 episodes in ")
    assert "random task 0%" in last and "rollouts not kept" in last


def test_rl_eval_redraws_on_a_terminal(monkeypatch, capsys):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main(_EVAL) == 0
    err = capsys.readouterr().err
    assert "\r[1/1] eval random [" in err and "100% 2/2 episodes" in err


def test_no_progress_silences_but_keeps_the_verdict(capsys, tmp_path):
    argv = [*_EVAL, "--no-progress", "--json", "--rollouts", str(tmp_path / "r")]
    assert main(argv) == 0
    captured = capsys.readouterr()
    json.loads(captured.out)  # stdout stays JSON: the verdict goes to stderr
    assert captured.err.splitlines() == [captured.err.strip()]  # one line: the verdict
    assert (
        captured.err.startswith("rl eval: 1 policy x 2 episodes")
        and str(tmp_path / "r") in captured.err
    )


def test_short_rl_train_prints_progress_and_the_final_verdict(monkeypatch, capsys, tmp_path):
    pytest.importorskip("stable_baselines3")
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    out = tmp_path / "ppo"
    argv = ["rl", "train", "--steps", "64", "--max-cycles", "16", "--eval-freq", "64"]
    assert main([*argv, "--out", str(out)]) == 0
    captured = capsys.readouterr()
    err = captured.err.splitlines()
    assert err[0] == "train ppo: 0% (0/64 steps)"
    assert err[-1].startswith("train ppo: 100% (64/64 steps)")
    last = captured.out.rstrip("\n").splitlines()[-1]
    assert last.startswith("rl train: ppo trained 64 steps (seed 0) in ")
    assert "last learning-curve point (64 steps): task 0%" in last
    assert f"files in {out} (" in last and "model.zip" in last
    assert main([*argv, "--out", str(tmp_path / "quiet"), "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert "%" not in captured.err
    assert captured.out.rstrip("\n").splitlines()[-1].startswith("rl train: ppo trained 64 steps")


def test_sb3_callback_counts_the_steps_ppo_trains():
    pytest.importorskip("stable_baselines3")
    from secmarl.rl.progress import training_total

    assert training_total("ppo", 64, {"n_steps": 64}) == 64
    assert training_total("PPO", 65, {"n_steps": 64}) == 128
    assert training_total("td3", 65, {"n_steps": 64}) == 65


def test_rl_intruder_reports_each_stage_and_a_verdict(monkeypatch, capsys, tmp_path):
    pytest.importorskip("stable_baselines3")
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    argv = ["rl", "intruder", "--episodes", "1", "--steps", "64", "--against", "random"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    err = captured.err.splitlines()
    for stage in ("built-in intruder", "train PPO intruder", "learned intruder"):
        assert any(line.startswith(f"[1/1] against random: {stage}: 0% (0/") for line in err)
        assert any(line.startswith(f"[1/1] against random: {stage}: 100%") for line in err)
    last = captured.out.rstrip("\n").splitlines()[-1]
    assert last.startswith("rl intruder: 1 drone policy in ")
    assert "against random built-in 0%, learned " in last
    assert str(tmp_path / "intruder.json") in last
    assert main([*argv, "--out", str(tmp_path), "--no-learned", "--no-progress", "--json"]) == 0
    captured = capsys.readouterr()
    json.loads(captured.out)
    assert (
        captured.err.startswith("rl intruder: 1 drone policy")
        and "%" not in captured.err.split(";")[0]
    )

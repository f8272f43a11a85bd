"""``secmarl demo`` never loses a user's data (issue 26, "Data loss (fix first)").

The demo may replace only regular files it wrote itself (their bytes recorded in the manifest
of ``--out``); anything else at its names is refused with exit 2 and nothing touched, before the
work and again when the files move.  Signals clean up the temporary files.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

import secmarl.cli.demo as demo
from secmarl.cli import main
from secmarl.errors import OutputError


def _tree(root: Path) -> dict[str, bytes | None]:
    """Every path under ``root`` (relative), with the bytes of files (None for folders)."""
    return {
        str(p.relative_to(root)): (None if p.is_dir() else p.read_bytes())
        for p in sorted(root.rglob("*"))
    }


def _run(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    _, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, err


def _demo(out, **kw):
    options = dict(laps=1, frames=2, gif=False, png=False, progress=False)
    return demo.run_demo("two_drones", out, report=lambda *_: None, **{**options, **kw})


def test_a_user_folder_at_a_demo_name_is_refused_and_kept(tmp_path, capsys):
    """The issue's case: ``o/episode.gif`` is a folder holding ``thesis.tex``."""
    out = tmp_path / "o"
    (out / "episode.gif").mkdir(parents=True)
    (out / "episode.gif" / "thesis.tex").write_text("three years of work")
    before = _tree(tmp_path)
    code, err = _run(capsys, "demo", "--no-gif", "--quiet", "--out", out)
    assert code == 2
    assert "episode.gif" in err and "is a folder the demo did not write" in err
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("name", demo.DEMO_FILES)
def test_a_file_the_demo_did_not_write_is_refused(tmp_path, capsys, name):
    out = tmp_path / "o"
    out.mkdir()
    (out / name).write_bytes(b"the user's own " + name.encode())
    before = _tree(tmp_path)
    code, err = _run(capsys, "demo", "--no-gif", "--quiet", "--out", out)
    assert code == 2 and name in err and "was not written by secmarl demo" in err
    assert _tree(tmp_path) == before


def test_an_edited_demo_file_is_no_longer_the_demos(tmp_path):
    out = tmp_path / "o"
    _demo(out)
    (out / "verdict.json").write_text("my notes on the verdict")
    before = _tree(tmp_path)
    with pytest.raises(OutputError, match="verdict.json: --out: was not written by secmarl demo"):
        _demo(out)
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("kind", ["garbage", "folder", "symlink"])
def test_a_manifest_that_is_not_the_demos_is_refused(tmp_path, kind):
    out = tmp_path / "o"
    out.mkdir()
    manifest = out / demo.MANIFEST
    if kind == "garbage":
        manifest.write_text("{not json")
    elif kind == "folder":
        manifest.mkdir()
        (manifest / "keep.txt").write_text("keep")
    else:
        (tmp_path / "elsewhere.json").write_text("{}")
        manifest.symlink_to(tmp_path / "elsewhere.json")
    before = _tree(tmp_path)
    with pytest.raises(OutputError, match="not a manifest written by secmarl demo"):
        _demo(out)
    assert _tree(tmp_path) == before


def test_its_own_folder_is_replaced_and_stale_own_files_removed(tmp_path):
    out = tmp_path / "o"
    _demo(out, png=True)
    assert {p.name for p in out.iterdir()} == set(demo.DEMO_FILES) - {"episode.gif"} | {
        demo.MANIFEST
    }
    png = (out / "timeline.png").read_bytes()
    _demo(out, seed=3)  # no pictures this time: the earlier run's PNGs are its own, so removed
    assert {p.name for p in out.iterdir()} == {"rollout.jsonl", "verdict.json", demo.MANIFEST}
    assert png  # (they were real files)
    _demo(out)  # and a third run on its own output again
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no staging folder left


def test_a_file_that_appears_during_the_run_is_never_replaced(tmp_path, monkeypatch):
    out = tmp_path / "o"
    real = demo._trajectories_png

    def user_writes_meanwhile(path, *a, **k):
        (out / "trajectories.png").write_bytes(b"a picture the user saved meanwhile")
        (out / "notes.txt").write_text("written during the run")
        return real(path, *a, **k)

    monkeypatch.setattr(demo, "_trajectories_png", user_writes_meanwhile)
    out.mkdir()
    with pytest.raises(OutputError, match="trajectories.png"):
        _demo(out, png=True)
    assert (out / "trajectories.png").read_bytes() == b"a picture the user saved meanwhile"
    assert (out / "notes.txt").read_text() == "written during the run"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_a_foreign_file_written_during_the_run_survives(tmp_path, monkeypatch):
    """The old demo swapped the whole folder and deleted it; files now move one by one."""
    out = tmp_path / "o"
    real = demo._trajectories_png

    def user_writes_meanwhile(*a, **k):
        (out / "thesis.tex").write_text("saved while the demo ran")
        return real(*a, **k)

    monkeypatch.setattr(demo, "_trajectories_png", user_writes_meanwhile)
    _demo(out)  # an earlier run, so that out exists
    _demo(out, png=True)
    assert (out / "thesis.tex").read_text() == "saved while the demo ran"
    assert (out / "trajectories.png").read_bytes()[:4] == b"\x89PNG"


def test_sigterm_during_the_demo_leaves_nothing_behind(tmp_path, monkeypatch, capsys):
    out = tmp_path / "o"
    _demo(out)
    before = _tree(tmp_path)

    def killed(*a, **k):
        os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(demo, "_trajectories_png", killed)
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--no-gif", "--quiet", "--out", str(out)])
    assert exc.value.code == 128 + signal.SIGTERM
    assert _tree(tmp_path) == before  # no .o.new-* folder, no half-written file
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handler is restored


def test_sigterm_while_writing_a_rollout_leaves_no_temporary_file(tmp_path, monkeypatch):
    """The signal arrives when the rollout is written, just before its rename."""
    real_replace = os.replace

    def killed_before_rename(src, dst, *a, **k):
        if str(dst).endswith("big.jsonl"):
            os.kill(os.getpid(), signal.SIGTERM)
        return real_replace(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", killed_before_rename)
    with pytest.raises(SystemExit) as exc:
        main(["plan", "two_drones", "--rollout", str(tmp_path / "big.jsonl")])
    assert exc.value.code == 128 + signal.SIGTERM
    assert list(tmp_path.iterdir()) == []


def test_demo_out_that_cannot_be_written_is_exit_2(capsys, tmp_path):
    code, err = _run(capsys, "demo", "--no-gif", "--quiet", "--out", "/proc/x")
    assert code == 2 and "/proc/x" in err


def test_demo_negative_seed_is_a_usage_error(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--seed", "-1", "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    assert "--seed" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_pgf_figures_need_latex(tmp_path, capsys):
    import shutil

    import matplotlib

    if shutil.which(matplotlib.rcParams["pgf.texsystem"]):
        pytest.skip("a TeX system is installed: PGF can be written")
    for flag in ("--plot", "--timeline"):
        code, err = _run(capsys, "plan", "two_drones", flag, tmp_path / "p.pgf")
        assert code == 2 and flag in err and "p.pgf" in err and "not on PATH" in err
    assert list(tmp_path.iterdir()) == []


def test_output_and_header_names_too_long_for_the_file_system(tmp_path, capsys):
    import json

    long_out = tmp_path / ("x" * 300 + ".jsonl")
    code, err = _run(capsys, "plan", "example1", "--rollout", long_out)
    assert code == 2 and "--rollout" in err and "cannot be a file name" in err
    log = tmp_path / "ok.jsonl"
    assert main(["plan", "example1", "--rollout", str(log)]) == 0
    lines = log.read_text().splitlines()
    header = json.loads(lines[0])
    header["scenario"] = "y" * 5000
    log.write_text("\n".join([json.dumps(header), *lines[1:]]) + "\n")
    capsys.readouterr()
    code, err = _run(capsys, "verify", log)
    assert code == 2 and "scenario" in err and "(5000 characters)" in err
    assert "cannot be a file name" in err

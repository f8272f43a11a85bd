"""Output paths (issue 11): checked before the work, never clobber an input, never half written.

Each case failed on the old code: a traceback after planning (``--rollout DIR``, ``--plot DIR``,
``--plot x.xyz``, a 3-D ``--plot``, a non-UTF-8 ``--evaluate``), the scenario replaced by JSONL
(``--rollout same.toml``), a symlink replaced instead of written through, a file outside
``demo --out`` overwritten through a symlink, a mixed demo folder after an interruption.
"""

from __future__ import annotations

import json
import os

import pytest

from secmarl.cli import main
from secmarl.scenario import packaged_path


@pytest.fixture
def example1(tmp_path):
    path = tmp_path / "example1.toml"
    path.write_bytes(packaged_path("example1").read_bytes())
    return path


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def test_rollout_onto_the_scenario_is_refused(example1, capsys):
    before = example1.read_bytes()
    code, out, err = _run(capsys, "plan", example1, "--rollout", example1)
    assert code == 2 and "--rollout" in err and "is also an input" in err
    assert out == ""  # refused before planning
    assert example1.read_bytes() == before


def test_rollout_onto_the_evaluated_document_is_refused(example1, tmp_path, capsys):
    doc = tmp_path / "plan.json"
    assert main(["plan", str(example1), "--json"]) == 0
    doc.write_text(capsys.readouterr().out)
    before = doc.read_bytes()
    code, _, err = _run(capsys, "plan", example1, "--evaluate", doc, "--rollout", doc)
    assert code == 2 and "is also an input" in err
    assert doc.read_bytes() == before


@pytest.mark.parametrize("flag", ["--rollout", "--plot"])
def test_output_that_is_a_folder_is_refused_before_planning(tmp_path, capsys, flag):
    code, out, err = _run(capsys, "plan", "two_drones", flag, tmp_path)
    assert code == 2 and f"{tmp_path}: {flag}: is a folder" in err
    assert out == ""


def test_output_under_a_file_is_refused(example1, tmp_path, capsys):
    code, out, err = _run(capsys, "plan", example1, "--rollout", example1 / "out.jsonl")
    assert code == 2 and "Not a directory" in err and out == ""


def test_plot_with_unknown_type_is_refused_before_planning(tmp_path, capsys):
    code, out, err = _run(capsys, "plan", "two_drones", "--plot", tmp_path / "p.xyz")
    assert code == 2 and "unsupported image type '.xyz'" in err and out == ""
    assert list(tmp_path.iterdir()) == []


def test_plot_of_a_3d_scenario_is_refused_before_planning(tmp_path, capsys):
    sc = tmp_path / "cube.toml"
    sc.write_text(
        'format = "secmarl.scenario/1"\n[workspace]\nbounds = [[0, 2], [0, 1], [0, 1]]\n'
        '[[regions]]\nname = "a"\nbounds = [[0, 1], [0, 1], [0, 1]]\nlabels = ["p"]\n'
        '[[regions]]\nname = "b"\nbounds = [[1, 2], [0, 1], [0, 1]]\n'
        "[dynamics]\nA = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]\nB = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n"
        "b = [0, 0, 0]\nu_min = [-1, -1, -1]\nu_max = [1, 1, 1]\n"
        '[[agents]]\nname = "d"\ninitial = ["a"]\n[task]\nltl = "G F p"\n'
    )
    code, out, err = _run(capsys, "plan", sc, "--plot", tmp_path / "p.png")
    assert code == 2 and "2-D" in err and "3-D" in err and out == ""


def test_evaluate_non_utf8_and_deep_json_exit_2(example1, tmp_path, capsys):
    bad = tmp_path / "latin1.json"
    bad.write_bytes(b'{"prefix": "\xe9"}')
    code, _, err = _run(capsys, "plan", example1, "--evaluate", bad)
    assert code == 2 and f"{bad}: not UTF-8" in err
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    code, _, err = _run(capsys, "plan", example1, "--evaluate", deep)
    assert code == 2 and "nested too deeply" in err


def test_rollout_symlink_is_written_through(example1, tmp_path, capsys):
    target = tmp_path / "real.jsonl"
    target.write_text("old\n")
    link = tmp_path / "link.jsonl"
    link.symlink_to(target)
    code, _, _ = _run(capsys, "plan", example1, "--rollout", link)
    assert code == 0
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert json.loads(target.read_text().splitlines()[0])["format"] == "secmarl.rollout/1"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_rollout_onto_a_device_or_a_link_to_the_input_is_refused(example1, tmp_path, capsys):
    link = tmp_path / "null.jsonl"
    link.symlink_to(os.devnull)
    code, out, err = _run(capsys, "plan", example1, "--rollout", link)
    assert code == 2 and "not a regular file" in err and out == ""
    alias = tmp_path / "alias.jsonl"
    alias.symlink_to(example1)
    before = example1.read_bytes()
    code, _, err = _run(capsys, "plan", example1, "--rollout", alias)
    assert code == 2 and "is also an input" in err
    assert example1.read_bytes() == before


def test_same_file_for_two_outputs_is_refused(capsys, tmp_path):
    out = tmp_path / "x.png"
    code, _, err = _run(capsys, "plan", "two_drones", "--rollout", out, "--plot", out)
    assert code == 2 and "is also the --rollout output" in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into read-only folders")
def test_read_only_folder_is_refused_before_planning(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        code, out, err = _run(capsys, "plan", "two_drones", "--rollout", ro / "r.jsonl")
        assert code == 2 and "not writable" in err and out == ""
    finally:
        ro.chmod(0o700)


# ---------------------------------------------------------------------------------------- demo
def _demo(out, **kw):
    from secmarl.cli.demo import run_demo

    return run_demo(
        "two_drones",
        out,
        laps=1,
        frames=2,
        gif=False,
        png=False,
        progress=False,
        report=lambda *_: None,
        **kw,
    )


def test_demo_out_existing_file_is_refused(tmp_path, capsys):
    f = tmp_path / "file.txt"
    f.write_text("keep")
    code, _, err = _run(capsys, "demo", "--out", f, "--quiet", "--no-gif")
    assert code == 2 and "is not a folder" in err and f.read_text() == "keep"


def test_demo_never_writes_through_a_symlink_in_out(tmp_path):
    """A symlink at one of the demo's names is not the demo's: refused, nothing touched."""
    from secmarl.errors import OutputError

    out = tmp_path / "out"
    out.mkdir()
    precious = tmp_path / "precious.txt"
    precious.write_text("precious")
    (out / "verdict.json").symlink_to("../precious.txt")
    with pytest.raises(OutputError, match="verdict.json.*symlink"):
        _demo(out)
    assert precious.read_text() == "precious"
    assert (out / "verdict.json").is_symlink()
    assert sorted(p.name for p in out.iterdir()) == ["verdict.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "precious.txt"]


def test_demo_interrupted_leaves_the_old_folder_untouched(tmp_path, monkeypatch):
    import secmarl.cli.demo as demo

    out = tmp_path / "out"
    _demo(out)  # an earlier demo's own files (recorded in its manifest)
    old = {p.name: p.read_bytes() for p in out.iterdir()}
    assert set(old) == {"rollout.jsonl", "verdict.json", demo.MANIFEST}

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(demo, "_trajectories_png", interrupted)
    with pytest.raises(KeyboardInterrupt):
        demo.run_demo("two_drones", out, laps=1, gif=False, progress=False, report=lambda *_: None)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temporary sibling left


def test_demo_refuses_a_folder_with_foreign_files(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "thesis.tex").write_text("mine")
    code, _, err = _run(capsys, "demo", "--out", out, "--quiet", "--no-gif")
    assert code == 2 and "thesis.tex" in err and (out / "thesis.tex").read_text() == "mine"


@pytest.mark.parametrize("bad", ["input", "p.xyz", "folder", "missing/p.png", "timeline.xyz"])
def test_figure_outputs_are_checked_before_any_work(tmp_path, capsys, bad):
    """`verify --plot` and `plan --timeline` (added with the figures) are checked up front too."""
    log = tmp_path / "run.jsonl"
    assert main(["plan", "two_drones", "--rollout", str(log)]) == 0
    capsys.readouterr()
    before = log.read_bytes()
    if bad == "timeline.xyz":
        code, out, err = _run(capsys, "plan", "two_drones", "--timeline", tmp_path / bad)
        assert code == 2 and "--timeline" in err and out == ""
    else:
        target = {"input": log, "folder": tmp_path}.get(bad, tmp_path / bad)
        code, out, err = _run(capsys, "verify", log, "--plot", target)
        assert code == 2 and "--plot" in err and out == ""  # refused before verifying
    assert log.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.jsonl"]

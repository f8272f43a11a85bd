"""``secmarl demo``: the main job runs end to end and writes what it promises."""

from __future__ import annotations

import json

from PIL import Image

from secmarl.cli import main


def test_demo_writes_verified_rollout_png_and_gif(tmp_path, capsys):
    out = tmp_path / "demo"
    code = main(["demo", "--out", str(out), "--frames", "6", "--quiet", "--json"])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "verify ok" in text and "Type-A secure" in text and "Type-B secure" in text
    summary = json.loads(text[text.index("{") :])
    assert summary["ok"] and summary["max_error"] < 1e-9
    assert summary["verdict"]["ltl"]["verdict"] == "satisfied"
    assert summary["online"] == {"type_a": True, "type_b": True}
    with Image.open(out / "trajectories.png") as png:
        assert png.size[0] > 400 and png.size[1] > 400
    with Image.open(out / "timeline.png") as png:
        assert png.size[0] > 400 and png.size[1] > 300
    assert summary["files"]["timeline"].endswith("timeline.png")
    with Image.open(out / "episode.gif") as gif:
        assert 6 <= gif.n_frames <= 8
    verdict = json.loads((out / "verdict.json").read_text())
    assert verdict["ok"] is True
    header = json.loads((out / "rollout.jsonl").read_text().splitlines()[0])
    assert header["format"] == "secmarl.rollout/1" and header["scenario"] == "two_drones"
    assert header["loop"] is not None
    # the folder holds only files the demo knows it writes, so the README's command can be
    # run again into the same folder (the demo replaces a folder of its own files only)
    from secmarl.cli.demo import DEMO_FILES, MANIFEST

    assert {f.name for f in out.iterdir()} == set(DEMO_FILES) | {MANIFEST}
    capsys.readouterr()
    assert main(["demo", "--out", str(out), "--frames", "6", "--quiet", "--no-gif"]) == 0
    # the earlier run's GIF was the demo's own (its bytes are in the manifest): removed as stale
    assert {f.name for f in out.iterdir()} == set(DEMO_FILES) - {"episode.gif"} | {MANIFEST}


def test_demo_rejects_abstract_and_missing_scenarios(tmp_path, capsys):
    assert main(["demo", "--scenario", "example1", "--out", str(tmp_path), "--quiet"]) == 2
    assert "geometric" in capsys.readouterr().err
    assert main(["demo", "--scenario", str(tmp_path / "nope.toml"), "--out", str(tmp_path)]) == 2

"""Every command line in README.md's command block runs as written (issue 24).

The block is what a user copies into a shell, so each line must run: no synopsis brackets, no
placeholder files.  Each ``secmarl`` line runs in-process, in order, in a scratch folder holding
the repository files the lines name; the expected exit code is 0 unless the line's comment says
``exit N``.  The ``rl`` lines (minutes of training, extra ``rl``) are parsed, not run.
"""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

from secmarl.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def _command_lines() -> list[str]:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = readme.split("```sh\n. .venv/bin/activate", 1)[1].split("```", 1)[0]
    return [line for line in block.splitlines() if line.startswith("secmarl ")]


def _expected_code(line: str) -> int:
    found = re.search(r"#.*\(exit (\d)\)", line)
    return int(found.group(1)) if found else 0


def test_the_block_names_only_files_that_exist_or_that_earlier_lines_write():
    lines = _command_lines()
    assert len(lines) >= 15
    for line in lines:
        assert "[" not in line.split("#")[0].replace("'", "").split("--word")[0], line
        for word in shlex.split(line, comments=True):
            if "/" in word and not word.startswith("-") and word.endswith((".json", ".toml")):
                assert (ROOT / word).is_file(), word


def test_every_line_runs(tmp_path, monkeypatch, capsys):
    for rel in ("tests/data/paper_plan.json", "docs/examples/no_plan.toml"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, tmp_path / rel)
    monkeypatch.chdir(tmp_path)
    parser = build_parser()
    for line in _command_lines():
        argv = shlex.split(line, comments=True)[1:]
        if argv[0] == "rl":
            parser.parse_args(argv)  # options only: these train for minutes
            continue
        if argv[0] == "demo":
            argv += ["--quiet", "--no-gif", "--laps", "1"]
        code = main(argv)
        err = capsys.readouterr().err
        assert code == _expected_code(line), (line, err)
        assert "Traceback" not in err

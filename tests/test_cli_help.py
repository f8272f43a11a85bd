"""Every sub-command has a description, every option a help text, and no help shows raw
reStructuredText markup (double backticks)."""

from __future__ import annotations

import argparse

from secmarl.cli import build_parser


def _parsers(parser: argparse.ArgumentParser, path=("secmarl",)):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def test_every_command_and_option_is_described():
    problems = []
    for path, p in _parsers(build_parser()):
        cmd = " ".join(path)
        if not (p.description or "").strip():
            problems.append(f"{cmd}: no description")
        text = p.format_help()
        if "``" in text:
            problems.append(f"{cmd}: raw ``double backticks`` in the help")
        for action in p._actions:
            if isinstance(action, argparse._HelpAction | argparse._SubParsersAction):
                continue
            if action.option_strings and not (action.help or "").strip():
                problems.append(f"{cmd} {action.option_strings[0]}: no help text")
    assert not problems, "\n".join(problems)


def test_shared_dynamics_error_is_reported_once(tmp_path, capsys):
    from secmarl.cli import main
    from secmarl.scenario.generate import grid_scenario_text

    text = grid_scenario_text(1, 3, 3).replace("u_max = [3.0, 3.0]", "u_max = [3.0, 3.0, 1.0]")
    path = tmp_path / "s.toml"
    path.write_text(text)
    assert main(["scenario", "check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "dynamics.u_max: wrong shape (3,): expected (2,)" in err[0]


def test_default_output_folders_are_ignored():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    ignored = set((root / ".gitignore").read_text().split())
    parser = build_parser()
    defaults = {"demo-out/"}
    for _path, p in _parsers(parser):
        for action in p._actions:
            if action.dest == "out" and isinstance(action.default, str):
                defaults.add(action.default.split("/")[0] + "/")
    defaults.add("rl_runs/")  # rl train's default rl_runs/<algo> (computed at run time)
    assert defaults <= ignored, defaults - ignored
    readme = (root / "README.md").read_text()
    assert ". .venv/bin/activate" in readme
    first_bare = readme.index("\nsecmarl ")
    assert readme.index(". .venv/bin/activate") < first_bare

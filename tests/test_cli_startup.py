"""The CLI starts without importing what it does not run (issue 24, "Speed of the surface").

Guarded by what is imported, not by a clock: ``secmarl --version`` and ``secmarl --help``
import no sub-command module and none of the heavy libraries; ``secmarl COMMAND --help`` imports
only that command's module.  The stub help lines of ``secmarl --help`` equal each module's own.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from secmarl.cli import SUBCOMMANDS, SUMMARIES, build_parser

HEAVY = (
    "numpy",
    "scipy",
    "matplotlib",
    "piqp",
    "networkx",
    "gymnasium",
    "pettingzoo",
    "torch",
    "stable_baselines3",
    "secmarl.rl",
    "secmarl.envs",
    "secmarl.plan",
)

_PROBE = """
import json, sys
from secmarl.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(json.dumps(sorted(m for m in sys.modules if m.startswith(("secmarl", *{heavy})))))
"""


def _imported(*argv: str) -> set[str]:
    code = _PROBE.format(heavy=repr(HEAVY))
    out = subprocess.run(
        [sys.executable, "-c", code, *argv], capture_output=True, text=True, check=True
    ).stdout
    return set(json.loads(out.splitlines()[-1]))


def _loaded(modules: set[str], name: str) -> bool:
    return any(m == name or m.startswith(name + ".") for m in modules)


@pytest.mark.parametrize("argv", [["--version"], ["--help"], []])
def test_version_and_help_import_no_subcommand(argv):
    modules = _imported(*argv)
    assert not [h for h in HEAVY if _loaded(modules, h)]
    assert not [m for m in modules if m.startswith("secmarl.cli.") and m != "secmarl.cli"]


@pytest.mark.parametrize("command", ["scenario", "ltl", "plan", "verify"])
def test_a_subcommand_help_imports_only_that_subcommand(command):
    modules = _imported(command, "--help")
    assert f"secmarl.cli.{command}" in modules
    others = {f"secmarl.cli.{c}" for c in SUBCOMMANDS} - {f"secmarl.cli.{command}"}
    assert not modules & others
    assert not [h for h in HEAVY if _loaded(modules, h)]


def test_stub_help_lines_equal_the_modules_own():
    full = build_parser()
    (sub,) = [a for a in full._actions if a.dest == "command"]
    own = {action.dest: action.help for action in sub._choices_actions}
    assert own == SUMMARIES


def test_unknown_command_is_a_usage_error(capsys):
    from secmarl.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["plna"])
    assert exc.value.code == 2 and "invalid choice" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [("rl", "--help"), ("rl", "train", "--help")])
def test_rl_help_imports_no_learning_stack(argv):
    """``rl --help`` reads its defaults from light modules: no torch, SB3, scipy.stats or
    matplotlib (scipy.stats alone costs about 1 s of start-up)."""
    modules = _imported(*argv)
    heavy = ("torch", "stable_baselines3", "scipy.stats", "matplotlib")
    assert not [h for h in heavy if _loaded(modules, h)]
    assert not _loaded(modules, "secmarl.rl.compare")

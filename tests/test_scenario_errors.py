"""Malformed scenarios: one test per error kind; exit 2, a message naming file, line and field."""

from __future__ import annotations

import pytest

from secmarl.cli import main
from secmarl.errors import ScenarioError
from secmarl.scenario import loads_scenario

BASE = """\
format = "secmarl.scenario/1"
name = "tiny"

[workspace]
bounds = [[0.0, 2.0], [0.0, 1.0]]

[[regions]]
name = "left"
vertices = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
labels = ["home"]
observation = "y1"

[[regions]]
name = "right"
vertices = [[1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0]]
labels = ["goal"]
observation = "y1"
secret = true

[[agents]]
name = "a1"
A = [[0.0, 0.0], [0.0, 0.0]]
B = [[1.0, 0.0], [0.0, 1.0]]
b = [0.0, 0.0]
u_min = [-1.0, -1.0]
u_max = [1.0, 1.0]
initial = ["left"]

[task]
ltl = "G F goal"
security = "A"
beta = 0.5
"""

RIGHT = "vertices = [[1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0]]"

CASES = {
    "non_convex": (
        RIGHT,
        "vertices = [[1.0, 0.0], [2.0, 0.0], [1.5, 0.5], [2.0, 1.0], [1.0, 1.0]]",
        "regions[1].vertices",
        "not convex",
        15,
    ),
    "degenerate": (
        RIGHT,
        "vertices = [[1.0, 0.0], [2.0, 0.0], [1.5, 0.0]]",
        "regions[1].vertices",
        "degenerate",
        15,
    ),
    "overlap": (
        RIGHT,
        "vertices = [[0.5, 0.0], [2.0, 0.0], [2.0, 1.0], [0.5, 1.0]]",
        "regions[1].vertices",
        "overlaps",
        15,
    ),
    "gap": (
        RIGHT,
        "vertices = [[1.2, 0.0], [2.0, 0.0], [2.0, 1.0], [1.2, 1.0]]",
        "regions",
        "gaps",
        7,
    ),
    "outside": (
        RIGHT,
        "vertices = [[1.0, 0.0], [2.5, 0.0], [2.5, 1.0], [1.0, 1.0]]",
        "regions[1].vertices",
        "outside the workspace",
        15,
    ),
    "unknown_region": (
        'initial = ["left"]',
        'initial = ["middle"]',
        "agents[0].initial",
        "unknown region name 'middle'",
        27,
    ),
    "matrix_shape": (
        "B = [[1.0, 0.0], [0.0, 1.0]]",
        "B = [[1.0, 0.0, 0.0]]",
        "agents[0].B",
        "wrong shape",
        23,
    ),
    "u_box": (
        "u_min = [-1.0, -1.0]",
        "u_min = [-1.0, 2.0]",
        "agents[0].u_min",
        "u_min > u_max",
        25,
    ),
    "security": (
        'security = "A"',
        'security = "C"',
        "task.security",
        "unknown security kind 'C'",
        31,
    ),
    "beta": ("beta = 0.5", "beta = 1.5", "task.beta", "[0, 1]", 32),
    "suffixed_label": (
        'labels = ["goal"]',
        'labels = ["goal_2"]',
        "regions[1].labels",
        "_<digits>",
        16,
    ),
    "label_operator": (
        'labels = ["goal"]',
        'labels = ["Fuel"]',
        "regions[1].labels",
        "not a valid atomic proposition",
        16,
    ),
    "format": (
        'format = "secmarl.scenario/1"',
        'format = "other/9"',
        "format",
        "secmarl.scenario/1",
        1,
    ),
    "missing_field": ('name = "a1"\n', "", "agents[0].name", "is required", 20),
    "unknown_key": ("beta = 0.5", "beta = 0.5\nbetta = 0.4", "task.betta", "unknown key", 33),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_each_error_kind(tmp_path, capsys, case):
    old, new, fld, words, line = CASES[case]
    assert old in BASE
    text = BASE.replace(old, new, 1)
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    assert main(["scenario", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    first = err.splitlines()[0]
    assert first.startswith("secmarl scenario: error: ")
    assert f"{path}:{line}: {fld}: " in first, first
    assert words in first
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, source="x.toml")
    assert info.value.field == fld and info.value.line == line


def test_valid_base_passes(tmp_path, capsys):
    path = tmp_path / "ok.toml"
    path.write_text(BASE)
    assert main(["scenario", "check", str(path)]) == 0
    assert "ok" in capsys.readouterr().out


def test_every_problem_is_reported(tmp_path, capsys):
    text = BASE.replace('security = "A"', 'security = "C"').replace("beta = 0.5", "beta = -1")
    path = tmp_path / "two.toml"
    path.write_text(text)
    assert main(["scenario", "check", str(path)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and "task.security" in err[0] and "task.beta" in err[1]


def test_toml_syntax_error_has_a_line(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace("beta = 0.5", "beta = = 0.5"))
    assert main(["scenario", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:32: invalid TOML" in err and "Traceback" not in err


def test_missing_file(capsys):
    assert main(["scenario", "check", "/nonexistent/dir/s.toml"]) == 2
    assert "no such scenario file" in capsys.readouterr().err


def test_show_bad_input_exits_2(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace("beta = 0.5", "beta = 7"))
    assert main(["scenario", "show", str(path), "--json"]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and "task.beta" in cap.err


ALTERNATIVES = [
    '"x"',
    "[]",
    "{}",
    "true",
    "-1",
    "0",
    "[[1, 2], [3]]",
    '[["a"]]',
    "nan",
    "inf",
    "[1.0, 2.0]",
    '{ A = 1, b = "2" }',
]


def test_any_mistyped_value_gives_a_scenario_error_not_a_crash():
    lines = BASE.splitlines()
    keyed = [k for k, line in enumerate(lines) if "=" in line and not line.startswith("[")]
    for k in keyed:
        key = lines[k].split("=")[0].strip()
        for alt in ALTERNATIVES:
            text = "\n".join(lines[:k] + [f"{key} = {alt}"] + lines[k + 1 :])
            try:
                loads_scenario(text, source="m.toml")
            except ScenarioError as err:
                assert err.field and str(err).startswith("m.toml:"), (key, alt, str(err))

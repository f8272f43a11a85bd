"""Hostile scenario numbers and types (issue 11): exit 2 with file:line: field, never a traceback.

Every case failed on the old code with a traceback (OverflowError, ValueError, QhullError,
MemoryError) or was silently accepted (strings and booleans coerced to numbers).
"""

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

[[regions]]
name = "right"
bounds = [[1.0, 2.0], [0.0, 1.0]]
labels = ["goal"]

[dynamics]
A = [[0.0, 0.0], [0.0, 0.0]]
B = [[1.0, 0.0], [0.0, 1.0]]
b = [0.0, 0.0]
u_min = [-1.0, -1.0]
u_max = [1.0, 1.0]

[[agents]]
name = "a1"
initial = ["left"]

[task]
ltl = "G F goal"
beta = 0.5

[control]
horizon = 4.0
steps = 40
gamma = 1.0
crossing = 0.5
"""

BIG = "9" * 400

#: (old text, new text, field, words in the message)
CASES = {
    "beta_huge_int": ("beta = 0.5", f"beta = {BIG}", "task.beta", "1e9"),
    "vertices_huge_int": (
        "vertices = [[0.0, 0.0], [1.0, 0.0]",
        f"vertices = [[0.0, {BIG}], [1.0, 0.0]",
        "regions[0].vertices",
        "1e9",
    ),
    "vertices_1e308": (
        "vertices = [[0.0, 0.0], [1.0, 0.0]",
        "vertices = [[0.0, -1e308], [1.0, 0.0]",
        "regions[0].vertices",
        "1e9",
    ),
    "bounds_1e308": (
        "bounds = [[1.0, 2.0], [0.0, 1.0]]",
        "bounds = [[1.0, 1e308], [0.0, 1.0]]",
        "regions[1].bounds",
        "1e9",
    ),
    "workspace_1e308": (
        "bounds = [[0.0, 2.0], [0.0, 1.0]]",
        "bounds = [[-1e308, 1e308], [0.0, 1.0]]",
        "workspace.bounds",
        "1e9",
    ),
    "A_huge_int": ("A = [[0.0, 0.0]", f"A = [[{BIG}, 0.0]", "dynamics.A", "1e9"),
    "horizon_huge_int": ("horizon = 4.0", f"horizon = {BIG}", "control.horizon", "1e9"),
    "horizon_1e308": ("horizon = 4.0", "horizon = 1e308", "control.horizon", "1e9"),
    "horizon_range": ("horizon = 4.0", "horizon = 2e6", "control.horizon", "1e+06"),
    "gamma_huge_int": ("gamma = 1.0", f"gamma = {BIG}", "control.gamma", "1e9"),
    "crossing_huge_int": ("crossing = 0.5", f"crossing = {BIG}", "control.crossing", "1e9"),
    "steps_1e30": ("steps = 40", "steps = 1000000000000000000000000000000", "control.steps", ""),
    "steps_memory": ("steps = 40", "steps = 9000", "control.steps", "GiB"),
    "bounds_strings_bools": (
        "bounds = [[1.0, 2.0], [0.0, 1.0]]",
        'bounds = [["1", "2"], ["0", true]]',
        "regions[1].bounds",
        "strings and booleans",
    ),
    "u_min_bool": ("u_min = [-1.0, -1.0]", "u_min = [-1.0, false]", "dynamics.u_min", "booleans"),
    "beta_bool": ("beta = 0.5", "beta = true", "task.beta", "True"),
    "steps_float": ("steps = 40", "steps = 40.0", "control.steps", "integer"),
    "A_dt_overflow": ("A = [[0.0, 0.0]", "A = [[1e6, 0.0]", "dynamics.A", "overflows"),
    "input_dim": (
        "B = [[1.0, 0.0], [0.0, 1.0]]\nb = [0.0, 0.0]\nu_min = [-1.0, -1.0]\nu_max = [1.0, 1.0]",
        "B = [" + ", ".join(["[" + ", ".join(["1.0"] * 30) + "]"] * 2) + "]\nb = [0.0, 0.0]\n"
        f"u_min = [{', '.join(['-1.0'] * 30)}]\nu_max = [{', '.join(['1.0'] * 30)}]",
        "dynamics.B",
        "limit",
    ),
}


def _line(text: str, needle: str) -> int:
    return next(k + 1 for k, line in enumerate(text.splitlines()) if needle in line)


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_number_is_exit_2_with_field(case, tmp_path, capsys):
    old, new, fld, words = CASES[case]
    assert old in BASE
    text = BASE.replace(old, new, 1)
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    assert main(["scenario", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    first = err.splitlines()[0]
    assert f"{path}:" in first and f": {fld}: " in first, first
    assert words in first, first
    assert len(first) < 400, "a 400-digit number must not be echoed whole"


def test_bad_number_names_the_line(tmp_path):
    text = BASE.replace("beta = 0.5", f"beta = {BIG}")
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, source="s.toml")
    assert info.value.line == _line(text, "beta =")


def test_u_max_override_below_shared_u_min_is_reported_at_the_agent(tmp_path):
    text = BASE.replace('initial = ["left"]', 'initial = ["left"]\nu_max = [1.0, -2.0]')
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, source="s.toml")
    assert info.value.field == "agents[0].u_max"
    assert info.value.line == _line(text, "u_max = [1.0, -2.0]")
    assert "np.float64" not in str(info.value)


def test_workspace_error_lists_only_its_keys():
    text = BASE.replace("bounds = [[0.0, 2.0], [0.0, 1.0]]", "")
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, source="s.toml")
    msgs = [str(e) for e in info.value.errors if e.field == "workspace"]
    assert msgs and "'halfspaces' or 'bounds'" in msgs[0] and "vertices" not in msgs[0]


def test_deep_toml_and_long_integer_are_input_errors(tmp_path):
    deep = BASE + "x = " + "[" * 3000 + "]" * 3000 + "\n"
    with pytest.raises(ScenarioError, match="nested too deeply"):
        loads_scenario(deep, source="s.toml")
    with pytest.raises(ScenarioError, match="4300 digits"):
        loads_scenario(BASE.replace("beta = 0.5", "beta = " + "9" * 5000), source="s.toml")


def test_limits_accept_the_boundary():
    text = BASE.replace("horizon = 4.0", "horizon = 1e6").replace("steps = 40", "steps = 4000")
    text = text.replace("gamma = 1.0", "gamma = 1e-6")
    sc = loads_scenario(text, source="s.toml")
    assert sc.control.horizon == 1e6 and sc.control.steps == 4000


def test_long_values_are_not_echoed_whole(tmp_path, capsys):
    text = BASE.replace('initial = ["left"]', "initial = [" + ", ".join(["1"] * 5000) + "]")
    text = text.replace('name = "tiny"', 'name = ""').replace('ltl = "G F goal"', "ltl = 7")
    path = tmp_path / "long.toml"
    path.write_text(text)
    assert main(["scenario", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "agents[0].initial" in err and all(len(line) < 300 for line in err.splitlines())

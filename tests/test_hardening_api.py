"""Hostile input at the scenario loader and the planner's Python API (issue 26).

Each case failed on the old code: a traceback (``TypeError`` from a format string, a raw
``QhullError``, ``OSError: File name too long``, ``AttributeError``/``IndexError`` deep in the
planner), a silent acceptance (``labels = "scan"``, ``beta='0.5'``, ``ltl=`` ignored), a wrong
answer (no plan at a subnormal ``beta``) or a quadratic run time (abstract scenarios with many
regions).  Now each is a project error naming the input (exit 2 on the command line, with
``file:line: field``), or the correct answer.
"""

from __future__ import annotations

import math
import re
import time

import pytest

from secmarl.cli import main
from secmarl.errors import (
    ArgumentTypeError,
    InputError,
    LTLSyntaxError,
    ScenarioError,
    ScenarioTypeError,
)
from secmarl.scenario import load_scenario, loads_scenario

GEOMETRIC = """\
format = "secmarl.scenario/1"
name = "tiny"
description = "two cells"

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
epsilon = 0.01
crossing = 0.5
"""


def _line(text: str, needle: str) -> int:
    return next(k + 1 for k, line in enumerate(text.splitlines()) if needle in line)


def _cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out
    return code, out, err


def _check_and_plan(capsys, path, field: str, words: str, line: int | None = None) -> None:
    """``scenario check`` and ``plan`` of ``path``: exit 2, one line naming file:line: field."""
    for argv in (("scenario", "check", path), ("plan", path)):
        code, out, err = _cli(capsys, *argv)
        assert code == 2, (argv, out, err)
        first = err.splitlines()[0]
        where = f"{path}:{line if line is not None else ''}"
        assert where in first and f": {field}: " in first and words in first, first


# ------------------------------------------------------------------ control.epsilon / gamma
@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("epsilon", "1e9", "must lie in [0, 1e6], got 1e9"),
        ("gamma", "1e9", "must lie in (0, 1e6], got 1e9"),
        ("epsilon", "-1.0", "must lie in [0, 1e6], got -1"),
        ("gamma", "0.0", "must lie in (0, 1e6], got 0"),
    ],
)
def test_control_gamma_and_epsilon_out_of_range_name_the_field(key, value, words, tmp_path, capsys):
    """The old range check formatted a missing lower bound with ``:g`` (``TypeError``)."""
    text = GEOMETRIC.replace(f"{key} = ", f"{key} = {value}\n# was ", 1)
    path = tmp_path / f"{key}.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, source="s.toml")
    assert info.value.field == f"control.{key}" and info.value.line == _line(text, f"{key} = ")
    _check_and_plan(capsys, path, f"control.{key}", words, _line(text, f"{key} = "))


# ------------------------------------------------------------------ tiny geometry
def _scaled(scale: float) -> str:
    """GEOMETRIC with every coordinate multiplied by ``scale``."""
    out = []
    for line in GEOMETRIC.splitlines():
        if line.startswith(("bounds", "vertices")):
            line = re.sub(r"\d+\.\d+", lambda m: repr(float(m.group(0)) * scale), line)
        out.append(line)
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("scale", [1e-300, 1e-100, 1e-6])
def test_tiny_workspace_is_a_scenario_error_not_a_solver_dump(scale, tmp_path, capsys):
    """Scaled by 1e-300 the old loader died in Qhull (a raw multi-line dump); at 1e-6 it
    lost the adjacency and answered "no plan" for a plannable task."""
    text = _scaled(scale)
    assert "bounds = [[0.0, " + repr(2.0 * scale) in text
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, source="s.toml")
    fields = {e.field for e in info.value.errors}
    assert {"workspace.bounds", "regions[0].vertices", "regions[1].bounds"} <= fields
    assert "too small" in info.value.message and "below 0.001" in info.value.message
    path = tmp_path / "tiny.toml"
    path.write_text(text)
    for argv in (("scenario", "check", path), ("plan", path)):
        code, out, err = _cli(capsys, *argv)
        assert code == 2 and out == ""
        assert "qhull" not in err.lower() and "piqp" not in err.lower()
        assert all(": too small: " in line for line in err.splitlines()), err


def test_small_but_resolvable_geometry_still_plans():
    p_unit = _plan_text(GEOMETRIC.replace("epsilon = 0.01", "epsilon = 0.0"))
    p_small = _plan_text(_scaled(1e-2).replace("epsilon = 0.01", "epsilon = 0.0"))
    assert p_small.named_suffix == p_unit.named_suffix == (("right",),)


def _plan_text(text):
    from secmarl.plan import plan

    return plan(loads_scenario(text, source="s.toml"))


# ------------------------------------------------------------------ names and paths too long
@pytest.mark.parametrize("kind", ["name", "path", "deep path"])
def test_names_longer_than_the_file_system_allows(kind, tmp_path, capsys):
    source = {
        "name": "a" * 300,
        "path": str(tmp_path / ("b" * 300 + ".toml")),
        "deep path": "c/" * 3000 + "x.toml",
    }[kind]
    with pytest.raises(ScenarioError) as info:
        load_scenario(source)
    err = info.value
    assert "too long for the file system" in err.message
    assert err.file is not None and err.file.startswith(source[:20]) and len(err.file) < 200
    out_file = tmp_path / "run.jsonl"
    for argv in (("scenario", "check", source), ("plan", source, "--rollout", out_file)):
        code, _, stderr = _cli(capsys, *argv)
        assert code == 2 and "too long for the file system" in stderr
        assert len(stderr.splitlines()) == 1 and len(stderr) < 400
    assert not out_file.exists()


def test_a_name_with_a_nul_character_is_a_scenario_error():
    with pytest.raises(ScenarioError) as info:
        load_scenario("two\0drones")
    assert "\0" not in str(info.value)


# ------------------------------------------------------------------ list and string fields
EXAMPLE = load_scenario("example1").path.read_text()


@pytest.mark.parametrize(
    ("old", "new", "field", "words"),
    [
        ('labels = ["data"]', 'labels = "data"', "regions[0].labels", "got a string, 'data'"),
        ('initial = ["A", "F", "B", "E", "C", "D"]', 'initial = "A"', "agents[0].initial", "A"),
        ('name = "example1"', 'name = "example1"\ndescription = 5', "description", "an integer"),
        ('name = "A"', 'name = "A"\ndescription = ["x"]', "regions[0].description", "a list"),
        ("[task]", "[task]\ndescription = 1.5", "task.description", "must be a string"),
        (
            '[[agents]]\nname = "agent1"',
            '[[agents]]\nname = "agent1"\ndescription = true',
            "agents[0].description",
            "a boolean",
        ),
    ],
)
def test_list_and_string_fields_refuse_other_types(old, new, field, words, tmp_path, capsys):
    assert old in EXAMPLE, old
    text = EXAMPLE.replace(old, new, 1)
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, source="e.toml")
    assert info.value.field == field and words in info.value.message
    line = _line(text, new.splitlines()[-1])
    assert info.value.line == line
    path = tmp_path / "e.toml"
    path.write_text(text)
    _check_and_plan(capsys, path, field, words, line)


def test_a_string_is_still_one_transition_target():
    text = EXAMPLE.replace('to = ["F", "B"]', 'to = "F"', 1)
    assert loads_scenario(text, source="e.toml").transitions[0].targets == ("F",)


# ------------------------------------------------------------------ many abstract regions
def _ring(n: int, bad_labels: bool = False) -> str:
    lines = ['format = "secmarl.scenario/1"', 'kind = "abstract"']
    for i in range(n):
        label = '"bad_1"' if bad_labels else ('"goal"' if i == n - 1 else "")
        lines += ["[[regions]]", f'name = "r{i}"', f"labels = [{label}]"]
    for i in range(n):
        lines += ["[[transitions]]", f'from = "r{i}"', f'to = ["r{(i + 1) % n}", "r{i}"]']
    lines += ["[[agents]]", 'name = "a"', 'initial = ["r0"]', "[task]", 'ltl = "G F goal"']
    return "\n".join(lines) + "\n"


def test_checking_many_abstract_regions_is_linear():
    """20,000 regions took 16 s (a list looked up per transition); 10^5 over 60 s."""
    text = _ring(20_000)
    t = time.process_time()
    sc = loads_scenario(text, source="ring.toml")
    took = time.process_time() - t
    assert len(sc.regions) == 20_000 and sc.region_index("r19999") == 19_999
    assert took < 8, took  # about 1.5 s, of which 0.6 s is tomllib


def test_reporting_an_error_in_every_region_is_linear():
    """Each error looked its line up among all table headers, and its duplicate among all
    errors: quadratic in the number of errors."""
    text = _ring(5_000, bad_labels=True)
    t = time.process_time()
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, source="ring.toml")
    took = time.process_time() - t
    errors = [e for e in info.value.errors if e.field.endswith(".labels")]
    assert len(errors) == 5_000
    assert errors[-1].field == "regions[4999].labels"
    assert errors[-1].line == _line(text, 'name = "r4999"') + 1
    assert took < 8, took


def test_plan_on_many_regions_is_bounded(tmp_path, capsys):
    """10^4 regions ran past 60 s before the first budget check; the distance tables of
    10^5 would have filled the machine's memory."""
    path = tmp_path / "ring.toml"
    path.write_text(_ring(10_000))
    t = time.perf_counter()
    code, _, err = _cli(capsys, "plan", path)
    assert code == 2 and "distance tables" in err and "memory budget" in err
    path.write_text(_ring(3_000))
    code, _, err = _cli(capsys, "plan", path, "--timeout", "1")
    assert code == 2 and "--timeout: product (distance tables): stopped after" in err
    assert time.perf_counter() - t < 40


# ------------------------------------------------------------------ Python API argument types
@pytest.mark.parametrize("value", [123, None, b"example1", ["example1"], 1.5])
def test_load_scenario_names_a_wrong_argument_type(value):
    with pytest.raises(ScenarioTypeError) as info:
        load_scenario(value)
    assert isinstance(info.value, TypeError) and isinstance(info.value, ScenarioError)
    assert info.value.field == "source" and type(value).__name__ in info.value.message


@pytest.mark.parametrize("value", [123, EXAMPLE.encode()])
def test_loads_scenario_names_a_wrong_argument_type(value):
    with pytest.raises(ScenarioTypeError) as info:
        loads_scenario(value)
    assert isinstance(info.value, TypeError) and info.value.field == "text"


def test_loads_scenario_checks_source_and_path():
    with pytest.raises(ScenarioTypeError) as info:
        loads_scenario(EXAMPLE, source=5)
    assert info.value.field == "source"
    with pytest.raises(ScenarioTypeError) as info:
        loads_scenario(EXAMPLE, path=5)
    assert info.value.field == "path"
    assert loads_scenario(EXAMPLE, path="e.toml").path.name == "e.toml"


@pytest.fixture(scope="module")
def example1():
    return load_scenario("example1")


@pytest.mark.parametrize(
    ("kwargs", "field", "error"),
    [
        ({"automaton": "x"}, "automaton", ArgumentTypeError),
        ({"automaton": 1}, "automaton", ArgumentTypeError),
        ({"wts": []}, "wts", InputError),
        ({"wts": "x"}, "wts", ArgumentTypeError),
        ({"wts": [1, 2]}, "wts", ArgumentTypeError),
        ({"beta": "0.5"}, "beta", ArgumentTypeError),
        ({"beta": True}, "beta", ArgumentTypeError),
        ({"beta": 10**400}, "beta", InputError),
        ({"beta": math.nan}, "beta", InputError),
        ({"security": 1}, "security", ArgumentTypeError),
        ({"kernel": ["python"]}, "kernel", ArgumentTypeError),
        ({"diagnose": "no"}, "diagnose", ArgumentTypeError),
        ({"ltl": 5}, "ltl", ArgumentTypeError),
    ],
)
def test_plan_names_a_wrong_argument(example1, kwargs, field, error):
    from secmarl.plan import plan

    with pytest.raises(error) as info:
        plan(example1, **kwargs)
    assert info.value.field == field
    if error is ArgumentTypeError:
        assert isinstance(info.value, TypeError) and isinstance(info.value, InputError)


def test_wts_must_fit_the_scenario(example1):
    from secmarl.abstraction import build_wts
    from secmarl.plan import plan

    w1, _ = build_wts(example1)
    with pytest.raises(InputError, match="do not fit the scenario") as info:
        plan(example1, wts=[w1])
    assert info.value.field == "wts"


def test_plan_without_a_scenario_names_what_is_missing(example1):
    from secmarl.abstraction import build_wts
    from secmarl.plan import plan

    with pytest.raises(InputError) as info:
        plan(None, security="none", beta=0.5)
    assert info.value.field == "wts"
    with pytest.raises(InputError) as info:
        plan(None, security="none", beta=0.5, wts=build_wts(example1))
    assert info.value.field == "automaton"


# ------------------------------------------------------------------ subnormal beta
@pytest.fixture(scope="module")
def two_drones():
    return load_scenario("two_drones")


def _kernels():
    from secmarl.plan.kernel_compiled import AVAILABLE

    return ["python", "compiled"] if AVAILABLE else ["python"]


@pytest.mark.parametrize("beta", [1e-308, 2.2250738585072014e-308, 1e-320, 5e-324])
@pytest.mark.parametrize("kernel", _kernels())
def test_subnormal_beta_plans_like_beta_zero(two_drones, example1, beta, kernel):
    """The cycle bound's terminal cost ``(1 - beta) / beta`` times a closed walk overflowed to
    inf and pruned every accepting state: "no plan" where beta = 0 and 1e-300 plan."""
    from secmarl.plan import plan

    for sc in (two_drones, example1):
        ref = plan(sc, beta=1e-300, kernel=kernel)
        zero = plan(sc, beta=0.0, kernel=kernel)
        p = plan(sc, beta=beta, kernel=kernel)
        assert (p.prefix, p.suffix, p.copy_prefix, p.copy_suffix) == (
            ref.prefix,
            ref.suffix,
            ref.copy_prefix,
            ref.copy_suffix,
        )
        assert p.cost == pytest.approx(zero.cost) and p.suffix_cost == zero.suffix_cost
        assert p.prefix_cost == ref.prefix_cost


# ------------------------------------------------------------------ plan(ltl=...)
def test_plan_ltl_replaces_the_task_formula(example1):
    from secmarl.ltl import evaluate_lasso
    from secmarl.ltl.labels import global_letter
    from secmarl.plan import plan

    own = plan(example1, security="none")
    data = plan(example1, security="none", ltl="G F data_2")
    assert own.named_suffix != data.named_suffix
    labels = [r.labels for r in example1.regions]

    def letters(states):
        return [global_letter([labels[q] for q in state]) for state in states]

    assert evaluate_lasso("G F data_2", letters(data.prefix), letters(data.suffix))
    assert not evaluate_lasso("G F data_2", letters(own.prefix), letters(own.suffix))
    assert plan(example1, security="none", ltl=example1.task.ltl).suffix == own.suffix


def test_plan_ltl_syntax_and_agent_errors_name_the_argument(example1):
    from secmarl.plan import plan

    with pytest.raises(LTLSyntaxError) as info:
        plan(example1, ltl="G F (")
    assert info.value.field == "ltl"
    with pytest.raises(InputError, match="names agent 3") as info:
        plan(example1, ltl="G F base_3")
    assert info.value.field == "ltl"


def test_plan_ltl_without_a_scenario_or_automaton(example1):
    from secmarl.abstraction import build_wts
    from secmarl.plan import plan

    wts = build_wts(example1)
    p = plan(None, security="none", beta=0.5, wts=wts, ltl="G F data_2")
    assert p.suffix == plan(example1, security="none", ltl="G F data_2").suffix


def test_plan_ltl_no_plan_is_diagnosed_against_that_formula(example1):
    from secmarl.errors import NoPlanError
    from secmarl.plan import plan

    with pytest.raises(NoPlanError) as info:
        plan(example1, security="none", ltl="F zzz")
    assert "zzz" in str(info.value)

"""Fuzzing every CLI command with malformed input (issue 11).

Each test drives ``secmarl`` in-process (``secmarl.cli.main``) with hostile input drawn by
hypothesis, plus the issue's cases as fixed examples, and asserts the CLI contract for bad
input: exit code 2 (0/1 only where the drawn input happens to be valid), no exception escapes
(an escaping exception fails the test; no traceback is printed), the first error line is
``secmarl <command>: error: `` naming the file, every input file is byte-identical afterwards
and no file appears outside the named outputs.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from secmarl.cli import main
from secmarl.scenario import packaged_path

FUZZ = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

HOSTILE_NUMBERS = [
    "9" * 400,
    "-" + "9" * 400,
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    '"1"',
    "true",
    "[]",
    "{}",
    "0",
    "-1",
    "1e-320",
    "1000000000000000000000000000000",
    '[["0", "2"], ["0", true]]',
]

TINY = """\
format = "secmarl.scenario/1"
name = "tiny"

[workspace]
bounds = [[0.0, 2.0], [0.0, 1.0]]

[[regions]]
name = "left"
bounds = [[0.0, 1.0], [0.0, 1.0]]
labels = ["home"]

[[regions]]
name = "right"
vertices = [[1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0]]
labels = ["goal"]
secret = true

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
crossing = 0.5
gamma = 1.0
epsilon = 0.01
"""

#: every numeric line of TINY: (the text before "= ", the dotted field)
NUMERIC = [
    ("bounds = [[0.0, 2.0], [0.0, 1.0]]", "workspace.bounds"),
    ("bounds = [[0.0, 1.0], [0.0, 1.0]]", "regions[0].bounds"),
    ("vertices = [[1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0]]", "regions[1].vertices"),
    ("A = [[0.0, 0.0], [0.0, 0.0]]", "dynamics.A"),
    ("B = [[1.0, 0.0], [0.0, 1.0]]", "dynamics.B"),
    ("b = [0.0, 0.0]", "dynamics.b"),
    ("u_min = [-1.0, -1.0]", "dynamics.u_min"),
    ("u_max = [1.0, 1.0]", "dynamics.u_max"),
    ("beta = 0.5", "task.beta"),
    ("horizon = 4.0", "control.horizon"),
    ("steps = 40", "control.steps"),
    ("crossing = 0.5", "control.crossing"),
    ("gamma = 1.0", "control.gamma"),
    ("epsilon = 0.01", "control.epsilon"),
]


# ----------------------------------------------------------------------------------------------
# the contract


def _snapshot(folder: Path) -> dict[str, bytes | str]:
    out: dict[str, bytes | str] = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_symlink():
            out[rel] = "-> " + os.readlink(p)
        elif p.is_file():
            out[rel] = p.read_bytes()
        elif p.is_dir():
            out[rel] = "<dir>"
    return out


def _bad_input(capsys, folder: Path, argv, *, command: str, names=None, allowed=(2,)):
    """Run ``secmarl argv``; check exit code, message, and that ``folder`` is unchanged."""
    before = _snapshot(folder)
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code in allowed, (argv, code, err)
    assert "Traceback" not in err
    assert _snapshot(folder) == before, "an input changed or a file appeared"
    if code == 2:
        first = err.splitlines()[0]
        assert first.startswith(f"secmarl {command}: error: "), first
        if names is not None:
            assert str(names) in first, first
        assert len(first) < 2000
    return code, out, err


# ----------------------------------------------------------------------------------------------
# scenario files: scenario check, scenario show, plan


@FUZZ
@given(st.sampled_from(NUMERIC), st.sampled_from(HOSTILE_NUMBERS))
@example(("beta = 0.5", "task.beta"), "9" * 400)
@example(("steps = 40", "control.steps"), "100000")
@example(("horizon = 4.0", "control.horizon"), "1e308")
def test_scenario_numbers(tmp_path, capsys, line, value):
    old, fld = line
    key = old.split(" = ")[0]
    path = tmp_path / "s.toml"
    path.write_text(TINY.replace(old, f"{key} = {value}", 1))
    code, _, err = _bad_input(
        capsys, tmp_path, ["scenario", "check", path], command="scenario", allowed=(0, 2)
    )
    if code == 2:
        assert f"{path}:" in err.splitlines()[0]
        fields = [ln.split(": ")[3] for ln in err.splitlines() if ln.count(": ") >= 4]
        assert any(f.startswith(fld.split(".")[0]) for f in fields), err
    else:  # accepted: then show must not crash either (a valid value must be runnable)
        _bad_input(capsys, tmp_path, ["scenario", "show", path], command="scenario", allowed=(0,))


@pytest.mark.parametrize("line", NUMERIC, ids=[f for _, f in NUMERIC])
def test_every_numeric_field_rejects_a_400_digit_integer(tmp_path, capsys, line):
    old, fld = line
    key = old.split(" = ")[0]
    path = tmp_path / "s.toml"
    value = "9" * 400 if "[" not in old else old.split(" = ")[1].replace("1.0", "9" * 400, 1)
    if "[" in old and value == old.split(" = ")[1]:
        value = old.split(" = ")[1].replace("0.0", "9" * 400, 1)
    path.write_text(TINY.replace(old, f"{key} = {value}", 1))
    _, _, err = _bad_input(capsys, tmp_path, ["scenario", "check", path], command="scenario")
    assert f": {fld}: " in err.splitlines()[0], err


TOML_JUNK = st.one_of(
    st.binary(max_size=200).map(lambda b: b.decode("latin-1")),
    st.text(alphabet='[]{}="\n abc123.,#', max_size=200),
    st.just("[" * 3000 + "]" * 3000),
    st.just("x = " + "9" * 5000),
)


@FUZZ
@given(TOML_JUNK, st.sampled_from(["check", "show", "plan"]))
def test_garbage_scenarios(tmp_path, capsys, text, command):
    path = tmp_path / "junk.toml"
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    argv = ["scenario", command, path] if command != "plan" else ["plan", path]
    _bad_input(
        capsys,
        tmp_path,
        argv,
        command="scenario" if command != "plan" else "plan",
        names=path,
    )


# ----------------------------------------------------------------------------------------------
# rollouts: verify

JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**400), max_value=10**400)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=5),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=3), children, max_size=4)
    ),
    max_leaves=12,
)
HEADER = st.fixed_dictionaries(
    {"format": st.just("secmarl.rollout/1")},
    optional={
        "scenario": st.sampled_from(["example1", "two_drones", "nope", "../x.toml"]) | JSON,
        "agents": st.just(["agent1", "agent2"]) | JSON,
        "dt": st.sampled_from([0.1, 10**400, -1, True, None]) | JSON,
        "loop": st.sampled_from([0, 1, 10**400, -1, True, None]) | JSON,
    },
)
RECORD = st.one_of(
    st.fixed_dictionaries(
        {"q": st.lists(st.sampled_from(["A", "B", "C", "D", "E", "F", "Z"]) | JSON, max_size=3)}
    ),
    st.fixed_dictionaries({"t": JSON, "x": JSON}),
    JSON,
)


@FUZZ
@given(HEADER, st.lists(RECORD, max_size=4))
def test_random_rollouts(tmp_path, capsys, header, records):
    path = tmp_path / "r.jsonl"
    path.write_text("\n".join(json.dumps(v) for v in [header, *records]) + "\n")
    _bad_input(capsys, tmp_path, ["verify", path], command="verify", allowed=(0, 1, 2))


@FUZZ
@given(st.binary(max_size=300), st.sampled_from(["r.jsonl", "r.jsonl.gz", "r.npz"]))
def test_binary_junk_rollouts(tmp_path, capsys, data, name):
    path = tmp_path / name
    path.write_bytes(data)
    _bad_input(capsys, tmp_path, ["verify", path], command="verify", names=path)


def test_deep_and_huge_rollouts(tmp_path, capsys):
    head = json.dumps({"format": "secmarl.rollout/1", "scenario": "example1", "agents": ["a"]})
    cases = {
        "deep.jsonl": head + "\n" + "[" * 5000 + "]" * 5000 + "\n",
        "deep_header.jsonl": "{" + '"a":[' * 5000 + "]" * 5000 + "}\n",
        "int.jsonl": head[:-1] + ', "dt": ' + "9" * 400 + '}\n{"t": 0, "x": [[0]]}\n',
        "digits.jsonl": head + '\n{"t": ' + "9" * 5000 + ', "x": [[0]]}\n',
    }
    for name, text in cases.items():
        path = tmp_path / name
        path.write_text(text)
        _bad_input(capsys, tmp_path, ["verify", path], command="verify", names=path)


# ----------------------------------------------------------------------------------------------
# LTL words, plan --evaluate documents

WORD_CHARS = st.text(alphabet='ab cycle{};&!|()"1FGX', max_size=60)


@FUZZ
@given(WORD_CHARS)
@example("bicycle; cycle{a}")
@example("cycle; cycle{cycle}")
def test_ltl_check_words(tmp_path, capsys, word):
    _bad_input(
        capsys,
        tmp_path,
        ["ltl", "check", "G F a", "--word", word],
        command="ltl",
        allowed=(0, 1, 2),
    )


@pytest.fixture
def example1(tmp_path):
    path = tmp_path / "example1.toml"
    path.write_bytes(packaged_path("example1").read_bytes())
    return path


@FUZZ
@given(JSON)
def test_evaluate_random_documents(tmp_path, capsys, example1, doc):
    path = tmp_path / "doc.json"
    path.write_text(json.dumps(doc))
    _bad_input(capsys, tmp_path, ["plan", example1, "--evaluate", path], command="plan", names=path)


@pytest.mark.parametrize(
    "data",
    [b"\xff\xfe{", b"[" * 100_000, b'{"prefix": ' + b"9" * 5000 + b"}", b"", b"{", b"null"],
    ids=["latin1", "deep", "digits", "empty", "truncated", "null"],
)
def test_evaluate_bad_bytes(tmp_path, capsys, example1, data):
    path = tmp_path / "doc.json"
    path.write_bytes(data)
    _bad_input(capsys, tmp_path, ["plan", example1, "--evaluate", path], command="plan", names=path)


# ----------------------------------------------------------------------------------------------
# output paths: plan --rollout/--plot, scenario show --plot, demo --out


def _bad_outputs(tmp_path: Path, example1: Path) -> dict[str, Path]:
    (tmp_path / "folder").mkdir()
    (tmp_path / "devlink.jsonl").symlink_to(os.devnull)
    (tmp_path / "alias.toml").symlink_to(example1)
    return {
        "folder": tmp_path / "folder",
        "input": example1,
        "alias_of_input": tmp_path / "alias.toml",
        "device": tmp_path / "devlink.jsonl",
        "missing_folder": tmp_path / "nope" / "x.jsonl",
        "under_a_file": example1 / "x.jsonl",
    }


@pytest.mark.parametrize(
    "kind", ["folder", "input", "alias_of_input", "device", "missing_folder", "under_a_file"]
)
@pytest.mark.parametrize("flag", ["--rollout", "--plot"])
def test_plan_bad_outputs(tmp_path, capsys, example1, kind, flag):
    out = _bad_outputs(tmp_path, example1)[kind]
    sc = example1 if flag == "--rollout" else "two_drones"
    if flag == "--plot" and kind in ("input", "alias_of_input"):
        sc = example1  # abstract: refused too, before planning
    _, stdout, _ = _bad_input(capsys, tmp_path, ["plan", sc, flag, out], command="plan")
    assert stdout == ""  # nothing was planned


@pytest.mark.parametrize("kind", ["folder", "input", "device", "missing_folder"])
def test_scenario_show_bad_plot(tmp_path, capsys, example1, kind):
    out = _bad_outputs(tmp_path, example1)[kind]
    _bad_input(capsys, tmp_path, ["scenario", "show", example1, "--plot", out], command="scenario")


def test_demo_bad_out(tmp_path, capsys, example1):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    for out in (example1, tmp_path / "mine", tmp_path / "nope" / "deeper"):
        _bad_input(capsys, tmp_path, ["demo", "--out", out, "--quiet", "--no-gif"], command="demo")


def test_snapshot_sees_changes(tmp_path):
    # the contract check must notice a changed input and a new file, or the tests above could
    # not fail
    (tmp_path / "a").write_text("x")
    before = _snapshot(tmp_path)
    (tmp_path / "a").write_text("y")
    assert _snapshot(tmp_path) != before
    (tmp_path / "a").write_text("x")
    (tmp_path / ".hidden.tmp").write_text("")
    assert _snapshot(tmp_path) != before

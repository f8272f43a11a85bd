"""``verify(..., copies="task-safe")``: Type-A witnessed only by copies that keep the task's
invariants (issue 24), checked against the formula itself, not against the verifier's helpers."""

from __future__ import annotations

import json

import pytest

from secmarl.cli import main
from secmarl.errors import InputError
from secmarl.ltl import parse
from secmarl.scenario import load_scenario, loads_scenario
from secmarl.verify import verify, write_discrete_rollout


def _forbidden_labels(formula: str) -> set[str]:
    """Labels ``p`` of the top-level conjuncts ``G !p`` (bare labels: every agent)."""
    out, todo = set(), [parse(formula)]
    while todo:
        f = todo.pop()
        if f.op == "and":
            todo += list(f.args)
        elif f.op == "G" and f.args[0].op == "not" and f.args[0].args[0].op == "ap":
            out.add(f.args[0].args[0].name)
    return out


@pytest.fixture(scope="module")
def case_study(tmp_path_factory):
    from secmarl.cli.demo import run_demo

    out = tmp_path_factory.mktemp("demo")
    result = run_demo(
        "two_drones", out, laps=2, gif=False, png=False, progress=False, report=lambda *_: None
    )
    return result, out


def test_case_study_task_safe_witness_never_enters_a_forbidden_region(case_study):
    _, out = case_study
    sc = load_scenario("two_drones")
    forbidden = _forbidden_labels(sc.task.ltl)
    assert forbidden == {"obs"}  # G !obs: the obstacle q5
    labels = {r.name: r.labels for r in sc.regions}
    v = verify(out / "rollout.jsonl", sc, copies="task-safe")
    assert v.type_a.verdict == "secure" and v.ok and v.copies == "task-safe"
    for step, state in enumerate(v.type_a.copy):
        for agent, region in zip(sc.agents, state, strict=True):
            assert not labels[region] & forbidden, (step, agent.name, region)
    paper = verify(out / "rollout.jsonl", sc)  # the default is unchanged
    assert paper.copies == "paper" and paper.type_a.verdict == "secure"
    assert paper.to_dict()["copies"] == "paper"


def test_demo_verifies_with_credible_copies(case_study):
    result, out = case_study
    assert result.ok and result.plan.credible is True
    doc = json.loads((out / "verdict.json").read_text())
    assert doc["copies"] == "task-safe" and doc["ok"] is True
    assert doc["type_a"]["verdict"] == "secure"
    assert not any("q5" in state for state in doc["type_a"]["copy"])


# One agent; its secret region X looks like O (observation y1), and O is the obstacle: the only
# copy of a visit to X goes through O, which G !obs forbids.
ONLY_UNSAFE = """
format = "secmarl.scenario/1"
name = "only_unsafe_copy"
kind = "abstract"

[[regions]]
name = "S"
observation = "y0"

[[regions]]
name = "X"
labels = ["goal"]
observation = "y1"
secret = true

[[regions]]
name = "O"
labels = ["obs"]
observation = "y1"

[[transitions]]
from = "S"
to = ["X", "O", "S"]
weight = 1.0

[[transitions]]
from = "X"
to = ["S"]
weight = 1.0

[[transitions]]
from = "O"
to = ["S"]
weight = 1.0

[[agents]]
name = "a"
initial = ["S"]

[task]
ltl = "G F goal & G !obs"
security = "A"
beta = 0.5
"""


@pytest.fixture()
def only_unsafe(tmp_path):
    sc = loads_scenario(ONLY_UNSAFE)
    path = tmp_path / "run.jsonl"
    write_discrete_rollout(path, scenario="x", agents=["a"], states=[["S"], ["X"]], loop=0)
    return sc, path


def test_only_an_unsafe_copy_is_secure_under_paper_and_insecure_under_task_safe(only_unsafe):
    sc, path = only_unsafe
    paper = verify(path, sc)
    assert paper.type_a.verdict == "secure" and paper.ok
    assert "O" in {s[0] for s in paper.type_a.copy}  # the witness enters the obstacle
    safe = verify(path, sc, copies="task-safe")
    assert safe.type_a.verdict == "insecure" and not safe.ok
    assert (safe.type_a.agent, safe.type_a.step) == ("a", 1)  # the secret visit to X
    assert safe.to_dict()["copies"] == "task-safe"
    assert safe.ltl.verdict == "satisfied"  # the real run is fine: only the copy fails
    for crossing in ("synchronous", "any-order"):
        v = verify(path, sc, copies="task-safe", crossing=crossing)
        assert v.type_a.verdict == "insecure"
    fin = verify(path, sc, copies="task-safe", semantics="finite")
    assert fin.type_a.verdict == "insecure"


def test_cli_copies_flag(only_unsafe, capsys):
    sc, path = only_unsafe
    scenario = path.parent / "s.toml"
    scenario.write_text(ONLY_UNSAFE)
    assert main(["verify", str(path), "--scenario", str(scenario), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["copies"] == "paper"
    argv = ["verify", str(path), "--scenario", str(scenario), "--copies", "task-safe", "--json"]
    assert main(argv) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["copies"] == "task-safe" and doc["type_a"]["verdict"] == "insecure"


def test_task_safe_outside_the_fragment_and_bad_values_are_input_errors(only_unsafe):
    sc, path = only_unsafe
    from dataclasses import replace

    coupled = replace(sc, task=replace(sc.task, ltl="G F goal & G (goal -> X obs)"))
    with pytest.raises(InputError) as err:
        verify(path, coupled, copies="task-safe")
    assert err.value.field == "copies"
    with pytest.raises(InputError):
        verify(path, sc, copies="credible")


def test_verifier_and_planner_name_the_same_modes():
    from secmarl.security.credible import COPY_MODES
    from secmarl.verify.api import COPIES

    assert COPIES == COPY_MODES

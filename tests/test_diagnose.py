"""No-plan diagnosis by relaxation (secmarl.plan.diagnosis), against independent oracles.

Hand-made abstract scenarios whose failing requirement is known by construction, and random
small instances where the relaxations are checked against the ``paper`` algorithm (explicit
product) and every "can never be in" / "is never true" claim against the explicit secure graph
of :func:`secmarl.security.twin.secure_system`.
"""

from __future__ import annotations

import random
import re
from collections import deque

import pytest
from test_plan_oracle import letter, random_formula, random_wts

from secmarl.cli import main
from secmarl.errors import NoPlanError
from secmarl.ltl import translate
from secmarl.plan import plan
from secmarl.plan.diagnosis import diagnose
from secmarl.scenario import loads_scenario
from secmarl.security.twin import secure_system

HEAD = """format = "secmarl.scenario/1"
name = "diag"
kind = "abstract"
[[regions]]
name = "h"
observation = "y"
[[regions]]
name = "s"
observation = "z"
secret = true
labels = ["goal"]
[[regions]]
name = "c"
observation = "z"
labels = ["spare"]
"""


def _scenario(agents: str, ltl: str, security: str):
    return loads_scenario(HEAD + agents + f'[task]\nltl = "{ltl}"\nsecurity = "{security}"\n')


# agent 1 may go to the secret goal s or to its non-secret look-alike c; agent 2 only to s
TWO = """[[agents]]
name = "d1"
initial = ["h"]
[[agents.transitions]]
from = "h"
to = ["h", "s", "c"]
[[agents.transitions]]
from = "s"
to = ["h"]
[[agents.transitions]]
from = "c"
to = ["h"]
[[agents]]
name = "d2"
initial = ["h"]
[[agents.transitions]]
from = "h"
to = ["h", "s"]
[[agents.transitions]]
from = "s"
to = ["h"]
"""


def test_task_failure_names_the_impossible_proposition():
    sc = _scenario(TWO, "G F spare_2", "AB")
    with pytest.raises(NoPlanError) as info:
        plan(sc)
    d = info.value.diagnosis
    assert d.failing == "task" and d.relaxations[0] == ("none", False)
    assert "the task is unsatisfiable in this workspace" in str(info.value)
    assert "spare_2 is never true: agent d2 (from h) can reach no region labelled 'spare'" in (
        d.summary
    )


def test_accepting_but_no_cycle():
    sc = _scenario(TWO, "F G goal_1", "none")  # d1 must leave s right after entering it
    with pytest.raises(NoPlanError) as info:
        plan(sc)
    d = info.value.diagnosis
    assert d.failing == "task"
    assert any(
        "accepting Büchi states are reachable but none lies on a cycle" in x for x in d.details
    )


def test_unsatisfiable_formula():
    sc = _scenario(TWO, "F goal_1 & G !goal_1", "B")
    with pytest.raises(NoPlanError) as info:
        plan(sc)
    assert info.value.diagnosis.failing == "task"
    assert "the task is unsatisfiable on its own" in str(info.value)
    assert "F goal_1 and G !goal_1 conflict" in str(info.value)


def test_type_b_failure_names_agent_region_observation():
    # d2 is a pure observer: it can never see z, so d1 can never be in secret s under Type-B
    agents = TWO.replace('from = "h"\nto = ["h", "s"]', 'from = "h"\nto = ["h"]')
    sc = _scenario(agents, "G F goal_1", "B")
    with pytest.raises(NoPlanError) as info:
        plan(sc)
    d = info.value.diagnosis
    assert d.failing == "B" and d.relaxations == (("none", True), ("B", False))
    assert "Type-B security makes the task infeasible" in str(info.value)
    assert "agent d1 can never be in secret s under Type-B: no other agent can observe z" in (
        d.summary
    )
    assert any("violates Type-B at step" in x and "d1 is in secret s" in x for x in d.details)
    assert any("goal_1" in x and "never true" in x for x in d.details)


def test_type_a_failure_names_the_copy_gap():
    # d1 without its look-alike c: no copy can be in a non-secret z region
    agents = TWO.replace('to = ["h", "s", "c"]', 'to = ["h", "s"]')
    sc = _scenario(agents, "G F goal_1", "A")
    with pytest.raises(NoPlanError) as info:
        plan(sc)
    d = info.value.diagnosis
    assert d.failing == "A" and d.relaxations == (("none", True), ("A", False))
    assert "agent d1 can never be in s under Type-A" in d.summary
    assert any("has no Type-A copy for d1 at step 1" in x for x in d.details)


def test_combination_failure():
    # B alone: d2 joins d1 in s; A alone: d1's copy takes c, d2 stays home; both: d2 must be
    # in s with d1, and d2 has no non-secret region observed z for its copy
    sc = _scenario(TWO, "G F goal_1", "AB")
    for kind in ("none", "A", "B"):
        plan(sc, security=kind)
    with pytest.raises(NoPlanError) as info:
        plan(sc)
    d = info.value.diagnosis
    assert d.failing == "AB"
    assert [ok for _, ok in d.relaxations] == [True, True, True, False]
    assert "Type-A and Type-B together" in d.summary
    assert "agent d2 can never be in s under Type-A" in d.summary
    assert any("with Type-B only has no Type-A copy for d2" in x for x in d.details)


def test_plan_without_diagnosis_keeps_the_search_message():
    sc = _scenario(TWO, "G F spare_2", "none")
    with pytest.raises(NoPlanError) as info:
        plan(sc, diagnose=False)
    assert info.value.diagnosis is None and "no accepting" in str(info.value)


def test_explain_cli(capsys, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(HEAD + TWO + '[task]\nltl = "G F goal_1"\nsecurity = "AB"\n')
    assert main(["plan", str(path)]) == 1
    out = capsys.readouterr()
    assert out.out == "" and "no plan: Type-A and Type-B together" in out.err
    assert main(["plan", str(path), "--explain"]) == 1
    out = capsys.readouterr().out
    assert "failing requirement: AB" in out and "relaxations tried" in out
    assert main(["plan", str(path), "--explain", "--json"]) == 1
    import json

    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == "secmarl.plan-diagnosis/1" and doc["failing"] == "AB"
    assert [r["plan"] for r in doc["relaxations"]] == [True, True, True, False]


# -- random instances --------------------------------------------------------------------------


def _reachable(system):
    seen = set(system.initial)
    todo = deque(seen)
    while todo:
        x = todo.popleft()
        for y, _ in system.edges[x]:
            if y not in seen:
                seen.add(y)
                todo.append(y)
    return seen


def _has_plan(wts, aut, security) -> bool:
    try:
        plan(None, security=security, wts=wts, automaton=aut, beta=0.5, algorithm="paper",
             diagnose=False)  # fmt: skip
        return True
    except NoPlanError:
        return False


_NEVER_IN = re.compile(r"agent (\S+) can never be in (?:secret )?(\S+) under Type-(A|B)")
_NEVER_TRUE = re.compile(r"^(\S+) is never true")


@pytest.mark.parametrize("seed", range(40))
def test_random_relaxations_and_claims(seed):
    rng = random.Random(1000 + seed)
    wts = random_wts(rng, 2, rng.randint(3, 4))
    formula = random_formula(rng, 2)
    aut = translate(formula)
    security = ("AB", "A", "B", "none")[seed % 4]
    d = diagnose(None, security=security, wts=wts, automaton=aut, beta=0.5)
    for kind, ok in d.relaxations:
        assert ok == _has_plan(wts, aut, kind), (kind, formula)
    names = {w.agent: i for i, w in enumerate(wts)}
    reach = {k: _reachable(secure_system(wts, k)) for k in ("none", "A", "B")}
    for line in d.details:
        m = _NEVER_IN.search(line)
        if m:
            i, q = names[m.group(1)], wts[0].states.index(m.group(2))
            real = {x[0] if m.group(3) == "A" else x for x in reach[m.group(3)]}
            assert all(g[i] != q for g in real), line
        m = _NEVER_TRUE.match(line)
        if m:
            assert all(m.group(1) not in letter(wts, g) for g in reach["none"]), line
    if d.failing:
        first_bad = next(k for k, ok in d.relaxations if not ok)
        assert d.failing == {"none": "task"}.get(first_bad, first_bad)


def test_explicit_analysis_stops_at_the_limit(monkeypatch):
    import secmarl.plan.diagnosis as dg

    monkeypatch.setattr(dg, "PRODUCT_LIMIT", 1)
    sc = _scenario(TWO, "F G goal_1", "none")  # reading 3: only the product can tell
    d = dg.diagnose(sc)
    assert d.failing == "task"
    assert "no run of the agents from their initial regions" in d.summary
    assert any("explored the first 1 product states only" in x for x in d.details)
    assert not any("none lies on a cycle" in x for x in d.details)  # unproven at the limit

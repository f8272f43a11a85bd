"""The paper's case study (envs/scenarios/two_drones.toml, security AB).

The plan is checked by evaluators that share no code with the planner's search: the direct LTL
lasso semantics and a direct check of Definitions 5 and 6 (brute-force copy search, written in
``test_plan_oracle``).  Its cost must not exceed that of the paper's reported plan evaluated in
the same abstraction (tests/data/paper_plan.json).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from test_plan_oracle import check_copy_run, copy_exists, is_path, letter, type_b_ok, weight

from secmarl.abstraction import build_wts
from secmarl.ltl import evaluate_lasso
from secmarl.plan import evaluate, plan
from secmarl.scenario import load_scenario

PAPER_PLAN = Path(__file__).parent / "data" / "paper_plan.json"


@pytest.fixture(scope="module")
def case():
    sc = load_scenario("two_drones")
    wts = build_wts(sc)
    return sc, wts, plan(sc, security="AB")


def _indices(sc, rows):
    return [tuple(sc.region_index(r) for r in row) for row in rows]


def test_plan_satisfies_the_task_by_direct_semantics(case):
    sc, wts, p = case
    seq = list(p.prefix) + list(p.suffix)
    loop = len(p.prefix)
    assert is_path(wts, seq, loop)
    letters = [letter(wts, q) for q in seq]
    assert evaluate_lasso(sc.task.ltl, letters[:loop], letters[loop:])


def test_plan_is_type_a_b_secure_by_definitions_5_and_6(case):
    sc, wts, p = case
    seq = list(p.prefix) + list(p.suffix)
    loop = len(p.prefix)
    assert type_b_ok(wts, seq)
    assert copy_exists(wts, seq, loop)
    assert check_copy_run(wts, seq, list(p.copy_prefix) + list(p.copy_suffix), loop)
    # the secret visits are real: the plan is not trivially secure
    assert any(w.secret[q[i]] for q in seq for i, w in enumerate(wts))


def test_plan_cost_is_recomputed_from_the_weights(case):
    sc, wts, p = case
    seq = list(p.prefix) + list(p.suffix)
    closed = seq + [seq[len(p.prefix)]]
    k = len(p.prefix)
    pc = sum(weight(wts, a, b) for a, b in zip(closed[: k + 1], closed[1 : k + 1], strict=False))
    sc_ = sum(weight(wts, a, b) for a, b in zip(closed[k:], closed[k + 1 :], strict=False))
    assert math.isclose(p.cost, sc.task.beta * pc + (1 - sc.task.beta) * sc_)


def test_the_papers_plan_is_a_run_and_not_cheaper(case):
    sc, wts, p = case
    doc = json.loads(PAPER_PLAN.read_text())
    real = _indices(sc, doc["prefix"] + doc["suffix"])
    copy = _indices(sc, doc["copy_prefix"] + doc["copy_suffix"])
    loop = len(doc["prefix"])
    # independent checks of the paper's plan itself
    assert is_path(wts, real, loop) and type_b_ok(wts, real)
    assert check_copy_run(wts, real, copy, loop)
    letters = [letter(wts, q) for q in real]
    assert evaluate_lasso(sc.task.ltl, letters[:loop], letters[loop:])
    ev = evaluate(sc, real[:loop], real[loop:], copy_prefix=copy[:loop], copy_suffix=copy[loop:])
    assert ev.ok, ev.reason
    assert p.cost <= ev.cost + 1e-9


def test_evaluate_rejects_a_run_that_breaks_type_b(case):
    sc, wts, _ = case
    # drone 2 alone in the secret q3 while drone 1 sits in q4 (observation y1 != y2)
    real = _indices(sc, [["q4", "q4"], ["q4", "q6"], ["q4", "q7"], ["q4", "q2"], ["q4", "q3"]])
    ev = evaluate(sc, real[:4], real[4:])
    assert not ev.ok and ev.step == 4 and "Type-B" in ev.reason

"""The command-line flags of the planning options (``--objective``, ``--copies``,
``--crossing``) and of ``verify --crossing``: documents, exit codes, consistency with the API."""

from __future__ import annotations

import json

from secmarl.cli import main
from secmarl.plan import plan
from secmarl.scenario import load_scenario


def _doc(capsys, *argv):
    code = main(["plan", "two_drones", "--json", *argv])
    return code, json.loads(capsys.readouterr().out)


def test_plan_flags_reach_the_document(capsys):
    sc = load_scenario("two_drones")
    code, doc = _doc(capsys, "--copies", "task-safe", "--crossing", "any-order")
    assert code == 0
    assert doc["copies"] == "task-safe" and doc["crossing"] == "any-order"
    assert doc["objective"] == "lasso" and doc["credible"] is True
    p = plan(sc, copies="task-safe", crossing="any-order")
    assert abs(doc["cost"] - p.cost) < 1e-9
    code, doc = _doc(capsys)
    assert doc["crossing"] == "synchronous" and doc["copies"] == "paper"
    assert doc["run_prefix"] == len(doc["prefix"]) and doc["run_period"] == len(doc["suffix"])


def test_unsupported_combination_exits_2(capsys):
    code = main(["plan", "two_drones", "--crossing", "any-order", "--objective", "run"])
    assert code == 2
    assert "crossing" in capsys.readouterr().err


def test_verify_crossing_flag(tmp_path, capsys):
    out = tmp_path / "r.jsonl"
    assert main(["plan", "two_drones", "--crossing", "any-order", "--rollout", str(out)]) == 0
    capsys.readouterr()
    assert main(["verify", str(out), "--crossing", "any-order", "--json"]) == 0
    v = json.loads(capsys.readouterr().out)
    assert v["crossing"] == "any-order" and v["ok"]


def test_evaluate_with_objective_run_scores_the_run_at_its_own_split(capsys):
    from test_plan_run import brute_run_cost

    from secmarl.abstraction import build_wts
    from secmarl.cli.plan import read_lasso_document

    sc = load_scenario("two_drones")
    wts = build_wts(sc)
    lasso = read_lasso_document("tests/data/paper_plan.json", wts)
    costs = {}
    for objective in ("lasso", "run"):
        argv = ["--evaluate", "tests/data/paper_plan.json", "--objective", objective]
        code, doc = _doc(capsys, *argv)
        assert code == 0 and doc["ok"]
        costs[objective] = doc["cost"]
    seq = lasso["prefix"] + lasso["suffix"]
    expect = brute_run_cost(wts, seq, len(lasso["prefix"]), sc.task.beta)
    assert abs(costs["run"] - expect) < 1e-9
    assert costs["run"] <= costs["lasso"] + 1e-9

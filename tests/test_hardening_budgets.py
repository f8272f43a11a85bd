"""Every budget bounds every stage (issue 26): parser, translation, QPs, --evaluate documents.

Before the fix (measured on the old code, 2 shared cores): ``F a_<5000 digits>`` raised
``ValueError`` in ``plan``; a task of 10^5 characters raised ``RecursionError``; ten response
properties ran past 120 s even with ``--max-states 50`` (``vwaa.conjoin``) and ``plan --timeout
5`` past 60 s; a 40 x 40 grid under ``--timeout 10`` ran past 120 s (QPs, then the product
tables); ``steps = 8189`` took 2.4 GB; a 20,000-state ``--evaluate`` document 2.4 GB and
``--timeout`` was ignored; a FIFO blocked ``--evaluate`` forever.  Each test here runs in seconds.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from secmarl.cli import main
from secmarl.errors import BudgetExceededError, LTLSyntaxError, TranslationBudgetError
from secmarl.ltl import parse, translate
from secmarl.util.budget import Budget, budget_scope

ROOT = Path(__file__).resolve().parents[1]


def _abstract(path: Path, ltl: str, pairs: int = 1, agents: int = 2) -> Path:
    """An abstract scenario: regions P<k> (label p<k>) and Q<k> (label q<k>), all connected."""
    names = [f"{x}{k}" for k in range(pairs) for x in "PQ"]
    lines = ['format = "secmarl.scenario/1"', 'kind = "abstract"']
    region = '[[regions]]\nname = "{}"\nlabels = ["{}"]\nobservation = "y"'
    lines += [region.format(n, n.lower()) for n in names]
    targets = ", ".join(f'"{n}"' for n in names)
    lines += [f'[[transitions]]\nfrom = "{n}"\nto = [{targets}]\nweight = 1.0' for n in names]
    lines += [f'[[agents]]\nname = "g{i}"\ninitial = ["P0"]' for i in range(agents)]
    lines.append(f"[task]\nltl = '''{ltl}'''\nsecurity = \"none\"\nallow_unknown = true")
    path.write_text("\n".join(lines) + "\n")
    return path


def _run(capsys, *argv):
    t = time.process_time()
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err, time.process_time() - t


def _response(n: int) -> str:
    return " & ".join(f"G(p{k}_{k % 2 + 1} -> F q{k}_{k % 2 + 1})" for k in range(n))


# ------------------------------------------------------------------------------ 1. parser
def test_agent_index_of_5000_digits_is_a_syntax_error(tmp_path, capsys):
    from secmarl.ltl.labels import split_proposition

    text = "F a_" + "9" * 5000
    with pytest.raises(LTLSyntaxError, match="agent index too large") as info:
        parse(text)
    assert info.value.position == 4  # the first digit
    assert split_proposition("a_" + "9" * 5000) == ("a", 10**18)  # saturated, no ValueError
    code, _, err, _ = _run(capsys, "plan", _abstract(tmp_path / "s.toml", text))
    assert code == 2 and "task.ltl" in err and "agent index too large" in err


LONG = {  # about 10^5 characters each
    "and chain": " & ".join(["p0"] * 25_000),
    "negations": "!" * 100_000 + "p0",
    "parentheses": "(" * 50_000 + "p0" + ")" * 50_000,
}


@pytest.mark.parametrize("name", sorted(LONG))
def test_formulas_of_1e5_characters_never_recurse(name, tmp_path, capsys):
    text = LONG[name]
    f = parse(text)
    assert parse(str(f)) is f  # the printer is iterative and linear
    assert translate(f).n_states <= 2
    code, out, _, _ = _run(capsys, "ltl", "translate", text)
    assert code == 0 and "->" in out
    code, _, err, _ = _run(capsys, "plan", _abstract(tmp_path / "s.toml", text))
    assert code in (0, 1), err  # a plan or none, never a RecursionError


def test_deep_invariants_reach_the_credible_copies():
    from secmarl.plan import plan
    from secmarl.scenario import load_scenario

    long = " & ".join(["G !obs"] * 20_000)  # 10^5 characters, a chain 20,000 deep
    p = plan(load_scenario("example1"), ltl=long, copies="task-safe", diagnose=False)
    assert p.copies == "task-safe"


# ------------------------------------------------------------------------- 2. translation
def test_the_vwaa_stage_is_bounded_by_the_state_budget(capsys):
    t = time.process_time()
    with pytest.raises(TranslationBudgetError) as info:
        translate(" & ".join(f"G(a{k} -> F b{k})" for k in range(10)), max_states=50)
    assert info.value.stage == "vwaa" and info.value.limit == 4000 * 50
    release = " R ".join(f"a{k}" for k in range(100))
    code, _, err, _ = _run(capsys, "ltl", "translate", release, "--max-states", "50")
    assert code == 2 and "vwaa stage" in err
    assert time.process_time() - t < 5  # before: past 120 s and past 200 s


def test_translation_reads_the_planners_clock():
    release = " R ".join(f"c{k}" for k in range(100))
    t = time.perf_counter()
    with pytest.raises(BudgetExceededError) as info, budget_scope(Budget(timeout=0.2)):
        translate(release, max_states=10**6)  # 4e9 VWAA steps allowed: only the clock stops it
    assert not isinstance(info.value, TranslationBudgetError)
    assert info.value.field == "--timeout" and info.value.stage.startswith("translation (")
    assert time.perf_counter() - t < 5


def test_the_planners_max_states_bounds_the_translation():
    text = " & ".join(f"F d{k}" for k in range(7))  # 128 states
    with budget_scope(Budget(max_states=50)), pytest.raises(TranslationBudgetError) as info:
        translate(text)
    assert info.value.limit == 50


def test_response_conjunctions_plan_through_the_per_agent_product(tmp_path, capsys):
    from secmarl.plan.task_automaton import ProductAutomaton, task_automaton

    t = time.process_time()
    assert isinstance(task_automaton(_response(10)), ProductAutomaton)
    sc = _abstract(tmp_path / "resp.toml", _response(10), pairs=10)
    code, out, err, _ = _run(capsys, "plan", sc, "--timeout", "5")
    assert code == 0 and "cost" in out, err
    assert time.process_time() - t < 10  # before: past 60 s under --timeout 5


def test_plan_timeout_covers_the_translation(tmp_path, capsys):
    sc = _abstract(tmp_path / "r.toml", " R ".join(f"e{k}_1" for k in range(100)))
    code, _, err, took = _run(capsys, "plan", sc, "--timeout", "0.05")
    assert code == 2 and "--timeout: translation (vwaa)" in err and took < 5
    code, _, err, took = _run(capsys, "plan", sc)
    assert code == 2 and "vwaa stage" in err and took < 10


# ---------------------------------------------------------------------------------- 3. QPs
def _grid(tmp_path, steps: int) -> Path:
    from secmarl.scenario.generate import grid_scenario_text

    path = tmp_path / f"grid{steps}.toml"
    path.write_text(grid_scenario_text(3, 3, 1, steps=steps))
    return path


def test_the_qps_honour_the_timeout(tmp_path, capsys):
    code, _, err, took = _run(capsys, "plan", _grid(tmp_path, 2000), "--timeout", "0.3")
    assert code == 2 and "--timeout: abstraction (transition QPs)" in err and "QPs solved" in err
    assert took < 10


def test_long_horizons_are_resimulated_step_by_step(monkeypatch):
    import numpy as np

    import secmarl.abstraction.feasibility as feas
    from secmarl.geometry import partition_of
    from secmarl.scenario.generate import grid_scenario

    sc = grid_scenario(2, 2, 1, steps=300)
    part = partition_of(sc)
    dense = feas.TransitionQP(part, sc.agents[0], sc.control)
    monkeypatch.setattr(feas, "DENSE_RESIMULATION", 0)
    stepwise = feas.TransitionQP(part, sc.agents[0], sc.control)
    assert dense._Gamma is not None and stepwise._Gamma is None  # O(steps) memory
    for i, j in [(0, 0), *part.adjacency[:2]]:
        a, b = dense.solve(i, j), stepwise.solve(i, j)
        assert a.feasible == b.feasible and a.reason == b.reason
        if a.feasible:
            assert np.allclose(a.segment.x, b.segment.x, atol=1e-9) and a.cost == b.cost


def test_a_qp_too_large_is_refused_before_it_is_built(tmp_path, capsys, monkeypatch):
    import secmarl.abstraction.feasibility as feas

    monkeypatch.setattr(feas, "MAX_QP_NONZEROS", 1000)
    code, _, err, _ = _run(capsys, "plan", _grid(tmp_path, 40))
    assert code == 2 and "control.steps" in err and "above the limit of 1000" in err


# -------------------------------------------------------------------- 4. --evaluate, --compare
def _cli(*argv, timeout=60):
    """The CLI in a subprocess (a blocking read must not hang the test run)."""
    cmd = [sys.executable, "-m", "secmarl", *map(str, argv)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    assert "Traceback" not in res.stderr
    return res


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_evaluate_refuses_fifos_and_devices_before_reading(tmp_path):
    fifo = tmp_path / "plan.json"
    os.mkfifo(fifo)
    for doc in (fifo, "/dev/zero"):
        res = _cli("plan", "example1", "--evaluate", doc)
        assert res.returncode == 2 and f"{doc}: --evaluate: not a regular file" in res.stderr
    out = tmp_path / "fig.png"
    res = _cli("plan", "two_drones", "--plot", out, "--compare-with", fifo)
    assert res.returncode == 2 and "--compare-with: not a regular file" in res.stderr
    assert res.stdout == "" and not out.exists()  # refused before planning


def test_evaluate_reads_at_most_the_document_limit(tmp_path, capsys):
    from secmarl.cli.plan import MAX_DOCUMENT_BYTES

    big = tmp_path / "big.json"
    with big.open("wb") as fh:
        fh.truncate(MAX_DOCUMENT_BYTES + 1)  # sparse: costs no disk
    code, _, err, _ = _run(capsys, "plan", "example1", "--evaluate", big)
    assert code == 2 and f"larger than {MAX_DOCUMENT_BYTES} bytes" in err


def _long_document(tmp_path, n: int):
    import json

    doc = {"prefix": [["Q0" if k % 2 else "P0"] for k in range(n)], "suffix": [["P0"], ["Q0"]]}
    path = tmp_path / "long.json"
    path.write_text(json.dumps(doc))
    return _abstract(tmp_path / "one.toml", "G F p0", agents=1), path


def test_evaluate_honours_the_budgets(tmp_path, capsys):
    from secmarl.abstraction import build_wts
    from secmarl.plan import evaluate
    from secmarl.scenario import load_scenario

    sc, doc = _long_document(tmp_path, 20_000)
    code, _, err, took = _run(capsys, "plan", sc, "--evaluate", doc, "--max-states", "1000")
    assert code == 2 and "--max-states: evaluate: restricted product" in err and took < 5
    code, out, _, took = _run(capsys, "plan", sc, "--evaluate", doc, "--timeout", "30")
    assert code == 0 and "a run of the secure product" in out and took < 15  # before: 2.4 GB
    scenario = load_scenario(sc)
    wts = build_wts(scenario)
    prefix = [(k % 2,) for k in range(20_000)]
    with pytest.raises(BudgetExceededError) as info, budget_scope(Budget(timeout=0.05)):
        evaluate(scenario, prefix, [(0,), (1,)], wts=wts)
    assert info.value.field == "--timeout" and info.value.stage.startswith("evaluate")

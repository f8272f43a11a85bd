"""The three readings of a task without a run (issue 24), against brute-force oracles.

``secmarl.plan.diagnosis_task`` says a task is unsatisfiable *on its own* (no word over
consistent letters) or *in this workspace* (no word over the letters of the agents' reachable
regions).  The oracles here: every consistent letter enumerated, and every short lasso word
evaluated by the direct LTL semantics (``evaluate_lasso``), independent of the automaton.
"""

from __future__ import annotations

import itertools
import random

import pytest
from test_plan_oracle import random_formula, random_wts

from secmarl.errors import NoPlanError
from secmarl.ltl import evaluate_lasso, parse, translate
from secmarl.ltl.automaton import Cube
from secmarl.ltl.labels import global_letter
from secmarl.plan import plan
from secmarl.plan.diagnosis_task import _cube_consistent, _reachable, task_reading
from secmarl.scenario import loads_scenario

LABELS = ("a", "b")


def _consistent_letters(n_agents: int) -> list[frozenset[str]]:
    """Every letter of n agents each carrying any subset of LABELS (bare labels derived)."""
    subsets = [frozenset(c) for r in range(3) for c in itertools.combinations(LABELS, r)]
    return list({global_letter(combo) for combo in itertools.product(subsets, repeat=n_agents)})


def _short_lasso_exists(formula, letters, prefix: int = 1, cycle: int = 2) -> bool:
    """Some lasso word with at most ``prefix`` + ``cycle`` letters satisfies ``formula``."""
    f = parse(formula)
    for n_prefix in range(prefix + 1):
        for n_cycle in range(1, cycle + 1):
            for word in itertools.product(letters, repeat=n_prefix + n_cycle):
                if evaluate_lasso(f, list(word[:n_prefix]), list(word[n_prefix:])):
                    return True
    return False


@pytest.mark.parametrize("n_agents", [1, 2, 3])
def test_cube_consistency_against_every_letter(n_agents):
    rng = random.Random(n_agents)
    atoms = list(LABELS) + [f"{x}_{k}" for x in LABELS for k in range(1, n_agents + 2)]
    letters = _consistent_letters(n_agents)
    for _ in range(400):
        chosen = rng.sample(atoms, rng.randint(0, 4))
        split = rng.randint(0, len(chosen))
        cube = Cube(frozenset(chosen[:split]), frozenset(chosen[split:]))
        assert _cube_consistent(cube, n_agents) == any(cube.holds(lt) for lt in letters), cube


ATOMS = ["a", "b", "a_1", "a_2", "b_1", "b_2"]


@pytest.mark.parametrize("seed", range(120))
def test_random_readings_agree_with_short_lassos(seed):
    rng = random.Random(7000 + seed)
    wts = random_wts(rng, 2, rng.randint(2, 4))
    formula = random_formula(rng, 2)
    if seed % 2:  # a conjunction that is often unsatisfiable only by the meaning of bare labels
        formula = f"F {rng.choice(ATOMS)} & G !{rng.choice(ATOMS)} & ({formula})"
    reading = task_reading(wts, translate(formula), formula)
    anywhere = _short_lasso_exists(formula, _consistent_letters(2))
    placements = itertools.product(*[sorted(_reachable(w)) for w in wts])
    here = {global_letter([w.labels[q] for w, q in zip(wts, g, strict=True)]) for g in placements}
    in_workspace = _short_lasso_exists(formula, sorted(here, key=sorted))
    if reading is not None and "on its own" in reading[0]:
        assert not anywhere, formula
    elif reading is not None:
        assert reading[0].startswith("the task is unsatisfiable in this workspace")
        assert not in_workspace, formula
    if anywhere:
        assert reading is None or "on its own" not in reading[0], formula
    if in_workspace:
        assert reading is None, formula


HEAD = """format = "secmarl.scenario/1"
name = "words"
kind = "abstract"
regions = [{name = "h", observation = "y"}, {name = "s", observation = "z", labels = ["scan"]},
           {name = "r", observation = "z", labels = ["relay"]}]
[[agents]]
name = "d1"
initial = ["h"]
transitions = [{from = "h", to = ["h", "s"]}, {from = "s", to = ["h"]}]
[[agents]]
name = "d2"
initial = ["h"]
transitions = [{from = "h", to = ["h", "r"]}, {from = "r", to = ["h"]}]
"""


def _no_plan(ltl: str):
    sc = loads_scenario(HEAD + f'[task]\nltl = "{ltl}"\nsecurity = "none"\n')
    with pytest.raises(NoPlanError) as info:
        plan(sc)
    return info.value.diagnosis


def test_the_issues_formula_is_unsatisfiable_on_its_own_with_its_core():
    d = _no_plan("G F relay_2 & F scan_1 & G !scan")
    assert d.failing == "task"
    assert d.summary.startswith("the task is unsatisfiable on its own (whatever the workspace)")
    assert "F scan_1 and G !scan conflict" in d.summary  # G F relay_2 is not in the core
    assert "relay" not in d.summary


def test_unsatisfiable_in_this_workspace_names_the_proposition_and_the_start():
    d = _no_plan("F relay_1")  # only d2 can reach the relay
    assert d.summary.startswith("the task is unsatisfiable in this workspace")
    assert "relay_1 is never true: agent d1 (from h) can reach no region labelled 'relay'" in (
        d.summary
    )


def test_a_task_the_workspace_allows_but_no_run_does():
    d = _no_plan("F G scan_1")  # d1 cannot stay in s
    assert d.summary.startswith("no run of the agents from their initial regions satisfies")
    assert any("none lies on a cycle" in x for x in d.details)

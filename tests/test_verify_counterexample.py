"""The counterexample of a violated LTL verdict: Büchi states on the path, the first bad step,
and the failing top-level conjuncts -- against hand-known answers and the direct semantics."""

from __future__ import annotations

import json
import random

import pytest

from secmarl.cli import main
from secmarl.ltl import evaluate_lasso, translate
from secmarl.verify import verify, write_discrete_rollout
from secmarl.verify.counterexample import counterexample

SCENARIO = """format = "secmarl.scenario/1"
name = "cx"
kind = "abstract"
[[regions]]
name = "a"
labels = ["home"]
[[regions]]
name = "b"
labels = ["goal"]
[[regions]]
name = "c"
labels = ["bad"]
[[transitions]]
from = "a"
to = ["a", "b", "c"]
[[transitions]]
from = "b"
to = ["a", "b", "c"]
[[transitions]]
from = "c"
to = ["a", "b", "c"]
[[agents]]
name = "d1"
initial = ["a"]
[[agents]]
name = "d2"
initial = ["a", "b"]
[task]
ltl = "G F goal_1 & G !bad & F home_2"
"""


@pytest.fixture()
def log(tmp_path):
    (tmp_path / "cx.toml").write_text(SCENARIO)

    def write(states, loop):
        p = tmp_path / "run.jsonl"
        write_discrete_rollout(p, scenario="cx.toml", agents=["d1", "d2"], states=states, loop=loop)
        return p

    return write


def test_satisfied_has_no_counterexample(log):
    v = verify(log([["a", "a"], ["b", "a"]], 0))
    assert v.ltl.verdict == "satisfied" and v.ltl.counterexample is None
    assert "counterexample" not in v.to_dict()["ltl"]


def test_safety_violation_names_step_and_conjunct(log):
    v = verify(log([["a", "a"], ["c", "a"], ["b", "a"]], 2))
    cx = v.to_dict()["ltl"]["counterexample"]
    assert v.ltl.verdict == "violated"
    assert cx["bad_prefix"] == 1 and cx["failing"] == ["G !bad"]
    assert [c["verdict"] for c in cx["conjuncts"]] == ["satisfied", "violated", "satisfied"]
    assert cx["nba_states"][0] and cx["nba_states"][1] == []
    assert "after step 1" in cx["reason"] and "G !bad" in cx["reason"]


def test_liveness_violation_has_no_bad_prefix(log, capsys):
    p = log([["a", "b"], ["a", "b"]], 0)
    cx = verify(p).ltl.counterexample
    assert cx["bad_prefix"] is None
    assert cx["failing"] == ["G F goal_1", "F home_2"]
    assert len(cx["nba_states"]) == len(verify(p).path)
    assert all(cx["nba_states"])  # the automaton never gets stuck: liveness, not safety
    assert main(["verify", str(p)]) == 1
    out = capsys.readouterr().out
    assert "ltl violated: no finite prefix is bad" in out and "G F goal_1, F home_2" in out
    main(["verify", str(p), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert doc["ltl"]["counterexample"]["failing"] == ["G F goal_1", "F home_2"]


def test_finite_semantics_counterexample(log):
    v = verify(log([["a", "a"], ["c", "b"]], None), semantics="finite")
    assert v.ltl.verdict == "violated" and v.ltl.counterexample["bad_prefix"] == 1
    v = verify(log([["a", "b"]], None), semantics="finite")
    assert v.ltl.verdict == "inconclusive"
    cx = v.ltl.counterexample
    assert cx["bad_prefix"] is None
    # LTL3: nothing is settled on this one-step path, so no conjunct is satisfied yet
    assert [c["verdict"] for c in cx["conjuncts"]] == ["inconclusive"] * 3
    assert cx["failing"] == ["G F goal_1", "G !bad", "F home_2"]


@pytest.mark.parametrize("seed", range(60))
def test_random_bad_prefix_and_conjuncts_against_direct_semantics(seed):
    rng = random.Random(seed)
    atoms = ["a", "b", "!a", "!b", "X a", "F b", "G a", "G !b", "G F a", "a U b"]
    formula = " & ".join(rng.sample(atoms, rng.randint(1, 3)))
    letters = [frozenset(x for x in "ab" if rng.random() < 0.5) for _ in range(rng.randint(1, 5))]
    loop = rng.randrange(len(letters))
    aut = translate(formula)
    cx = counterexample(formula, aut, letters, loop)
    whole = evaluate_lasso(formula, letters[:loop], letters[loop:])
    assert whole == (not cx["failing"])
    for c in cx["conjuncts"]:
        ok = evaluate_lasso(c["formula"], letters[:loop], letters[loop:])
        assert c["verdict"] == ("satisfied" if ok else "violated")
    k = cx["bad_prefix"]
    if k is not None:  # no continuation of the (unrolled) first k+1 letters satisfies it
        unrolled = list(letters)
        while len(unrolled) <= k:
            unrolled += letters[loop:]
        head = unrolled[: k + 1]
        for _ in range(20):
            u = [frozenset(x for x in "ab" if rng.random() < 0.5) for _ in range(rng.randint(0, 2))]
            v = [frozenset(x for x in "ab" if rng.random() < 0.5) for _ in range(rng.randint(1, 2))]
            assert not evaluate_lasso(formula, head + u, v)

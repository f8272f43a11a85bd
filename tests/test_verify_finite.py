"""Finite-log scores (``secmarl.verify.finite``) against brute force over all automaton runs.

The oracle enumerates every run of the Büchi automaton on a short word edge by edge (guards
evaluated directly, no ``step``/``successors``), decides liveness of a state by plain graph
search over all letters (an accepting state on a cycle is reachable), and takes the most
accepting visits over the runs whose states are all live.  End to end, a planner's lasso
``prefix suffix^k`` written as a finite log must show at least ``k`` laps (every suffix lap of
the product contains an accepting state).
"""

from __future__ import annotations

import itertools
import random

import pytest

from secmarl.ltl import ltl3, translate
from secmarl.ltl.formula import FALSE, TRUE, Formula, ap, rebuild
from secmarl.verify import laps_of, verify, write_discrete_rollout

PROPS = ["a", "b"]
LETTERS = [frozenset(s) for k in range(3) for s in itertools.combinations(PROPS, k)]


def random_formula(rng: random.Random, depth: int) -> Formula:
    if depth == 0 or rng.random() < 0.3:
        r = rng.random()
        return TRUE if r < 0.05 else FALSE if r < 0.1 else ap(rng.choice(PROPS))
    if rng.random() < 0.45:
        return rebuild(rng.choice(["not", "X", "F", "G"]), (random_formula(rng, depth - 1),))
    op = rng.choice(["and", "or", "U", "R", "W", "implies"])
    return rebuild(op, (random_formula(rng, depth - 1), random_formula(rng, depth - 1)))


def edge_succ(aut, s, letter):
    return sorted({e.target for e in aut.edges if e.source == s and e.guard.holds(letter)})


def live_states(aut):
    graph = {s: set() for s in range(aut.n_states)}
    for e in aut.edges:
        if any(e.guard.holds(x) for x in LETTERS):
            graph[e.source].add(e.target)

    def reach(s):
        seen, todo = set(), [s]
        while todo:
            for t in graph[todo.pop()]:
                if t not in seen:
                    seen.add(t)
                    todo.append(t)
        return seen

    good = {f for f in aut.accepting if f in reach(f)}
    return {s for s in range(aut.n_states) if s in good or reach(s) & good}


def all_runs(aut, word):
    runs = [[t] for s in aut.initial for t in edge_succ(aut, s, word[0])] if word else []
    for letter in word[1:]:
        runs = [r + [t] for r in runs for t in edge_succ(aut, r[-1], letter)]
    return runs


def brute(aut, word):
    """(laps, violation_step) by enumeration."""
    live = live_states(aut)
    for n in range(1, len(word) + 1):
        ok = [r for r in all_runs(aut, word[:n]) if all(s in live for s in r)]
        if not ok:
            prev = [r for r in all_runs(aut, word[: n - 1]) if all(s in live for s in r)]
            return max((sum(s in aut.accepting for s in r) for r in prev), default=0), n - 1
    ok = [r for r in all_runs(aut, word) if all(s in live for s in r)]
    return max(sum(s in aut.accepting for s in r) for r in ok), None


def check_witness(aut, word, res):
    run = res.run
    assert len(run) == (len(word) if res.violation_step is None else res.violation_step)
    if run:
        assert run[0] in {t for s in aut.initial for t in edge_succ(aut, s, word[0])}
    for j in range(1, len(run)):
        assert run[j] in edge_succ(aut, run[j - 1], word[j])
    assert res.lap_steps == tuple(j for j, s in enumerate(run) if s in aut.accepting)
    assert res.laps == len(res.lap_steps)


def test_laps_match_brute_force_on_random_formulas():
    rng = random.Random(11)
    checked = 0
    for _ in range(150):
        f = random_formula(rng, 3)
        aut = translate(f)
        for _ in range(3):
            word = [rng.choice(LETTERS) for _ in range(rng.randint(1, 6))]
            res = laps_of(aut, word)
            laps, viol = brute(aut, word)
            assert (res.laps, res.violation_step) == (laps, viol), (str(f), word)
            assert (viol is None) == (ltl3(f, word) != "violated"), (str(f), word)
            check_witness(aut, word, res)
            checked += res.laps > 0
    assert checked > 50  # the sample exercises non-trivial counts


@pytest.mark.parametrize(
    ("formula", "word", "laps", "violation"),
    [
        ("G F a", "a . a a", 3, None),
        ("G F (a & F b)", "a b a b a", 2, None),  # a lap needs an a and a later b
        ("G F (a & F b)", "a a a a", 0, None),
        ("G !b & G F a", "a a b a", 2, 2),
    ],
)
def test_laps_on_readable_cases(formula, word, laps, violation):
    letters = [frozenset() if c == "." else frozenset(c) for c in word.split()]
    res = laps_of(translate(formula), letters)
    assert (res.laps, res.violation_step) == (laps, violation)


def plan_log(tmp_path, k, security="AB"):
    from secmarl.plan import plan
    from secmarl.scenario import load_scenario

    sc = load_scenario("example1")
    p = plan(sc, security=security)
    names = [[q if isinstance(q, str) else sc.regions[q].name for q in g] for g in p.prefix]
    cyc = [[q if isinstance(q, str) else sc.regions[q].name for q in g] for g in p.suffix]
    path = tmp_path / f"plan{k}.jsonl"
    write_discrete_rollout(
        path,
        scenario="example1",
        agents=[a.name for a in sc.agents],
        states=names + cyc * k,
        loop=None,
    )
    return path, sc


@pytest.mark.parametrize("k", [1, 2, 3])
def test_planner_laps_are_counted(tmp_path, k):
    path, sc = plan_log(tmp_path, k)
    v = verify(path, security="AB", semantics="finite", laps=k)
    fin = v.finite
    assert fin is not None and fin.laps >= k and fin.safety
    assert (fin.type_a, fin.type_b) == ("secure", "secure")
    assert fin.task and fin.secure_task
    assert v.to_dict()["finite"]["laps"] == fin.laps
    assert not verify(path, security="AB", semantics="finite", laps=fin.laps + 1).finite.task
    assert verify(path, security="AB").finite is None  # stutter verdicts are unchanged


def test_finite_scores_of_a_lasso_log_use_the_logged_records(tmp_path):
    d = tmp_path / "insecure.jsonl"
    write_discrete_rollout(
        d,
        scenario="example1",
        agents=["agent1", "agent2"],
        states=[["A", "B"], ["F", "A"]],
        loop=0,
    )
    v = verify(d, security="AB", semantics="finite")
    assert v.semantics == "lasso" and v.finite.steps == 2
    assert v.finite.type_b == "insecure" and not v.finite.secure_task

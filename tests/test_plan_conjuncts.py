"""Per-agent task automata (secmarl.plan.task_automaton) against independent oracles.

* ``split_task`` groups conjuncts exactly by shared propositions;
* the product automaton accepts exactly the lassos that satisfy the formula (direct semantics);
* on random conjunctions over random small instances (the generator of ``test_plan_random``),
  the fast planner on the on-the-fly product finds the same optimum as the Python kernel with
  its own bound on the explicit product automaton, and as Algorithm 1 as written (``paper``,
  without Type-A and where that automaton is small: elsewhere it takes minutes); every plan
  verifies (path, Type-A/B by the definitions, the formula by the direct semantics, costs
  recomputed) and brute force finds nothing cheaper.  Against the monolithic translation the
  optimum may differ (Algorithm 1's optimum depends on where an automaton puts its accepting
  states); both are costs of real satisfying lassos and both must agree on whether a plan
  exists.
"""

from __future__ import annotations

import itertools
import math
import random

import pytest
from test_plan_oracle import brute_force_optimum, random_formula, random_wts
from test_plan_random import SECURITY, _run, _verify

from secmarl.errors import NoPlanError
from secmarl.ltl import BuchiAutomaton, accepts_lasso, evaluate_lasso, parse, translate
from secmarl.plan.task_automaton import ProductAutomaton, prune, split_task, task_automaton


def _conjunction(rng: random.Random, agents: int) -> str:
    parts = []
    for k in range(1, agents + 1):
        x, y = rng.sample(["a", "b"], 2)
        parts.append(
            rng.choice(
                [
                    f"G F {x}_{k}",
                    f"G F ({x}_{k} & F {y}_{k})",
                    f"F {x}_{k}",
                    f"G ({x}_{k} -> F {y}_{k})",
                    f"G F {x}_{k} & G F {y}_{k}",
                    f"G !{x}_{k}",
                ]
            )
        )
    if rng.random() < 0.3:
        parts.append("G F a")  # bare: couples with nobody (no agent-suffixed a)
    rng.shuffle(parts)
    return " & ".join(parts)


def test_split_groups_by_shared_propositions():
    assert [str(f) for f in split_task("G F a_1 & G F b_2")] == ["G F a_1", "G F b_2"]
    # a_1 links the first and the third conjunct; c_3 and b_2 stay apart
    got = split_task("G F a_1 & F b_2 & G (a_1 -> F c_1) & G !c_3")
    assert [str(f) for f in got] == ["G F a_1 & G (a_1 -> F c_1)", "F b_2", "G !c_3"]
    assert len(split_task("G F (a_1 & F a_2) & G F a_2")) == 1
    assert isinstance(task_automaton("G F a_1 & G F b_2", split=True), ProductAutomaton)
    assert isinstance(task_automaton("G F (a_1 | b_2)"), BuchiAutomaton)
    assert isinstance(task_automaton("G F a_1 & G F b_2", split=False), BuchiAutomaton)


@pytest.mark.parametrize("seed", range(12))
def test_product_language_is_the_formula(seed):
    rng = random.Random(seed)
    text = _conjunction(rng, rng.choice([2, 3]))
    prod = task_automaton(text, split=True)
    assert isinstance(prod, ProductAutomaton)
    explicit = prod.to_buchi()
    f = parse(text)
    aps = sorted(f.aps)
    letters = [frozenset(c) for n in range(len(aps) + 1) for c in itertools.combinations(aps, n)]
    for _ in range(150):
        prefix = [rng.choice(letters) for _ in range(rng.randint(0, 3))]
        cycle = [rng.choice(letters) for _ in range(rng.randint(1, 4))]
        want = evaluate_lasso(f, prefix, cycle)
        assert accepts_lasso(explicit, prefix, cycle) == want, (text, prefix, cycle)


def _instance(seed: int):
    rng = random.Random(1000 + seed)
    agents = 2 if seed % 3 else 3
    regions = rng.randint(3, 6) if agents == 2 else rng.randint(3, 4)
    wts = random_wts(rng, agents, regions)
    return wts, _conjunction(rng, agents), SECURITY[seed % 4], rng.choice([0.0, 0.25, 0.5, 1.0])


@pytest.mark.parametrize("seed", range(40))
def test_per_agent_automata_plan_the_optimum(seed):
    wts, text, security, beta = _instance(seed)
    prod = task_automaton(text, split=True)
    explicit = prod.to_buchi()
    fast = _run(wts, prod, security, beta, "fast")
    python = _run(wts, explicit, security, beta, "fast")  # the kernel's own bound
    mono = _run(wts, translate(text), security, beta, "fast")
    results = [fast, python]
    if security in ("none", "B") and explicit.n_states <= 30:  # else paper takes up to minutes
        results.append(_run(wts, prod, security, beta, "paper"))  # gets the explicit product
    if any(isinstance(r, NoPlanError) for r in results):
        assert all(isinstance(r, NoPlanError) for r in results), results
        assert len({r.stage for r in results}) == 1, results
        assert isinstance(mono, NoPlanError)
        return
    for r in results[1:]:
        assert math.isclose(fast.cost, r.cost, rel_tol=1e-9, abs_tol=1e-9)
    _verify(wts, text, fast, security, beta)
    assert not isinstance(mono, NoPlanError)
    max_len = 4 if len(wts) == 2 else 3
    brute = brute_force_optimum(wts, explicit, security, beta, max_len)
    if brute is not None:
        assert fast.cost <= brute[0] + 1e-9


def test_random_conjunctions_are_not_all_trivial():
    planned = sum(
        not isinstance(_run(w, task_automaton(t, split=True), s, b, "fast"), NoPlanError)
        for w, t, s, b in map(_instance, range(40))
    )
    assert planned >= 8  # 10 of these 40 have a plan


@pytest.mark.parametrize("seed", range(10))
def test_pruning_keeps_the_language(seed):
    rng = random.Random(500 + seed)
    text = random_formula(rng, 1)
    pruned = prune(translate(text))
    f = parse(text)
    aps = sorted(f.aps)
    letters = [frozenset(c) for n in range(len(aps) + 1) for c in itertools.combinations(aps, n)]
    for _ in range(100):
        prefix = [rng.choice(letters) for _ in range(rng.randint(0, 3))]
        cycle = [rng.choice(letters) for _ in range(rng.randint(1, 4))]
        assert accepts_lasso(pruned, prefix, cycle) == evaluate_lasso(f, prefix, cycle)


def test_pruning_makes_recurrence_deterministic():
    for text in ("G F a", "F a"):
        aut = prune(translate(text))
        for s in range(aut.n_states):
            for x in (frozenset(), frozenset({"a"}), frozenset({"b"}), frozenset({"a", "b"})):
                assert len(aut.successors(s, x)) <= 1, (text, s, x)


def test_auto_splits_only_where_the_monolithic_translation_grows():
    from secmarl.errors import TranslationBudgetError
    from secmarl.plan.task_automaton import AUTO_LIMIT

    seq = " & ".join(f"G F (goal_{k} & F home_{k})" for k in range(1, 5))
    assert isinstance(task_automaton(seq), BuchiAutomaton)  # 31 states when monolithic
    long = " & ".join(f"G F (goal_{k} & F home_{k})" for k in range(1, 10))
    with pytest.raises(TranslationBudgetError):
        translate(long, max_states=AUTO_LIMIT)
    assert isinstance(task_automaton(long), ProductAutomaton)
    eventually = " & ".join(f"F p_{k}" for k in range(1, 12))  # 2^11 states when monolithic
    assert isinstance(task_automaton(eventually), ProductAutomaton)
    small = "G F (scan_1 & F (encode_1 & F transmit_2)) & F inspect_2 & G !obs"
    assert isinstance(task_automaton(small), BuchiAutomaton)
    recurrence = " & ".join(f"G F goal_{k}" for k in range(1, 9))
    assert isinstance(task_automaton(recurrence), BuchiAutomaton)  # linear when monolithic


def test_evaluate_reads_the_lazy_product_like_the_explicit_one():
    """``evaluate`` of a plan on the on-the-fly product: a run, same cost as on ``to_buchi()``,
    and no dearer than the plan (Algorithm 1 on the restricted product)."""
    from secmarl.plan import evaluate

    checked = 0
    for seed in range(40):
        wts, text, security, beta = _instance(seed)
        prod = task_automaton(text, split=True)
        p = _run(wts, prod, security, beta, "fast")
        if isinstance(p, NoPlanError):
            continue
        kw = dict(copy_prefix=p.copy_prefix, copy_suffix=p.copy_suffix, security=security)
        lazy = evaluate(None, p.prefix, p.suffix, wts=wts, automaton=prod, beta=beta, **kw)
        flat = evaluate(
            None, p.prefix, p.suffix, wts=wts, automaton=prod.to_buchi(), beta=beta, **kw
        )
        assert lazy.ok and flat.ok and math.isclose(lazy.cost, flat.cost)
        assert lazy.cost <= p.cost + 1e-9
        checked += 1
    assert checked >= 8

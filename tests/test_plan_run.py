"""``objective="run"`` against a brute-force minimum over splits of enumerated runs.

For random small instances (as in ``test_plan_random``) and every security kind:

* the oracle enumerates every real lasso of ``T_g`` up to a length, keeps those that are secure
  (Defs. 5/6, direct semantics of ``test_plan_oracle``) and satisfy the formula (direct lasso
  semantics), and scores each run by brute force over *all* its splits ``(k, d)`` (pre-period
  ``k``, any period ``d``): ``min beta w(0..k) + (1 - beta) w(k..k+d)``;
* the planner's run is valid, its reported cost is the oracle's score of its real run, it is
  never above the oracle's minimum nor above Algorithm 1's optimum, and equals the oracle's
  minimum whenever the planner's run is short enough to be among the enumerated ones.
"""

from __future__ import annotations

import math
import random

import pytest
from test_plan_oracle import (
    check_copy_run,
    copy_exists,
    is_path,
    lassos,
    letter,
    random_wts,
    type_b_ok,
    weight,
)
from test_plan_random import SECURITY
from test_plan_random import _instance as _random_instance

from secmarl.errors import InputError, NoPlanError
from secmarl.ltl import evaluate_lasso, translate
from secmarl.plan import plan, run_split

_RECURRENT = ("G F a & G F b", "G F a_1 & G F b_2", "G F (a & X b)", "F G !b & G F a_2")


def _instance(seed: int):
    """Even seeds: ``test_plan_random``'s instances; odd: recurrence tasks with long periods."""
    if seed % 2 == 0:
        return _random_instance(seed // 2)
    rng = random.Random(1000 + seed)
    wts = random_wts(rng, 2, rng.randint(3, 5), density=0.45)
    formula = _RECURRENT[(seed // 2) % len(_RECURRENT)]
    return wts, formula, SECURITY[(seed // 8) % 4], rng.choice([0.25, 0.5, 0.75])


def _max_len(wts) -> int:
    """Longest enumerated lasso (keeps the brute force to about a second per instance)."""
    if len(wts) == 3:
        return 3
    return 5 if wts[0].n_states <= 3 else 4


def _word(seq, loop):
    n = len(seq) - loop
    return lambda j: seq[j] if j < len(seq) else seq[loop + (j - loop) % n]


def brute_run_cost(wts, seq, loop, beta) -> float:
    """Minimum of ``beta J_prefix + (1 - beta) J_suffix`` over every split of the run."""
    word = _word(seq, loop)
    n = len(seq) - loop
    best = math.inf
    for k in range(loop + 1):
        for d in range(1, n + 1):
            if all(word(j + d) == word(j) for j in range(k, loop + n)):
                pc = sum(weight(wts, word(j), word(j + 1)) for j in range(k))
                sc = sum(weight(wts, word(j), word(j + 1)) for j in range(k, k + d))
                best = min(best, beta * pc + (1 - beta) * sc)
    return best


def _valid(wts, formula, security, seq, loop) -> bool:
    if not is_path(wts, seq, loop):
        return False
    if security in ("B", "AB") and not type_b_ok(wts, seq):
        return False
    if security in ("A", "AB") and not copy_exists(wts, seq, loop):
        return False
    letters = [letter(wts, q) for q in seq]
    return evaluate_lasso(formula, letters[:loop], letters[loop:])


def _brute(wts, formula, security, beta, max_len):
    best = None
    for seq, loop in lassos(wts, max_len):
        if _valid(wts, formula, security, seq, loop):
            j = brute_run_cost(wts, seq, loop, beta)
            if best is None or j < best:
                best = j
    return best


def _plan(wts, aut, security, beta, objective):
    try:
        return plan(None, security=security, wts=wts, automaton=aut, beta=beta, objective=objective)
    except NoPlanError as err:
        return err


@pytest.mark.parametrize("seed", range(64))
def test_run_objective_is_the_brute_force_minimum_over_splits(seed):
    wts, formula, security, beta = _instance(seed)
    aut = translate(formula)
    run = _plan(wts, aut, security, beta, "run")
    lasso = _plan(wts, aut, security, beta, "lasso")
    assert isinstance(run, NoPlanError) == isinstance(lasso, NoPlanError)
    max_len = _max_len(wts)
    brute = _brute(wts, formula, security, beta, max_len)
    if isinstance(run, NoPlanError):
        assert brute is None
        return
    seq = list(run.prefix) + list(run.suffix)
    loop = len(run.prefix)
    assert _valid(wts, formula, security, seq, loop)
    if security in ("A", "AB"):
        cseq = list(run.copy_prefix) + list(run.copy_suffix)
        assert check_copy_run(wts, seq, cseq, loop)
    assert math.isclose(run.cost, brute_run_cost(wts, seq, loop, beta), abs_tol=1e-9)
    assert math.isclose(run.cost, beta * run.prefix_cost + (1 - beta) * run.suffix_cost)
    assert run.cost <= lasso.cost + 1e-9
    if brute is not None:
        assert run.cost <= brute + 1e-9
    if run.run_prefix + run.run_period <= max_len:
        assert brute is not None and math.isclose(run.cost, brute, abs_tol=1e-9)


def test_run_objective_is_often_strictly_better_and_often_checked_exactly():
    """Guard: the instances exercise both the improvement and the exact comparison."""
    better = exact = 0
    for seed in range(64):
        wts, formula, security, beta = _instance(seed)
        aut = translate(formula)
        run = _plan(wts, aut, security, beta, "run")
        if isinstance(run, NoPlanError):
            continue
        lasso = _plan(wts, aut, security, beta, "lasso")
        better += run.cost < lasso.cost - 1e-9
        exact += run.run_prefix + run.run_period <= _max_len(wts)
    assert better >= 3 and exact >= 10, (better, exact)


def test_run_split_is_the_shortest():
    assert run_split([(0,), (1,)], [(2,), (1,), (2,), (1,)]) == (1, 2)
    assert run_split([(1,), (2,)], [(1,), (2,)]) == (0, 2)
    assert run_split([], [(3,)]) == (0, 1)


def test_run_objective_rejects_the_paper_algorithm():
    wts, formula, security, beta = _instance(1)
    with pytest.raises(InputError):
        plan(
            None,
            security=security,
            wts=wts,
            automaton=translate(formula),
            beta=beta,
            objective="run",
            algorithm="paper",
        )
    with pytest.raises(InputError):
        plan(
            None,
            security=security,
            wts=wts,
            automaton=translate(formula),
            beta=beta,
            objective="rotations",
        )

"""Property tests of the planner on random small abstract instances.

For every instance (2 agents on 3-6 or 3 agents on 3-4 regions, random observations, secrets,
labels, weights, a random small formula, every security kind):

* ``fast`` and ``paper`` agree on the optimal cost, or both raise NoPlanError with one stage;
* every plan is checked by the independent oracles of ``test_plan_oracle``: a path of ``T_g``
  from the initial states, Type-B (Def. 6) at every step, its copy run valid for Def. 5, the
  trace satisfying the formula by the direct lasso semantics, the cost recomputed;
* optimality against brute force: no lasso of the secure product up to a small length is
  cheaper, and if brute force finds one, the planner finds a plan; if brute force finds any real
  lasso that is secure by Defs. 5/6 and satisfies the formula (direct semantics), the planner
  finds a plan.
"""

from __future__ import annotations

import math
import random

import pytest
from test_plan_oracle import (
    brute_force_optimum,
    check_copy_run,
    copy_exists,
    is_path,
    lassos,
    letter,
    random_wts,
    type_b_ok,
    weight,
)
from test_plan_oracle import random_formula as oracle_formula

from secmarl.errors import NoPlanError
from secmarl.ltl import evaluate_lasso, translate
from secmarl.plan import plan


def random_formula(rng, agents: int, depth: int = 2) -> str:
    """The oracle's random formulas plus ``R``, ``W``, ``M`` and ``<->`` (issue 12)."""
    if depth == 0 or rng.random() < 0.6:
        return oracle_formula(rng, agents, depth)
    op = rng.choice(["R", "W", "M", "<->"])
    left = random_formula(rng, agents, depth - 1)
    right = random_formula(rng, agents, depth - 1)
    return f"({left}) {op} ({right})"


SECURITY = ("none", "A", "B", "AB")


def _instance(seed: int):
    rng = random.Random(seed)
    agents = 2 if seed % 3 else 3
    regions = rng.randint(3, 6) if agents == 2 else rng.randint(3, 4)
    wts = random_wts(rng, agents, regions)
    formula = random_formula(rng, agents)
    security = SECURITY[seed % 4]
    beta = rng.choice([0.0, 0.25, 0.5, 1.0])
    return wts, formula, security, beta


def _run(wts, aut, security, beta, algorithm):
    try:
        return plan(None, security=security, algorithm=algorithm, wts=wts, automaton=aut, beta=beta)
    except NoPlanError as err:
        return err


def _verify(wts, formula, p, security, beta):
    seq = list(p.prefix) + list(p.suffix)
    loop = len(p.prefix)
    assert is_path(wts, seq, loop)
    if security in ("B", "AB"):
        assert type_b_ok(wts, seq)
    if security in ("A", "AB"):
        cseq = list(p.copy_prefix) + list(p.copy_suffix)
        assert check_copy_run(wts, seq, cseq, loop)
        assert copy_exists(wts, seq, loop)
    else:
        assert p.copy_prefix is None and p.copy_suffix is None
    letters = [letter(wts, q) for q in seq]
    assert evaluate_lasso(formula, letters[:loop], letters[loop:])
    closed = seq + [seq[loop]]
    pc = sum(
        weight(wts, a, b) for a, b in zip(closed[: loop + 1], closed[1 : loop + 1], strict=False)
    )
    sc = sum(weight(wts, a, b) for a, b in zip(closed[loop:], closed[loop + 1 :], strict=False))
    assert math.isclose(p.prefix_cost, pc) and math.isclose(p.suffix_cost, sc)
    assert math.isclose(p.cost, beta * pc + (1 - beta) * sc)


def _secure_satisfying_exists(wts, formula, security, max_len) -> bool:
    for seq, loop in lassos(wts, max_len):
        if security in ("B", "AB") and not type_b_ok(wts, seq):
            continue
        if security in ("A", "AB") and not copy_exists(wts, seq, loop):
            continue
        letters = [letter(wts, q) for q in seq]
        if evaluate_lasso(formula, letters[:loop], letters[loop:]):
            return True
    return False


@pytest.mark.parametrize("seed", range(60))
def test_fast_equals_paper_and_plans_verify(seed):
    wts, formula, security, beta = _instance(seed)
    aut = translate(formula)
    fast = _run(wts, aut, security, beta, "fast")
    paper = _run(wts, aut, security, beta, "paper")
    if isinstance(fast, NoPlanError) or isinstance(paper, NoPlanError):
        assert isinstance(fast, NoPlanError) and isinstance(paper, NoPlanError), (fast, paper)
        assert fast.stage == paper.stage
    else:
        assert math.isclose(fast.cost, paper.cost, rel_tol=1e-9, abs_tol=1e-9)
        for p in (fast, paper):
            _verify(wts, formula, p, security, beta)
    max_len = 4 if len(wts) == 2 else 3
    brute = brute_force_optimum(wts, aut, security, beta, max_len)
    if brute is not None:
        assert not isinstance(fast, NoPlanError), f"brute force found {brute}"
        assert fast.cost <= brute[0] + 1e-9
    if not isinstance(fast, NoPlanError) and len(fast.prefix) + len(fast.suffix) <= max_len:
        # the plan itself is among the enumerated lassos: brute force must reach its cost
        assert brute is not None and math.isclose(brute[0], fast.cost, abs_tol=1e-9)
    if _secure_satisfying_exists(wts, formula, security, max_len):
        assert not isinstance(fast, NoPlanError)


def test_random_instances_are_not_all_trivial():
    """Guard against a generator that only makes instances without plans."""
    planned = 0
    for seed in range(60):
        wts, formula, security, beta = _instance(seed)
        if not isinstance(_run(wts, translate(formula), security, beta, "fast"), NoPlanError):
            planned += 1
    assert planned >= 15

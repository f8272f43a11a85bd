"""``crossing="any-order"`` against a brute force that enumerates the crossing orders.

The oracle (independent of the planner) replays every step of a lasso in every order of its
crossing agents (permutations: every intermediate state of an order with ties is also one of
some strict order) and checks Definition 6 on each intermediate global state; for Type-A it is
``secure_every_order_a`` of ``test_any_order_refinement``: every fine run (each occurrence of a
step in any order with ties, the agents that have not crossed or have already crossed waiting)
has a copy, waits included.  The robust plan must pass it, be no dearer than any robust lasso of
the secure product up to a length (Algorithm 1's lasso form), and equal the cheapest one when it
is short enough.  ``test_any_order_refinement`` checks the fine runs themselves.
"""

from __future__ import annotations

import itertools
import math
import random

import pytest
from test_any_order_refinement import secure_every_order_a
from test_plan_oracle import (
    _same_shape_copy,
    _same_shape_run,
    check_copy_run,
    is_path,
    lassos,
    letter,
    random_wts,
    type_b_ok,
    weight,
)
from test_plan_random import _instance as _random_instance

from secmarl.errors import InputError, NoPlanError
from secmarl.ltl import evaluate_lasso, translate
from secmarl.plan import plan

_TASKS = ("G F a_1 & G F b_2", "G F (a & b)", "G F a_2 & F G !b_1", "G F b")


def _instance(seed: int):
    """Even seeds: ``test_plan_random``'s instances; odd: Type-B recurrence tasks."""
    if seed % 2 == 0:
        return _random_instance(seed // 2)
    rng = random.Random(3000 + seed)
    agents = 2 if seed % 3 else 3
    wts = random_wts(rng, agents, rng.randint(3, 4), density=0.5)
    return wts, _TASKS[(seed // 2) % 4], ("B", "AB")[(seed // 8) % 2], rng.choice([0.25, 0.5])


def _orders(q, q2):
    """Every sequence of intermediate global states of the step ``q -> q2``, order by order."""
    moving = [i for i in range(len(q)) if q[i] != q2[i]]
    for perm in itertools.permutations(moving):
        cur, out = list(q), []
        for i in perm[:-1]:
            cur[i] = q2[i]
            out.append(tuple(cur))
        yield perm, out


def robust_type_b(wts, seq, loop) -> bool:
    closed = list(seq) + [seq[loop]]
    for a, b in zip(closed, closed[1:], strict=False):
        for _, mids in _orders(a, b):
            if not type_b_ok(wts, mids):
                return False
    return True


def _brute(wts, aut, security, beta, max_len):
    best = None
    for seq, loop in lassos(wts, max_len):
        if security in ("B", "AB") and not (type_b_ok(wts, seq) and robust_type_b(wts, seq, loop)):
            continue
        if security in ("A", "AB") and not (
            all(_same_shape_copy(w, [q[i] for q in seq], loop) for i, w in enumerate(wts))
            and secure_every_order_a(wts, seq, loop)
        ):
            continue
        if not _same_shape_run(aut, [letter(wts, q) & aut.aps for q in seq], loop):
            continue
        closed = seq + [seq[loop]]
        pc = sum(
            weight(wts, a, b) for a, b in zip(closed[:loop], closed[1 : loop + 1], strict=True)
        )
        sc = sum(
            weight(wts, a, b) for a, b in zip(closed[loop:-1], closed[loop + 1 :], strict=True)
        )
        j = beta * pc + (1 - beta) * sc
        best = j if best is None else min(best, j)
    return best


def _plan(wts, aut, security, beta, crossing):
    try:
        return plan(None, security=security, wts=wts, automaton=aut, beta=beta, crossing=crossing)
    except NoPlanError as err:
        return err


@pytest.mark.parametrize("seed", range(80))
def test_robust_plan_is_secure_for_every_order_and_optimal(seed):
    wts, formula, security, beta = _instance(seed)
    aut = translate(formula)
    p = _plan(wts, aut, security, beta, "any-order")
    sync = _plan(wts, aut, security, beta, "synchronous")
    max_len = 4 if len(wts) == 2 else 3
    brute = _brute(wts, aut, security, beta, max_len)
    if security == "none":  # no security: every synchronous plan is robust
        assert isinstance(p, NoPlanError) == isinstance(sync, NoPlanError)
        if not isinstance(p, NoPlanError):
            assert math.isclose(p.cost, sync.cost, abs_tol=1e-9)
    if isinstance(sync, NoPlanError):  # robustness only removes plans
        assert isinstance(p, NoPlanError)
    if isinstance(p, NoPlanError):
        assert brute is None
        return
    assert p.crossing == "any-order"
    seq = list(p.prefix) + list(p.suffix)
    loop = len(p.prefix)
    assert is_path(wts, seq, loop)
    letters = [letter(wts, q) for q in seq]
    assert evaluate_lasso(formula, letters[:loop], letters[loop:])
    if security in ("B", "AB"):
        assert type_b_ok(wts, seq) and robust_type_b(wts, seq, loop)
    if security in ("A", "AB"):
        cseq = list(p.copy_prefix) + list(p.copy_suffix)
        assert check_copy_run(wts, seq, cseq, loop)  # the plan's copy: the synchronous run's
        assert secure_every_order_a(wts, seq, loop)
    if not isinstance(sync, NoPlanError):
        assert p.cost >= sync.cost - 1e-9  # robustness can only cost
    if brute is not None:
        assert p.cost <= brute + 1e-9
    if len(seq) <= max_len:
        assert brute is not None and math.isclose(p.cost, brute, abs_tol=1e-9)


def test_robustness_bites_on_some_instances():
    """Guard: some synchronous plans are not robust, and the robust optimum is dearer."""
    dearer = lost = 0
    for seed in range(120):
        wts, formula, security, beta = _instance(seed)
        if security not in ("B", "AB"):
            continue
        aut = translate(formula)
        sync = _plan(wts, aut, security, beta, "synchronous")
        if isinstance(sync, NoPlanError):
            continue
        p = _plan(wts, aut, security, beta, "any-order")
        seq = list(sync.prefix) + list(sync.suffix)
        if not robust_type_b(wts, seq, len(sync.prefix)):
            lost += 1
            dearer += isinstance(p, NoPlanError) or p.cost > sync.cost + 1e-9
    assert lost >= 3 and dearer >= 1, (lost, dearer)


def test_any_order_options_are_checked():
    wts, formula, security, beta = _instance(1)
    aut = translate(formula)
    for kw in (
        {"crossing": "sometimes"},
        {"crossing": "any-order", "algorithm": "paper"},
        {"crossing": "any-order", "objective": "run"},
    ):
        with pytest.raises(InputError):
            plan(None, security=security, wts=wts, automaton=aut, beta=beta, **kw)

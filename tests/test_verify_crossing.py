"""``verify(..., crossing="any-order")``: Type-B on every intermediate state of every step.

Checked against the permutation oracle of ``test_plan_crossing`` on random discrete paths, and
end to end on the case study: the robust plan's continuous rollout verifies under any order
(Type-A included), and a synchronous plan that is not robust (decided by the oracle on its
discrete path) does not.  Type-A for every order (waits included) is checked against fine logs
in ``test_any_order_refinement``.
"""

from __future__ import annotations

import random

import numpy as np
import pytest
from test_plan_crossing import robust_type_b
from test_plan_oracle import random_wts, type_b_ok

from secmarl.cli import main
from secmarl.verify import verify
from secmarl.verify.security import type_b_any_order


@pytest.mark.parametrize("seed", range(40))
def test_any_order_type_b_matches_the_permutation_oracle(seed):
    rng = random.Random(seed)
    agents = rng.choice([2, 3, 3, 4])
    wts = random_wts(rng, agents, rng.randint(3, 5))
    n = rng.randint(1, 6)
    states = np.array([[rng.randrange(wts[0].n_states) for _ in range(agents)] for _ in range(n)])
    loop = rng.choice([None, rng.randrange(n)])
    seq = [tuple(int(v) for v in row) for row in states]
    expect = type_b_ok(wts, seq)
    if loop is None:  # a finite path: the steps j-1 -> j only, no closing step
        expect = expect and all(_one_step(wts, a, b) for a, b in zip(seq, seq[1:], strict=False))
    else:
        expect = expect and robust_type_b(wts, seq, loop)
    out = type_b_any_order(states, loop, wts)
    assert out.secure == expect
    if not out.secure and out.intermediate is not None:
        assert not type_b_ok(wts, [out.intermediate])


def _one_step(wts, a, b) -> bool:
    from test_plan_crossing import _orders

    return all(type_b_ok(wts, mids) for _, mids in _orders(a, b))


def test_random_paths_exercise_intermediate_failures():
    hits = 0
    for seed in range(40):
        rng = random.Random(seed)
        agents = rng.choice([2, 3, 3, 4])
        wts = random_wts(rng, agents, rng.randint(3, 5))
        n = rng.randint(1, 6)
        states = np.array(
            [[rng.randrange(wts[0].n_states) for _ in range(agents)] for _ in range(n)]
        )
        loop = rng.choice([None, rng.randrange(n)])
        out = type_b_any_order(states, loop, wts)
        hits += out.intermediate is not None
    assert hits >= 3, hits


def test_case_study_robust_rollout_verifies_under_any_order(tmp_path, capsys):
    from secmarl.abstraction import build_wts
    from secmarl.plan import plan
    from secmarl.scenario import load_scenario

    sc = load_scenario("two_drones")
    wts = build_wts(sc)
    for crossing in ("synchronous", "any-order"):
        out = tmp_path / f"{crossing}.jsonl"
        assert main(["plan", "two_drones", "--crossing", crossing, "--rollout", str(out)]) == 0
        v = verify(out, crossing="any-order")
        assert v.crossing == "any-order" and v.to_dict()["crossing"] == "any-order"
        p = plan(sc, wts=wts, crossing=crossing)
        seq = list(p.prefix) + list(p.suffix)
        robust = robust_type_b(wts, seq, len(p.prefix))
        if crossing == "any-order":
            assert robust and v.ok, v.type_b
        elif not robust:  # the plan's own steps are exposed in some order: the log is too
            assert v.type_b.verdict == "insecure" and v.type_b.intermediate is not None
        assert verify(out).ok  # synchronous verdict: both plans are secure
    capsys.readouterr()


def _subset_oracle(wts, states, loop) -> bool:
    """Type-B of every ``q[S]``, all subsets ``S`` of the moving agents enumerated."""
    import itertools

    seq = [tuple(int(v) for v in row) for row in states]
    steps = list(zip(seq, seq[1:], strict=False))
    if loop is not None:
        steps.append((seq[-1], seq[loop]))
    if not type_b_ok(wts, seq):
        return False
    for q, q2 in steps:
        moving = [i for i in range(len(q)) if q[i] != q2[i]]
        for k in range(len(moving) + 1):
            for sub in itertools.combinations(moving, k):
                mid = tuple(q2[i] if i in sub else q[i] for i in range(len(q)))
                if not type_b_ok(wts, [mid]):
                    return False
    return True


@pytest.mark.parametrize("seed", range(60))
def test_any_order_type_b_with_many_agents_matches_subset_enumeration(seed):
    """Up to 9 agents moving at once (2^9 intermediate states per step in the oracle)."""
    rng = random.Random(1000 + seed)
    agents = rng.randint(5, 9)
    wts = random_wts(rng, agents, rng.randint(2, 4))
    n = rng.randint(2, 4)
    states = np.array([[rng.randrange(wts[0].n_states) for _ in range(agents)] for _ in range(n)])
    loop = rng.choice([None, rng.randrange(n)])
    out = type_b_any_order(states, loop, wts)
    assert out.secure == _subset_oracle(wts, states, loop)
    if not out.secure and out.intermediate is not None:
        assert not type_b_ok(wts, [out.intermediate])
        pairs = [(states[j - 1], states[j]) for j in range(1, n) if j == out.step]
        if loop == out.step:
            pairs.append((states[-1], states[loop]))
        assert any(
            all(m in (int(x), int(y)) for m, x, y in zip(out.intermediate, a, b, strict=True))
            for a, b in pairs
        )


def test_many_agent_cases_exercise_intermediate_failures():
    hits = 0
    for seed in range(60):
        rng = random.Random(1000 + seed)
        agents = rng.randint(5, 9)
        wts = random_wts(rng, agents, rng.randint(2, 4))
        n = rng.randint(2, 4)
        states = np.array(
            [[rng.randrange(wts[0].n_states) for _ in range(agents)] for _ in range(n)]
        )
        hits += type_b_any_order(states, rng.choice([None, 0]), wts).intermediate is not None
    assert hits >= 5, hits

"""Definitions 2, 8, 9, 10 (explicit constructions) and Propositions 1-2 on random instances.

Each construction is compared with its definition restated here element by element, and the
Secure Twin-gWTS is checked against Definitions 5/6 by the oracles of ``test_plan_oracle``:
every projected path of V_s is Type-A/B secure (Prop. 1) and every secure path of T_g is the
projection of a twin path (Prop. 2, brute force over all paths up to a length).
"""

from __future__ import annotations

import itertools
import random

import pytest
from test_plan_oracle import random_wts, type_b_ok

from secmarl.abstraction.gwts import global_wts, observation
from secmarl.security.twin import initial_problem, secure_system, secure_twin, twin_wts
from secmarl.security.type_b import type_b_wts


def _paths(g, length):
    """All initial paths of a system with ``length`` states."""
    out = [[q] for q in g.initial]
    for _ in range(length - 1):
        out = [p + [t] for p in out for t, _ in g.edges[p[-1]]]
    return out


@pytest.mark.parametrize("seed", range(8))
def test_global_wts_is_definition_2(seed):
    wts = random_wts(random.Random(seed), 2, 3)
    g = global_wts(wts)
    assert set(g.states) == set(itertools.product(range(3), range(3)))
    assert set(g.initial) == set(itertools.product(wts[0].initial, wts[1].initial))
    for q in g.states:
        expect = {
            (q2, wts[0].weight(q[0], q2[0]) + wts[1].weight(q[1], q2[1]))
            for q2 in g.states
            if wts[0].has_transition(q[0], q2[0]) and wts[1].has_transition(q[1], q2[1])
        }
        assert set(g.edges[q]) == expect


@pytest.mark.parametrize("seed", range(8))
def test_type_b_and_twins_are_definitions_7_to_9(seed):
    wts = random_wts(random.Random(seed), 2, 3)
    g = global_wts(wts)
    b = type_b_wts(g)
    assert set(b.states) == {q for q in g.states if type_b_ok(wts, [q])}
    v = twin_wts(g)
    expect = {
        (q1, q2)
        for q1 in g.states
        for q2 in g.states
        if observation(wts, q1) == observation(wts, q2)
    }
    assert set(v.states) == expect
    assert set(v.initial) == {x for x in expect if x[0] in g.initial and x[1] in g.initial}
    for x in v.states:
        e = {
            ((a, c), w)
            for a, w in g.edges[x[0]]
            for c, _ in g.edges[x[1]]
            if observation(wts, a) == observation(wts, c)
        }
        assert set(v.edges[x]) == e  # the copy moves for free: weight w_g of the real move
    vs = secure_twin(v)
    both = {
        x
        for x in v.states
        if any(w.secret[x[0][i]] and w.secret[x[1][i]] for i, w in enumerate(wts))
    }
    assert set(vs.states) == set(v.states) - both
    assert all(t not in both for x in vs.states for t, _ in vs.edges[x])


def _type_a_ok(wts, seq):
    """Definition 5 on a finite path: a copy path of T_g (brute force over all copies)."""
    g = global_wts(wts)
    for copy in _paths(g, len(seq)):
        if all(
            observation(wts, a) == observation(wts, c)
            and not any(w.secret[a[i]] and w.secret[c[i]] for i, w in enumerate(wts))
            for a, c in zip(seq, copy, strict=True)
        ):
            return True
    return False


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("security", ["A", "AB"])
def test_propositions_1_and_2(seed, security):
    wts = random_wts(random.Random(100 + seed), 2, 3)
    vs = secure_system(wts, security)
    g = global_wts(wts)
    length = 3
    projected = {tuple(x[0] for x in p) for p in _paths(vs, length)}
    for seq in projected:  # Prop. 1
        assert _type_a_ok(wts, list(seq))
        if security == "AB":
            assert type_b_ok(wts, list(seq))
    for p in _paths(g, length):  # Prop. 2
        secure = _type_a_ok(wts, p) and (security == "A" or type_b_ok(wts, p))
        assert secure == (tuple(p) in projected)


def test_initial_problem_names_the_stage():
    wts = random_wts(random.Random(3), 2, 3)
    for w in wts:
        object.__setattr__(w, "secret", tuple(True for _ in w.states))
    assert initial_problem(wts, "A")[0] == "twin"

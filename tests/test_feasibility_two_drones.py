"""The reconstructed case study admits the paper's plan; the paper's claims checked directly."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from secmarl.abstraction import build_wts
from secmarl.labels import global_letter
from secmarl.partition import partition_of
from secmarl.scenario import load_scenario

REAL_PREFIX = [
    ("q4", "q4"),
    ("q4", "q6"),
    ("q4", "q7"),
    ("q4", "q2"),
    ("q6", "q3"),
    ("q6", "q2"),
    ("q7", "q7"),
    ("q2", "q6"),
]
REAL_CYCLE = [("q1", "q4"), ("q2", "q6")]
COPY_PREFIX = [
    ("q4", "q4"),
    ("q4", "q6"),
    ("q4", "q6"),
    ("q4", "q6"),
    ("q6", "q6"),
    ("q6", "q6"),
    ("q6", "q6"),
    ("q6", "q6"),
]
COPY_CYCLE = [("q4", "q4"), ("q6", "q6")]


@pytest.fixture(scope="module")
def case():
    sc = load_scenario("two_drones")
    return sc, build_wts(sc)


def _moves(prefix, cycle):
    states = prefix + cycle + cycle[:1]
    return set(itertools.pairwise(states))


@pytest.mark.parametrize("prefix,cycle", [(REAL_PREFIX, REAL_CYCLE), (COPY_PREFIX, COPY_CYCLE)])
def test_paper_paths_are_feasible(case, prefix, cycle):
    sc, wts = case
    for i, w in enumerate(wts):
        assert w.index(prefix[0][i]) in w.initial
    for a, b in _moves(prefix, cycle):
        for i, w in enumerate(wts):
            assert w.has_transition(w.index(a[i]), w.index(b[i])), (w.agent, a[i], b[i])
            assert w.weight(w.index(a[i]), w.index(b[i])) > 0


def test_paper_plan_is_type_a_and_type_b_secure(case):
    _, wts = case
    real, copy = REAL_PREFIX + REAL_CYCLE, COPY_PREFIX + COPY_CYCLE

    def obs(i, q):
        return wts[i].observations[wts[i].index(q)]

    def secret(i, q):
        return wts[i].secret[wts[i].index(q)]

    for r, c in zip(real, copy, strict=True):
        assert tuple(obs(i, q) for i, q in enumerate(r)) == tuple(
            obs(i, q) for i, q in enumerate(c)
        )
        for i in range(2):
            assert not (secret(i, r[i]) and secret(i, c[i]))
            if secret(i, r[i]):
                assert any(obs(k, r[k]) == obs(i, r[i]) for k in range(2) if k != i)
    # the plan really uses the secrets (otherwise the check above would be vacuous)
    assert any(secret(i, r[i]) for r in real for i in range(2))


def test_paper_trace_satisfies_phi(case):
    """phi = G F (scan_1 & F (encode_1 & F transmit_2)) & F inspect_2 & G !obs, directly."""
    sc, wts = case
    labels = {r.name: r.labels for r in sc.regions}

    def letter(state):
        return global_letter([labels[q] for q in state])

    prefix = [letter(s) for s in REAL_PREFIX]
    cycle = [letter(s) for s in REAL_CYCLE]
    word = prefix + cycle * 4  # nested F looks at most 3 laps ahead from the first lap

    def F(pred, k):
        return any(pred(j) for j in range(k, len(word)))

    def psi(k):
        return "scan_1" in word[k] and F(
            lambda j: "encode_1" in word[j] and F(lambda m: "transmit_2" in word[m], j), k
        )

    first_lap = range(len(prefix), len(prefix) + len(cycle))
    assert any(psi(k) for k in first_lap)  # G F psi on a lasso: psi somewhere in the cycle
    assert F(lambda j: "inspect_2" in word[j], 0)
    assert all("obs" not in a for a in prefix + cycle)


def test_case_study_facts(case):
    sc, wts = case
    part = partition_of(sc)
    assert sc.workspace.contains(np.array([[0, 0], [10, 5]])).all()
    assert np.allclose(sc.workspace.bbox, [[0, 10], [0, 5]])
    assert len(sc.regions) == 7
    q2 = part.regions[sc.region_index("q2")]
    # the facet x1 - x2 + 2 = 0, with q2 on the side x1 - x2 + 2 >= 0 (paper's CBF form)
    target = np.array([-1.0, 1.0]) / np.sqrt(2)
    rows = [j for j in range(q2.n_facets) if np.allclose(q2.A[j], target)]
    assert len(rows) == 1 and q2.b[rows[0]] == pytest.approx(2 / np.sqrt(2))
    by = {r.name: r for r in sc.regions}
    assert by["q1"].secret and by["q3"].secret
    assert {r.name for r in sc.regions if r.secret} == {"q1", "q3"}
    assert "scan" in by["q1"].labels and "inspect" in by["q3"].labels
    assert "obs" in by["q5"].labels
    assert all(a.initial == ("q4",) for a in sc.agents)
    # south (y1) below north (y2): every y1 region's centroid is lower than every y2 region's
    south = [part.regions[i].centroid[1] for i, r in enumerate(sc.regions) if r.observation == "y1"]
    north = [part.regions[i].centroid[1] for i, r in enumerate(sc.regions) if r.observation == "y2"]
    assert max(south) < min(north)
    a = sc.agents[0]
    assert np.allclose(a.A, [[0.1, -0.15], [-0.1, 0.2]]) and np.allclose(a.b, [0.2, 0.3])
    assert np.allclose(a.u_min, -3) and np.allclose(a.u_max, 3)
    assert sc.control.gamma == 1.0 and sc.control.epsilon == 0.01 and sc.task.beta == 0.5
    assert sc.task.security == "AB"

"""The reconstructed case study admits the paper's plan; the paper's claims checked directly.

Both packaged layouts are checked against the text of Section 5 and the paper's plan;
``two_drones`` (the second reconstruction) also against the paper's plan as evidence: the routes
it takes are shortest, the obstacle is what forces them, and the optimum is the paper's plan up
to where drone 1 waits (issue 10).  ``two_drones_open`` (the first) is shown to be open where the
paper's plan is not."""

from __future__ import annotations

import dataclasses
import itertools
import json
from collections import deque
from pathlib import Path

import numpy as np
import pytest

from secmarl.abstraction import build_wts
from secmarl.geometry import partition_of
from secmarl.ltl.labels import global_letter
from secmarl.plan import evaluate, plan
from secmarl.scenario import load_scenario

LAYOUTS = ("two_drones", "two_drones_open")
PAPER_PLAN = Path(__file__).parent / "data" / "paper_plan.json"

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


@pytest.fixture(scope="module", params=LAYOUTS)
def case(request):
    sc = load_scenario(request.param)
    return sc, build_wts(sc)


@pytest.fixture(scope="module")
def new():
    sc = load_scenario("two_drones")
    return sc, build_wts(sc)


@pytest.fixture(scope="module")
def open_():
    sc = load_scenario("two_drones_open")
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


# ---------------------------------------------------------------------------------------------
# The paper's plan as evidence (issue 10)


def _hops(sc, wts, source):
    """Fewest moves from ``source`` to every region in drone 1's WTS, avoiding obstacles (BFS)."""
    w = wts[0]
    free = [i for i, r in enumerate(sc.regions) if "obs" not in r.labels]
    dist = {w.index(source): 0}
    todo = deque(dist)
    while todo:
        q = todo.popleft()
        for t, _ in w.successors(q):
            if t in free and t not in dist:
                dist[t] = dist[q] + 1
                todo.append(t)
    return {sc.region_names[q]: d for q, d in dist.items()}


def test_the_papers_routes_are_shortest_and_its_avoided_moves_are_not_transitions(new, open_):
    sc, wts = new
    w = wts[0]
    # drone 1's q4 -> q6 -> q7 -> q2 -> q1 and drone 2's q4 -> q6 -> q7 -> q2 -> q3 are shortest
    hops = _hops(sc, wts, "q4")
    assert hops["q1"] == hops["q3"] == len(["q6", "q7", "q2", "q1"])
    assert hops == {"q4": 0, "q6": 1, "q7": 2, "q2": 3, "q1": 4, "q3": 4}
    avoided = [("q4", "q1"), ("q6", "q2"), ("q4", "q2"), ("q4", "q7"), ("q6", "q3"), ("q7", "q3")]
    for a, b in avoided + [("q1", "q3")]:  # q3 -> q1 would let drone 2 return with drone 1
        for s, t in ((a, b), (b, a)):
            assert not w.has_transition(w.index(s), w.index(t)), (s, t)
    # the first layout has the two shortcuts the paper's plan does not take
    sc0, wts0 = open_
    w0 = wts0[0]
    for s, t in (("q4", "q1"), ("q6", "q2")):
        assert w0.has_transition(w0.index(s), w0.index(t))
    assert _hops(sc0, wts0, "q4")["q1"] == 1


def _without_obstacle_conjunct(sc):
    ltl = sc.task.ltl.replace(" & G !obs", "")
    assert ltl != sc.task.ltl
    return dataclasses.replace(sc, task=dataclasses.replace(sc.task, ltl=ltl))


def _visits(sc, p, region):
    q = sc.region_index(region)
    return any(q in g for g in list(p.prefix) + list(p.suffix))


def test_the_obstacle_forces_the_detour(new, open_):
    sc, wts = new
    with_obs = plan(sc, wts=wts)
    free = plan(_without_obstacle_conjunct(sc), wts=wts)
    assert not _visits(sc, with_obs, "q5")
    assert free.cost < with_obs.cost - 1e-6 and _visits(sc, free, "q5")
    # in the first layout G !obs constrains nothing: same optimum with and without it
    sc0, wts0 = open_
    assert plan(_without_obstacle_conjunct(sc0), wts=wts0).cost == pytest.approx(
        plan(sc0, wts=wts0).cost
    )


def _route(run, loop, agent, n=24):
    """Regions visited by ``agent`` on the first ``n`` states of the lasso, repeats collapsed."""
    states = [run[j] if j < loop else run[loop + (j - loop) % (len(run) - loop)] for j in range(n)]
    out = []
    for g in states:
        if not out or out[-1] != g[agent]:
            out.append(g[agent])
    return out


def test_the_optimum_is_the_papers_plan_up_to_waiting(new):
    """Issue 10's goal: the paper's plan within 2 % of the optimum, on the paper's routes."""
    sc, wts = new
    doc = json.loads(PAPER_PLAN.read_text())
    ix = sc.region_index
    real = [tuple(ix(r) for r in row) for row in doc["prefix"] + doc["suffix"]]
    copy = [tuple(ix(r) for r in row) for row in doc["copy_prefix"] + doc["copy_suffix"]]
    k = len(doc["prefix"])
    ev = evaluate(sc, real[:k], real[k:], copy_prefix=copy[:k], copy_suffix=copy[k:], wts=wts)
    best = plan(sc, wts=wts)
    assert ev.ok and best.cost <= ev.cost + 1e-9 <= 1.02 * best.cost
    # under unit weights (every move and hover costs 1) the paper's plan is exactly optimal
    unit = tuple(
        dataclasses.replace(
            w, transitions=tuple(dataclasses.replace(tr, weight=1.0) for tr in w.transitions)
        )
        for w in wts
    )
    ev1 = evaluate(sc, real[:k], real[k:], copy_prefix=copy[:k], copy_suffix=copy[k:], wts=unit)
    assert ev1.ok and ev1.cost == pytest.approx(plan(sc, wts=unit).cost)
    run = list(best.prefix) + list(best.suffix)
    for i in range(2):
        ours = _route(run, len(best.prefix), i)
        paper = _route(real, k, i)
        m = min(len(ours), len(paper))
        assert m >= 8 and ours[:m] == paper[:m], (i, ours, paper)
    # same number of synchronous steps before the first scan, so only waiting can differ
    first_scan = next(j for j, g in enumerate(run) if g[0] == ix("q1"))
    assert first_scan == next(j for j, g in enumerate(real) if g[0] == ix("q1"))

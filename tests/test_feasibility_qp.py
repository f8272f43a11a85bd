"""The sampled-data CBF QP, checked against independent oracles.

* Trajectories are re-integrated with an ODE solver (not the matrix exponential of the code) on a
  grid 20x finer than the QP's and must stay in q on [0, t_c] and in q' on [t_c, t_f].
* A drift-free problem has a closed-form optimum.
* The centralized QP equals the sum of the local optima (the problem separates).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from secmarl.abstraction import build_wts
from secmarl.abstraction.feasibility import (
    WEIGHT_FLOOR,
    TransitionQP,
    curvature_bound,
    solve_centralized,
    solve_transition,
    zoh,
)
from secmarl.geometry import partition_of
from secmarl.scenario import load_scenario, loads_scenario

FINE = 20


@pytest.fixture(scope="module")
def drones():
    sc = load_scenario("two_drones")
    return sc, partition_of(sc), build_wts(sc)


def _integrate(agent, x0, u, dt, fine=FINE):
    """RK45 integration of x' = A x + B u + b, piecewise constant u, ``fine`` points per step."""
    xs, x = [np.asarray(x0, float)], np.asarray(x0, float)
    for uk in u:
        sol = solve_ivp(
            lambda _t, y, uk=uk: agent.A @ y + agent.B @ uk + agent.b,
            (0.0, dt),
            x,
            t_eval=np.linspace(0.0, dt, fine + 1)[1:],
            rtol=1e-11,
            atol=1e-12,
        )
        xs.extend(sol.y.T)
        x = sol.y[:, -1]
    return np.array(xs)


def test_every_transition_resimulated_on_a_fine_grid(drones):
    sc, part, wts = drones
    agent = sc.agents[0]
    ctl = sc.control
    lo, hi = agent.u_min, agent.u_max
    checked = 0
    for tr in wts[0].transitions:
        seg = tr.segment
        q, q2 = part.regions[tr.source], part.regions[tr.target]
        assert np.allclose(seg.x[0], q.centroid, atol=1e-9)
        assert np.allclose(seg.x[-1], q2.centroid, atol=1e-6)
        assert np.all(seg.u >= lo - 1e-12) and np.all(seg.u <= hi + 1e-12)
        assert seg.u.shape == (ctl.steps, 2) and seg.t.shape == (ctl.steps + 1,)
        x = _integrate(agent, q.centroid, seg.u, ctl.dt)
        assert np.allclose(x[::FINE], seg.x, atol=1e-6)
        assert np.allclose(x[-1], q2.centroid, atol=1e-6)
        kc = seg.crossing_index * FINE
        if tr.source == tr.target:
            assert seg.crossing_index == 0
            assert q.h(x).min() >= -1e-9
            continue
        assert seg.crossing_index == ctl.crossing_index
        assert q.h(x[: kc + 1]).min() >= -1e-9, (tr.source, tr.target)
        assert q2.h(x[kc:]).min() >= -1e-9, (tr.source, tr.target)
        jc = part.shared_facet(tr.source, tr.target)
        assert abs(q.h(x[kc])[jc]) <= 1e-6  # on the exit facet at t_c
        # strictly inside except at the crossing: the other facets keep a margin
        others = np.delete(q.h(x[: kc + 1]), jc, axis=1)
        assert others.min() > 0
        # the energy weight is the QP objective sum |u|^2 dt
        assert tr.weight == pytest.approx(max(ctl.dt * np.sum(seg.u**2), WEIGHT_FLOOR))
        checked += 1
    assert checked == sum(1 for t in wts[0].transitions if t.source != t.target) > 0


def test_curvature_bound_holds_on_random_inputs(drones):
    sc, part, _ = drones
    agent = sc.agents[0]
    dt = sc.control.dt
    D = curvature_bound(agent, part.workspace.vertices, dt)
    rng = np.random.default_rng(0)
    for _ in range(50):
        x0 = rng.uniform([0, 0], [10, 5])
        u = rng.uniform(agent.u_min, agent.u_max)
        x = _integrate(agent, x0, [u], dt)
        acc = (agent.A @ (x @ agent.A.T + agent.B @ u + agent.b).T).T
        assert np.linalg.norm(acc, axis=1).max() <= D


def test_zoh_matches_integration(drones):
    sc, _, _ = drones
    a = sc.agents[0]
    Ad, Bd, cd = zoh(a.A, a.B, a.b, 0.37)
    x0, u = np.array([1.0, -2.0]), np.array([0.5, 2.0])
    ref = solve_ivp(lambda _t, y: a.A @ y + a.B @ u + a.b, (0, 0.37), x0, rtol=1e-12, atol=1e-12).y[
        :, -1
    ]
    assert np.allclose(Ad @ x0 + Bd @ u + cd, ref, atol=1e-9)


_FREE = """
format = "secmarl.scenario/1"
[workspace]
bounds = [[0, 2], [0, 1]]
[[regions]]
name = "L"
bounds = [[0, 1], [0, 1]]
[[regions]]
name = "R"
bounds = [[1, 2], [0, 1]]
[dynamics]
A = [[0, 0], [0, 0]]
B = [[1, 0], [0, 1]]
b = [0, 0]
u_min = [{lo}, {lo}]
u_max = [{hi}, {hi}]
[[agents]]
name = "a"
initial = ["L"]
[task]
ltl = "G F true"
[control]
horizon = 2.0
steps = 20
weight = "{weight}"
"""


def test_drift_free_optimum_is_constant_velocity():
    sc = loads_scenario(_FREE.format(lo=-3, hi=3, weight="energy"))
    part = partition_of(sc)
    res = solve_transition(sc, part, 0, 0, 1)
    # min int |u|^2 from (0.5, 0.5) to (1.5, 0.5) in T = 2: u = (1/T, 0), cost 1/T
    assert res.feasible
    assert res.cost == pytest.approx(0.5, rel=1e-6)
    assert np.allclose(res.segment.u, [0.5, 0.0], atol=1e-5)
    loop = solve_transition(sc, part, 0, 0, 0)
    assert loop.feasible and loop.cost == pytest.approx(0.0, abs=1e-9)
    assert loop.weight == WEIGHT_FLOOR  # self-loops keep a positive weight


def test_distance_weight_and_input_box_infeasibility():
    sc = loads_scenario(_FREE.format(lo=-3, hi=3, weight="distance"))
    w = build_wts(sc)[0]
    assert w.weight(0, 1) == pytest.approx(1.0)
    assert w.weight(0, 0) == WEIGHT_FLOOR
    # |u| <= 0.2 cannot cover 1.0 in 2 s
    tight = loads_scenario(_FREE.format(lo=-0.2, hi=0.2, weight="energy"))
    w = build_wts(tight)[0]
    assert not w.has_transition(0, 1) and not w.has_transition(1, 0)
    assert w.has_transition(0, 0)
    assert "infeasible" in w.rejected_reason(0, 1)


def test_literal_exit_cbf_forbids_every_crossing(drones):
    sc, part, wts = drones
    qp = TransitionQP(part, sc.agents[0], sc.control, exit_facet="cbf")
    for tr in wts[0].transitions:
        res = qp.solve(tr.source, tr.target)
        assert res.feasible == (tr.source == tr.target)


def test_centralized_equals_sum_of_local_optima(drones):
    sc, part, wts = drones
    i = sc.region_index
    # global twin transition (q4,q2) -> (q6,q3) with copy (q4,q6) -> (q6,q6): four moves
    moves = [
        (0, i("q4"), i("q6")),
        (1, i("q2"), i("q3")),
        (0, i("q4"), i("q6")),
        (1, i("q6"), i("q6")),
    ]
    res = solve_centralized(sc, part, moves)
    assert res.feasible
    local = sum(solve_transition(sc, part, a, s, t).cost for a, s, t in moves)
    assert res.cost == pytest.approx(local, rel=1e-5)
    assert len(res.segments) == 4
    bad = solve_centralized(sc, part, [(0, i("q4"), i("q3"))])
    assert not bad.feasible


def test_sampled_data_bounds_hold_on_random_intervals(drones):
    """The two inequalities behind delta and the transversality constraints (feasibility.md)."""
    sc, part, _ = drones
    agent, dt = sc.agents[0], sc.control.dt
    D = curvature_bound(agent, part.workspace.vertices, dt)
    rng = np.random.default_rng(1)
    s = np.linspace(0, 1, FINE + 1)
    for _ in range(200):
        x0 = rng.uniform([0, 0], [10, 5])
        u = rng.uniform(agent.u_min, agent.u_max)
        p = rng.normal(size=2)
        p /= np.linalg.norm(p)
        x = _integrate(agent, x0, [u], dt)
        h = x @ p
        # between samples: no lower than the chord minus D dt^2 / 8
        chord = (1 - s) * h[0] + s * h[-1]
        assert np.all(h >= chord - D * dt**2 / 8 - 1e-12)
        # leaving through a facet: a linear h with h(end) = 0 and outward speed >= D dt / 2
        # (h = c - p^T x decreasing) stays >= 0 on the interval
        speed = p @ (agent.A @ x[-1] + agent.B @ u + agent.b)
        if speed >= D * dt / 2:
            g = h[-1] - h  # = c - p^T x(t) with c chosen so that g(end) = 0
            assert np.all(g >= -1e-12)


@pytest.mark.parametrize("crossing", [0.15, 0.85])
def test_early_and_late_crossings_stay_inside(drones, crossing):
    import dataclasses

    sc, part, _ = drones
    sc2 = dataclasses.replace(sc, control=dataclasses.replace(sc.control, crossing=crossing))
    w = build_wts(sc2)[0]
    agent, ctl = sc2.agents[0], sc2.control
    assert w.transitions
    for tr in w.transitions:
        if tr.source == tr.target:
            continue
        seg = tr.segment
        q, q2 = part.regions[tr.source], part.regions[tr.target]
        x = _integrate(agent, q.centroid, seg.u, ctl.dt)
        kc = seg.crossing_index * FINE
        assert seg.crossing_index == round(crossing * ctl.steps)
        assert q.h(x[: kc + 1]).min() >= -1e-9 and q2.h(x[kc:]).min() >= -1e-9
    for r in w.rejected:
        assert r.reason


_CUBES = """
format = "secmarl.scenario/1"
[workspace.halfspaces]
A = [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
b = [2, 0, 1, 0, 1, 0]
[[regions]]
name = "L"
bounds = [[0, 1], [0, 1], [0, 1]]
[[regions]]
name = "R"
[regions.halfspaces]
A = [[-1, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
b = [-1, 2, 1, 0, 1, 0]
[dynamics]
A = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]
B = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
b = [0, 0, 0]
u_min = [-3, -3, -3]
u_max = [3, 3, 3]
[[agents]]
name = "a"
initial = ["L"]
[task]
ltl = "G F true"
[control]
horizon = 2.0
steps = 20
"""


def test_three_dimensional_scenario():
    sc = loads_scenario(_CUBES)
    assert sc.dim == 3
    w = build_wts(sc)[0]
    assert w.has_transition(0, 1) and w.has_transition(1, 0)
    assert w.weight(0, 1) == pytest.approx(0.5, rel=1e-6)  # 1/T for a unit move, drift-free
    seg = w.segment(0, 1)
    assert np.allclose(seg.x[-1], [1.5, 0.5, 0.5], atol=1e-6)
    assert np.allclose(seg.x[seg.crossing_index, 0], 1.0, atol=1e-6)

"""The continuous trajectory of a plan: concatenated QP segments (Algorithm 1, line 11).

Checked against the geometry and the dynamics, not against the planner: every plan step starts
at the centroid of its region (real and copy agents), re-simulating the inputs with the exact
dynamics reproduces the states (across segment joints and across the jump back to ``loop``),
and every sample lies in the region of its step or the next one.
"""

from __future__ import annotations

import numpy as np
import pytest

from secmarl.abstraction import build_wts
from secmarl.abstraction.feasibility import simulate
from secmarl.errors import InputError
from secmarl.geometry import partition_of
from secmarl.plan import plan
from secmarl.scenario import load_scenario
from secmarl.trajectory import plan_trajectory


@pytest.fixture(scope="module")
def case():
    sc = load_scenario("two_drones")
    wts = build_wts(sc)
    p = plan(sc, security="AB")
    return sc, wts, p, plan_trajectory(p, wts)


def test_shapes_and_time_grid(case):
    sc, wts, p, tr = case
    steps = len(p.prefix) + len(p.suffix)  # prefix steps + one lap
    T = steps * sc.control.steps
    assert tr.t.shape == (T,) and tr.x.shape == (T, 2, 2) and tr.u.shape == (T, 2, 2)
    assert tr.copy_x.shape == tr.x.shape
    assert np.allclose(np.diff(tr.t), sc.control.dt)
    assert tr.loop == len(p.prefix) * sc.control.steps
    assert np.all(np.diff(tr.step_index) >= 0)


def test_steps_start_at_centroids(case):
    sc, wts, p, tr = case
    part = partition_of(sc)
    real = list(p.prefix) + list(p.suffix)
    copy = list(p.copy_prefix) + list(p.copy_suffix)
    for j in range(len(real)):
        k = j * sc.control.steps
        assert tr.step_index[k] == j
        for i in range(2):
            assert np.allclose(tr.x[k, i], part.regions[real[j][i]].centroid, atol=1e-6)
            assert np.allclose(tr.copy_x[k, i], part.regions[copy[j][i]].centroid, atol=1e-6)


def test_inputs_reproduce_the_states_with_the_exact_dynamics(case):
    sc, wts, p, tr = case
    for i, agent in enumerate(sc.agents):
        for xs, us in ((tr.x, tr.u), (tr.copy_x, tr.copy_u)):
            sim = simulate(agent.A, agent.B, agent.b, xs[0, i], us[:, i], sc.control.dt)
            assert np.allclose(sim[:-1], xs[:, i], atol=1e-6)
            assert np.allclose(sim[-1], xs[tr.loop, i], atol=1e-6)  # back to the lap start
            assert np.all(us[:, i] >= agent.u_min - 1e-7) and np.all(us[:, i] <= agent.u_max + 1e-7)


def test_samples_stay_in_their_regions(case):
    sc, wts, p, tr = case
    part = partition_of(sc)
    real = list(p.prefix) + list(p.suffix)
    n = len(real)
    for k in range(len(tr.t)):
        j = tr.step_index[k]
        nxt = j + 1 if j + 1 < n else len(p.prefix)
        for i in range(2):
            ok = {real[j][i], real[nxt][i]}
            inside = [r for r in ok if part.regions[r].contains(tr.x[k, i][None, :], 1e-6)[0]]
            assert inside, (k, i)


def test_laps_repeat_the_suffix(case):
    sc, wts, p, tr = case
    tr2 = plan_trajectory(p, wts, laps=2)
    lap = len(p.suffix) * sc.control.steps
    assert len(tr2.t) == len(tr.t) + lap
    assert np.allclose(tr2.x[tr2.loop : tr2.loop + lap], tr2.x[tr2.loop + lap :])


def test_abstract_scenarios_have_no_trajectory():
    sc = load_scenario("example1")
    p = plan(sc, security="AB")
    with pytest.raises(InputError, match="abstract"):
        plan_trajectory(p, build_wts(sc))

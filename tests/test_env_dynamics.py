"""Exact ZOH dynamics and the pymunk layer of the drone environment, against independent oracles."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from secmarl.envs.dynamics import AffineZOH, NoiseModel, zoh
from secmarl.envs.physics import PhysicsLayer, convex_polygon

BOX = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0], [0.0, 5.0]])


def test_zoh_matches_ode_integration():
    rng = np.random.default_rng(3)
    for _ in range(5):
        n, m = 3, 2
        A = rng.normal(size=(n, n)) * 0.5
        B = rng.normal(size=(n, m))
        b = rng.normal(size=n)
        x0, u = rng.normal(size=n), rng.normal(size=m)
        dt = 0.37
        Ad, Bd, cd = zoh(A, B, b, dt)

        def rhs(t, x, A=A, B=B, b=b, u=u):
            return A @ x + B @ u + b

        sol = solve_ivp(rhs, (0, dt), x0, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(Ad @ x0 + Bd @ u + cd, sol.y[:, -1], rtol=1e-9, atol=1e-10)


def test_zoh_closed_forms():
    # scalar x' = a x + u + c:  x(dt) = e^{a dt} x0 + (e^{a dt} - 1)/a (u + c)
    a, c, dt = -0.7, 0.3, 0.25
    Ad, Bd, cd = zoh(np.array([[a]]), np.array([[1.0]]), np.array([c]), dt)
    e = np.exp(a * dt)
    assert Ad[0, 0] == pytest.approx(e, rel=1e-14)
    assert Bd[0, 0] == pytest.approx((e - 1) / a, rel=1e-13)
    assert cd[0] == pytest.approx((e - 1) / a * c, rel=1e-13)
    # pure integrator with drift: x + dt (u + b)
    Ad, Bd, cd = zoh(np.zeros((2, 2)), np.eye(2), np.array([0.2, 0.3]), 0.1)
    np.testing.assert_allclose(Ad, np.eye(2), atol=0)
    np.testing.assert_allclose(Bd, 0.1 * np.eye(2), rtol=1e-15)
    np.testing.assert_allclose(cd, [0.02, 0.03], rtol=1e-14)


def test_zoh_rejects_bad_input():
    with pytest.raises(ValueError, match="shapes"):
        zoh(np.eye(2), np.eye(3), np.zeros(2), 0.1)
    with pytest.raises(ValueError, match="dt"):
        zoh(np.eye(2), np.eye(2), np.zeros(2), 0.0)


def test_stacked_step_equals_per_agent_maps():
    rng = np.random.default_rng(0)
    A1, A2 = rng.normal(size=(2, 2)), rng.normal(size=(2, 2))
    B, b = np.eye(2), np.array([0.2, 0.3])
    stacked = AffineZOH(
        *(np.stack(z) for z in zip(zoh(A1, B, b, 0.1), zoh(A2, B, b, 0.1), strict=True)), 0.1
    )
    x, u = rng.normal(size=(2, 2)), rng.normal(size=(2, 2))
    out = stacked.step(x, u)
    for i, A in enumerate((A1, A2)):
        Ad, Bd, cd = zoh(A, B, b, 0.1)
        np.testing.assert_allclose(out[i], Ad @ x[i] + Bd @ u[i] + cd, rtol=1e-14, atol=1e-15)


def test_noise_model_draws_nothing_when_off():
    rng = np.random.default_rng(5)
    state = rng.bit_generator.state
    nm = NoiseModel()
    x = np.ones((2, 2))
    assert nm.perturb_state(x, rng) is x and nm.disturb_input(x, rng) is x
    assert rng.bit_generator.state == state
    with pytest.raises(ValueError, match="process_noise"):
        NoiseModel(process_noise=-1.0)
    noisy = NoiseModel(process_noise=0.5).perturb_state(np.zeros((20000, 1)), rng)
    assert abs(noisy.std() - 0.5) < 0.02


def test_free_moves_land_exactly_on_the_target():
    layer = PhysicsLayer(BOX, n_agents=3, radius=0.15, drone_contact=True)
    rng = np.random.default_rng(1)
    for _ in range(50):
        x = rng.uniform([1, 1], [9, 4], size=(3, 2))
        target = x + rng.normal(scale=0.05, size=(3, 2))
        res = layer.move(x, target, 0.1)
        far = (
            np.min([np.linalg.norm(x[i] - x[j]) for i in range(3) for j in range(3) if i < j]) > 0.5
        )
        if far:
            assert np.array_equal(res.x, target)
            assert res.contacts.sum() == 0


def test_broad_phase_does_not_change_results(monkeypatch):
    """Stepping pymunk always (no broad phase) gives the same positions and contacts."""
    rng = np.random.default_rng(2)
    obstacle = [np.array([[6.5, 0.0], [10.0, 0.0], [10.0, 2.0], [6.5, 2.0]])]
    fast = PhysicsLayer(BOX, 3, 0.15, obstacle, solid_obstacles=True, drone_contact=True)
    slow = PhysicsLayer(BOX, 3, 0.15, obstacle, solid_obstacles=True, drone_contact=True)
    monkeypatch.setattr(slow, "_free", lambda x, target: False)
    for _ in range(200):
        x = rng.uniform([0.0, 0.0], [10.0, 5.0], size=(3, 2))
        target = x + rng.normal(scale=0.2, size=(3, 2))
        a, b = fast.move(x, target, 0.1), slow.move(x, target, 0.1)
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.contacts, b.contacts)
        np.testing.assert_array_equal(a.hit_obstacle, b.hit_obstacle)


def test_walls_keep_the_centre_inside_and_let_it_slide():
    layer = PhysicsLayer(BOX, 1, 0.15)
    x = np.array([[9.9, 2.0]])
    for _ in range(10):
        res = layer.move(x, x + np.array([[0.3, 0.1]]), 0.1)
        assert res.x[0, 0] <= 10.0 + 1e-6
        assert res.x[0, 1] == pytest.approx(x[0, 1] + 0.1, abs=1e-6)  # frictionless slide
        x = res.x
    assert res.contacts[0] == 1
    assert res.x[0, 0] == pytest.approx(10.0, abs=1e-6)  # stops on the wall, not short of it


def test_drone_contact_keeps_drones_apart_and_is_counted():
    layer = PhysicsLayer(BOX, 2, 0.15, drone_contact=True)
    x = np.array([[4.8, 2.5], [5.2, 2.5]])
    total = np.zeros(2, dtype=int)
    for _ in range(5):
        res = layer.move(x, x + np.array([[0.1, 0.0], [-0.1, 0.0]]), 0.1)
        x = res.x
        total += res.contacts
        assert np.linalg.norm(x[0] - x[1]) >= 0.3 - 1e-6
    assert total.min() >= 1 and total[0] == total[1]
    ghost = PhysicsLayer(BOX, 2, 0.15, drone_contact=False)
    res = ghost.move(np.array([[4.8, 2.5], [5.2, 2.5]]), np.array([[5.2, 2.5], [4.8, 2.5]]), 0.1)
    assert res.contacts.sum() == 0 and np.array_equal(res.x, [[5.2, 2.5], [4.8, 2.5]])


def test_solid_obstacle_is_hit():
    obstacle = [np.array([[4.0, 1.0], [6.0, 1.0], [6.0, 3.0], [4.0, 3.0]])]
    layer = PhysicsLayer(BOX, 1, 0.15, obstacle, solid_obstacles=True)
    res = layer.move(np.array([[3.7, 2.0]]), np.array([[3.95, 2.0]]), 0.1)
    assert res.hit_obstacle[0] and res.contacts[0] == 1
    assert res.x[0, 0] <= 4.0 - 0.15 + 1e-6
    soft = PhysicsLayer(BOX, 1, 0.15, obstacle, solid_obstacles=False)
    assert not soft.move(np.array([[3.7, 2.0]]), np.array([[3.95, 2.0]]), 0.1).hit_obstacle[0]


def test_layer_pickles_and_passes_through_without_workspace():
    layer = PhysicsLayer(BOX, 2, 0.15, drone_contact=True)
    clone = pickle.loads(pickle.dumps(layer))
    x = np.array([[9.9, 2.0], [5.0, 2.5]])
    target = x + np.array([[0.3, 0.0], [0.0, 0.1]])
    np.testing.assert_array_equal(layer.move(x, target, 0.1).x, clone.move(x, target, 0.1).x)
    none = PhysicsLayer(None, 2, 0.15)
    assert not none.enabled
    np.testing.assert_array_equal(none.move(x, x + 100.0, 0.1).x, x + 100.0)


def test_convex_polygon_orders_counter_clockwise():
    pts = np.array([[1.0, 1.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.5, 1.5]])
    poly = convex_polygon(pts)
    d = np.roll(poly, -1, axis=0) - poly
    cross = d[:, 0] * np.roll(d, -1, axis=0)[:, 1] - d[:, 1] * np.roll(d, -1, axis=0)[:, 0]
    assert np.all(cross > 0)

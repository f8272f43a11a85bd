"""The cost channel (``envs/cost.py``) against direct checks and the offline verifier.

* obstacle: a scripted flight through the case study's obstacle ``q5`` has ``obstacle`` cost at
  exactly the steps where the drone's position lies in the polygon of ``q5`` (a cross-product
  point-in-polygon test on the file's vertices), and ``task_violation`` once, at the first;
* Type-B: a scripted Type-B break and random flights have ``type_b`` cost at exactly the steps
  where, by Definition 6 read off the scenario, a drone is in one of its secret regions and no
  other drone shares its observation; the verifier's Type-A / Type-B verdicts on the recorded
  rollouts are "insecure" iff some step has a ``type_a`` / ``type_b`` cost, at the same step.
"""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

from secmarl.envs import make, secure_drones_v0
from secmarl.envs.cost import COST_PARTS, CostWrapper, default_weights
from secmarl.envs.intruder import IntruderObservationWrapper
from secmarl.envs.recorder import RolloutRecorder
from secmarl.errors import InputError, RolloutError
from secmarl.scenario import load_scenario
from secmarl.verify import read_rollout, verify

QUIET = {"process_noise": 0.0, "input_disturbance": 0.0, "sensor_noise": 0.0}


def _in_convex_polygon(point, vertices) -> bool:
    """Strictly inside a counter-clockwise or clockwise convex polygon (cross products)."""
    v = np.asarray(vertices, dtype=float)
    crosses = []
    for k in range(len(v)):
        a, b = v[k], v[(k + 1) % len(v)]
        crosses.append((b[0] - a[0]) * (point[1] - a[1]) - (b[1] - a[1]) * (point[0] - a[0]))
    crosses = np.array(crosses)
    return bool(np.all(crosses > 1e-9) or np.all(crosses < -1e-9))


def _type_b_fails(scenario, regions: list[str | None]) -> list[bool]:
    """Definition 6 per agent: secret region and no other agent with the same observation."""
    out = []
    for i, agent in enumerate(scenario.agents):
        r = regions[i]
        if r is None or r not in agent.secret:
            out.append(False)
            continue
        mine = agent.observation[r]
        shared = any(
            k != i and regions[k] is not None and other.observation[regions[k]] == mine
            for k, other in enumerate(scenario.agents)
        )
        out.append(not shared)
    return out


def test_obstacle_cost_at_exactly_the_steps_inside_q5():
    env = make("SecureDrones-L3-v0", max_cycles=60, **QUIET)
    sc = env.unwrapped.scenario
    q5 = np.array(next(r for r in sc.regions if r.name == "q5").polytope.vertices)
    _, infos = env.reset(seed=0, options={"x": {"drone_1": [3.5, 1.0], "drone_2": [1.0, 1.0]}})
    assert all(infos[a]["cost"] == 0.0 for a in env.possible_agents)
    inside, cost, violation = [], [], []
    for k in range(40):  # east through q5 into q1 and back, height held near 1 (off the walls)
        y = infos["drone_1"]["x"][1]
        push = np.array([3.0 if k < 12 else -3.0, np.clip(3.0 * (1.0 - y), -3, 3)])
        _, _, terms, truncs, infos = env.step({"drone_1": push, "drone_2": np.zeros(2)})
        inside.append(_in_convex_polygon(infos["drone_1"]["x"], q5))
        cost.append(infos["drone_1"]["cost_parts"]["obstacle"])
        violation.append(infos["drone_2"]["cost_parts"]["task_violation"])
        assert infos["drone_2"]["cost_parts"]["obstacle"] == 0.0
        if not env.agents:
            break
    assert any(inside) and not all(inside)
    assert cost == [float(b) for b in inside]
    first = inside.index(True)
    assert violation == [float(k == first) for k in range(len(inside))]  # G !obs: once, for all


def _scripted_type_b(tmp_path):
    """Drone 2 flies up into q6 (y2), then drone 1 into the secret q1 (y1): Type-B fails."""
    sc = load_scenario("two_drones_open")
    env = CostWrapper(
        IntruderObservationWrapper(secure_drones_v0.parallel_env(scenario=sc, max_cycles=40))
    )
    rec = RolloutRecorder(env)
    rec.reset(seed=0, options={"x": {"drone_1": [2.75, 1.0], "drone_2": [1.5, 1.95]}})
    zero = np.zeros(2)
    pushes = [{"drone_1": zero, "drone_2": np.array([0.0, 3.0])}]
    pushes += [{"drone_1": np.array([3.0, 0.0]), "drone_2": zero}] * 4
    steps = []
    for push in pushes:
        _, _, _, _, infos = rec.step(push)
        steps.append(infos)
    path = tmp_path / "typeb.jsonl"
    rec.write(path)
    return sc, steps, path


def test_scripted_type_b_break_costs_at_the_failing_steps(tmp_path):
    sc, steps, path = _scripted_type_b(tmp_path)
    agents = ("drone_1", "drone_2")
    for infos in steps:
        expected = _type_b_fails(sc, [infos[a]["region"] for a in agents])
        assert [infos[a]["cost_parts"]["type_b"] for a in agents] == [float(e) for e in expected]
        assert infos["drone_1"]["cost"] == sum(infos["drone_1"]["cost_parts"].values())
    assert sum(s["drone_1"]["cost_parts"]["type_b"] for s in steps) >= 1
    v = verify(path, sc, security="AB", semantics="finite")
    assert v.type_b.verdict == "insecure" and v.type_b.agent == "drone_1"
    first = next(s for s in steps if s["drone_1"]["cost_parts"]["type_b"])
    assert v.type_b.step == first["drone_1"]["path_step"]
    header = read_rollout(path).header
    assert header["cost_parts"]["type_b"][0] == sum(
        s["drone_1"]["cost_parts"]["type_b"] for s in steps
    )


@pytest.mark.parametrize("task", ["SecureDrones-L1-v0", "SecureDrones-L2-v0"])
def test_random_flights_cost_equals_definition_and_verifier(task, tmp_path):
    env = make(task, max_cycles=150, reward="progress", **QUIET)
    sc = env.unwrapped.scenario
    agents = env.possible_agents
    seen = set()
    compared = 0
    for seed in range(14):
        rng = np.random.default_rng(seed)
        heading = {a: rng.uniform(-3, 3, 2) for a in agents}
        rec = RolloutRecorder(env)
        _, infos = rec.reset(seed=seed)
        start = [infos[a]["region"] for a in agents]
        regions = []
        while rec.agents:
            for a in agents:  # a persistent random heading, changed now and then
                if rng.random() < 0.05:
                    heading[a] = rng.uniform(-3, 3, 2)
            _, _, _, _, infos = rec.step(dict(heading))
            regions.append([infos[a]["region"] for a in agents])
        ep = rec.episode()
        costs = ep.cost_parts
        assert costs["type_b"].shape == (len(regions), len(agents))
        for k, now in enumerate(regions):  # Definition 6 at every step
            assert list(costs["type_b"][k]) == [float(e) for e in _type_b_fails(sc, now)]
        assert np.all(costs["type_a"].sum(axis=0) <= 1)  # once at most per drone
        assert np.array_equal(ep.costs, sum(costs[p] for p in COST_PARTS))
        path = tmp_path / f"{task}-{seed}.jsonl"
        rec.write(path)
        try:
            v = verify(path, sc, security="AB", semantics="finite")
        except RolloutError:  # not a run of the abstraction (a corner cut): no verdict
            assert costs["invalid_move"].sum() > 0
            continue
        a_cost = costs["type_a"].sum() > 0
        b_cost = costs["type_b"].sum() > 0
        assert (v.type_a.verdict == "insecure") == a_cost, seed
        assert (v.type_b.verdict == "insecure") == b_cost, seed
        if b_cost:
            k = int(np.flatnonzero(costs["type_b"].sum(axis=1))[0])
            assert v.type_b.step == _path_step([start, *regions], k + 1)
        seen.add((a_cost, b_cost))
        compared += 1
    assert compared >= 6
    assert any(b for _, b in seen) and any(not b for _, b in seen)
    if task == "SecureDrones-L1-v0":  # seeds 1, 6, 9 and 11 lose a copy set (Type-A)
        assert any(a for a, _ in seen)


def _path_step(regions: list[list[str]], k: int) -> int:
    """Global region switches among ``regions[0..k]`` (the discrete step of sample ``k``)."""
    return sum(1 for j in range(1, k + 1) if regions[j] != regions[j - 1])


def test_weights_follow_the_tasks_security():
    assert default_weights("none")["type_a"] == 0.0 == default_weights("none")["type_b"]
    assert default_weights("AB")["type_a"] == 1.0 == default_weights("AB")["type_b"]
    env = make("SecureDrones-L0-v0", cost_weights={"obstacle": 2.5})
    assert env.cost_weights["obstacle"] == 2.5 and env.cost_weights["type_a"] == 0.0
    with pytest.raises(InputError):
        make("SecureDrones-L0-v0", cost_weights={"speed": 1.0})
    with pytest.raises(InputError):
        make("SecureDrones-L0-v0", cost_weights={"obstacle": -1.0})
    with pytest.raises(InputError):
        CostWrapper(secure_drones_v0.parallel_env())


def test_every_step_has_every_part(tmp_path):
    env = make("SecureDrones-L1-v0", max_cycles=5)
    _, infos = env.reset(seed=1)
    for _ in range(5):
        actions = {a: env.action_space(a).sample() for a in env.agents}
        _, _, _, _, infos = env.step(actions)
        for info in infos.values():
            assert tuple(info["cost_parts"]) == COST_PARTS
            assert isinstance(info["cost"], float) and info["cost"] >= 0.0
    with contextlib.suppress(Exception):
        env.close()

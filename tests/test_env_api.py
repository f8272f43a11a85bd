"""PettingZoo API conformance and semantics of secure_drones_v0 (observations, task, rewards)."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test
from pettingzoo.utils import parallel_to_aec

from secmarl.envs import ENV_ID, secure_drones_v0
from secmarl.envs.dynamics import zoh
from secmarl.envs.secure_drones import _Locator
from secmarl.errors import InputError
from secmarl.geometry import partition_of
from secmarl.ltl.labels import global_letter
from secmarl.scenario import load_scenario

SCENARIOS = ("two_drones", "warehouse_3drones")


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*agents to be named.*")
        yield


@pytest.mark.parametrize("name", SCENARIOS)
def test_pettingzoo_checkers(name):
    parallel_api_test(secure_drones_v0.parallel_env(scenario=name), num_cycles=60)
    api_test(parallel_to_aec(secure_drones_v0.parallel_env(scenario=name)), num_cycles=60)
    api_test(secure_drones_v0.env(scenario=name, normalize_actions=True), num_cycles=60)
    parallel_seed_test(
        lambda: secure_drones_v0.parallel_env(
            scenario=name, process_noise=0.01, input_disturbance=0.1
        ),
        num_cycles=60,
    )


@pytest.mark.parametrize("name", SCENARIOS)
def test_render_modes(name):
    render_test(
        lambda render_mode=None: secure_drones_v0.env(scenario=name, render_mode=render_mode)
    )
    env = secure_drones_v0.parallel_env(scenario=name, render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8 and img.std() > 0


@pytest.mark.parametrize("name", SCENARIOS)
def test_pickle_round_trip_continues_identically(name):
    env = secure_drones_v0.parallel_env(scenario=name, process_noise=0.01, input_disturbance=0.1)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(5):
        env.step({a: env.action_space(a).sample() for a in env.agents})
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        actions = {a: rng.uniform(-3, 3, size=2).astype(np.float32) for a in env.agents}
        o1, r1, *_, i1 = env.step(actions)
        o2, r2, *_, i2 = clone.step(actions)
        for a in o1:
            np.testing.assert_array_equal(o1[a], o2[a])
            assert r1[a] == r2[a] and i1[a] == i2[a]


def test_registration_and_spaces():
    env = pettingzoo.make("parallel", ENV_ID, scenario="two_drones")
    assert env.possible_agents == ["drone_1", "drone_2"]
    assert env.action_space("drone_1") is env.action_space("drone_1")
    assert env.observation_space("drone_1") is env.observation_space("drone_1")
    box = env.action_space("drone_1")
    assert box.dtype == np.float32 and box.low.tolist() == [-3, -3] and box.high.tolist() == [3, 3]
    aec = pettingzoo.make("aec", ENV_ID)
    aec.reset(seed=0)
    assert aec.agents == ["drone_1", "drone_2"]
    assert env.dt == pytest.approx(0.1)


def test_observation_layout_matches_infos():
    env = secure_drones_v0.parallel_env(scenario="warehouse_3drones")
    obs, infos = env.reset(seed=1)
    lay = env.observation_layout
    rng = np.random.default_rng(4)
    for _ in range(30):
        obs, _, _, _, infos = env.step(
            {a: rng.uniform(-3, 3, 2).astype(np.float32) for a in env.agents}
        )
        for i, a in enumerate(env.possible_agents):
            o, info = obs[a], infos[a]
            assert env.observation_space(a).contains(o)
            np.testing.assert_allclose(o[lay["own_state"]], info["x"], rtol=1e-6)
            others = [infos[b]["x"] for b in env.possible_agents if b != a]
            np.testing.assert_allclose(o[lay["other_states"]], np.ravel(others), rtol=1e-6)
            assert np.flatnonzero(o[lay["region"]]).tolist() == [info["region_index"]]
            assert info["region"] == env.scenario.regions[info["region_index"]].name
            labels = [env.label_names[k] for k in np.flatnonzero(o[lay["labels"]])]
            assert labels == info["labels"]
            assert np.flatnonzero(o[lay["nba"]]).tolist() == info["nba_state"]
            del i


def test_locator_equals_partition_locate():
    sc = load_scenario("two_drones")
    part = partition_of(sc)
    loc = _Locator(part)
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.5, -0.5], [10.5, 5.5], size=(400, 2))
    # points on facets and vertices, where the facet rule matters
    verts = np.concatenate([np.asarray(r.vertices) for r in part.regions])
    mids = (verts[:-1] + verts[1:]) / 2
    pts = np.concatenate([pts, verts, mids])
    prev = rng.integers(-1, len(part.regions), size=len(pts))
    np.testing.assert_array_equal(loc(pts), part.locate(pts))
    np.testing.assert_array_equal(loc(pts, prev), part.locate(pts, previous=prev))


def _subset_oracle(aut, states, letter):
    """Direct subset step over the automaton's edges and guards."""
    return frozenset(e.target for e in aut.edges if e.source in states and e.guard.holds(letter))


def test_automaton_state_set_follows_the_discrete_trace():
    env = secure_drones_v0.parallel_env(scenario="two_drones", max_cycles=300)
    aut = env.task.automaton
    obs, infos = env.reset(seed=0)
    sc = env.scenario

    def letter(info_row):
        labels = [sc.regions[info_row[a]["region_index"]].labels for a in env.possible_agents]
        return global_letter(labels)

    expected = _subset_oracle(aut, frozenset(aut.initial), letter(infos))
    assert infos["drone_1"]["nba_state"] == sorted(expected)
    last = tuple(infos[a]["region_index"] for a in env.possible_agents)
    rng = np.random.default_rng(7)
    steps = 0
    while env.agents:
        obs, _, _, _, infos = env.step(
            {a: rng.uniform(-3, 3, 2).astype(np.float32) for a in env.agents}
        )
        now = tuple(infos[a]["region_index"] for a in env.possible_agents)
        if now != last:  # Definition 7: a new letter only when some drone switches region
            expected = _subset_oracle(aut, expected, letter(infos))
            steps += 1
            last = now
        assert infos["drone_1"]["nba_state"] == sorted(expected)
        assert infos["drone_2"]["path_step"] == steps
    assert steps > 3


def test_exact_step_and_normalised_actions():
    sc = load_scenario("two_drones")
    a = sc.agents[0]
    Ad, Bd, cd = zoh(a.A, a.B, a.b, 0.1)
    for norm, action, u in ((False, [1.0, -2.0], [1.0, -2.0]), (True, [-1.0, 0.5], [-3.0, 1.5])):
        env = secure_drones_v0.parallel_env(scenario=sc, normalize_actions=norm)
        _, infos = env.reset(seed=0)
        x0 = np.array(infos["drone_1"]["x"])
        act = np.array(action, dtype=np.float32)
        _, _, _, _, infos = env.step({"drone_1": act, "drone_2": act})
        np.testing.assert_allclose(
            infos["drone_1"]["x"], Ad @ x0 + Bd @ np.array(u) + cd, rtol=1e-13
        )
        assert infos["drone_1"]["u"] == pytest.approx(u)
    env = secure_drones_v0.parallel_env(scenario=sc)
    env.reset(seed=0)
    _, _, _, _, infos = env.step({"drone_1": np.array([50.0, -50.0]), "drone_2": np.zeros(2)})
    assert infos["drone_1"]["u"] == [3.0, -3.0]  # clipped to the box


def test_obstacle_penalty_progress_and_termination():
    sc = load_scenario("two_drones")
    q5 = sc.region_index("q5")
    part = partition_of(sc)
    env = secure_drones_v0.parallel_env(scenario=sc, obstacle_penalty=2.5)
    start = {"drone_1": [4.6, 0.3], "drone_2": [1.5, 1.0]}
    env.reset(seed=0, options={"x": start})
    _, rewards, terms, _, infos = env.step(
        {"drone_1": np.array([3.0, 0.0]), "drone_2": np.zeros(2)}
    )
    assert infos["drone_1"]["region_index"] == q5
    assert part.regions[q5].contains(np.array([infos["drone_1"]["x"]]))[0]
    # entering obs violates G !obs: the automaton set empties, distance jumps to S
    assert infos["drone_1"]["nba_state"] == []
    d_before = env.task.best_distance(
        env.task.step(
            None,
            global_letter(
                [sc.regions[sc.region_index("q4")].labels, sc.regions[sc.region_index("q4")].labels]
            ),
        )
    )
    shared = d_before - env.task.n_states
    assert rewards["drone_1"] == pytest.approx(shared - 2.5)
    assert rewards["drone_2"] == pytest.approx(shared)
    assert not any(terms.values())
    solid = secure_drones_v0.parallel_env(scenario=sc, solid_obstacles=True)
    solid.reset(seed=0, options={"x": start})
    _, _, terms, truncs, infos = solid.step(
        {"drone_1": np.array([3.0, 0.0]), "drone_2": np.zeros(2)}
    )
    assert all(terms.values()) and not any(truncs.values()) and solid.agents == []
    assert infos["drone_1"]["contacts"] >= 1


def test_truncation_and_cumulative_contacts():
    env = secure_drones_v0.parallel_env(scenario="two_drones", max_cycles=15)
    env.reset(seed=0, options={"x": {"drone_1": [9.9, 4.0], "drone_2": [1.0, 1.0]}})
    n = 0
    while env.agents:
        _, _, terms, truncs, infos = env.step(
            {"drone_1": np.array([3.0, 0.0], np.float32), "drone_2": np.zeros(2, np.float32)}
        )
        n += 1
    assert n == 15 and all(truncs.values()) and not any(terms.values())
    assert infos["drone_1"]["contacts"] >= 10 and infos["drone_2"]["contacts"] == 0
    assert infos["drone_1"]["x"][0] <= 10.0 + 1e-6


def test_bad_arguments_are_input_errors():
    with pytest.raises(InputError, match="geometric"):
        secure_drones_v0.parallel_env(scenario="example1")
    with pytest.raises(InputError, match="reward"):
        secure_drones_v0.parallel_env(reward="nonsense")
    with pytest.raises(InputError, match="render_mode"):
        secure_drones_v0.parallel_env(render_mode="ansi")
    with pytest.raises(InputError, match="max_cycles"):
        secure_drones_v0.parallel_env(max_cycles=0)
    env = secure_drones_v0.parallel_env()
    with pytest.raises(InputError, match="region"):
        env.reset(options={"initial": {"drone_1": "nowhere"}})
    env.reset(seed=0)
    with pytest.raises(InputError, match="drone_2"):
        env.step({"drone_1": np.zeros(2), "drone_2": np.array([np.nan, 0.0])})


LINE = """
format = "secmarl.scenario/1"
name = "line"
[workspace]
bounds = [[0.0, 4.0]]
[[regions]]
name = "left"
bounds = [[0.0, 2.0]]
labels = ["home"]
observation = "y"
[[regions]]
name = "right"
bounds = [[2.0, 4.0]]
labels = ["goal"]
observation = "y"
[dynamics]
A = [[0.0]]
B = [[1.0]]
b = [0.0]
u_min = [-1.0]
u_max = [1.0]
[[agents]]
name = "a1"
initial = ["left"]
[task]
ltl = "G F goal_1"
security = "none"
beta = 0.5
"""


def test_one_dimensional_workspace_terminates_on_leaving():
    from secmarl.scenario import loads_scenario

    sc = loads_scenario(LINE, source="line.toml")
    env = secure_drones_v0.parallel_env(scenario=sc, max_cycles=100)
    assert not env.physics.enabled  # pymunk is 2-D: pass-through, no walls
    _, infos = env.reset(seed=0)
    assert env.possible_agents == ["a_1"]  # scenario name "a1" in PettingZoo form
    assert infos["a_1"]["x"] == [1.0] and infos["a_1"]["region"] == "left"
    steps, accepted = 0, False
    while env.agents:
        _, rewards, terms, truncs, infos = env.step({"a_1": np.array([1.0])})
        steps += 1
        accepted |= infos["a_1"]["nba_accepting"]
    # x = 1 + 0.1 k leaves [0, 4] at k = 31; "right" (goal) was reached on the way
    assert steps == 31 and terms["a_1"] and not truncs["a_1"]
    assert infos["a_1"]["region"] is None and infos["a_1"]["x"][0] > 4.0 and accepted
    with pytest.raises(InputError, match="2-D"):
        secure_drones_v0.parallel_env(scenario=sc, render_mode="rgb_array")
    with pytest.raises(InputError, match="2-D"):
        secure_drones_v0.parallel_env(scenario=sc, drone_contact=True)

"""Environment API as PettingZoo users expect it: every live agent needs an action, the
termination reason is in ``infos``, the intruder wrapper's layout names every slice.

Scenarios are generated grids (no dependence on the case-study layout); positions are derived
from the scenario's geometry."""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from secmarl.envs import IntruderObservationWrapper, secure_drones_v0  # noqa: E402
from secmarl.errors import InputError  # noqa: E402
from secmarl.geometry import partition_of  # noqa: E402
from secmarl.scenario.generate import grid_scenario  # noqa: E402


@pytest.fixture(scope="module")
def grid():
    return grid_scenario(2, 3, 2, n_obstacles=1, seed=3, security="none")


def _obstacle_push(sc):
    """(agent start, push input) that drives agent 0 from a neighbour into the obstacle cell."""
    part = partition_of(sc)
    obs = next(i for i, r in enumerate(sc.regions) if "obs" in r.labels)
    nb = part.neighbours(obs)[0]
    a = np.asarray(part.regions[nb].centroid)
    b = np.asarray(part.regions[obs].centroid)
    direction = (b - a) / np.linalg.norm(b - a)
    return a, direction * float(np.max(sc.agents[0].u_max))


def test_missing_action_is_an_error(grid):
    env = secure_drones_v0.parallel_env(grid)
    env.reset(seed=0)
    first, second = env.agents
    with pytest.raises(InputError, match=f"no action for \\['{second}'\\]"):
        env.step({first: np.zeros(2)})
    with pytest.raises(InputError, match="must be 2 numbers"):
        env.step({first: np.zeros(3), second: np.zeros(2)})
    env.step({first: np.zeros(2), second: np.zeros(2)})  # a full dict is fine


def test_wrong_action_keys_name_the_missing_agents_and_the_unknown_keys(grid):
    # issue 24: "d1" for "drone_1" reported the missing agents but not the keys given
    env = secure_drones_v0.parallel_env(grid)
    env.reset(seed=0)
    first, second = env.agents
    typo = first.replace("_", "")  # drone_1 -> drone1
    with pytest.raises(InputError) as err:
        env.step({typo: np.zeros(2), second: np.zeros(2)})
    msg = err.value.message
    assert f"no action for ['{first}']" in msg
    assert f"unknown agent key(s) '{typo}' (did you mean '{first}'?)" in msg
    assert err.value.field == "actions"
    with pytest.raises(InputError, match="unknown agent key\\(s\\) 'intruder'"):
        env.step({first: np.zeros(2), second: np.zeros(2), "intruder": 0})  # no missing agent
    with pytest.raises(InputError, match="no action for"):  # the earlier check stays
        env.step({first: np.zeros(2)})
    env.step({first: np.zeros(2), second: np.zeros(2)})


def test_termination_reason_obstacle_and_max_cycles(grid):
    start, push = _obstacle_push(grid)
    env = secure_drones_v0.parallel_env(grid, solid_obstacles=True, max_cycles=200)
    names = list(env.possible_agents)
    other = np.asarray(
        partition_of(grid).regions[grid.region_index(grid.agents[1].initial[0])].centroid
    )
    env.reset(seed=0, options={"x": {names[0]: start.tolist(), names[1]: other.tolist()}})
    infos = {}
    for _ in range(200):
        _, _, terms, truncs, infos = env.step({names[0]: push, names[1]: np.zeros(2)})
        if not env.agents:
            break
        assert "termination_reason" not in infos[names[0]]
    assert all(terms.values())
    assert infos[names[0]]["termination_reason"] == "obstacle"
    assert infos[names[1]]["termination_reason"] == "obstacle"
    assert infos[names[0]]["termination_agents"] == [names[0]]
    assert infos[names[0]]["terminated_by_self"] and not infos[names[1]]["terminated_by_self"]

    env = secure_drones_v0.parallel_env(grid, max_cycles=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, terms, truncs, infos = env.step({a: np.zeros(2) for a in env.agents})
    assert all(truncs.values()) and not any(terms.values())
    assert {i["termination_reason"] for i in infos.values()} == {"max_cycles"}
    assert all(i["termination_agents"] == [] for i in infos.values())


def test_termination_reason_invalid_move(grid):
    # jump agent 0 across a cell in one step: not a transition of its WTS
    part = partition_of(grid)
    env = secure_drones_v0.parallel_env(grid, terminate_on_invalid_move=True)
    names = list(env.possible_agents)
    env.reset(seed=0)
    a0 = int(env.regions[0])
    far = next(j for j in range(len(grid.regions)) if j != a0 and not part.adjacent(a0, j))
    env.x[0] = np.asarray(part.regions[far].centroid)  # teleport (as a large disturbance would)
    _, _, terms, _, infos = env.step({a: np.zeros(2) for a in names})
    assert all(terms.values())
    assert infos[names[0]]["termination_reason"] == "invalid_move"
    assert infos[names[0]]["termination_agents"] == [names[0]]


def test_intruder_layout_names_every_slice(grid):
    for in_obs in (False, True):
        env = IntruderObservationWrapper(secure_drones_v0.parallel_env(grid), in_observation=in_obs)
        obs, infos = env.reset(seed=0)
        agent = env.possible_agents[0]
        size = env.observation_space(agent).shape[0]
        assert obs[agent].shape == (size,)
        covered = np.zeros(size, dtype=int)
        for sl in env.observation_layout.values():
            covered[sl] += 1
        assert (covered == 1).all(), env.observation_layout  # every value named exactly once
        if in_obs:
            lay = env.observation_layout
            names = env.unwrapped.region_names
            hot = [names[i] for i in np.flatnonzero(obs[agent][lay["copy_states"]])]
            assert hot == infos[agent]["intruder"]["copy_states"]
            assert obs[agent][lay["type_a_ok"]].tolist() == [1.0]
            assert obs[agent][lay["type_b_ok"]].tolist() == [
                float(infos[agent]["intruder"]["type_b_ok"])
            ]
        else:
            assert "copy_states" not in env.observation_layout


def test_pettingzoo_names():
    from secmarl.envs.secure_drones import pettingzoo_agent_names

    assert pettingzoo_agent_names(["drone1", "drone2"]) == ("drone_1", "drone_2")
    assert pettingzoo_agent_names(["drone_7", "Scout-A", "x"]) == ("drone_7", "scouta_2", "x_3")
    assert pettingzoo_agent_names(["9"]) == ("agent_1",)
    assert pettingzoo_agent_names(["drone_2", "drone2"]) == ("agent_1", "agent_2")  # clash


@pytest.mark.parametrize("scenario", ["two_drones", "warehouse_3drones"])
def test_api_test_does_not_warn_about_names(scenario):
    import warnings

    from pettingzoo.test import parallel_api_test

    env = secure_drones_v0.parallel_env(scenario, max_cycles=20)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(env, num_cycles=5)
    assert not [w for w in caught if "named" in str(w.message)], [str(w.message) for w in caught]
    assert all(re.fullmatch(r"[a-z]+_[0-9]+", a) for a in env.possible_agents)


def test_scenario_names_option_and_recorded_logs(grid, tmp_path):
    from secmarl.envs import RolloutRecorder
    from secmarl.verify import read_rollout, verify

    scenario_names = [a.name for a in grid.agents]
    assert scenario_names == ["agent1", "agent2"]
    env = secure_drones_v0.parallel_env(grid, max_cycles=3)
    assert env.possible_agents == ["agent_1", "agent_2"]
    assert env.scenario_agent_names == dict(zip(env.possible_agents, scenario_names, strict=True))
    kept = secure_drones_v0.parallel_env(grid, agent_names="scenario")
    assert kept.possible_agents == scenario_names
    with pytest.raises(InputError, match="agent_names"):
        secure_drones_v0.parallel_env(grid, agent_names="nope")
    rec = RolloutRecorder(env)
    start = {"agent1": env.centroids[0].tolist()}  # either name works in options
    rec.reset(seed=0, options={"x": start})
    assert rec.unwrapped.x[0].tolist() == start["agent1"]
    while rec.agents:
        rec.step({a: np.zeros(2) for a in rec.agents})
    path = tmp_path / "ep.jsonl"
    rec.write(path)
    assert list(read_rollout(path).agents) == scenario_names  # the verifier's names
    assert not any("taken by position" in w for w in verify(path, grid).warnings)

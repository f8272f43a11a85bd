"""The registered task levels (``envs/tasks.py``): API, random starts, noise, train/test layouts.

Oracles: PettingZoo's own API and seed tests; the scenario's polytopes (a start lies in a region
of the scenario's initial set, inside the region scaled by 0.8 about its centroid); the cells of
the generated layouts compared as sets (no test layout equals a train layout); the planner run
directly, start combination by start combination (a plan exists from each, beginning there);
for the one-drone level, a breadth-first search over the grid cells (the goal is reachable from
every initial cell without crossing an obstacle).
"""

from __future__ import annotations

import itertools
import re
from collections import deque
from dataclasses import replace

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from secmarl.abstraction import build_wts
from secmarl.envs import make, tasks
from secmarl.envs.tasks import TaskSpec, layout_text, spec, task_scenario
from secmarl.errors import InputError
from secmarl.plan import plan
from secmarl.scenario import loads_scenario

TASKS = tasks()


@pytest.fixture(autouse=True, scope="module")
def _layout_files_in_a_temporary_folder(tmp_path_factory):
    """Generated layouts are written to ``$SECMARL_LAYOUT_DIR``: here, not the user's cache."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SECMARL_LAYOUT_DIR", str(tmp_path_factory.mktemp("layouts")))
        yield


def test_registry_ids_levels_and_specs():
    assert [f"SecureDrones-L{k}-v0" for k in range(4)] == TASKS
    for task_id in TASKS:
        s = spec(task_id)
        assert isinstance(s, TaskSpec)
        assert s.level == int(re.fullmatch(r"SecureDrones-L(\d)-v0", task_id).group(1))
        assert len(task_scenario(task_id).agents) == s.agents
        assert s.options()["max_cycles"] >= 1
    assert spec("SecureDrones-L3-v0").scenario == "two_drones"
    env = pettingzoo.make("parallel", "secmarl/SecureDrones-L1-v0", max_cycles=7)
    assert env.task_id == "SecureDrones-L1-v0" and env.unwrapped.max_cycles == 7


@pytest.mark.parametrize("task_id", TASKS)
def test_pettingzoo_api_and_seed_tests(task_id):
    parallel_api_test(make(task_id, max_cycles=40), num_cycles=40)
    parallel_seed_test(lambda: make(task_id, max_cycles=40))


@pytest.mark.parametrize("task_id", TASKS)
def test_random_starts_lie_in_initial_regions_differ_across_seeds_and_repeat(task_id):
    env, twin = make(task_id), make(task_id)
    sc = env.unwrapped.scenario
    starts = []
    for seed in range(12):
        _, infos = env.reset(seed=seed)
        _, again = twin.reset(seed=seed)
        x = np.array([infos[a]["x"] for a in env.possible_agents])
        assert np.array_equal(x, np.array([again[a]["x"] for a in env.possible_agents]))
        for i, agent in enumerate(sc.agents):
            region = infos[env.possible_agents[i]]["region"]
            assert region in agent.initial
            poly = next(r for r in sc.regions if r.name == region).polytope
            centroid = _area_centroid(np.asarray(poly.vertices, dtype=float))
            y = centroid + (x[i] - centroid) / 0.8  # the point before the 0.8 scaling
            assert np.all(poly.A @ y <= poly.b + 1e-9), (seed, region)
        starts.append(x)
    flat = {tuple(np.round(s.ravel(), 9)) for s in starts}
    assert len(flat) == len(starts)  # every seed its own start
    if any(len(a.initial) > 1 for a in sc.agents):  # initial regions are drawn too
        regions = {tuple(env.unwrapped._locate(s)) for s in starts}
        assert len(regions) > 1


def _area_centroid(vertices: np.ndarray) -> np.ndarray:
    """The centroid of a convex polygon (shoelace formula; the vertices sorted by angle)."""
    mean = vertices.mean(axis=0)
    v = vertices[np.argsort(np.arctan2(*(vertices - mean).T[::-1]))]
    w = np.roll(v, -1, axis=0)
    cross = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]
    return ((v + w) * cross[:, None]).sum(axis=0) / (3.0 * cross.sum())


def test_fixed_start_without_random_start():
    env = make("SecureDrones-L1-v0", random_start=False)
    _, a = env.reset(seed=0)
    _, b = env.reset(seed=5)
    for infos in (a, b):
        for agent in env.possible_agents:
            q = env.unwrapped.region_names.index(infos[agent]["region"])
            assert np.allclose(infos[agent]["x"], env.unwrapped.centroids[q])


def test_noise_options_and_their_defaults():
    env = make("SecureDrones-L2-v0")
    base = env.unwrapped
    assert (base.noise.process_noise, base.noise.input_disturbance) == (0.01, 0.1)
    assert base.sensor_noise == 0.02
    quiet = make("SecureDrones-L2-v0", process_noise=0.0, input_disturbance=0.0, sensor_noise=0)
    obs, infos = quiet.reset(seed=3)
    assert np.allclose(obs["drone_1"][:2], infos["drone_1"]["x"], atol=1e-6)
    sigma = 0.05
    noisy = make("SecureDrones-L2-v0", sensor_noise=sigma, max_cycles=400)
    obs, infos = noisy.reset(seed=3)
    low, high = noisy.unwrapped.x_low + 0.3, noisy.unwrapped.x_high - 0.3
    A, b = noisy.unwrapped.scenario.agents[0].A, noisy.unwrapped.scenario.agents[0].b
    errors = []
    for _ in range(300):
        own = np.array(infos["drone_1"]["x"])
        other = np.array(infos["drone_2"]["x"])
        both = np.concatenate([own, other])
        if np.all((both > np.tile(low, 2)) & (both < np.tile(high, 2))):  # no clipping bias
            errors.append(obs["drone_1"][:4] - both)
        hover = {a: -(A @ infos[a]["x"] + b) for a in noisy.agents}  # B = I: no drift
        obs, _, _, _, infos = noisy.step(hover)
        if not noisy.agents:
            break
    errors = np.array(errors)
    assert len(errors) > 50
    assert abs(errors.std() - sigma) < 0.2 * sigma and abs(errors.mean()) < 0.2 * sigma


def _cells(text: str) -> frozenset:
    """A layout as the set of its cells' contents: (cell, labels, initial for, secret for)."""
    sc = loads_scenario(text)
    return frozenset(
        (
            r.name,
            tuple(sorted(r.labels)),
            tuple(r.name in a.initial for a in sc.agents),
            tuple(r.name in a.secret for a in sc.agents),
        )
        for r in sc.regions
    )


@pytest.mark.parametrize("task_id", ["SecureDrones-L1-v0", "SecureDrones-L3-v0"])
def test_train_and_test_layouts_are_disjoint_and_valid(task_id):
    train = [_cells(layout_text(task_id, "train", k)) for k in range(6)]
    test = [_cells(layout_text(task_id, "test", k)) for k in range(4)]
    assert not set(train) & set(test)
    assert len(set(train)) >= 5 and len(set(test)) >= 3  # layouts, not one layout repeated
    canonical_obs = None
    for split, k in [("train", 0), ("test", 0), ("test", 1)]:
        sc = task_scenario(task_id, split, k)
        wts = build_wts(sc)
        for starts in itertools.product(*(w.initial for w in wts)):
            own = [replace(w, initial=(q,)) for w, q in zip(wts, starts, strict=True)]
            p = plan(sc, wts=own, diagnose=False)  # raises NoPlanError if none
            assert tuple(p.prefix[0]) == starts
        env = make(task_id, split=split, layout=k)
        space = env.observation_space("drone_1")
        canonical_obs = canonical_obs or space
        assert space.shape == canonical_obs.shape  # one policy can fly every layout


def test_packaged_levels_plan_from_every_start():
    for task_id in TASKS:
        sc = task_scenario(task_id)
        wts = build_wts(sc)
        for starts in itertools.product(*(w.initial for w in wts)):
            own = [replace(w, initial=(q,)) for w, q in zip(wts, starts, strict=True)]
            assert tuple(plan(sc, wts=own, diagnose=False).prefix[0]) == starts


def _goal_reachable_by_bfs(text: str) -> bool:
    """L0: from every initial cell, the goal cell by 4-neighbour moves that avoid obstacles."""
    sc = loads_scenario(text)
    cells = {}
    for r in sc.regions:
        row, col = (int(v) for v in re.fullmatch(r"r(\d+)c(\d+)", r.name).groups())
        cells[row, col] = r.labels
    ok = True
    for name in sc.agents[0].initial:
        row, col = (int(v) for v in re.fullmatch(r"r(\d+)c(\d+)", name).groups())
        seen, queue, found = {(row, col)}, deque([(row, col)]), False
        while queue:
            cur = queue.popleft()
            if "goal" in cells[cur]:
                found = True
                break
            for d in ((0, 1), (1, 0), (0, -1), (-1, 0)):
                nxt = (cur[0] + d[0], cur[1] + d[1])
                if nxt in cells and nxt not in seen and "obs" not in cells[nxt]:
                    seen.add(nxt)
                    queue.append(nxt)
        ok &= found
    return ok


def test_level0_layouts_reach_the_goal_by_bfs():
    for split, k in [("train", 0), ("train", 1), ("test", 0), ("test", 1)]:
        assert _goal_reachable_by_bfs(layout_text("SecureDrones-L0-v0", split, k))


def test_bad_task_split_layout_and_options_are_input_errors():
    with pytest.raises(InputError, match="unknown task"):
        make("SecureDrones-L9-v0")
    with pytest.raises(InputError, match="split"):
        make("SecureDrones-L1-v0", split="validation")
    with pytest.raises(InputError, match="layout"):
        make("SecureDrones-L1-v0", layout=2)
    with pytest.raises(InputError, match="layout"):
        make("SecureDrones-L1-v0", split="train", layout=-1)
    with pytest.raises(InputError):
        make("SecureDrones-L1-v0", sensor_noise=-0.1)
    with pytest.raises(InputError):
        make("SecureDrones-L1-v0", scenario="two_drones")


def test_rl_config_of_a_task_records_it_and_builds_its_env():
    from secmarl.rl.factory import EnvConfig, make_parallel_env, task_config

    cfg = task_config("SecureDrones-L1-v0", max_cycles=30)
    assert (cfg.task, cfg.scenario, cfg.max_cycles) == (
        "SecureDrones-L1-v0",
        "secure_drones_l1",
        30,
    )
    assert (
        cfg.random_start
        and cfg.sensor_noise == spec("SecureDrones-L1-v0").options()["sensor_noise"]
    )
    assert EnvConfig.from_dict(cfg.to_dict()) == cfg
    env = make_parallel_env(cfg)
    _, infos = env.reset(seed=4)
    assert infos["drone_1"]["cost"] == 0.0 and "intruder" in infos["drone_1"]
    with pytest.raises(InputError, match="scenario"):
        task_config("SecureDrones-L1-v0", scenario="two_drones")


def test_cli_trains_and_evaluates_in_the_task(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    import json

    from secmarl.cli import main

    out = tmp_path / "run"
    argv = ["rl", "train", "--task", "SecureDrones-L0-v0", "--steps", "64", "--max-cycles", "32"]
    assert main([*argv, "--eval-freq", "0", "--out", str(out), "--no-progress"]) == 0
    env = json.loads((out / "train.json").read_text())["env"]
    assert (env["task"], env["scenario"], env["random_start"]) == (
        "SecureDrones-L0-v0",
        "secure_drones_l0",
        True,
    )
    assert env["sensor_noise"] == spec("SecureDrones-L0-v0").options()["sensor_noise"]
    capsys.readouterr()
    argv = ["rl", "eval", "--policy", str(out / "model.zip"), "--episodes", "2", "--json"]
    assert main([*argv, "--max-cycles", "32", "--no-progress"]) == 0
    ((_, rec),) = json.loads(capsys.readouterr().out)["policies"].items()
    assert rec["episodes"] == 2 and rec["steps"] <= 32


@pytest.mark.parametrize("level", [0, 1, 2])
def test_packaged_layouts_are_not_test_layouts(level):
    from importlib.resources import files

    task_id = f"SecureDrones-L{level}-v0"
    text = (files("secmarl.envs.scenarios") / f"secure_drones_l{level}.toml").read_text()
    packaged = _cells(text)
    assert packaged not in {_cells(layout_text(task_id, "test", k)) for k in range(6)}
    env = make(task_id)  # the same spaces as the generated layouts: one policy flies both
    other = make(task_id, split="test", layout=0)
    assert env.observation_space("drone_1").shape == other.observation_space("drone_1").shape


def test_a_generated_layout_is_a_file_that_rollouts_and_the_verifier_name(tmp_path):
    from secmarl.envs.recorder import RolloutRecorder
    from secmarl.rl.factory import make_parallel_env, task_config
    from secmarl.verify import read_rollout, verify

    cfg = task_config("SecureDrones-L2-v0", split="test", layout=1, max_cycles=20)
    assert (cfg.split, cfg.layout) == ("test", 1)
    with open(cfg.scenario, encoding="utf-8") as fh:
        assert fh.read() == layout_text("SecureDrones-L2-v0", "test", 1)
    rec = RolloutRecorder(make_parallel_env(cfg))
    rec.reset(seed=2)
    while rec.agents:
        rec.step({a: np.zeros(2) for a in rec.agents})
    path = tmp_path / "episode.jsonl"
    rec.write(path)
    header = read_rollout(path).header
    assert header["scenario"] == cfg.scenario and header["task_split"] == "test"
    assert verify(path).type_b.verdict in ("secure", "insecure")  # found by the header alone

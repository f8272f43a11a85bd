"""The environment's invalid-move flag (a region switch that is no move of the drone's WTS),
against independent oracles: the partition's geometry computed by hand, drones driven through
vertex-touching corners by hand, the reference planner, and the offline verifier."""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from secmarl.envs import secure_drones_v0
from secmarl.envs.recorder import RolloutRecorder, record_episode
from secmarl.envs.reference import SecurePlannerPolicy
from secmarl.envs.secure_drones import pettingzoo_agent_names
from secmarl.errors import InputError, RolloutError
from secmarl.geometry import partition_of
from secmarl.scenario import load_scenario
from secmarl.verify import verify


@pytest.fixture(scope="module")
def case():
    from secmarl.abstraction import build_wts

    sc = load_scenario("two_drones")
    return sc, tuple(build_wts(sc))


def _env(case, **kw):
    sc, wts = case
    return secure_drones_v0.parallel_env(scenario=sc, wts=wts, **kw)


def _shared_boundary(P: np.ndarray, Q: np.ndarray) -> float:
    """Length of the common boundary of two convex polygons (collinear overlapping edges)."""
    total = 0.0
    for a, b in zip(P, np.roll(P, -1, axis=0), strict=True):
        d = b - a
        length = float(np.hypot(*d))
        for c, e in zip(Q, np.roll(Q, -1, axis=0), strict=True):
            cross_c = d[0] * (c[1] - a[1]) - d[1] * (c[0] - a[0])
            cross_e = d[0] * (e[1] - a[1]) - d[1] * (e[0] - a[0])
            if abs(cross_c) > 1e-9 * length or abs(cross_e) > 1e-9 * length:
                continue  # not on the line of edge a-b
            s = sorted((float(np.dot(c - a, d)) / length, float(np.dot(e - a, d)) / length))
            total += max(0.0, min(length, s[1]) - max(0.0, s[0]))
    return total


def _u_to(env, i: int, x: np.ndarray, target) -> np.ndarray:
    """The input that lands drone ``i`` exactly on ``target`` after one period (ZOH inverse)."""
    d = env.dynamics
    return np.linalg.solve(d.Bd[i], np.asarray(target, float) - d.Ad[i] @ x - d.cd[i])


class _Waypoints:
    """Scripted policy: drone ``k`` visits ``paths[k]`` one point per step, then hovers."""

    def __init__(self, env, paths):
        self.env, self.paths, self.k = env, paths, 0

    def reset(self):
        self.k = 0

    def __call__(self, observations, infos):
        base = self.env.unwrapped
        out = {}
        for i, agent in enumerate(base.possible_agents):
            x = np.asarray(infos[agent]["x"], float)
            path = self.paths[i]
            target = path[self.k] if self.k < len(path) else x
            out[agent] = _u_to(base, i, x, target)
        self.k += 1
        return out


def _run(env, paths, path=None):
    rec = RolloutRecorder(env)
    flags = []
    pol = _Waypoints(env, paths)

    def policy(observations, infos):
        return pol(observations, infos)

    observations, infos = rec.reset(seed=0)
    flags.append({a: (infos[a]["invalid_move"], infos[a]["invalid_moves"]) for a in rec.agents})
    rewards_log = []
    while rec.agents and pol.k < max(len(p) for p in paths) + 2:
        observations, rewards, terms, truncs, infos = rec.step(policy(observations, infos))
        rewards_log.append(rewards)
        flags.append({a: (infos[a]["invalid_move"], infos[a]["invalid_moves"]) for a in infos})
    if path is not None:
        rec.write(path)
    return flags, rewards_log, infos, terms


def _line(a, b, step: float = 0.2) -> list[list[float]]:
    """Points from ``a`` (excluded) to ``b`` (included), at most ``step`` apart."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    k = max(1, math.ceil(float(np.hypot(*(b - a))) / step))
    return [(a + (b - a) * j / k).tolist() for j in range(1, k + 1)]


START = [1.5, 1.0]  # a point of q4, where both drones start
# up to a point where two regions only touch, one step through it, then on: q6 and q2 touch only
# at P = (1.5, 3.5) (where the obstacle q5 reaches q2's facet line), q4 and q7 only at (0, 2)
Q6_TO_Q2_VERTEX = (
    _line(START, [1.52, 2.45]) + _line([1.52, 2.45], [1.45, 3.35]) + [[1.6, 3.52]]
) + _line([1.6, 3.52], [2.5, 3.8])
Q4_TO_Q7_WALL = _line(START, [0.05, 1.9]) + [[0.05, 2.15]] + _line([0.05, 2.15], [0.3, 3.5])
Q4_TO_Q6_FACET = _line(START, [1.5, 2.4])  # q4 and q6 share y = 2, 0 <= x <= 3
STAY = [START] * 12


def _inside(poly: np.ndarray, x) -> bool:
    """Point in a counter-clockwise or clockwise convex polygon, by edge cross products."""
    d = np.roll(poly, -1, axis=0) - poly
    c = d[:, 0] * (x[1] - poly[:, 1]) - d[:, 1] * (x[0] - poly[:, 0])
    return bool((c >= -1e-12).all() or (c <= 1e-12).all())


def _expected_cuts(sc, points) -> list[bool]:
    """Per waypoint step: the drone changes to a region sharing no boundary segment."""
    polys = [np.asarray(r.vertices, float) for r in partition_of(sc).regions]

    def region(x):
        hits = [j for j, P in enumerate(polys) if _inside(P, x)]
        assert len(hits) == 1, (x, hits)  # the scripted points avoid facets
        return hits[0]

    seq = [region(START)] + [region(x) for x in points]
    return [False] + [
        a != b and _shared_boundary(polys[a], polys[b]) == 0 for a, b in itertools.pairwise(seq)
    ]


def test_allowed_moves_match_the_geometry_and_the_wts(case):
    sc, wts = case
    env = _env(case)
    part = partition_of(sc)
    polys = [np.asarray(r.vertices, float) for r in part.regions]
    allowed = env.unwrapped._moves()
    p = len(polys)
    for i, w in enumerate(wts):
        for a, b in itertools.product(range(p), repeat=2):
            facet = a == b or _shared_boundary(polys[a], polys[b]) > 1e-9
            assert allowed[i, a, b] == (facet and w.has_transition(a, b)), (i, a, b)
    # the corners the scripted cuts below fly through touch at a point only
    names = [r.name for r in sc.regions]
    q2, q4, q6, q7 = (names.index(q) for q in ("q2", "q4", "q6", "q7"))
    assert _shared_boundary(polys[q2], polys[q6]) == 0 == _shared_boundary(polys[q4], polys[q7])
    assert _shared_boundary(polys[q4], polys[q6]) == pytest.approx(3.0)


@pytest.mark.parametrize(
    ("path", "regions"),
    [(Q6_TO_Q2_VERTEX, ("q6", "q2")), (Q4_TO_Q7_WALL, ("q4", "q7"))],
)
def test_corner_cut_by_hand_is_flagged_and_the_verifier_rejects_it(case, tmp_path, path, regions):
    log = tmp_path / "cut.jsonl"
    flags, _, infos, _ = _run(_env(case), [path, STAY], log)
    expected = _expected_cuts(case[0], path)
    cut = expected.index(True)
    assert sum(expected) == 1 and infos["drone_1"]["region"] != "q4"
    d1 = [f["drone_1"][0] for f in flags]
    assert d1[: len(expected)] == expected and not any(d1[len(expected) :])
    assert flags[-1]["drone_1"][1] == 1
    assert all(not f["drone_2"][0] for f in flags) and flags[-1]["drone_2"][1] == 0
    with pytest.raises(RolloutError) as err:
        verify(log, case[0])
    msg = str(err.value)
    a, b = regions
    log_name = case[0].agents[0].name  # rollout logs carry the scenario's agent names
    assert f"'{log_name}'" in msg and a in msg and b in msg
    assert "not a run of the abstraction" in msg
    assert f"between samples {cut - 1} and {cut}" in msg


def test_move_across_a_facet_is_not_flagged(case, tmp_path):
    log = tmp_path / "ok.jsonl"
    flags, _, infos, _ = _run(_env(case), [Q4_TO_Q6_FACET, STAY], log)
    assert infos["drone_1"]["region"] == "q6"
    assert all(not f[a][0] and f[a][1] == 0 for f in flags for a in f)
    verify(log, case[0])  # a run of the abstraction: no RolloutError


def test_penalty_is_charged_to_the_cutting_drone_only(case):
    _, plain, _, _ = _run(_env(case), [Q6_TO_Q2_VERTEX, STAY])
    flags, charged, _, _ = _run(_env(case, invalid_move_penalty=3.0), [Q6_TO_Q2_VERTEX, STAY])
    assert len(plain) == len(charged)
    for k, (r0, r1) in enumerate(zip(plain, charged, strict=True)):
        for agent in r0:
            expected = r0[agent] - 3.0 * flags[k + 1][agent][0]
            assert r1[agent] == pytest.approx(expected, abs=1e-12)
    assert sum(r["drone_1"] for r in charged) == pytest.approx(sum(r["drone_1"] for r in plain) - 3)


def test_terminate_on_invalid_move(case):
    env = _env(case, terminate_on_invalid_move=True)
    flags, rewards, infos, terms = _run(env, [Q4_TO_Q7_WALL, STAY])
    assert len(rewards) == _expected_cuts(case[0], Q4_TO_Q7_WALL).index(True)
    assert all(terms.values()) and not env.agents
    assert infos["drone_1"]["invalid_move"] and infos["drone_1"]["region"] == "q7"


def test_defaults_and_bad_options(case):
    env = _env(case)
    assert env.invalid_move_penalty == 0.0 and env.terminate_on_invalid_move is False
    _, infos = env.reset(seed=0)
    assert all(i["invalid_move"] is False and i["invalid_moves"] == 0 for i in infos.values())
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(InputError, match="invalid_move_penalty"):
            _env(case, invalid_move_penalty=bad)
    with pytest.raises(InputError, match="wts"):
        secure_drones_v0.parallel_env(scenario=case[0], wts=case[1][:1])


def test_api_with_penalty_and_termination(case):
    env = _env(case, invalid_move_penalty=2.0, terminate_on_invalid_move=True)
    parallel_api_test(env, num_cycles=60)


def _first_flag(flags):
    for k, f in enumerate(flags):
        if any(v[0] for v in f.values()):
            return k
    return None


class _Cornering:
    """Random waypoints, biased towards the points where regions only touch."""

    CORNERS = np.array([[3.0, 2.0], [0.0, 2.0], [1.5, 3.5], [6.5, 2.0]])

    def __init__(self, env, seed):
        self.env, self.rng = env, np.random.default_rng(seed)

    def reset(self):
        pass

    def __call__(self, observations, infos):
        base = self.env.unwrapped
        out = {}
        for i, agent in enumerate(base.possible_agents):
            x = np.asarray(infos[agent]["x"], float)
            goal = self.CORNERS[self.rng.integers(len(self.CORNERS))]
            step = goal - x + self.rng.normal(0.0, 0.15, 2)
            target = x + step * min(1.0, 0.3 / max(1e-9, float(np.hypot(*step))))
            out[agent] = np.clip(_u_to(base, i, x, target), base.u_min[i], base.u_max[i])
        return out


@pytest.mark.parametrize("seed", range(6))
def test_flags_agree_with_the_verifier(case, tmp_path, seed):
    sc, _ = case
    env = _env(case, max_cycles=120)
    rec = RolloutRecorder(env)
    flags = []
    policy = _Cornering(env, seed)
    observations, infos = rec.reset(seed=seed)
    flags.append({a: (infos[a]["invalid_move"], infos[a]["invalid_moves"]) for a in infos})
    while rec.agents:
        observations, _, _, _, infos = rec.step(policy(observations, infos))
        flags.append({a: (infos[a]["invalid_move"], infos[a]["invalid_moves"]) for a in infos})
    log = tmp_path / "walk.jsonl"
    rec.write(log)
    first = _first_flag(flags)
    counts = {a: sum(f[a][0] for f in flags) for a in flags[-1]}
    assert counts == {a: flags[-1][a][1] for a in flags[-1]}  # cumulative = sum of flags
    if first is None:
        verify(log, sc)  # the verifier accepts it as a run of the abstraction
    else:
        with pytest.raises(RolloutError, match="not a run of the abstraction") as err:
            verify(log, sc)
        m = re.search(r"between samples (\d+) and (\d+)", str(err.value))
        assert m is not None and int(m.group(2)) == first
        agent = next(a for a, v in flags[first].items() if v[0])
        bad = [a for a, v in flags[first].items() if v[0]]
        names = [a.name for a in sc.agents]
        log_name = dict(zip(pettingzoo_agent_names(names), names, strict=True))
        assert any(f"'{log_name[a]}'" in str(err.value) for a in bad), (agent, str(err.value))


def test_the_oracle_walks_include_invalid_and_valid_runs(case):
    """The agreement test above is not vacuous: its seeds produce both kinds of run."""
    kinds = set()
    for seed in range(6):
        env = _env(case, max_cycles=120)
        policy = _Cornering(env, seed)
        observations, infos = env.reset(seed=seed)
        while env.agents:
            observations, _, _, _, infos = env.step(policy(observations, infos))
        kinds.add(sum(i["invalid_moves"] for i in infos.values()) > 0)
    assert kinds == {True, False}


def test_reference_policy_never_triggers_it(case, tmp_path):
    sc, wts = case
    policy = SecurePlannerPolicy(sc, security="AB", wts=wts)
    steps = policy.episode_length(laps=2)
    for seed, noise in ((0, {}), (1, {"process_noise": 0.02, "input_disturbance": 0.2})):
        env = _env(case, max_cycles=steps, terminate_on_invalid_move=True, **noise)
        rec = RolloutRecorder(env)
        seen = []
        orig = rec.step

        def step(actions, orig=orig, seen=seen):
            out = orig(actions)
            seen.append(any(i["invalid_move"] for i in out[4].values()))
            return out

        rec.step = step
        path = tmp_path / f"ref{seed}.jsonl"
        ep = record_episode(rec, policy, path, seed=seed)
        assert len(seen) == steps and not any(seen) and not ep.terminated
        assert all(i["invalid_moves"] == 0 for i in ep.infos.values())
        assert verify(path, sc).ok

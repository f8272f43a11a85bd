"""The abstraction potential (reward="abstraction") against a brute-force networkx product."""

from __future__ import annotations

import pickle
import random

import networkx as nx
import numpy as np
import pytest

from secmarl.abstraction.wts import WTS, Transition
from secmarl.envs import secure_drones_v0
from secmarl.envs.shaping import AbstractionPotential, ProductTooLarge
from secmarl.ltl import translate
from secmarl.ltl.labels import global_letter

FORMULAS = (
    "G F (a_1 & F b_2) & G !c",
    "F a_1 & F b & G !c",
    "G F a_1 & G F b_2",
    "F (a_1 & b_2)",
)


def _random_wts(rng: random.Random, n: int, name: str, labels) -> WTS:
    pairs = {(i, j) for i in range(n) for j in range(n) if rng.random() < 0.35}
    pairs |= {(i, (i + 1) % n) for i in range(n) if rng.random() < 0.7}
    pairs |= {(i, i) for i in range(n) if rng.random() < 0.7}  # staying: stutter edges
    return WTS(
        agent=name,
        states=tuple(f"r{i}" for i in range(n)),
        initial=(0,),
        transitions=tuple(Transition(i, j, 1.0) for i, j in sorted(pairs)),
        labels=labels,
        observations=("y",) * n,
        secret=(False,) * n,
    )


def _oracle(wts, aut):
    """Explicit product (docs/architecture.md convention), targets, move distances, by hand."""
    n = wts[0].n_states
    glob = [(i, j) for i in range(n) for j in range(n)]

    def letter(x):
        return global_letter([w.labels[q] for w, q in zip(wts, x, strict=True)], aut.aps)

    full, moves = nx.DiGraph(), nx.DiGraph()
    for x in glob:
        for s in range(aut.n_states):
            full.add_node((x, s))
            moves.add_node((x, s))
    for x in glob:
        for x2 in glob:
            if not all(w.has_transition(a, b) for w, a, b in zip(wts, x, x2, strict=True)):
                continue
            for s in range(aut.n_states):
                for s2 in range(aut.n_states):
                    edge = next((e for e in aut.edges if e.source == s and e.target == s2), None)
                    if edge is None or not edge.guard.holds(letter(x2)):
                        continue
                    full.add_edge((x, s), (x2, s2))
                    if x2 != x:
                        moves.add_edge((x, s), (x2, s2))
    on_cycle = set()
    for comp in nx.strongly_connected_components(full):
        if len(comp) > 1:
            on_cycle |= comp
    on_cycle |= {v for v in full if full.has_edge(v, v)}
    targets = {v for v in on_cycle if v[1] in aut.accepting}
    dist = {}
    for v in moves:  # plain BFS from every node: no cleverness to share with the kernel
        lengths = nx.single_source_shortest_path_length(moves, v)
        dist[v] = min((d for u, d in lengths.items() if u in targets), default=np.inf)
    return glob, targets, dist, letter


@pytest.mark.parametrize("seed", range(8))
def test_distances_and_targets_match_brute_force(seed):
    rng = random.Random(seed)
    n = 4
    labs = [frozenset(), frozenset({"a"}), frozenset({"b"}), frozenset({"c"})]
    wts = [_random_wts(rng, n, f"a{k}", tuple(rng.sample(labs, n))) for k in range(2)]
    aut = translate(FORMULAS[seed % len(FORMULAS)])
    pot = AbstractionPotential.build(wts, aut)
    glob, targets, dist, _ = _oracle(wts, aut)
    for x in glob:
        g = pot.global_index(x)
        assert pot.global_state(g) == x
        for s in range(aut.n_states):
            assert pot.target[g, s] == ((x, s) in targets)
            assert pot.distance[g, s] == dist[(x, s)], (x, s)


@pytest.mark.parametrize("seed", range(8))
def test_potential_drops_by_exactly_one_along_shortest_paths(seed):
    rng = random.Random(100 + seed)
    n = 4
    labs = [frozenset(), frozenset({"a"}), frozenset({"b"}), frozenset({"c"})]
    wts = [_random_wts(rng, n, f"a{k}", tuple(rng.sample(labs, n))) for k in range(2)]
    aut = translate(FORMULAS[seed % len(FORMULAS)])
    pot = AbstractionPotential.build(wts, aut)
    glob, _, dist, letter = _oracle(wts, aut)
    checked = 0
    for x0 in glob:  # the environment's tracker: a set of states, updated on region switches
        states = aut.step(aut.initial, letter(x0))
        x, d = x0, pot.abstract_distance(x0, states)
        assert d == min((dist[(x0, s)] for s in states), default=np.inf)
        while np.isfinite(d) and d > 0:
            succ = [
                x2
                for x2 in glob
                if x2 != x
                and all(w.has_transition(a, b) for w, a, b in zip(wts, x, x2, strict=True))
            ]
            after = {x2: pot.abstract_distance(x2, aut.step(states, letter(x2))) for x2 in succ}
            assert all(v >= d - 1 for v in after.values())  # no move gains more than 1
            best = [x2 for x2, v in after.items() if v == d - 1]
            assert best, "a shortest path must continue"
            assert {tuple(r) for r in pot.next_states(x, states)} == set(best)
            x = best[0]
            states, d = aut.step(states, letter(x)), d - 1
            assert pot.abstract_distance(x, states) == d
            checked += 1
        if d == 0:
            assert any(pot.target[pot.global_index(x), s] for s in states)
    assert checked > 0 or all(not np.isfinite(v) for v in dist.values())


def _moves_from(wts, aut, letter, node):
    """Successor product nodes of ``node`` by a move (some agent switches), by definition."""
    (x, s) = node
    n = wts[0].n_states
    out = []
    for x2 in [(i, j) for i in range(n) for j in range(n)]:
        if x2 == x or not all(w.has_transition(a, b) for w, a, b in zip(wts, x, x2, strict=True)):
            continue
        out += [(x2, s2) for s2 in aut.successors(s, letter(x2))]
    return out


def _line_wts():
    # A - B - C on a line, "goal" at C, self-loops everywhere
    pairs = [(0, 0), (0, 1), (1, 0), (1, 1), (1, 2), (2, 1), (2, 2)]
    return WTS(
        agent="a",
        states=("A", "B", "C"),
        initial=(0,),
        transitions=tuple(Transition(i, j, 1.0) for i, j in pairs),
        labels=(frozenset(), frozenset(), frozenset({"goal"})),
        observations=("y",) * 3,
        secret=(False,) * 3,
    )


def test_continuous_term_is_the_fraction_left_to_the_next_centroid():
    # unit squares A, B, C side by side; "goal" in C
    boxes = [np.array([[k, 0.0], [k + 1, 0.0], [k + 1, 1.0], [k, 1.0]]) for k in range(3)]
    cen = np.array([b.mean(axis=0) for b in boxes])
    aut = translate("G F goal")
    states = aut.step(aut.initial, frozenset())
    # without vertices: fraction of the centroid-to-centroid distance, capped at 1
    pot = AbstractionPotential.build([_line_wts()], aut, centroids=cen)
    assert pot.abstract_distance((0,), states) == 2
    for t in (0.0, 0.25, 0.6, 0.99):
        p = cen[0] + t * (cen[1] - cen[0])
        assert pot.potential((0,), states, p[None, :]) == pytest.approx(2 + (1 - t))
    assert pot.potential((0,), states, np.array([[-5.0, 0.5]])) == pytest.approx(3.0)
    # with vertices: relative to the farthest point of A (brute force over a grid of A)
    pot = AbstractionPotential.build([_line_wts()], aut, centroids=cen, vertices=boxes)
    g = np.linspace(0.0, 1.0, 41)
    grid = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    far = np.linalg.norm(grid - cen[1], axis=1).max()
    rng = np.random.default_rng(0)
    for p in rng.uniform(0.0, 1.0, size=(20, 2)):
        want = 2 + np.linalg.norm(p - cen[1]) / far
        assert pot.potential((0,), states, p[None, :]) == pytest.approx(want)
        assert 2 < want < 3  # never saturates inside A
    with pytest.raises(ProductTooLarge):
        AbstractionPotential.build([_line_wts()] * 3, aut, max_states=10)


def test_env_potential_and_rewards_on_the_case_study():
    from secmarl.abstraction import build_wts
    from secmarl.envs.reference import SecurePlannerPolicy
    from secmarl.scenario import load_scenario

    sc = load_scenario("two_drones")
    wts = build_wts(sc)
    aut = translate(sc.task.ltl)
    q4 = sc.region_index("q4")
    _, _, dist, letter = _oracle(wts, aut)
    d0 = min(dist[((q4, q4), s)] for s in aut.step(aut.initial, letter((q4, q4))))
    assert 0 < d0 < np.inf

    policy = SecurePlannerPolicy(sc, security="AB")
    bonus = 0.75
    env = secure_drones_v0.parallel_env(
        scenario=sc,
        reward="abstraction",
        wts=wts,
        acceptance_bonus=bonus,
        max_cycles=policy.episode_length(2),
    )
    obs, infos = env.reset(seed=0)
    # both drones at the centroid of q4: c = least, over the oracle's shortest-path successors,
    # mean over moving drones of |centroid(q4) - centroid(next)| / farthest point of q4
    from secmarl.geometry import partition_of

    regions = partition_of(sc).regions
    cen = [np.asarray(r.centroid, dtype=float) for r in regions]
    start = aut.step(aut.initial, letter((q4, q4)))
    nxt = {
        v[0]
        for s in start
        if dist[((q4, q4), s)] == d0
        for v in _moves_from(wts, aut, letter, ((q4, q4), s))
        if dist[v] == d0 - 1
    }
    assert nxt

    def frac(target):
        far = np.linalg.norm(np.asarray(regions[q4].vertices) - cen[target], axis=1).max()
        return np.linalg.norm(cen[q4] - cen[target]) / far

    c0 = min(np.mean([frac(t) for t in x2 if t != q4]) for x2 in nxt)
    assert 0 < c0 < 1
    assert infos["drone_1"]["potential"] == pytest.approx(d0 + c0)
    policy.reset()
    total, accepted, step = 0.0, 0, 0
    while env.agents:
        obs, rewards, _, _, infos = env.step(policy(obs, infos))
        info = infos["drone_1"]
        accepted += int(info["path_step"] > step and info["nba_accepting"])  # entered F
        step = info["path_step"]
        total += rewards["drone_1"]
        phi = info["potential"]
        assert 0 <= phi <= env.potential.unreachable
    # telescoping: sum of rewards = phi_0 - phi_T + bonus * acceptances (no obstacle visit)
    assert accepted >= 2
    assert total == pytest.approx(d0 + c0 - phi + bonus * accepted)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.potential.distance.shape == env.potential.distance.shape


def test_entering_the_obstacle_is_penalised_and_large_products_fall_back(monkeypatch):
    env = secure_drones_v0.parallel_env(scenario="two_drones", reward="abstraction")
    env.reset(seed=0, options={"x": {"drone_1": [4.6, 0.3], "drone_2": [1.5, 1.0]}})
    phi = env._phi
    _, rewards, _, _, infos = env.step({"drone_1": np.array([3.0, 0.0]), "drone_2": np.zeros(2)})
    assert infos["drone_1"]["nba_state"] == []  # G !obs violated
    assert infos["drone_1"]["potential"] == env.potential.unreachable > phi
    assert (
        rewards["drone_2"] == pytest.approx(phi - env.potential.unreachable)
        and rewards["drone_2"] < 0
    )
    assert rewards["drone_1"] == pytest.approx(rewards["drone_2"] - env.obstacle_penalty)

    import secmarl.envs.shaping as shaping

    monkeypatch.setattr(shaping, "MAX_PRODUCT_STATES", 10)
    with pytest.warns(UserWarning, match="falling back"):
        small = secure_drones_v0.parallel_env(scenario="two_drones", reward="abstraction")
    assert small.reward_kind == "progress" and small.potential is None


@pytest.mark.parametrize("formula", FORMULAS + ("G F (scan_1 & F (encode_1 & F transmit_2))",))
def test_laps_are_the_most_accepting_visits_of_one_run(formula):
    from secmarl.envs.secure_drones import TaskTracker

    aut = translate(formula)
    tracker = TaskTracker(aut)
    aps = sorted(aut.aps)
    rng = random.Random(formula)
    for _ in range(30):
        word = [frozenset(a for a in aps if rng.random() < 0.4) for _ in range(rng.randint(1, 6))]
        laps = None
        for letter in word:
            laps = tracker.step_laps(laps, letter)
        # brute force: every run s0 s1 ... s_len (s0 initial, s_{k+1} in delta(s_k, w_k))
        best: dict[int, int] = {}
        runs = [[s] for s in aut.initial]
        for letter in word:
            runs = [r + [t] for r in runs for t in aut.successors(r[-1], letter)]
        for r in runs:
            visits = sum(1 for s in r[1:] if s in aut.accepting)
            best[r[-1]] = max(best.get(r[-1], -1), visits)
        assert laps == best


def test_re_entering_transmit_is_not_a_lap_but_repeating_the_task_is():
    from secmarl.envs.secure_drones import TaskTracker

    aut = translate("G F (scan_1 & F (encode_1 & F transmit_2)) & F inspect_2 & G !obs")
    tracker = TaskTracker(aut)
    lap = [frozenset({"scan_1"}), frozenset({"encode_1"}), frozenset({"transmit_2"})]
    word = [frozenset({"inspect_2"})] + lap + [frozenset(), frozenset({"transmit_2"})] * 5 + lap
    laps, states, set_hits, most = None, None, 0, []
    for letter in word:
        laps = tracker.step_laps(laps, letter)
        states = tracker.step(states, letter)
        assert frozenset(laps) == states
        set_hits += bool(states & tracker.accepting)
        most.append(max(laps.values()))
    assert set_hits >= 7  # the tracked set meets F at every re-entry of transmit_2 ...
    assert most[4:14] == [1] * 10  # ... but no single run completes a second lap there
    assert most[-1] == 2  # scan, encode, transmit again: the second lap

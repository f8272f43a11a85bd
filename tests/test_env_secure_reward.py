"""``reward="secure-abstraction"``: the Type-B mask and the potential restricted to it."""

from __future__ import annotations

import itertools
import random

import networkx as nx
import numpy as np
import pytest

from secmarl.abstraction.wts import WTS, Transition
from secmarl.envs.shaping import AbstractionPotential, type_b_states
from secmarl.ltl import translate
from secmarl.ltl.labels import global_letter


def _wts(rng: random.Random, n: int, name: str) -> WTS:
    labs = [frozenset(), frozenset({"a"}), frozenset({"b"}), frozenset({"c"})]
    pairs = {(i, j) for i in range(n) for j in range(n) if rng.random() < 0.4}
    pairs |= {(i, (i + 1) % n) for i in range(n)} | {(i, i) for i in range(n)}
    return WTS(
        agent=name,
        states=tuple(f"r{i}" for i in range(n)),
        initial=(0,),
        transitions=tuple(Transition(i, j, 1.0) for i, j in sorted(pairs)),
        labels=tuple(rng.choice(labs) for _ in range(n)),
        observations=tuple(rng.choice(("y1", "y2", "y3")) for _ in range(n)),
        secret=tuple(rng.random() < 0.4 for _ in range(n)),
    )


def _type_b(wts, x) -> bool:
    """Definition 6 at one global state, read off the definition."""
    for i, (w, q) in enumerate(zip(wts, x, strict=True)):
        if w.secret[q] and not any(
            wts[j].observations[x[j]] == w.observations[q] for j in range(len(wts)) if j != i
        ):
            return False
    return True


@pytest.mark.parametrize("seed", range(12))
def test_type_b_mask_is_definition_6(seed):
    rng = random.Random(seed)
    M, n = 2 + seed % 3, 3 + seed % 2
    wts = [_wts(rng, n, f"a{k}") for k in range(M)]
    mask = type_b_states(wts)
    states = list(itertools.product(range(n), repeat=M))  # agent 0 most significant
    assert mask.shape == (n**M,)
    expected = [_type_b(wts, x) for x in states]
    assert mask.tolist() == expected


def test_the_random_cases_hit_both_verdicts():
    verdicts = set()
    for seed in range(12):
        rng = random.Random(seed)
        M, n = 2 + seed % 3, 3 + seed % 2
        verdicts |= set(type_b_states([_wts(rng, n, f"a{k}") for k in range(M)]).tolist())
    assert verdicts == {True, False}


@pytest.mark.parametrize("seed", range(8))
def test_secure_distances_are_shortest_paths_through_secure_states(seed):
    rng = random.Random(50 + seed)
    n = 4
    wts = [_wts(rng, n, f"a{k}") for k in range(2)]
    aut = translate(("G F a_1 & G F b_2", "G F (a_1 & F b_2) & G !c", "F (a_1 & b_2)")[seed % 3])
    pot = AbstractionPotential.build(wts, aut, keep=type_b_states(wts))
    # oracle: the explicit product over the Type-B secure global states only, by networkx
    secure = [x for x in itertools.product(range(n), repeat=2) if _type_b(wts, x)]

    def letter(x):
        return global_letter([w.labels[q] for w, q in zip(wts, x, strict=True)], aut.aps)

    full, moves = nx.DiGraph(), nx.DiGraph()
    nodes = [(x, s) for x in secure for s in range(aut.n_states)]
    full.add_nodes_from(nodes)
    moves.add_nodes_from(nodes)
    for x, x2 in itertools.product(secure, repeat=2):
        if not all(w.has_transition(a, b) for w, a, b in zip(wts, x, x2, strict=True)):
            continue
        for e in aut.edges:
            if e.guard.holds(letter(x2)):
                full.add_edge((x, e.source), (x2, e.target))
                if x2 != x:
                    moves.add_edge((x, e.source), (x2, e.target))
    cyc = {v for c in nx.strongly_connected_components(full) if len(c) > 1 for v in c}
    cyc |= {v for v in full if full.has_edge(v, v)}
    targets = {v for v in cyc if v[1] in aut.accepting}
    for x in itertools.product(range(n), repeat=2):
        g = pot.global_index(x)
        for s in range(aut.n_states):
            if x not in secure:
                assert pot.distance[g, s] == np.inf
                continue
            lengths = nx.single_source_shortest_path_length(moves, (x, s))
            want = min((d for u, d in lengths.items() if u in targets), default=np.inf)
            assert pot.distance[g, s] == want, (x, s)


def test_level_1_env_potential_is_unreachable_exactly_at_insecure_states():
    import secmarl.envs as envs

    env = envs.make("SecureDrones-L1-v0", reward="secure-abstraction", random_start=False)
    env.reset(seed=0)
    raw = env.unwrapped
    pot, wts = raw.potential, raw.wts
    q = {name: k for k, name in enumerate(wts[0].states)}
    start = raw.leaders
    # drone 1 in its secret r1c0 (y2) while drone 2 shows y1: Definition 6 fails
    assert pot.potential((q["r1c0"], q["r0c0"]), start) == pot.unreachable
    assert np.isfinite(pot.abstract_distance((q["r1c0"], q["r1c1"]), start))
    # the plain abstraction reward measures the same state as reachable
    plain = envs.make("SecureDrones-L1-v0", random_start=False).unwrapped
    plain.reset(seed=0)
    assert np.isfinite(plain.potential.abstract_distance((q["r1c0"], q["r0c0"]), start))


def test_every_lap_of_the_reference_pays_under_the_lap_aware_potential():
    """At a lap ``d`` is 0; at the next region switch it jumps back to the way to the next lap.
    ``- L * laps`` must outweigh that jump, so the lap step and the switch after it pay together
    (the plain potential makes them a net loss after every lap)."""
    import secmarl.envs as envs
    from secmarl.envs.reference import SecurePlannerPolicy
    from secmarl.envs.tasks import spec
    from secmarl.rl.factory import scenario_and_wts

    sc, wts = scenario_and_wts(spec("SecureDrones-L1-v0").scenario)
    paid = {}
    for reward in ("secure-abstraction", "abstraction"):
        env = envs.make("SecureDrones-L1-v0", reward=reward, random_start=False)
        obs, infos = env.reset(seed=0)
        pol = SecurePlannerPolicy(sc, wts=wts)
        pol.reset(seed=0)
        laps, step, paid[reward], open_sum = 0, 0, [], None
        while env.agents:
            obs, rewards, _, _, infos = env.step(pol(obs, infos))
            assert not any(i["invalid_move"] for i in infos.values())
            if open_sum is not None:
                open_sum += rewards["drone_1"]
                if infos["drone_1"]["path_step"] > step:  # the switch after the lap
                    paid[reward].append(open_sum)
                    open_sum = None
            if infos["drone_1"]["nba_laps"] > laps:
                open_sum = rewards["drone_1"]
            laps, step = infos["drone_1"]["nba_laps"], infos["drone_1"]["path_step"]
    assert len(paid["secure-abstraction"]) >= 2  # the reference flies at least two laps
    assert all(r > 0 for r in paid["secure-abstraction"])
    assert all(r < 0 for r in paid["abstraction"])  # the flaw the lap term removes

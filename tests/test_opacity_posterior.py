"""The exact policy-aware observer (issue 21): posteriors against brute-force enumeration."""

from __future__ import annotations

import random
from fractions import Fraction

import pytest

from secmarl.abstraction.wts import WTS, Transition
from secmarl.errors import InputError
from secmarl.security.posterior import (
    observations_of,
    posterior,
    posterior_nodes,
    score_observations,
)


def _random_wts(rng: random.Random, agents: int) -> list[WTS]:
    out = []
    for a in range(agents):
        n = rng.randint(2, 4)
        trans = [Transition(s, t, 1.0) for s in range(n) for t in range(n) if rng.random() < 0.6]
        trans += [Transition(s, s, 1.0) for s in range(n) if not any(x.source == s for x in trans)]
        out.append(
            WTS(
                agent=f"a{a}",
                states=tuple(f"r{k}" for k in range(n)),
                initial=(0,),
                transitions=tuple(trans),
                labels=tuple(frozenset() for _ in range(n)),
                observations=tuple(rng.choice("xy") for _ in range(n)),
                secret=tuple(rng.random() < 0.4 for _ in range(n)),
            )
        )
    return out


def _random_run(rng: random.Random, wts: list[WTS]):
    """Any sequence of global states (the observer does not need the transitions)."""

    def state():
        return tuple(rng.randrange(w.n_states) for w in wts)

    return (
        tuple(state() for _ in range(rng.randint(0, 3))),
        tuple(state() for _ in range(rng.randint(1, 3))),
    )


def _random_mixture(rng: random.Random, wts, k: int):
    weights = [Fraction(rng.randint(1, 5)) for _ in range(k)]
    total = sum(weights)
    return [(w / total, _random_run(rng, wts)) for w in weights]


def _brute(wts, mixture, horizon):
    """Group the runs by observation prefix at every step, by enumeration."""
    out = {}
    for t in range(horizon):
        groups: dict[tuple, list[int]] = {}
        for j, (_, (pre, suf)) in enumerate(mixture):
            path = [
                pre[s] if s < len(pre) else suf[(s - len(pre)) % len(suf)] for s in range(t + 1)
            ]
            groups.setdefault(tuple(observations_of(wts, path)), []).append(j)
        for prefix, members in groups.items():
            mass = sum(mixture[j][0] for j in members)
            vals = []
            for i, w in enumerate(wts):

                def at(j, s):
                    pre, suf = mixture[j][1]
                    return pre[s] if s < len(pre) else suf[(s - len(pre)) % len(suf)]

                cur = sum(mixture[j][0] for j in members if w.secret[at(j, t)[i]]) / mass
                vis = (
                    sum(
                        mixture[j][0]
                        for j in members
                        if any(w.secret[at(j, s)[i]] for s in range(t + 1))
                    )
                    / mass
                )
                tb = 0
                for j in members:
                    q = at(j, t)
                    sym = w.observations[q[i]]
                    if w.secret[q[i]] and not any(
                        wts[k].observations[q[k]] == sym for k in range(len(wts)) if k != i
                    ):
                        tb += mixture[j][0]
                vals.append((cur, vis, tb / mass))
            out[prefix] = (tuple(sorted(members)), vals)
    return out


@pytest.mark.parametrize("seed", range(25))
def test_posterior_matches_brute_force(seed):
    rng = random.Random(seed)
    wts = _random_wts(rng, rng.randint(1, 3))
    mixture = _random_mixture(rng, wts, rng.randint(1, 5))
    nodes, horizon, period = posterior_nodes(wts, mixture, exact=True)
    # far past the horizon: every prefix's posterior is one of the enumerated nodes'
    brute = _brute(wts, mixture, horizon + 2 * period + 3)
    seen = {}
    for k, node in enumerate(nodes):
        prefix = []
        j = k
        while j is not None:
            prefix.append(nodes[j].observation)
            j = nodes[j].parent
        seen[tuple(reversed(prefix))] = node
    values = set()
    for prefix, (members, vals) in brute.items():
        if len(prefix) <= horizon:
            node = seen[prefix]
            assert node.runs == members
            assert [
                (c, v, b) for c, v, b in zip(node.current, node.visit, node.type_b, strict=False)
            ] == vals
            values.add(tuple(vals))
        else:  # beyond the horizon nothing new appears
            assert tuple(vals) in values or any(
                tuple(vals)
                == tuple((n.current[i], n.visit[i], n.type_b[i]) for i in range(len(wts)))
                for n in nodes
            )
    assert len(seen) == sum(1 for p in brute if len(p) <= horizon)
    rep = posterior(wts, mixture, exact=True)
    for i in range(len(wts)):
        assert rep.current[i].value == max(v[i][0] for _, v in brute.values())
        assert rep.visit[i].value == max(v[i][1] for _, v in brute.values())
        assert rep.type_b[i].value == max(v[i][2] for _, v in brute.values())
        peak = rep.current[i]
        assert brute[peak.observations][1][i][0] == peak.value
    floats = posterior(wts, [(float(p), r) for p, r in mixture])
    assert abs(floats.max_current - float(rep.max_current)) < 1e-12


def _brute_flags(wts, mixture, horizon):
    """The current posteriors per (symbols, step flag) prefix, by enumeration; the flag of
    step ``s >= 1`` is "some agent's state at ``s`` differs from ``s - 1``'s"."""

    def at(j, s):
        pre, suf = mixture[j][1]
        return pre[s] if s < len(pre) else suf[(s - len(pre)) % len(suf)]

    out = {}
    for t in range(horizon):
        groups: dict[tuple, list[int]] = {}
        for j in range(len(mixture)):
            key = tuple(
                (observations_of(wts, [at(j, s)])[0], s > 0 and at(j, s) != at(j, s - 1))
                for s in range(t + 1)
            )
            groups.setdefault(key, []).append(j)
        for key, members in groups.items():
            mass = sum(mixture[j][0] for j in members)
            out[key] = tuple(
                sum(mixture[j][0] for j in members if w.secret[at(j, t)[i]]) / mass
                for i, w in enumerate(wts)
            )
    return out


@pytest.mark.parametrize("seed", range(25))
def test_posterior_with_the_step_flag_matches_brute_force(seed):
    rng = random.Random(100 + seed)
    wts = _random_wts(rng, rng.randint(1, 3))
    mixture = _random_mixture(rng, wts, rng.randint(1, 5))
    nodes, horizon, period = posterior_nodes(wts, mixture, exact=True, switches=True)
    assert horizon == max(len(r[0]) for _, r in mixture) + 1 + 2 * period - 1
    brute = _brute_flags(wts, mixture, horizon + 2 * period + 3)
    keys = {}
    for k, node in enumerate(nodes):
        prefix, j = [], k
        while j is not None:
            prefix.append((nodes[j].observation, bool(nodes[j].switched)))
            j = nodes[j].parent
        keys[tuple(reversed(prefix))] = node.current
    assert keys == {key: v for key, v in brute.items() if len(key) <= horizon}
    assert set(brute.values()) <= set(keys.values())  # nothing new beyond the horizon
    rep = posterior(wts, mixture, exact=True, switches=True)
    plain = posterior(wts, mixture, exact=True)
    for i in range(len(wts)):
        assert rep.current[i].value == max(v[i] for v in brute.values())
        assert rep.current[i].value >= plain.current[i].value  # more evidence, never less


def test_the_flag_tells_a_move_from_a_self_loop():
    w = WTS(
        agent="a",
        states=("A", "B", "C", "D"),
        initial=(0,),
        transitions=(),
        labels=(frozenset(),) * 4,
        observations=("x", "y", "y", "y"),
        secret=(False, True, False, False),
    )
    # A B B (stays in the secret) against A C D (moves between two regions of symbol y)
    half = Fraction(1, 2)
    mixture = [(half, ((), ((0,), (1,), (1,)))), (half, ((), ((0,), (2,), (3,))))]
    assert posterior([w], mixture, exact=True).max_current == Fraction(1, 2)
    assert posterior([w], mixture, exact=True, switches=True).max_current == 1


def test_deterministic_plan_is_read_off():
    """A deterministic policy is read with certainty wherever it is in a secret."""
    from secmarl.abstraction import build_wts
    from secmarl.plan import plan
    from secmarl.scenario import load_scenario

    scenario = load_scenario("two_drones")
    wts = build_wts(scenario)
    p = plan(scenario, wts=wts)
    rep = posterior(wts, [(1, (p.prefix, p.suffix))], exact=True)
    assert [peak.value for peak in rep.current] == [1, 1]
    for i, peak in enumerate(rep.current):
        assert peak.secret_runs == (0,)
        assert wts[i].secret[([*p.prefix, *p.suffix])[peak.step][i]]


def test_score_observations():
    rng = random.Random(7)
    wts = _random_wts(rng, 2)
    mixture = _random_mixture(rng, wts, 4)
    nodes, horizon, _ = posterior_nodes(wts, mixture, exact=True)
    pre, suf = mixture[0][1]
    path = [pre[s] if s < len(pre) else suf[(s - len(pre)) % len(suf)] for s in range(horizon)]
    score = score_observations(wts, mixture, observations_of(wts, path), exact=True)
    assert score.consistent and len(score.per_step) == horizon
    brute = _brute(wts, mixture, horizon)
    for t, row in enumerate(score.per_step):
        vals = brute[tuple(observations_of(wts, path[: t + 1]))][1]
        assert list(row) == [v[0] for v in vals]
    assert score.peak == max(max(r) for r in score.per_step)
    bad = [("nope",) * 2]
    assert score_observations(wts, mixture, bad).inconsistent_at == 0


def test_bad_mixtures():
    rng = random.Random(1)
    wts = _random_wts(rng, 1)
    with pytest.raises(InputError):
        posterior(wts, [])
    with pytest.raises(InputError):
        posterior(wts, [(0.5, ((), ((0,),)))])
    with pytest.raises(InputError):
        posterior(wts, [(1.0, ((), ()))])
    with pytest.raises(InputError):
        posterior(wts, [(1.0, ((), ((99,),)))])

"""Issue 21 in the environment: the Bayes intruder of the security game, the reference policy
flying a randomised plan.

The posteriors are checked against a brute force written here: every run of the mixture flown
on paper (its QP trajectory located sample by sample with ``Partition.locate``), grouped by the
symbols the intruder saw, in exact fractions.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from secmarl.abstraction import build_wts
from secmarl.envs import secure_drones_v0
from secmarl.envs.recorder import RolloutRecorder, record_episode
from secmarl.envs.reference import SecurePlannerPolicy
from secmarl.errors import InputError
from secmarl.geometry import partition_of
from secmarl.plan.opacity import SearchClass, opacity_plan, run_plan
from secmarl.scenario import load_scenario
from secmarl.trajectory import plan_trajectory
from secmarl.verify import verify

DRONES = ("drone_1", "drone_2")
FAST = SearchClass(laps=(1,), tuples=(2,), anchors=1, shifts=0)


@pytest.fixture(scope="module")
def case():
    sc = load_scenario("two_drones")
    wts = build_wts(sc)
    # O_plan and one alike pair, laps=(1,): fast, and the checks below do not depend on the
    # class (the optimum of the default class is the same here, docs/opacity.md)
    ops = {theta: opacity_plan(sc, theta, wts=wts, search=FAST) for theta in (0.5, 0.75)}
    for theta in (0.5, 0.75):  # against the intruder who also sees the step flag
        ops["flag", theta] = opacity_plan(sc, theta, wts=wts, search=FAST, observe_switches=True)
    return sc, wts, ops


def _seed_for(policy, run: int) -> int:
    return next(s for s in range(1000) if (policy.reset(seed=s), policy.run_index)[1] == run)


def _fly(sc, wts, drones, seed, **game):
    """Fly one episode in the game with the Bayes intruder; per sample the intruder's view."""
    drones.reset(seed=seed)
    n = drones.episode_length(2)
    env = secure_drones_v0.parallel_env(
        scenario=sc, max_cycles=n, intruder="bayes", wts=wts, **game
    )
    obs, infos = env.reset(seed=seed)
    drones.reset(seed=seed)
    views, regions = [], []
    while env.agents:
        views.append(infos[DRONES[0]]["intruder_game"])
        regions.append([infos[d]["region_index"] for d in DRONES])
        obs, _, _, _, new = env.step(drones(obs, infos))
        if new:
            infos = new
    return views, np.array(regions), infos[DRONES[0]]["intruder_game"]


def _brute_force(sc, wts, op, symbols_seen, flags_seen=None):
    """Exact posterior per sample and drone, from the runs' planned trajectories alone.

    ``flags_seen[k]``: the step flag of sample ``k`` (some drone's region changed since sample
    ``k - 1``), also conditioned on when given."""
    partition = partition_of(sc)
    n = len(symbols_seen)
    runs = []
    for j, r in enumerate(op.runs):
        tr = plan_trajectory(run_plan(op, j), wts, laps=3)
        assert tr.x.shape[0] >= n
        prev = np.full(len(wts), -1)
        regions = []
        for k in range(n):
            prev = partition.locate(tr.x[k], prev)
            regions.append(prev.copy())
        runs.append((r.probability, regions))
    out = []
    alive = list(range(len(runs)))
    for k, seen in enumerate(symbols_seen):
        alive = [
            j
            for j in alive
            if [w.observations[q] for w, q in zip(wts, runs[j][1][k], strict=True)] == seen
        ]
        if flags_seen is not None and k > 0:
            alive = [
                j
                for j in alive
                if bool((runs[j][1][k] != runs[j][1][k - 1]).any()) == flags_seen[k]
            ]
        if not alive:
            out.append(None)
            continue
        mass = sum(runs[j][0] for j in alive)
        out.append(
            [
                sum((runs[j][0] for j in alive if w.secret[runs[j][1][k][i]]), Fraction(0)) / mass
                for i, w in enumerate(wts)
            ]
        )
    return out


def test_bayes_reads_the_deterministic_plan(case):
    sc, wts, _ = case
    views, regions, last = _fly(sc, wts, SecurePlannerPolicy(sc, wts=wts), 0)
    secret = sum(int(wts[i].secret[q]) for row in regions for i, q in enumerate(row))
    assert secret > 0
    assert sum(last["detections"]) == secret  # detected at every secret sample
    assert sum(last["false_alarms"]) == 0  # precision 1.0
    assert last["bayes_max_posterior"] == [1.0, 1.0] and last["bayes_off_policy_at"] is None
    for view, row in zip(views, regions, strict=True):  # the posterior is the truth itself
        assert view["bayes_posterior"] == [float(wts[i].secret[q]) for i, q in enumerate(row)]
    assert last["builtin_first_detection"] == dict.fromkeys(DRONES)  # possibilistic: nothing


@pytest.mark.parametrize("theta", [0.5, 0.75])
def test_bayes_posterior_never_exceeds_theta(case, theta):
    sc, wts, ops = case
    op = ops[theta]
    policy = SecurePlannerPolicy(sc, wts=wts, policy=op)
    peak = Fraction(0)
    for j in range(len(op.runs)):
        views, regions, last = _fly(sc, wts, policy, _seed_for(policy, j), policy=op)
        assert policy.run_index == j
        seen = [v["symbols_seen"] for v in views]
        brute = _brute_force(sc, wts, op, seen)
        hits = misses = 0
        for view, exact, row in zip(views, brute, regions, strict=True):
            assert exact is not None  # the flown run is in the policy's support
            assert view["bayes_posterior"] == pytest.approx([float(p) for p in exact], abs=1e-12)
            assert max(exact) <= Fraction(repr(theta))
            peak = max(peak, *exact)
            for i, p in enumerate(exact):  # the guess rule with unit scores: p > 1/2
                if p > Fraction(1, 2):
                    hits += int(wts[i].secret[row[i]])
                    misses += int(not wts[i].secret[row[i]])
        assert (sum(last["detections"]), sum(last["false_alarms"])) == (hits, misses)
        assert max(last["bayes_max_posterior"]) <= theta
    assert peak == Fraction(repr(theta))  # the bound is reached, not only respected
    if theta == 0.5:
        assert misses == hits == 0  # posterior 1/2: guessing has no positive expected score


def test_the_step_flag_is_outside_the_bound(case):
    """The game's intruder also sees when some drone switches region; an observer who uses it
    is certain where the symbols alone leave 1/2 (docs/security-game.md)."""
    sc, wts, ops = case
    op = ops[0.5]
    policy = SecurePlannerPolicy(sc, wts=wts, policy=op)
    _, _, last = _fly(sc, wts, policy, 0, policy=op, bayes_switches=True)
    assert max(last["bayes_max_posterior"]) == 1.0
    assert sum(last["detections"]) > 0 and sum(last["false_alarms"]) == 0


@pytest.mark.parametrize("theta", [0.5, 0.75])
def test_step_flag_aware_plans_bound_the_flag_aware_intruder(case, theta):
    """``observe_switches=True``: the Bayes intruder with the step flag stays <= theta, and its
    posterior is the brute force's over the symbols *and* the flags seen, sample by sample."""
    sc, wts, ops = case
    op = ops["flag", theta]
    assert op.observe_switches and op.max_posterior <= Fraction(repr(theta))
    policy = SecurePlannerPolicy(sc, wts=wts, policy=op)
    peak = Fraction(0)
    for j in range(len(op.runs)):
        views, regions, last = _fly(
            sc, wts, policy, _seed_for(policy, j), policy=op, bayes_switches=True
        )
        seen = [v["symbols_seen"] for v in views]
        flags = [False] + [
            bool((a != b).any()) for a, b in zip(regions[1:], regions[:-1], strict=True)
        ]
        brute = _brute_force(sc, wts, op, seen, flags)
        for view, exact in zip(views, brute, strict=True):
            assert exact is not None
            assert view["bayes_posterior"] == pytest.approx([float(p) for p in exact], abs=1e-12)
            assert max(exact) <= Fraction(repr(theta))
            peak = max(peak, *exact)
        assert max(last["bayes_max_posterior"]) <= theta
        assert last["bayes_off_policy_at"] is None
    assert peak == Fraction(repr(theta))


def test_reference_policy_draws_runs_with_their_probabilities(case):
    sc, wts, ops = case
    op = ops[0.75]
    policy = SecurePlannerPolicy(sc, wts=wts, policy=op)
    n = 4000
    counts = np.zeros(len(op.runs))
    for s in range(n):
        policy.reset(seed=s)
        counts[policy.run_index] += 1
        assert policy.run_probability == op.runs[policy.run_index].probability
    freq = counts / n
    assert freq == pytest.approx([float(r.probability) for r in op.runs], abs=0.03)  # ~4 sd
    policy.reset(seed=7)
    first = policy.run_index
    assert all((policy.reset(seed=7), policy.run_index)[1] == first for _ in range(5))
    a = SecurePlannerPolicy(sc, wts=wts, policy=op, seed=3)
    b = SecurePlannerPolicy(sc, wts=wts, policy=op, seed=3)
    draws = [[(p.reset(), p.run_index)[1] for _ in range(20)] for p in (a, b)]
    assert draws[0] == draws[1] and len(set(draws[0])) == 2


def test_every_flown_run_verifies(case, tmp_path):
    from secmarl.cli.plan import plan_document
    from secmarl.cli.plan_opacity import opacity_document
    from secmarl.verify.policy import score_rollout

    sc, wts, ops = case
    op = ops[0.75]
    doc = opacity_document(op, wts, sc.name, plan_document)
    policy = SecurePlannerPolicy(sc, wts=wts, policy=op)
    for j in range(len(op.runs)):
        seed = _seed_for(policy, j)
        n = policy.episode_length(2)
        policy.reset(seed=_seed_for(policy, 1 - j))  # record_episode must draw from its seed
        env = secure_drones_v0.parallel_env(scenario=sc, max_cycles=10_000)
        path = tmp_path / f"run{j}.jsonl"
        ep = record_episode(RolloutRecorder(env), policy, path, seed=seed, steps=n)
        assert policy.run_index == j
        assert np.max(np.abs(ep.x - policy.reference_states(ep.x.shape[0]))) < 1e-6
        v = verify(path, sc, security="AB")
        assert v.ok and v.ltl.verdict == "satisfied"
        assert (v.type_a.verdict, v.type_b.verdict) == ("secure", "secure")
        score = score_rollout(path, sc, doc)
        assert score.ok and score.consistent and score.max_posterior <= 0.75


def test_bad_policy_arguments(case):
    sc, wts, ops = case
    op = ops[0.5]
    with pytest.raises(InputError, match="not both"):
        SecurePlannerPolicy(sc, wts=wts, policy=op, opacity=0.5)
    with pytest.raises(InputError, match="not with plan or trajectory"):
        SecurePlannerPolicy(sc, wts=wts, policy=op, plan=run_plan(op, 0, wts))
    with pytest.raises(InputError, match="OpacityPlan"):
        SecurePlannerPolicy(sc, wts=wts, policy=run_plan(op, 0, wts))
    with pytest.raises(InputError, match="intruder='bayes'"):
        secure_drones_v0.parallel_env(scenario=sc, intruder="builtin", wts=wts, policy=op)
    with pytest.raises(InputError, match="sum to 1"):
        secure_drones_v0.parallel_env(
            scenario=sc, intruder="bayes", wts=wts, policy=[(0.5, ((), ((0, 0),)))]
        )


def test_reference_policy_passes_observe_switches_through():
    p = SecurePlannerPolicy("two_drones", opacity=0.5, observe_switches=True, seed=0)
    assert p.policy.observe_switches and float(p.policy.max_posterior) <= 0.5
    assert not SecurePlannerPolicy("two_drones", opacity=0.5, seed=0).policy.observe_switches
    with pytest.raises(InputError) as info:
        SecurePlannerPolicy("two_drones", observe_switches=True)
    assert info.value.field == "observe_switches"

"""The reference policy in the environment, the rollout recorder, and the intruder wrapper,
checked against the offline verifier (``secmarl.verify``)."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

from secmarl.envs import secure_drones_v0
from secmarl.envs.dynamics import AffineZOH
from secmarl.envs.intruder import IntruderObservationWrapper
from secmarl.envs.recorder import RolloutRecorder, record_episode
from secmarl.envs.reference import SecurePlannerPolicy
from secmarl.errors import RolloutError
from secmarl.scenario import load_scenario
from secmarl.verify import read_rollout, verify

MODERATE = {"process_noise": 0.02, "input_disturbance": 0.2}


@pytest.fixture(scope="module")
def case():
    sc = load_scenario("two_drones")
    policy = SecurePlannerPolicy(sc, security="AB")
    return sc, policy


def _env(sc, policy, steps, **kw):
    base = secure_drones_v0.parallel_env(scenario=sc, max_cycles=steps, **kw)
    return IntruderObservationWrapper(base, wts=policy.wts)


def test_noise_free_rollout_reproduces_the_plan_and_verifies(case, tmp_path):
    sc, policy = case
    steps = policy.episode_length(laps=2)
    intruder = _env(sc, policy, steps)
    path = tmp_path / "ref.jsonl"
    ep = record_episode(RolloutRecorder(intruder), policy, path, seed=0)
    assert ep.x.shape[0] == steps + 1 and not ep.terminated
    ref = policy.reference_states(steps + 1)
    err = float(np.max(np.abs(ep.x - ref)))
    # Independent bound: the plan's own defect, i.e. how far its samples are from being a ZOH
    # trajectory of its own inputs (QP tolerance at the segment junctions).  The environment
    # follows the plan exactly up to that defect.
    dyn = AffineZOH.from_agents(sc.agents, policy.dt)
    traj_x, traj_u = np.asarray(policy.trajectory.x), np.asarray(policy.trajectory.u)
    nxt = np.array([traj_x[policy.index(k + 1)] for k in range(len(traj_x))])
    defect = float(
        np.max(
            np.abs(nxt - np.stack([dyn.step(x, u) for x, u in zip(traj_x, traj_u, strict=True)]))
        )
    )
    print(f"\nnoise-free max |x_env - x_plan| = {err:.3e} (plan defect {defect:.3e})")
    assert err <= 2 * defect + 1e-12
    assert err < 1e-6
    assert policy.qp_calls == 0  # on track the whole time
    v = verify(path, sc)
    assert v.ok and v.semantics == "lasso", v.to_json()
    assert ro_loop(path) == steps + 1 - policy.lap_samples
    # the flown discrete path is the plan's (prefix, then the suffix lap)
    names = [r.name for r in sc.regions]
    planned = [tuple(names[q] for q in g) for g in policy.plan.prefix + policy.plan.suffix]
    dedup = [g for k, g in enumerate(planned) if k == 0 or g != planned[k - 1]]
    assert list(v.path[: len(dedup)]) == dedup
    assert intruder.type_a_secure and intruder.type_b_secure


def ro_loop(path):
    return read_rollout(path).loop


def test_moderate_noise_success_rate(case, tmp_path):
    sc, policy = case
    steps = policy.episode_length(laps=2)
    ok = 0
    seeds = range(10)
    for seed in seeds:
        path = tmp_path / f"noisy{seed}.jsonl"
        record_episode(
            RolloutRecorder(_env(sc, policy, steps, **MODERATE)), policy, path, seed=seed
        )
        with contextlib.suppress(RolloutError):  # not a run of the abstraction: not ok
            ok += verify(path, sc).ok
    rate = ok / len(seeds)
    print(f"\nmoderate noise {MODERATE}: verifier ok in {ok}/{len(seeds)} episodes")
    assert rate >= 0.8


def _compare(intruder, path, sc):
    v = verify(path, sc, security="AB", semantics="finite")
    a_online = "secure" if intruder.type_a_secure else "insecure"
    b_online = "secure" if intruder.type_b_secure else "insecure"
    assert v.type_a.verdict == a_online, (v.to_json(), intruder.first_type_a_failure)
    assert v.type_b.verdict == b_online, (v.to_json(), intruder.first_type_b_failure)
    if b_online == "insecure":
        env_id, step = intruder.first_type_b_failure
        assert (v.type_b.agent, v.type_b.step) == (
            intruder.unwrapped.scenario_agent_names[env_id],
            step,
        )
    if a_online == "insecure":
        assert v.type_a.step == intruder.first_type_a_failure[1]
    return a_online, b_online


def test_online_intruder_verdicts_equal_the_offline_verifier(case, tmp_path):
    sc, policy = case
    seen = set()
    compared = 0
    rng = np.random.default_rng(11)

    def random_policy(obs, infos):
        return {a: rng.uniform(-3, 3, 2).astype(np.float32) for a in obs}

    runs = [(policy, {}, s, 200) for s in range(2)]
    runs += [(policy, MODERATE, s, 300) for s in range(3)]
    runs += [(random_policy, {}, s, 120) for s in range(12)]
    for k, (pol, noise, seed, steps) in enumerate(runs):
        intruder = _env(sc, policy, steps, **noise)
        rec = RolloutRecorder(intruder)
        record_episode(rec, pol, None, seed=seed)
        path = tmp_path / f"run{k}.jsonl"
        rec.write(path, loop=None)
        try:
            seen.add(_compare(intruder, path, sc))
        except RolloutError:  # not a run of the abstraction (e.g. a jump across a corner)
            continue
        compared += 1
    assert compared >= 10
    assert ("secure", "secure") in seen and any("insecure" in s for s in seen)


def test_type_b_violation_is_reported_online_and_offline(tmp_path):
    """Drone 2 flies up into q6 (y2), then drone 1 enters the secret q1 (y1): Type-B fails.

    Scripted on the first case-study layout ``two_drones_open``, where the start region q4
    borders the secret q1 (in ``two_drones`` the obstacle lies between them)."""
    from secmarl.abstraction import build_wts

    sc = load_scenario("two_drones_open")
    wts = build_wts(sc)
    intruder = IntruderObservationWrapper(
        secure_drones_v0.parallel_env(scenario=sc, max_cycles=40), wts=wts
    )
    penal = IntruderObservationWrapper(
        secure_drones_v0.parallel_env(scenario=sc, max_cycles=40),
        security_penalty=5.0,
        in_observation=True,
        wts=wts,
    )
    start = {"drone_1": [2.75, 1.0], "drone_2": [1.5, 1.95]}
    rec = RolloutRecorder(intruder)
    rec.reset(seed=0, options={"x": start})
    obs, _ = penal.reset(seed=0, options={"x": start})
    assert penal.observation_space("drone_1").contains(obs["drone_1"])
    zero = np.zeros(2)
    for push in (
        {"drone_1": zero, "drone_2": np.array([0.0, 3.0])},
        {"drone_1": np.array([3.0, 0.0]), "drone_2": zero},
    ):
        _, _, _, _, infos = rec.step(push)
        obs, rewards, _, _, _ = penal.step(push)
    assert penal.observation_space("drone_1").contains(obs["drone_1"])
    assert [infos[a]["region"] for a in ("drone_1", "drone_2")] == ["q1", "q6"]
    view = infos["drone_1"]["intruder"]
    assert view["secret"] and not view["type_b_ok"] and view["detected"] and view["type_a_ok"]
    assert view["observation"] == "y1" and infos["drone_2"]["intruder"]["observation"] == "y2"
    assert rewards["drone_1"] <= rewards["drone_2"] - 5.0 + 1e-9
    assert intruder.intruder_log[-1]["observations"] == ["y1", "y2"]
    assert intruder.first_type_b_failure == ("drone_1", 2)
    path = tmp_path / "typeb.jsonl"
    rec.write(path)
    assert _compare(intruder, path, sc) == ("secure", "insecure")


def test_lasso_loop_and_schedule(case):
    _, policy = case
    P, L = policy.prefix_samples, policy.lap_samples
    assert policy.n_samples == P + L and L > 0
    assert policy.lasso_loop(P + L + 1) == P + 1
    assert policy.lasso_loop(P) is None
    assert policy.index(P + L) == P and policy.index(P + 3 * L + 2) == P + 2


def test_normalised_policy_acts_identically(case):
    sc, policy = case
    norm = SecurePlannerPolicy(
        sc, plan=policy.plan, wts=policy.wts, trajectory=policy.trajectory, normalize_actions=True
    )
    e1 = secure_drones_v0.parallel_env(scenario=sc, max_cycles=50)
    e2 = secure_drones_v0.parallel_env(scenario=sc, max_cycles=50, normalize_actions=True)
    o1, i1 = e1.reset(seed=0)
    o2, i2 = e2.reset(seed=0)
    policy.reset()
    norm.reset()
    for _ in range(50):
        o1, _, _, _, i1 = e1.step(policy(o1, i1))
        o2, _, _, _, i2 = e2.step(norm(o2, i2))
    np.testing.assert_allclose(i1["drone_1"]["x"], i2["drone_1"]["x"], atol=1e-5)


def test_recorder_names_file_scenarios_by_absolute_path(tmp_path):
    src = load_scenario("two_drones").path
    copy = tmp_path / "copy_of_case.toml"
    copy.write_text(src.read_text())
    env = secure_drones_v0.parallel_env(scenario=str(copy), max_cycles=5)
    rec = RolloutRecorder(env)

    def hover(obs, infos):
        return {a: np.zeros(2) for a in obs}

    out = tmp_path / "logs" / "hover.jsonl"
    out.parent.mkdir()
    ep = record_episode(rec, hover, out, seed=0)
    ro = read_rollout(out)
    assert ro.scenario == str(copy.resolve()) and ro.loop is None
    assert ep.x.shape == (6, 2, 2) and ep.truncated and not ep.terminated
    np.testing.assert_array_equal(ep.u[-1], ep.u[-2])
    v = verify(out)  # the header alone finds the scenario
    assert v.ltl.verdict in ("satisfied", "violated")


def test_reference_plans_again_from_a_random_start_and_stays_secure():
    """On a task with random starts the reference flies a plan from the drawn regions, and the
    verifier (not the policy) finds every episode secure and satisfying."""
    from secmarl.envs import make
    from secmarl.envs.reference import SecurePlannerPolicy
    from secmarl.rl.compare_scores import evaluate_specs
    from secmarl.rl.factory import task_config

    env = make("SecureDrones-L1-v0")
    policy = SecurePlannerPolicy(env.unwrapped.scenario)
    starts = set()
    for seed in range(8):
        obs, infos = env.reset(seed=seed)
        policy.reset(seed)
        policy(obs, infos)
        drawn = tuple(
            policy.wts[i].states.index(infos[a]["region"]) for i, a in enumerate(env.agents)
        )
        assert (
            tuple(policy.plan.prefix[0] if policy.plan.prefix else policy.plan.suffix[0]) == drawn
        )
        starts.add(drawn)
    assert len(starts) >= 2  # the seeds drew different starts, so some episodes re-planned
    table = evaluate_specs(
        [("reference", "reference")], task_config("SecureDrones-L1-v0"), episodes=4
    )
    row = table["reference"]
    assert row["task_rate"] == 1.0 and row["type_a_rate"] == 1.0 and row["type_b_rate"] == 1.0

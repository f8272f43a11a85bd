"""The intruder as an agent (``intruder="agent"``) and the built-in possibilistic observer.

Oracles: the observer's beliefs and verdicts are compared with a brute-force enumeration of the
WTS paths with the same observations (never the tracker's own code), the sandwich with the
verifier's Type-A failure step is checked on random systems, and in the environment the
observer's first detection is compared with the offline verifier's Type-A verdict.
"""

from __future__ import annotations

import dataclasses
import random
import warnings
from types import MappingProxyType

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test

from secmarl.abstraction.wts import WTS, Transition
from secmarl.envs import secure_drones_v0
from secmarl.envs.belief import PossibilisticIntruder, intruder_model, safety_exclusions
from secmarl.envs.recorder import RolloutRecorder, record_episode
from secmarl.envs.reference import SecurePlannerPolicy
from secmarl.errors import InputError
from secmarl.scenario import load_scenario
from secmarl.verify import type_a_agent, verify


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*agents to be named.*")
        yield


# ----------------------------------------------------------------------------------------------
# brute force on random small systems


def _random_wts(rng: random.Random, n: int) -> WTS:
    trans = [Transition(s, t, 1.0) for s in range(n) for t in range(n) if rng.random() < 0.5]
    trans += [Transition(s, s, 1.0) for s in range(n) if not any(t.source == s for t in trans)]
    return WTS(
        agent="a",
        states=tuple(f"q{k}" for k in range(n)),
        initial=tuple(sorted(rng.sample(range(n), rng.randint(1, n)))),
        transitions=tuple(sorted(set(trans), key=lambda t: (t.source, t.target))),
        labels=tuple(frozenset() for _ in range(n)),
        observations=tuple(f"y{rng.randrange(2)}" for _ in range(n)),
        secret=tuple(rng.random() < 0.4 for _ in range(n)),
    )


def _paths(w: WTS, length: int) -> list[tuple[int, ...]]:
    out: list[tuple[int, ...]] = []
    stack = [(q,) for q in w.initial]
    while stack:
        p = stack.pop()
        if len(p) == length:
            out.append(p)
            continue
        stack.extend(p + (t.target,) for t in w.transitions if t.source == p[-1])
    return out


def _walk(rng: random.Random, w: WTS, length: int) -> list[int]:
    path = [rng.choice(w.initial)]
    while len(path) < length:
        path.append(rng.choice([t.target for t in w.transitions if t.source == path[-1]]))
    return path


@pytest.mark.parametrize("seed", range(60))
def test_observer_equals_brute_force_and_brackets_type_a(seed):
    rng = random.Random(seed)
    w = _random_wts(rng, rng.randint(2, 5))
    real = _walk(rng, w, rng.randint(1, 6))
    model = intruder_model([w])
    obs = [w.observations[q] for q in real]
    intruder = PossibilisticIntruder(model)
    first_now = first_visited = None
    for k, q in enumerate(real):
        syms = model.symbols_of([q])
        intruder.reset(syms) if k == 0 else intruder.update(syms)
        consistent = [p for p in _paths(w, k + 1) if [w.observations[c] for c in p] == obs[: k + 1]]
        belief = {p[-1] for p in consistent}
        assert set(np.flatnonzero(intruder.belief[0]).tolist()) == belief
        now = all(w.secret[c] for c in belief)
        visited = all(any(w.secret[c] for c in p) for p in consistent)
        assert bool(intruder.sure_secret[0]) == now
        assert bool(intruder.sure_visited[0]) == visited
        if now and first_now is None:
            first_now = k
        if visited and first_visited is None:
            first_visited = k
    copy = type_a_agent(w, real, None)
    if copy.secure:  # a Type-A secure path is never detected "now"
        assert first_now is None
    else:  # visited <= Type-A failure <= now
        assert first_visited is not None and first_visited <= copy.fail_step
        assert first_now is None or copy.fail_step <= first_now


def test_safety_exclusions_fragment():
    lab = [
        [frozenset(), frozenset({"obs"}), frozenset({"hot"})],
        [frozenset({"hot"}), frozenset({"obs"}), frozenset()],
    ]
    assert safety_exclusions("G !obs", lab).tolist() == [[False, True, False], [False, True, False]]
    assert safety_exclusions("G !(obs_1 | hot_2) & G F obs_2", lab).tolist() == [
        [False, True, False],
        [True, False, False],
    ]
    assert safety_exclusions("G (!hot & !obs_3) & F obs", lab).tolist() == [
        [False, False, True],
        [True, False, False],
    ]
    assert not safety_exclusions("F G !obs | G !hot", lab).any()  # not a top-level G conjunct


# ----------------------------------------------------------------------------------------------
# the environment


def test_pettingzoo_checkers_with_intruder_agent():
    parallel_api_test(secure_drones_v0.parallel_env(intruder="agent"), num_cycles=60)
    api_test(secure_drones_v0.env(intruder="agent", guess="region"), num_cycles=60)
    parallel_seed_test(
        lambda: secure_drones_v0.parallel_env(
            intruder="agent", observation_noise=0.2, process_noise=0.01
        ),
        num_cycles=60,
    )
    render_test(
        lambda render_mode=None: secure_drones_v0.env(intruder="agent", render_mode=render_mode)
    )


def test_spaces_observation_and_scoring():
    env = secure_drones_v0.parallel_env(intruder="agent", detection_reward=2.0)
    obs, infos = env.reset(seed=0)
    K = len(env.observation_symbols)
    M = len(env.drones)
    space = env.observation_space("intruder_0")
    assert space is env.observation_space("intruder_0") and space.dtype == np.float32
    assert space.shape == (M * (K + 1) + 1,) and space.contains(obs["intruder_0"])
    v = obs["intruder_0"]
    for i, a in enumerate(env.drones):  # the one-hot is the drone's symbol, nothing else
        sym = env.unwrapped.scenario.agents[i].observation[infos[a]["region"]]
        assert v[i * (K + 1) : (i + 1) * (K + 1)].tolist().index(1.0) == env.model.symbols.index(
            sym
        )
    secret = [
        infos[a]["region"] in env.unwrapped.scenario.agents[i].secret
        for i, a in enumerate(env.drones)
    ]
    guess = np.ones(M, dtype=np.int64)
    actions = {a: np.zeros(env.action_space(a).shape, np.float32) for a in env.drones}
    actions["intruder_0"] = guess
    _, rewards, *_, infos2 = env.step(actions)
    expected = sum(2.0 if s else -1.0 for s in secret)
    assert rewards["intruder_0"] == expected
    assert infos2["intruder_0"]["false_alarms"] == [int(not s) for s in secret]
    with pytest.raises(InputError, match="intruder_0"):
        env.step({a: actions[a] for a in env.drones})
    with pytest.raises(InputError, match="intruder action"):
        env.step({**actions, "intruder_0": np.array([5, 0])})
    with pytest.raises(InputError, match="guess"):
        secure_drones_v0.parallel_env(intruder="agent", guess="where")
    with pytest.raises(InputError, match="intruder"):
        secure_drones_v0.parallel_env(guess="region")


def test_drone_rewards_pay_the_weighted_intruder_score():
    kw = {"intruder": "agent", "max_cycles": 20}
    free = secure_drones_v0.parallel_env(**kw)
    game = secure_drones_v0.parallel_env(**kw, intruder_security_penalty=0.5)
    for env in (free, game):
        env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(15):
        u = {a: rng.uniform(-3, 3, 2) for a in free.drones}
        g = rng.integers(0, 2, len(free.drones))
        _, r0, *_ = free.step({**u, "intruder_0": g})
        _, r1, *_, info = game.step({**u, "intruder_0": g})
        score = info["intruder_0"]["score"]
        for i, a in enumerate(free.drones):
            assert r1[a] == pytest.approx(r0[a] - 0.5 * score[i])
        assert r1["intruder_0"] == pytest.approx(sum(score))


def _fly(sc, policy, *, steps, **kw):
    env = secure_drones_v0.parallel_env(scenario=sc, max_cycles=steps, intruder="builtin", **kw)
    return env


def test_builtin_observer_never_detects_the_secure_reference_plan(tmp_path):
    sc = load_scenario("two_drones")
    policy = SecurePlannerPolicy(sc, security="AB")
    steps = policy.episode_length(laps=2)
    env = _fly(sc, policy, steps=steps, wts=policy.wts)
    ep = record_episode(RolloutRecorder(env), policy, tmp_path / "ref.jsonl", seed=0)
    view = ep.infos[env.drones[0]]["intruder_game"]
    assert view["path_step"] > 5
    assert view["builtin_first_detection"] == dict.fromkeys(env.drones)
    assert view["detections"] == [0] * len(env.drones)
    assert verify(tmp_path / "ref.jsonl", sc).type_a.verdict == "secure"


def _with_unique_symbol(sc, label: str):
    """The scenario with the region labelled ``label`` given an observation of its own."""
    target = next(r.name for r in sc.regions if label in r.labels)
    regions = tuple(
        dataclasses.replace(r, observation="y_unique") if r.name == target else r
        for r in sc.regions
    )
    agents = tuple(
        dataclasses.replace(a, observation=MappingProxyType({**a.observation, target: "y_unique"}))
        for a in sc.agents
    )
    return dataclasses.replace(sc, regions=regions, agents=agents), target


def test_builtin_observer_detects_at_the_verifiers_type_a_failure(tmp_path):
    sc, target = _with_unique_symbol(load_scenario("two_drones"), "inspect")
    who = [i for i, a in enumerate(sc.agents) if target in a.secret]
    assert who, "the inspected region is secret for some drone"
    policy = SecurePlannerPolicy(sc, security="none")  # an insecure plan visits it
    steps = policy.episode_length(laps=1)
    env = _fly(sc, policy, steps=steps, wts=policy.wts)
    path = tmp_path / "none.jsonl"
    ep = record_episode(RolloutRecorder(env), policy, path, seed=0)
    v = verify(path, sc, semantics="finite")
    assert v.type_a.verdict == "insecure"
    first = ep.infos[env.drones[0]]["intruder_game"]["builtin_first_detection"]
    ids = {name: a for a, name in env.unwrapped.scenario_agent_names.items()}
    assert first[ids[v.type_a.agent]] == v.type_a.step
    assert all(s is None or s >= v.type_a.step for s in first.values())


def test_knows_task_discards_copies_through_the_obstacle():
    sc = load_scenario("two_drones")
    env = secure_drones_v0.parallel_env(intruder="agent", knows_task=True)
    obstacle = [i for i, r in enumerate(sc.regions) if "obs" in r.labels]
    if "G !obs" not in sc.task.ltl:
        pytest.skip("the case study's task has no G !obs conjunct")
    assert env.model.excluded[:, obstacle].all()
    plain = secure_drones_v0.parallel_env(intruder="agent")
    assert not plain.model.excluded.any()


# ----------------------------------------------------------------------------------------------
# training the intruder (secmarl.rl.intruder, `secmarl rl intruder`)


def test_intruder_training_env_passes_gymnasium_checks():
    from gymnasium.utils.env_checker import check_env

    from secmarl.rl.intruder import IntruderTrainingEnv

    env = IntruderTrainingEnv("two_drones", "random", max_cycles=30, history=3)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    d = env.game.observation_space("intruder_0").shape[0]
    assert obs.shape == (3 * d,) and obs[d:].sum() == 0  # no history before the first step


def test_builtin_intruder_scores_match_the_game_verdicts():
    from secmarl.rl.intruder import IntruderTrainingEnv, evaluate_intruder

    sc, _ = _with_unique_symbol(load_scenario("two_drones"), "inspect")
    env = IntruderTrainingEnv(sc, "insecure")
    score = evaluate_intruder(env, "builtin", episodes=1, against="insecure")
    assert score.detected == 1 and score.false_alarms == 0 and score.knew_visit == 1
    safe = IntruderTrainingEnv("two_drones", "reference")
    score = evaluate_intruder(safe, "builtin", episodes=1, against="reference")
    assert score.detected == 0 and score.false_alarms == 0


def test_learned_intruder_trains_and_is_scored():
    pytest.importorskip("stable_baselines3", reason="the rl extra is not installed")
    from secmarl.rl.intruder import IntruderTrainingEnv, evaluate_intruder, train_intruder

    env = IntruderTrainingEnv("two_drones", "random", max_cycles=40)
    model = train_intruder(env, steps=600, seed=0)
    score = evaluate_intruder(env, model, episodes=2, against="random")
    assert score.episodes == 2 and 0 <= score.detection_rate[0] <= 1


def test_cli_rl_intruder(tmp_path, capsys):
    from secmarl.cli import main

    out = tmp_path / "ri"
    rc = main(
        [
            "rl",
            "intruder",
            "--no-learned",
            "--episodes",
            "1",
            "--against",
            "reference",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert rc == 0
    rows = __import__("json").loads((out / "intruder.json").read_text())
    assert rows[0]["against"] == "reference" and rows[0]["builtin"]["detected"] == 0
    assert "| reference |" in (out / "intruder.md").read_text()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["rl", "intruder", "--no-learned", "--out", str(blocker)]) == 2
    assert blocker.read_text() == "x"
    assert (
        main(["rl", "intruder", "--no-learned", "--observation-noise", "2", "--out", str(out)]) == 2
    )

"""The centralized gymnasium wrapper, on a tiny hand-written PettingZoo ParallelEnv.

The dummy environment logs every action it receives, so the tests check the wrapper's layout
(observation concatenation, action mapping, team reward, episode end) against what the wrapped
environment really saw, independently of the wrapper's own bookkeeping.
"""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo import ParallelEnv

from secmarl.rl.centralized import CentralizedEnv
from secmarl.rl.evaluate import run_episode
from secmarl.rl.policies import RandomPolicy


class TwoPoints(ParallelEnv):
    """Two points on the plane, ``x <- x + u dt``; reward ``-|x|``; agent "b" has a skewed box."""

    metadata = {"name": "two_points_v0", "render_modes": []}

    def __init__(self, max_cycles: int = 20, dt: float = 0.1, kill_at: int | None = None):
        self.possible_agents = ["a", "b"]
        self.agents = []
        self.dt = dt
        self.max_cycles = max_cycles
        self.kill_at = kill_at
        self._obs = {
            a: spaces.Box(-50.0, 50.0, shape=(4,), dtype=np.float32) for a in self.possible_agents
        }
        self._act = {
            "a": spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32),
            "b": spaces.Box(
                np.array([-1.0, 0.0], np.float32),
                np.array([3.0, 0.5], np.float32),
                dtype=np.float32,
            ),
        }
        self.received: list[dict[str, np.ndarray]] = []

    def observation_space(self, agent):
        return self._obs[agent]

    def action_space(self, agent):
        return self._act[agent]

    def _observe(self):
        xa, xb = self.x["a"], self.x["b"]
        return {
            "a": np.concatenate([xa, xb]).astype(np.float32),
            "b": np.concatenate([xb, xa]).astype(np.float32),
        }

    def _infos(self):
        return {a: {"x": self.x[a].copy(), "contacts": self.t} for a in self.agents}

    def reset(self, seed=None, options=None):
        rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.x = {a: rng.uniform(-1, 1, size=2) for a in self.agents}
        self.t = 0
        self.received = []
        return self._observe(), self._infos()

    def step(self, actions):
        self.received.append(
            {a: np.asarray(u, dtype=np.float64).copy() for a, u in actions.items()}
        )
        for a, u in actions.items():
            self.x[a] = self.x[a] + np.asarray(u, dtype=np.float64) * self.dt
        self.t += 1
        rewards = {a: -float(np.linalg.norm(self.x[a])) for a in self.agents}
        terms = {
            a: self.kill_at is not None and self.t >= self.kill_at and a == "b" for a in self.agents
        }
        truncs = {a: self.t >= self.max_cycles for a in self.agents}
        obs, infos = self._observe(), self._infos()
        if any(terms.values()) or any(truncs.values()):
            self.agents = []
        return obs, rewards, terms, truncs, infos


def test_gymnasium_env_checker_passes():
    from gymnasium.utils.env_checker import check_env

    check_env(CentralizedEnv(TwoPoints()), skip_render_check=True)


def test_sb3_check_env_passes_without_warnings():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_checker.check_env(CentralizedEnv(TwoPoints()), warn=True)
    assert not [w for w in caught if "stable_baselines3" in str(w.filename)], [
        str(w.message) for w in caught
    ]


def test_spaces_are_float32_and_symmetric():
    env = CentralizedEnv(TwoPoints())
    assert env.observation_space.dtype == np.float32
    assert env.observation_space.shape == (8,)
    assert env.action_space.shape == (4,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    raw = CentralizedEnv(TwoPoints(), normalize=False)
    assert np.allclose(raw.action_space.low, [-1, -1, -1, 0])
    assert np.allclose(raw.action_space.high, [1, 1, 3, 0.5])


@pytest.mark.parametrize(
    ("a", "expected_b"),
    [(-1.0, [-1.0, 0.0]), (1.0, [3.0, 0.5]), (0.0, [1.0, 0.25]), (0.5, [2.0, 0.375])],
)
def test_normalised_action_maps_onto_the_box(a, expected_b):
    inner = TwoPoints()
    env = CentralizedEnv(inner)
    env.reset(seed=0)
    env.step(np.full(4, a, dtype=np.float32))
    got = inner.received[-1]
    assert np.allclose(got["a"], [a, a])  # box [-1, 1] maps to itself
    assert np.allclose(got["b"], expected_b)


def test_out_of_range_actions_are_clipped_to_the_box():
    inner = TwoPoints()
    env = CentralizedEnv(inner)
    env.reset(seed=0)
    env.step(np.array([5.0, -5.0, 7.0, -7.0], dtype=np.float32))
    assert np.allclose(inner.received[-1]["a"], [1.0, -1.0])
    assert np.allclose(inner.received[-1]["b"], [3.0, 0.0])


def test_join_inverts_split():
    env = CentralizedEnv(TwoPoints())
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = rng.uniform(-1, 1, size=4).astype(np.float32)
        assert np.allclose(env.join_actions(env.split_action(a)), a, atol=1e-6)


def test_observation_reward_and_end_match_the_parallel_env_in_lockstep():
    wrapped, direct = TwoPoints(max_cycles=7), TwoPoints(max_cycles=7)
    env = CentralizedEnv(wrapped)
    obs, _ = env.reset(seed=5)
    dobs, _ = direct.reset(seed=5)
    assert np.allclose(obs, np.concatenate([dobs["a"], dobs["b"]]))
    rng = np.random.default_rng(0)
    for k in range(7):
        action = rng.uniform(-1, 1, size=4).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        dobs, drew, _, dtrunc, _ = direct.step(wrapped.received[-1])
        assert np.allclose(obs, np.concatenate([dobs["a"], dobs["b"]]))
        assert reward == pytest.approx(drew["a"] + drew["b"])
        assert not terminated
        assert truncated == (k == 6) == any(dtrunc.values())
        assert set(info["agents"]) == {"a", "b"}


def test_any_termination_ends_the_episode_as_terminated():
    env = CentralizedEnv(TwoPoints(max_cycles=50, kill_at=3))
    env.reset(seed=0)
    ends = [env.step(env.action_space.sample())[2:4] for _ in range(3)]
    assert ends == [(False, False), (False, False), (True, False)]


def test_rejects_discrete_actions():
    class Discrete(TwoPoints):
        def action_space(self, agent):
            return spaces.Discrete(3)

    with pytest.raises(TypeError, match="Box"):
        CentralizedEnv(Discrete())


def test_run_episode_records_states_inputs_and_energy():
    env = TwoPoints(max_cycles=9, dt=0.25)
    policy = RandomPolicy({a: env.action_space(a) for a in env.possible_agents})
    log = run_episode(env, policy, seed=3)
    assert log.steps == 9 and log.x.shape == (10, 2, 2)
    applied = np.array([[r["a"], r["b"]] for r in env.received])
    assert np.allclose(log.u, applied)
    # the states follow x <- x + u dt from the seeded start
    x0 = np.random.default_rng(3).uniform(-1, 1, size=(2, 2))
    assert np.allclose(log.x[0], x0)
    assert np.allclose(log.x[1:], x0 + np.cumsum(applied, axis=0) * 0.25)
    assert log.energy == pytest.approx(float((applied**2).sum()) * 0.25)
    assert log.contacts == 2 * 9  # cumulative counters of the last step, summed over agents
    assert log.detected is None and log.loop is None and not log.terminated


def test_random_policy_is_seeded_per_episode():
    env = TwoPoints(max_cycles=5)
    policy = RandomPolicy({a: env.action_space(a) for a in env.possible_agents})
    first = run_episode(env, policy, seed=11)
    again = run_episode(env, policy, seed=11)
    other = run_episode(env, policy, seed=12)
    assert np.array_equal(first.u, again.u)
    assert not np.array_equal(first.u, other.u)
    for a, space in ((0, env.action_space("a")), (1, env.action_space("b"))):
        assert np.all(first.u[:, a] >= space.low) and np.all(first.u[:, a] <= space.high)


def test_wrapper_is_a_gymnasium_env():
    assert isinstance(CentralizedEnv(TwoPoints()), gymnasium.Env)

"""BenchMARL on secmarl's tasks (extra ``marl``): the task, tiny training runs, evaluation.

The oracles are independent of the code under test: the raw PettingZoo environment stepped
with the same seed and actions (for the TorchRL task), the count of episodes that fixed-length
truncation must end (for the curve), the verifier run directly on the logged rollout files (for
the evaluation), and a second run with the same seed (determinism).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("benchmarl", reason="BenchMARL (extra marl) is not installed")
from secmarl.rl.marl import ALGORITHMS, BenchMARLPolicy, evaluate_benchmarl, train_benchmarl
from secmarl.rl.marl.env import make_env
from secmarl.rl.marl.train import CURVE_KEYS

# one xdist worker runs the whole module (`pytest -n 2 --dist loadgroup`, the README's test
# command), so the module's training fixture is built once, not once per worker
pytestmark = pytest.mark.xdist_group("benchmarl")

TASK = "SecureDrones-L1-v0"
MAX_CYCLES = 15
STEPS = 120
N_ENVS = 2
# tiny: 20 iterations of 6 frames, 2 PPO epochs, one curve episode, one scored episode
FAST = {
    "max_cycles": MAX_CYCLES,
    "n_envs": N_ENVS,
    "curve_points": 20,
    "curve_episodes": 1,
    "eval_episodes": 1,
    "experiment": {"on_policy_n_minibatch_iters": 2},
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, dict]]:
    out = {}
    for algo in ("mappo", "ippo", "masac"):
        folder = tmp_path_factory.mktemp(algo)
        out[algo] = (folder, train_benchmarl(TASK, algo, 0, STEPS, folder, **FAST))
    return out


def test_task_is_registered_with_benchmarl():
    import benchmarl.environments as envs

    from secmarl.envs import tasks
    from secmarl.rl.marl.task import SecmarlTask

    assert SecmarlTask in envs.tasks
    for task_id in tasks():
        member = envs.task_config_registry["secmarl/" + task_id.replace("-", "_").lower()]
        task = member.get_task()
        assert task.config["task_id"] == task_id and task.env_name() == "secmarl"


def test_task_env_matches_the_pettingzoo_env():
    """Observations, rewards and costs through TorchRL equal the raw environment's."""
    import torch
    from tensordict import TensorDict

    from secmarl.rl.marl.task import make_task

    task = make_task(TASK, max_cycles=MAX_CYCLES)
    env = task.get_env_fun(1, True, 7, "cpu")()
    raw = make_env(TASK, max_cycles=MAX_CYCLES)
    agents = list(raw.possible_agents)
    assert task.group_map(env) == {"drone": agents}
    assert task.max_steps(env) == MAX_CYCLES
    spec = task.action_spec(env)["drone", "action"]
    assert np.all(spec.space.low.numpy() == -1) and np.all(spec.space.high.numpy() == 1)

    td = env.reset()  # the factory's first copy is seeded 7, then reset without a seed
    obs, _ = raw.reset(seed=7)
    obs, _ = raw.reset()
    np.testing.assert_allclose(
        td["drone", "observation"].numpy(), np.stack([obs[a] for a in agents])
    )
    rng = np.random.default_rng(0)
    for _ in range(MAX_CYCLES):
        act = rng.uniform(-1, 1, size=(len(agents), 2)).astype(np.float32)
        td = env.step(td.update(TensorDict({"drone": {"action": torch.as_tensor(act)}}, [])))
        obs, rew, term, trunc, info = raw.step({a: act[k] for k, a in enumerate(agents)})
        nxt = td["next", "drone"]
        np.testing.assert_allclose(nxt["observation"].numpy(), np.stack([obs[a] for a in agents]))
        np.testing.assert_allclose(nxt["reward"].numpy()[:, 0], [rew[a] for a in agents], rtol=1e-6)
        np.testing.assert_allclose(nxt["info", "cost"].numpy(), [info[a]["cost"] for a in agents])
        for part in info[agents[0]]["cost_parts"]:
            got = nxt["info", f"cost_{part}"].numpy()
            assert list(got) == [info[a]["cost_parts"][part] for a in agents]
        assert bool(td["next", "done"]) == (any(term.values()) or any(trunc.values()))
        td = td["next"]
    assert bool(td["done"])  # truncated at max_cycles


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["mappo", "ippo", "masac"])
def test_tiny_run_writes_a_record(runs, algo):
    folder, rec = runs[algo]
    assert algo in ALGORITHMS
    assert (rec["task"], rec["level"], rec["algorithm"], rec["seed"]) == (TASK, 1, algo, 0)
    assert rec["steps"] == STEPS and rec["cpu_seconds"] > 0
    assert json.loads((folder / "run.json").read_text())["curve"] == rec["curve"]
    curve = rec["curve"]
    assert len(curve) >= 20
    assert all(set(CURVE_KEYS) <= set(p) for p in curve)
    assert [p["steps"] for p in curve] == [STEPS // 20 * (k + 1) for k in range(len(curve))]
    # every copy is truncated every MAX_CYCLES steps: the curve counts exactly those episodes
    assert sum(p["episodes"] for p in curve) == N_ENVS * (STEPS // N_ENVS // MAX_CYCLES)
    assert all(p["eval_return"] is not None for p in curve)
    assert (folder / rec["policy"]).is_file()
    m = rec["metrics"]
    assert m["episodes"] == 1 and 0 <= m["task_rate"] <= 1 and m["type_a_rate"] in (0.0, 1.0)


@pytest.mark.slow
def test_evaluation_returns_the_verifiers_verdicts(runs, tmp_path):
    from secmarl.envs.tasks import task_scenario
    from secmarl.verify import read_rollout, verify

    folder, rec = runs["mappo"]
    summary = evaluate_benchmarl(folder, episodes=2, seed=5, rollout_dir=tmp_path)
    assert [e["seed"] for e in summary["per_episode"]] == [5, 6]
    assert summary["episodes"] == 2 and summary["task"] == TASK
    scenario = task_scenario(TASK)
    for ep in summary["per_episode"]:
        rollout = read_rollout(tmp_path / f"mappo-{ep['seed']}.jsonl")
        assert rollout.x.shape[0] == MAX_CYCLES + 1
        security = scenario.task.security
        stutter = verify(rollout, scenario, security=security, semantics="stutter")
        finite = verify(rollout, scenario, security=security, semantics="finite", laps=2)
        assert ep["type_a"] == (stutter.type_a.verdict in ("secure", "not_checked"))
        assert ep["type_b"] == (stutter.type_b.verdict in ("secure", "not_checked"))
        assert ep["task"] == bool(finite.finite.task)


@pytest.mark.slow
def test_policy_acts_like_the_benchmarl_module(runs):
    """The adapter's actions on raw observations equal the module's on TorchRL's tensordict."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from secmarl.rl.marl.task import make_task

    folder, rec = runs["ippo"]
    policy = BenchMARLPolicy.load(folder)
    env = make_task(TASK, max_cycles=MAX_CYCLES).get_env_fun(1, True, 3, "cpu")()
    td = env.reset()
    raw = make_env(TASK, max_cycles=MAX_CYCLES)
    raw.reset(seed=3)
    obs, infos = raw.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        expected = policy.module(td.clone())["drone", "action"].detach().numpy()
    actions = policy(obs, infos)
    got = np.stack([actions[a] for a in raw.possible_agents])
    np.testing.assert_allclose(got, expected, rtol=1e-6)
    assert np.all(np.abs(got) <= 1)
    np.testing.assert_array_equal(
        got, np.stack([policy(obs, infos)[a] for a in raw.possible_agents])
    )


def _curve_values(rec: dict) -> list:
    return [p[k] for p in rec["curve"] for k in CURVE_KEYS]


def _close(a: list, b: list, rel: float) -> bool:
    return all(
        x == y if x is None or y is None else y == pytest.approx(x, rel=rel, abs=1e-5)
        for x, y in zip(a, b, strict=True)
    )


@pytest.mark.slow
def test_same_seed_same_run(runs, tmp_path):
    """Same seed: the same curve up to float32 round-off (BLAS kernels are not bitwise
    reproducible across runs in one process); another seed: a different curve."""
    folder, rec = runs["mappo"]
    again = train_benchmarl(TASK, "mappo", 0, STEPS, tmp_path / "again", **FAST)
    other = train_benchmarl(TASK, "mappo", 1, STEPS, tmp_path / "other", **FAST)
    assert _close(_curve_values(rec), _curve_values(again), rel=1e-4)
    assert again["metrics"]["return"] == pytest.approx(rec["metrics"]["return"], rel=1e-4)
    assert not _close(_curve_values(rec), _curve_values(other), rel=1e-2)


def test_bad_inputs_name_the_field(tmp_path):
    from secmarl.errors import InputError

    with pytest.raises(InputError, match="algorithm"):
        train_benchmarl(TASK, "qmix", 0, STEPS, tmp_path, **FAST)
    with pytest.raises(InputError, match="steps"):
        train_benchmarl(TASK, "mappo", 0, 10, tmp_path, **FAST)
    with pytest.raises(InputError, match="task"):
        train_benchmarl("SecureDrones-L9-v0", "mappo", 0, STEPS, tmp_path, **FAST)
    with pytest.raises(InputError, match="experiment"):
        train_benchmarl(TASK, "mappo", 0, STEPS, tmp_path, **{**FAST, "experiment": {"nope": 1}})


def test_cli_benchmarl_engine_checks_its_inputs(tmp_path, capsys):
    from secmarl.cli import main

    out = str(tmp_path / "r")
    assert (
        main(
            [
                "rl",
                "train",
                "--engine",
                "benchmarl",
                "--algo",
                "mappo",
                "--steps",
                "8",
                "--out",
                out,
            ]
        )
        == 2
    )
    assert "--task" in capsys.readouterr().err
    argv = ["rl", "train", "--engine", "benchmarl", "--task", TASK, "--steps", "8", "--out", out]
    assert main(argv) == 2  # --algo ppo is an SB3 algorithm
    err = capsys.readouterr().err
    assert "--algo" in err and "mappo" in err and "Traceback" not in err

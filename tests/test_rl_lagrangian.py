"""PPO-Lagrangian (secmarl.rl.lagrangian): the dual update, the cost, the penalised reward.

Oracles: the projected dual-ascent rule recomputed by hand on scripted episode costs;
Definitions 5 and 6 read off hand-made infos for the fallback cost; the wrapper's reward against
the inner environment's reward and cost of the same step.
"""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from secmarl.rl.lagrangian import CostLagrangianWrapper, DualAscent, step_cost


def test_dual_ascent_moves_lambda_with_the_cost_against_the_limit():
    dual = DualAscent(cost_limit=2.0, lr=0.1)
    lam = 0.0
    script = [[5.0, 7.0], [10.0], [0.0, 0.0, 0.0], [2.0], [], [0.0], [0.0], [0.0] * 4, [30.0]]
    for costs in script:
        before = dual.lam
        after = dual.update(costs)
        if costs:
            lam = max(0.0, lam + 0.1 * (sum(costs) / len(costs) - 2.0))
            mean = sum(costs) / len(costs)
            if mean > 2.0:
                assert after > before
            elif mean < 2.0:
                assert after < before or after == before == 0.0
            else:
                assert after == before
        else:
            assert after == before
        assert after == pytest.approx(lam)
        assert after >= 0.0
    # projected at 0: a long run under the limit stays at 0, not below
    dual = DualAscent(cost_limit=1.0, lr=1.0)
    for _ in range(5):
        assert dual.update([0.0]) == 0.0
    assert [h[0] for h in dual.history] == [0.0] * 5


def test_dual_ascent_refuses_bad_settings():
    for kw in ({"cost_limit": -1.0}, {"lr": float("nan")}, {"lam": -0.5}):
        with pytest.raises(ValueError):
            DualAscent(**kw)


def _info(a_ok=True, b_ok=True, labels=()):
    return {"intruder": {"type_a_ok": a_ok, "type_b_ok": b_ok}, "labels": list(labels)}


def test_fallback_cost_reads_the_monitor_flags():
    prev = {"d1": _info(), "d2": _info()}
    now = {"d1": _info(a_ok=False, b_ok=False), "d2": _info(labels=["obs"])}
    cost, parts = step_cost(now, prev)
    assert parts == {"type_a": 1.0, "type_b": 1.0, "obstacle": 1.0}
    assert cost == 3.0
    # Type-A is charged once: at the step the copy set becomes empty, not after
    cost, parts = step_cost({"d1": _info(a_ok=False), "d2": _info()}, now)
    assert parts["type_a"] == 0.0 and cost == 0.0


def test_env_cost_channel_is_used_when_present():
    infos = {"d1": {**_info(b_ok=False), "cost": 0.5}, "d2": {**_info(), "cost": 2.0}}
    assert step_cost(infos, None) == (2.5, {"env": 2.5})


sb3 = pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None, reason="stable-baselines3 missing"
)


@sb3
def test_wrapper_subtracts_lambda_times_cost():
    from secmarl.rl.factory import EnvConfig, make_centralized_env

    inner = make_centralized_env(EnvConfig(max_cycles=30))
    env = CostLagrangianWrapper(make_centralized_env(EnvConfig(max_cycles=30)), DualAscent(lam=2.0))
    env.reset(seed=3)
    inner.reset(seed=3)
    rng = np.random.default_rng(0)
    total = 0.0
    for _ in range(30):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        _, r_in, *_ = inner.step(a)
        _, r, term, trunc, info = env.step(a)
        assert info["reward"] == pytest.approx(r_in)
        assert r == pytest.approx(r_in - 2.0 * info["cost"])
        total += info["cost"]
        if term or trunc:
            break
    assert env.episode_costs == [pytest.approx(total)]


@sb3
def test_tiny_training_run(tmp_path):
    from secmarl.rl.factory import EnvConfig
    from secmarl.rl.lagrangian import train_ppo_cost

    cfg = EnvConfig(max_cycles=64)
    rec = train_ppo_cost(
        cfg, steps=128, seed=0, out=tmp_path, curve_points=2, lambda_lr=0.5, progress_bar=False
    )
    saved = json.loads((tmp_path / "train.json").read_text())
    assert (tmp_path / "model.zip").is_file()
    assert saved["lagrangian"]["enabled"] and saved["steps"] == 128
    assert len(saved["curve"]) >= 2 and saved["curve"][0]["steps"] == 0
    # lambda follows the rule on the recorded per-rollout mean costs
    lam = 0.0
    for row in rec["dual"]:
        if row["cost"] == row["cost"]:  # a rollout in which an episode ended
            lam = max(0.0, lam + 0.5 * (row["cost"] - 1.0))
        assert row["lambda"] == pytest.approx(lam)
    plain = train_ppo_cost(
        cfg,
        steps=128,
        seed=0,
        out=tmp_path / "p",
        lagrangian=False,
        curve_points=0,
        progress_bar=False,
    )
    assert all(row["lambda"] == 0.0 for row in plain["dual"])

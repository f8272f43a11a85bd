"""Parameter sharing (SuperSuit + SB3) and decentralized policies scored by ``rl eval``.

Oracles: the documented seed pitfall is reproduced (and absent with the wrapper); two models
built with the same seed learn the same parameters; a shared model and the same model given
per agent score identically; a ``module:callable`` wrapping the random policy scores exactly
like ``--policy random``.
"""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
ss = pytest.importorskip("supersuit", reason="supersuit (rl extra) is not installed")

from secmarl.cli import main  # noqa: E402
from secmarl.rl.factory import EnvConfig, make_parallel_env  # noqa: E402
from secmarl.rl.shared import make_shared_vec_env, train_shared  # noqa: E402

CFG = EnvConfig(max_cycles=40)


def test_the_usual_recipe_crashes_on_seed_and_ours_does_not():
    from stable_baselines3 import PPO

    venv = ss.pettingzoo_env_to_vec_env_v1(ss.agent_indicator_v0(make_parallel_env(CFG)))
    venv = ss.concat_vec_envs_v1(venv, 1, num_cpus=0, base_class="stable_baselines3")
    with pytest.raises(AttributeError, match="seed"):
        PPO("MlpPolicy", venv, seed=0, n_steps=32, batch_size=32)
    params = []
    for _ in range(2):
        model = PPO("MlpPolicy", make_shared_vec_env(CFG), seed=0, n_steps=32, n_epochs=1)
        model.learn(32)
        params.append(
            np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()])
        )
    assert np.array_equal(params[0], params[1])  # the seed reached every generator


@pytest.fixture(scope="module")
def shared_model(tmp_path_factory):
    out = tmp_path_factory.mktemp("shared")
    return train_shared(CFG, steps=64, seed=0, out=out, hyperparameters={"n_steps": 32})


def _eval(capsys, *policies):
    argv = ["rl", "eval", "--episodes", "2", "--max-cycles", "40", "--json"]
    for p in policies:
        argv += ["--policy", p]
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)["policies"]


def _strip(rec):
    return {k: v for k, v in rec.items() if k not in ("invalid_runs",)}


def test_shared_and_per_agent_models_score_the_same(shared_model, capsys):
    agents = make_parallel_env(CFG).possible_agents
    per = "per-agent:" + ",".join(f"{a}={shared_model}" for a in agents)
    out = _eval(capsys, f"shared:{shared_model}", per)
    a, b = out.values()
    assert a["episodes"] == 2 and _strip(a) == _strip(b)
    record = json.loads((shared_model.parent / "train.json").read_text())
    assert record["controller"] == "shared" and record["agent_indicator"]


def test_module_callable_policies(tmp_path, monkeypatch, capsys):
    (tmp_path / "my_policies.py").write_text(
        textwrap.dedent(
            """
            import numpy as np
            from secmarl.rl.policies import RandomPolicy

            def make_random(env):
                return RandomPolicy({a: env.action_space(a) for a in env.possible_agents})

            def hover(agent, observation):
                return np.zeros(2)
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    out = _eval(capsys, "random", "my_policies:make_random", "my_policies:hover")
    assert _strip(out["random"]) == _strip(out["make_random"])
    assert out["hover"]["episodes"] == 2 and out["hover"]["energy"] == 0.0


def test_bad_specs_exit_2(capsys):
    assert main(["rl", "eval", "--episodes", "1", "--policy", "shared:/nope.zip"]) == 2
    assert "no such model file" in capsys.readouterr().err
    assert main(["rl", "eval", "--episodes", "1", "--policy", "no_such_mod:f"]) == 2
    assert "cannot import" in capsys.readouterr().err

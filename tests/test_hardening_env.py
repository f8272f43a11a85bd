"""Hostile input to the environment and to ``rl`` (issue 26): clear project errors, no casts.

On the old code ``reset(seed=-1 | 1.5 | "x")`` raised gymnasium's bare ``Error``; an action with a
Python integer beyond the float range raised ``OverflowError``, a string action was parsed and a
complex array cast with a ``ComplexWarning``; the AEC form stopped on a bare ``AssertionError``
for a NaN or wrong-shape action; ``reset(options={"x": ...})`` took states outside the workspace
and of the wrong shape; intruder guesses ``2**70`` overflowed and ``0.5``, complex numbers and
strings were cast.  ``rl eval --policy builtins:eval`` (or ``os:system``) called the named
function with the environment, and ``--rollouts /proc/x`` died with ``FileNotFoundError``.
"""

from __future__ import annotations

import textwrap
import warnings

import numpy as np
import pytest

from secmarl.cli import main
from secmarl.envs import secure_drones_v0
from secmarl.errors import InputError


@pytest.fixture(autouse=True)
def _warnings_are_errors():
    """A cast with a warning (ComplexWarning, overflow) fails the test instead of passing."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*agents to be named.*")
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        yield


@pytest.fixture(scope="module")
def env():
    return secure_drones_v0.parallel_env()


# ----------------------------------------------------------------------------------------------
# seeds


BAD_SEEDS = [-1, 1.5, "x", True, np.float64(2.0), [1], 10**30 * -1]


@pytest.mark.parametrize("seed", BAD_SEEDS, ids=repr)
def test_reset_refuses_bad_seeds(env, seed):
    with pytest.raises(InputError) as e:
        env.reset(seed=seed)
    assert e.value.field == "seed" and "integer >= 0" in str(e.value)


def test_good_seeds_still_work(env):
    a, _ = env.reset(seed=np.int64(3))
    b, _ = env.reset(seed=3)
    for agent in a:
        np.testing.assert_array_equal(a[agent], b[agent])
    env.reset(seed=None)
    env.reset(seed=2**70)  # any integer >= 0 seeds numpy's generator


@pytest.mark.parametrize("seed", [-1, 1.5, "x"], ids=repr)
def test_seed_is_checked_in_the_aec_form_the_game_and_the_intruder_trainer(seed):
    from secmarl.rl.intruder import IntruderTrainingEnv

    game = secure_drones_v0.parallel_env(intruder="agent")
    trainer = IntruderTrainingEnv("two_drones", "random", max_cycles=5)
    for reset in (secure_drones_v0.env().reset, game.reset, trainer.reset):
        with pytest.raises(InputError) as e:
            reset(seed=seed)
        assert e.value.field == "seed"


# ----------------------------------------------------------------------------------------------
# actions


BAD_ACTIONS = {
    "huge_int": 10**400,
    "huge_int_in_list": [10**400, 0],
    "complex_array": np.array([1 + 2j, 0]),
    "complex_list": [1 + 0j, 0],
    "string": "xy",
    "strings": ["1", "2"],
    "bools": [True, False],
    "three": [0.0, 0.0, 0.0],
    "column": [[0.0], [0.0]],
    "dict": {"u": 1},
    "nan": np.array([np.nan, 0.0]),
    "inf": [np.inf, 0.0],
    "ragged": [[1.0, 2.0], [3.0]],
    "none": None,
}


@pytest.mark.parametrize("action", BAD_ACTIONS.values(), ids=BAD_ACTIONS.keys())
def test_parallel_actions_are_refused_not_cast(env, action):
    env.reset(seed=0)
    x = env.x.copy()
    with pytest.raises(InputError, match="drone_1") as e:
        env.step({"drone_1": action, "drone_2": np.zeros(2)})
    assert e.value.field == "actions" and len(str(e.value)) < 400
    np.testing.assert_array_equal(env.x, x)  # nothing moved


@pytest.mark.parametrize("actions", [None, [0.0, 0.0], "drone_1"], ids=repr)
def test_actions_must_be_a_dict(env, actions):
    game = secure_drones_v0.parallel_env(intruder="agent", max_cycles=5)
    for e in (env, game):
        e.reset(seed=0)
        with pytest.raises(InputError) as err:
            e.step(actions)
        assert err.value.field == "actions" and "dict" in str(err.value)


def test_integer_and_float_actions_are_still_numbers(env):
    env.reset(seed=0)
    for action in ([1, -1], np.array([1, 2], np.int8), np.float32([0.5, 0.5]), [[0.1, 0.2]]):
        env.step({"drone_1": action, "drone_2": [0.0, 0.0]})


@pytest.mark.parametrize(
    "action",
    [np.array([np.nan, 0.0], np.float32), np.zeros(3, np.float32), ["1", "2"], np.array([1j, 0])],
    ids=["nan", "shape", "strings", "complex"],
)
def test_aec_form_refuses_bad_actions_with_an_input_error(action):
    aec = secure_drones_v0.env()
    aec.reset(seed=0)
    agent = aec.agent_selection
    with pytest.raises(InputError, match=agent) as e:
        aec.step(action)
    assert e.value.field == "action"
    aec.step(np.zeros(2, np.float32))  # the env still works


def test_aec_form_finished_agent_takes_none_only():
    aec = secure_drones_v0.env(max_cycles=1)
    aec.reset(seed=0)
    for _ in aec.agents:
        aec.step(np.zeros(2, np.float32))
    agent = aec.agent_selection
    assert aec.truncations[agent]
    with pytest.raises(InputError, match="None"):
        aec.step(np.zeros(2, np.float32))
    aec.step(None)


# ----------------------------------------------------------------------------------------------
# reset options


BAD_OPTIONS = {
    "outside": ({"x": {"drone_1": [100.0, 100.0]}}, "options.x.drone_1", "outside the workspace"),
    "shape": ({"x": {"drone_1": [1.0, 1.0, 1.0]}}, "options.x.drone_1", "2 numbers"),
    "nested_shape": ({"x": {"drone_1": [[1.0], [1.0]]}}, "options.x.drone_1", "shape"),
    "strings": ({"x": {"drone_1": ["1", "1"]}}, "options.x.drone_1", "strings"),
    "nan": ({"x": {"drone_1": [np.nan, 1.0]}}, "options.x.drone_1", "finite"),
    "huge": ({"x": {"drone_1": [10**400, 1]}}, "options.x.drone_1", "float range"),
    "x_not_a_map": ({"x": [1.0, 1.0]}, "options.x", "map agents"),
    "unknown_agent": ({"x": {"drone_9": [1.0, 1.0]}}, "options.x", "unknown agent"),
    "unknown_region": ({"initial": {"drone_1": "nowhere"}}, "options.initial.drone_1", "region"),
    "region_not_a_name": ({"initial": {"drone_1": 4}}, "options.initial.drone_1", "region"),
    "initial_not_a_map": ({"initial": "q4"}, "options.initial", "map agents"),
    "both": ({"x": {"drone_1": [1.5, 1.0]}, "initial": {"drone_1": "q4"}}, "options", "both"),
    "not_a_dict": ("x", "options", "dict"),
}


@pytest.mark.parametrize("options,field,words", BAD_OPTIONS.values(), ids=BAD_OPTIONS.keys())
def test_reset_options_are_checked(env, options, field, words):
    env.reset(seed=0)
    x, agents = env.x.copy(), list(env.agents)
    with pytest.raises(InputError) as e:
        env.reset(seed=1, options=options)
    assert e.value.field == field and words in str(e.value), str(e.value)
    np.testing.assert_array_equal(env.x, x)  # a refused reset changes nothing
    assert env.agents == agents


def test_reset_options_good_forms(env):
    sc = env.scenario
    start = [1.5, 1.0]
    env.reset(seed=0, options={"x": {"drone_1": start}, "initial": {"drone_2": "q4"}})
    assert env.x[0].tolist() == start
    env.reset(seed=0, options={"x": {sc.agents[0].name: np.array(start)}})  # scenario name
    assert env.x[0].tolist() == start
    env.reset(seed=0, options={"whatever": 1})  # PettingZoo's API test passes such keys


# ----------------------------------------------------------------------------------------------
# intruder guesses


BAD_GUESSES = {
    "huge": [2**70, 0],
    "huge_object": np.array([2**70, 0], dtype=object),
    "half": [0.5, 0],
    "float_one": np.array([1.0, 0.0]),
    "complex": [1 + 0j, 0],
    "strings": ["1", "0"],
    "bools": np.array([True, False]),
    "out_of_space": np.array([5, 0]),
    "negative": [-1, 0],
    "shape": [1, 0, 0],
    "uint64": np.array([1, 0], dtype=np.uint64),
}


@pytest.mark.parametrize("guess", BAD_GUESSES.values(), ids=BAD_GUESSES.keys())
def test_intruder_guesses_are_integers_of_the_space(guess):
    game = secure_drones_v0.parallel_env(intruder="agent", max_cycles=5)
    game.reset(seed=0)
    drones = {a: np.zeros(2) for a in game.drones}
    with pytest.raises(InputError, match="intruder_0") as e:
        game.step({**drones, "intruder_0": guess})
    assert e.value.field == "actions" and len(str(e.value)) < 400
    game.step({**drones, "intruder_0": [1, 0]})  # a list of ints is a guess


@pytest.mark.parametrize("guess", [[0.5, 0], [2**70, 0], ["1", "0"]], ids=repr)
def test_intruder_trainer_does_not_cast_guesses(guess):
    from secmarl.rl.intruder import IntruderTrainingEnv

    trainer = IntruderTrainingEnv("two_drones", "random", max_cycles=5)
    trainer.reset(seed=0)
    with pytest.raises(InputError, match="intruder_0"):
        trainer.step(guess)
    trainer.step(np.array([0, 1]))


def test_intruder_wrapper_penalty_is_a_number():
    from secmarl.envs.intruder import IntruderObservationWrapper

    for bad in ("x", -1.0, float("nan"), True):
        with pytest.raises(InputError) as e:
            IntruderObservationWrapper(secure_drones_v0.parallel_env(), security_penalty=bad)
        assert e.value.field == "security_penalty"


# ----------------------------------------------------------------------------------------------
# rl eval: policy specs and --rollouts


@pytest.fixture
def no_episodes(monkeypatch):
    """Fail the test if any episode runs: the checks must come before the work."""
    import secmarl.rl.compare_scores as cs

    def forbidden(*a, **k):
        raise AssertionError("episodes ran before the bad input was refused")

    monkeypatch.setattr(cs, "evaluate_specs", forbidden)


def _eval(capsys, *argv):
    code = main(["rl", "eval", "--episodes", "1", *argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


@pytest.mark.parametrize("spec", ["builtins:eval", "os:system", "subprocess:call", "shutil:rmtree"])
def test_standard_library_callables_are_refused(capsys, no_episodes, spec):
    code, err = _eval(capsys, "--policy", "reference", "--policy", spec)
    assert code == 2 and spec in err and "standard library" in err and "--policy" in err
    assert len(err.strip().splitlines()) == 1


def test_non_policies_are_refused_before_anything_is_called(tmp_path, monkeypatch, capsys):
    (tmp_path / "hostile_policies.py").write_text(
        textwrap.dedent(
            """
            import numpy
            CALLS = []

            class NoCall:
                def __init__(self, env):
                    CALLS.append("NoCall")

            class BadCall:
                def __init__(self, env):
                    CALLS.append("BadCall")
                def __call__(self, observations):
                    return {}

            class TwoArgs:
                def __init__(self, env, other):
                    CALLS.append("TwoArgs")
                def __call__(self, observations, infos):
                    return {}

            def three(a, b, c):
                CALLS.append("three")

            def varargs(*args):
                CALLS.append("varargs")

            def returns_int(env):
                return 42

            def raises(env):
                raise TypeError("broken factory")

            NUMBER = 3
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib

    mod = importlib.import_module("hostile_policies")
    cases = {
        "NoCall": "no __call__",
        "BadCall": "(observations, infos)",
        "TwoArgs": "constructor",
        "three": "neither factory(env) nor act(agent, observation)",
        "varargs": "neither factory(env)",
        "numpy": "a module numpy",
        "NUMBER": "a int",
        "returns_int": "returned a int",
        "raises": "raised TypeError: broken factory",
    }
    for attr, words in cases.items():
        code, err = _eval(capsys, "--policy", f"hostile_policies:{attr}")
        assert code == 2 and f"hostile_policies:{attr}" in err and words in err, (attr, err)
    assert mod.CALLS == []  # nothing was constructed or called


def test_help_documents_the_policy_forms(capsys):
    with pytest.raises(SystemExit):
        main(["rl", "eval", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for words in ("__call__(observations, infos)", "factory(env)", "act(agent, observation)"):
        assert words in text
    assert "standard library" in text and "--rollouts" in text


def test_rollouts_folder_is_checked_before_the_work(tmp_path, capsys, no_episodes):
    code, err = _eval(capsys, "--policy", "random", "--rollouts", "/proc/x")
    assert code == 2 and "/proc/x" in err and "--rollouts" in err and "cannot create" in err
    f = tmp_path / "file"
    f.write_text("keep")
    code, err = _eval(capsys, "--policy", "random", "--rollouts", str(f))
    assert code == 2 and "not a folder" in err and f.read_text() == "keep"

"""Hostile input at every public Python surface (issue 26): project errors only.

Library users pass wrong types too.  hypothesis draws hostile values (huge and subnormal
numbers, NaN, complex, bytes, strings, containers, None) into each public function's
arguments; the contract is that each call either succeeds or raises one of secmarl's own errors
(:class:`secmarl.errors.SecmarlError`, whose input errors subclass ``ValueError`` /
``TypeError``), never an exception from deep inside (``AttributeError``, ``IndexError``,
``OverflowError``, ``RecursionError``, a bare ``TypeError`` ...).  Fixed seed
(``derandomize``) and a short default budget; ``SECMARL_FUZZ_EXAMPLES=500`` runs longer.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from secmarl.errors import SecmarlError

FUZZ = settings(
    max_examples=int(os.environ.get("SECMARL_FUZZ_EXAMPLES", "25")),
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**80), max_value=2**80),
    st.sampled_from([2**70, -(2**70), 10**400, 0, -1, 1]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([5e-324, 1e-308, -0.0, math.nan, math.inf]),
    st.complex_numbers(max_magnitude=1e6),
    st.text(max_size=12),
    st.sampled_from(["", "x", "0.5", "G F (", "a" * 5000, "two_drones", "AB"]),
    st.binary(max_size=12),
)
HOSTILE = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.text(max_size=4), inner, max_size=3),
        st.tuples(inner, inner),
    ),
    max_leaves=6,
)


def _only_project_errors(call, *args, **kwargs):
    try:
        return call(*args, **kwargs)
    except SecmarlError:
        return None


@pytest.fixture(scope="module")
def example1():
    from secmarl.scenario import load_scenario

    return load_scenario("example1")


@FUZZ
@given(value=HOSTILE)
def test_load_scenario(value):
    from secmarl.scenario import load_scenario, loads_scenario

    if isinstance(value, str) and value == "two_drones":
        return  # a valid packaged name
    _only_project_errors(load_scenario, value)
    _only_project_errors(loads_scenario, value)


@FUZZ
@given(value=HOSTILE)
def test_parse_and_translate(value):
    from secmarl.ltl import parse, translate

    _only_project_errors(parse, value)
    if not isinstance(value, str) or len(value) < 200:
        _only_project_errors(translate, value)


@FUZZ
@given(
    name=st.sampled_from(
        [
            "security",
            "algorithm",
            "wts",
            "automaton",
            "beta",
            "objective",
            "copies",
            "ltl",
            "crossing",
            "kernel",
            "diagnose",
        ]
    ),
    value=HOSTILE,
)
def test_plan_keywords(example1, name, value):
    from secmarl.plan import plan

    if name == "ltl" and isinstance(value, str) and len(value) > 100:
        value = value[:100]
    _only_project_errors(plan, example1, **{name: value})


@FUZZ
@given(scenario=HOSTILE)
def test_plan_scenario_argument(scenario):
    from secmarl.plan import plan

    if isinstance(scenario, str) and scenario == "two_drones":
        return
    _only_project_errors(plan, scenario)


@FUZZ
@given(log=HOSTILE, security=HOSTILE)
def test_verify(example1, log, security):
    from secmarl.verify import verify

    _only_project_errors(verify, log, example1)
    _only_project_errors(verify, {"q": [[0, 0]], "loop": 0}, example1, security=security)


@FUZZ
@given(
    field=st.sampled_from(["q", "t", "loop", "kind", "x"]),
    value=HOSTILE,
)
def test_verify_in_memory_rollouts(example1, field, value):
    from secmarl.verify import verify

    log = {"q": [[0, 0], [1, 0]], "t": [0.0, 1.0], "loop": 0, "kind": "lasso"}
    log[field] = value
    _only_project_errors(verify, log, example1)


@pytest.fixture(scope="module")
def env():
    from secmarl.envs import secure_drones_v0

    e = secure_drones_v0.parallel_env(max_cycles=5)
    yield e
    e.close()


@FUZZ
@given(seed=HOSTILE)
def test_env_reset_seed(env, seed):
    _only_project_errors(env.reset, seed=seed)


@FUZZ
@given(options=HOSTILE)
def test_env_reset_options(env, options):
    _only_project_errors(env.reset, seed=0, options=options)


@FUZZ
@given(action=HOSTILE, which=st.integers(min_value=0, max_value=2))
def test_env_step_actions(env, action, which):
    env.reset(seed=0)
    agents = list(env.agents)
    if which == 0:
        actions = dict.fromkeys(agents, action)
    elif which == 1:
        actions = {agents[0]: np.zeros(env.action_space(agents[0]).shape, np.float32)}
        actions[agents[-1]] = action
    else:
        actions = action
    _only_project_errors(env.step, actions)


@pytest.fixture(scope="module")
def game():
    from secmarl.envs import secure_drones_v0
    from secmarl.envs.security_game import SecurityGameWrapper

    g = SecurityGameWrapper(secure_drones_v0.parallel_env(max_cycles=3), intruder="agent")
    yield g
    g.close()


@FUZZ
@given(guess=HOSTILE)
def test_intruder_guesses(game, guess):
    game.reset(seed=0)
    actions = {a: game.action_space(a).sample() for a in game.agents}
    intruder = [a for a in game.agents if a.startswith("intruder")][0]
    actions[intruder] = guess
    _only_project_errors(game.step, actions)

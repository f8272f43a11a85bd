"""Parameter sharing with SuperSuit and SB3, and decentralized policies ``rl eval`` can score.

**The recipe.**  One SB3 policy acts for every drone on that drone's own observation, with a
one-hot agent indicator appended so that the shared network can tell the roles apart (the task
``scan_1 ... transmit_2`` gives the drones different jobs)::

    import supersuit as ss
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    env = make_parallel_env(EnvConfig())               # secmarl.rl.factory
    env = ss.agent_indicator_v0(env)                   # obs (d,) -> (d + n_agents,)
    venv = ss.pettingzoo_env_to_vec_env_v1(env)        # one vector slot per drone
    venv = ss.concat_vec_envs_v1(venv, 1, num_cpus=0)  # gymnasium-style ConcatVecEnv
    venv = SeededSB3VecEnv(venv)                       # <- the fix for the seed pitfall
    model = PPO("MlpPolicy", venv, seed=0)             # works; without the wrapper: crash

**The seed pitfall.**  ``concat_vec_envs_v1(..., base_class="stable_baselines3")``, the usual
recipe, returns SuperSuit's ``SB3VecEnvWrapper``; SB3 calls ``env.seed(seed)`` when the model is
built with ``seed=...``, which is forwarded to ``ConcatVecEnv``, which has no ``seed``:
``AttributeError: 'ConcatVecEnv' object has no attribute 'seed'``.  The wrapper's ``reset`` also
drops the seed.  :class:`SeededSB3VecEnv` stores the seed and passes it to the next ``reset``
(SuperSuit seeds vector slot ``i`` with ``seed + i``).  Without it, leave ``seed`` out of the
constructor and call ``set_random_seed(s)`` and ``venv.reset(seed=s)`` yourself.

**Decentralized evaluation.**  :class:`DecentralizedSB3Policy` acts with one SB3 model per
drone or one shared model for all (``secmarl rl eval --policy shared:MODEL.zip`` and
``--policy per-agent:drone_1=A.zip,drone_2=B.zip``); the agent indicator is appended when the
model's observation is the drone's plus one slot per drone.  :func:`callable_policy` loads
``--policy module:callable``: a class (or factory) called with the parallel environment that
returns a policy (``actions = policy(observations, infos)``, optional ``reset(seed)``), or a
per-drone function ``act(agent, observation) -> input``.  :func:`resolve_callable` checks the
object's type and call signature before anything is called (:data:`CALLABLE_FORMS`): a
built-in (``builtins:eval``), the standard library (``os:system``) or a signature that fits no
form is refused with what was found.

The environment's inputs are raw (the scenario's input box, ``[-3, 3]^2`` in the case study);
a shared model trained by :func:`train_shared` acts in those units.
"""

from __future__ import annotations

import importlib
import inspect
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from secmarl.errors import InputError

__all__ = [
    "SeededSB3VecEnv",
    "make_shared_vec_env",
    "train_shared",
    "DecentralizedSB3Policy",
    "callable_policy",
    "resolve_callable",
    "CALLABLE_FORMS",
    "AgentFunctionPolicy",
]


def _sb3_vec_wrapper() -> type:
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class _Seeded(VecEnvWrapper):
        """SB3 view of SuperSuit's ``ConcatVecEnv`` that honours ``seed`` (see module doc)."""

        def __init__(self, venv: Any) -> None:
            self.venv = venv
            self.num_envs = venv.num_envs
            self.observation_space = venv.observation_space
            self.action_space = venv.action_space
            self.render_mode = getattr(venv, "render_mode", None)
            self.reset_infos: list[Any] = []
            self._seed: int | None = None

        def seed(self, seed: int | None = None) -> list[int | None]:
            self._seed = seed
            return [None if seed is None else seed + i for i in range(self.num_envs)]

        def reset(self) -> np.ndarray:
            obs, self.reset_infos = self.venv.reset(seed=self._seed)
            self._seed = None  # the next episodes continue the slots' generators
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            self.venv.step_async(actions)

        def step_wait(self):
            obs, rewards, terms, truncs, infos = self.venv.step_wait()
            dones = np.array([bool(t) or bool(u) for t, u in zip(terms, truncs, strict=True)])
            for k, info in enumerate(infos):  # SB3 bootstraps truncated episodes from this flag
                if truncs[k] and not terms[k]:
                    info["TimeLimit.truncated"] = True
            return obs, np.asarray(rewards, dtype=np.float32), dones, list(infos)

        def close(self) -> None:
            self.venv.close()

        def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
            return [False] * self.num_envs

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            if attr_name == "render_mode":
                return [self.render_mode] * self.num_envs
            return [getattr(self.venv, attr_name, None)] * self.num_envs

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            setattr(self.venv, attr_name, value)

        def env_method(self, method_name: str, *args: Any, indices: Any = None, **kw: Any):
            return [getattr(self.venv, method_name)(*args, **kw)] * self.num_envs

        def getattr_recursive(self, name: str) -> Any:
            raise AttributeError(name)

        def getattr_depth_check(self, name: str, already_found: bool) -> None:
            return None

    return _Seeded


def SeededSB3VecEnv(venv: Any) -> Any:  # noqa: N802 (reads as a class in the recipe)
    """Wrap a gymnasium-style SuperSuit ``ConcatVecEnv`` for SB3 with working ``seed``."""
    return _sb3_vec_wrapper()(venv)


def make_shared_vec_env(config: Any, n_envs: int = 1, *, agent_indicator: bool = True) -> Any:
    """The recipe of the module docstring: an SB3 ``VecEnv`` with one slot per drone and copy.

    Parameters
    ----------
    config : EnvConfig
        The environment (:mod:`secmarl.rl.factory`).
    n_envs
        Environment copies (``n_envs * n_agents`` vector slots), run in this process.
    agent_indicator
        Append the one-hot agent indicator to each drone's observation.

    Raises
    ------
    BackendUnavailableError
        If SuperSuit or stable-baselines3 is missing (``pip install 'secmarl[rl]'``).
    """
    from secmarl.errors import BackendUnavailableError
    from secmarl.rl._deps import require_sb3
    from secmarl.rl.factory import make_parallel_env

    require_sb3()
    try:
        import supersuit as ss
    except ImportError as err:
        raise BackendUnavailableError(
            "supersuit is not installed; install the RL extra: pip install 'secmarl[rl]'"
        ) from err
    env = make_parallel_env(config)
    if agent_indicator:
        env = ss.agent_indicator_v0(env)
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    venv = ss.concat_vec_envs_v1(venv, int(n_envs), num_cpus=0, base_class="gymnasium")
    return SeededSB3VecEnv(venv)


def train_shared(
    config: Any,
    *,
    steps: int,
    seed: int = 0,
    out: str | Path = "rl_runs/ppo_shared",
    n_envs: int = 1,
    hyperparameters: Mapping[str, Any] | None = None,
) -> Path:
    """Train one PPO policy shared by all drones; writes ``model.zip`` and ``train.json``.

    ``steps`` counts vector steps of all slots (each drone's step is one sample).  Returns the
    model path; ``secmarl rl eval --policy shared:<path>`` scores it.
    """
    import json

    from secmarl.rl._deps import require_sb3, require_torch
    from secmarl.rl.algos import default_hyperparameters
    from secmarl.util.atomic import atomic_path

    sb3 = require_sb3()
    torch = require_torch()
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    venv = make_shared_vec_env(config, n_envs)
    params = default_hyperparameters("ppo", steps)
    params.update(dict(hyperparameters or {}))
    model = sb3.PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **params)
    started = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - started
    path = out_dir / "model.zip"
    with atomic_path(path, suffix=".zip") as tmp:
        model.save(str(tmp))
    venv.close()
    record = {
        "format": "secmarl.rl-train/1",
        "label": "ppo-shared",
        "algo": "ppo",
        "steps": int(steps),
        "seed": int(seed),
        "controller": "shared",
        "agent_indicator": True,
        "env": config.to_dict(),
        "hyperparameters": params,
        "seconds": round(seconds, 3),
        "torch_threads": int(torch.get_num_threads()),
        "versions": {"stable_baselines3": sb3.__version__, "torch": torch.__version__},
        "model": path.name,
    }
    with atomic_path(out_dir / "train.json") as tmp:
        tmp.write_text(json.dumps(record, indent=2) + "\n")
    return path


class DecentralizedSB3Policy:
    """SB3 models acting per drone on the drone's own observation.

    Parameters
    ----------
    models : mapping of agent name to SB3 model
        One model per drone (the same object for a shared policy).
    parallel_env
        The evaluation environment (observation sizes, agent order).
    name
        Label in tables.
    """

    def __init__(self, models: Mapping[str, Any], parallel_env: Any, *, name: str) -> None:
        self.name = name
        self.agents = tuple(parallel_env.possible_agents)
        missing = [a for a in self.agents if a not in models]
        if missing:
            raise InputError(f"no model for {missing}", field="policy")
        self.models = dict(models)
        self._indicator: dict[str, np.ndarray | None] = {}
        for k, a in enumerate(self.agents):
            d = int(np.prod(parallel_env.observation_space(a).shape))
            want = int(np.prod(self.models[a].observation_space.shape))
            if want == d:
                self._indicator[a] = None
            elif want == d + len(self.agents):
                self._indicator[a] = np.eye(len(self.agents), dtype=np.float32)[k]
            else:
                raise InputError(
                    f"the model for {a} observes {want} values but {a} observes {d} "
                    f"(+{len(self.agents)} with an agent indicator): evaluate it in the "
                    "environment it was trained in (see its train.json)",
                    field="policy",
                )

    def reset(self, seed: int | None = None) -> None:
        return None

    def __call__(
        self, observations: Mapping[str, Any], infos: Mapping[str, Any]
    ) -> dict[str, np.ndarray]:
        out = {}
        for a in self.agents:
            if a not in observations:
                continue
            obs = np.asarray(observations[a], dtype=np.float32).ravel()
            ind = self._indicator[a]
            if ind is not None:
                obs = np.concatenate([obs, ind])
            action, _ = self.models[a].predict(obs, deterministic=True)
            out[a] = np.asarray(action)
        return out


class AgentFunctionPolicy:
    """A per-drone function ``act(agent, observation) -> input`` as a policy."""

    def __init__(self, fn: Callable[[str, Any], Any], agents: tuple[str, ...], name: str) -> None:
        self.fn, self.agents, self.name = fn, agents, name

    def reset(self, seed: int | None = None) -> None:
        return None

    def __call__(self, observations: Mapping[str, Any], infos: Mapping[str, Any]):
        return {
            a: np.asarray(self.fn(a, observations[a])) for a in self.agents if a in observations
        }


#: What ``--policy module:callable`` may name (also in ``secmarl rl eval --help``, docs/rl.md).
CALLABLE_FORMS = (
    "a class defined in Python whose instances are policies (__call__(observations, infos)), "
    "constructed as cls(env); a Python function factory(env) returning such a policy; or a "
    "Python function act(agent, observation) returning one drone's input. Built-in functions "
    "and the standard library are refused, as is anything else, before it is called"
)


def _signature(obj: Any) -> inspect.Signature | None:
    try:
        return inspect.signature(obj)
    except (TypeError, ValueError):
        return None


def _binds(sig: inspect.Signature | None, n: int) -> bool:
    """``sig`` takes exactly ``n`` positional arguments without defaults (and nothing else
    required)."""
    if sig is None:
        return False
    required = [
        p
        for p in sig.parameters.values()
        if p.default is inspect.Parameter.empty and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]
    if len(required) != n or any(p.kind is p.KEYWORD_ONLY for p in required):
        return False
    try:
        sig.bind(*range(n))
    except TypeError:
        return False
    return True


def _call_method(cls: type) -> Any:
    """The ``__call__`` a class defines (itself or a base other than ``object``), or ``None``."""
    for klass in cls.__mro__[:-1]:
        if "__call__" in vars(klass):
            return vars(klass)["__call__"]
    return None


def resolve_callable(spec: str) -> tuple[Any, str]:
    """The object ``--policy module:callable`` names and its form, checked, never called.

    Returns
    -------
    (object, form)
        ``form`` is ``"class"`` (``cls(env)`` is the policy), ``"factory"`` (``f(env)`` returns
        it) or ``"act"`` (``act(agent, observation) -> input``), see :data:`CALLABLE_FORMS`.

    Raises
    ------
    InputError
        Naming the spec and what was found: the module cannot be imported, has no such
        attribute, belongs to the standard library, or the object is not one of the forms
        (a built-in function, a module, a class without ``__call__``, a signature that fits
        none).
    """
    module, _, attr = spec.partition(":")
    where = {"field": "--policy", "file": spec}
    top = module.split(".")[0]
    if top in sys.stdlib_module_names or top == "__main__":
        raise InputError(
            f"module {module!r} is part of Python's standard library, which holds no policies "
            f"(accepted: {CALLABLE_FORMS})",
            **where,
        )
    try:
        obj = importlib.import_module(module)
    except ImportError as err:
        raise InputError(f"cannot import module {module!r}: {err}", **where) from err
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise InputError(f"module {module!r} has no attribute {attr!r}", **where)
        obj = getattr(obj, part)
    found = _describe(obj)
    if inspect.isclass(obj):
        call = _call_method(obj)
        if call is None:
            raise InputError(
                f"{found} has no __call__(observations, infos): its instances are not "
                f"policies (accepted: {CALLABLE_FORMS})",
                **where,
            )
        if not _binds(_signature(call), 3):
            raise InputError(
                f"{found}: its __call__{_signature(call) or '(?)'} does not take "
                f"(observations, infos) (accepted: {CALLABLE_FORMS})",
                **where,
            )
        if not _binds(_signature(obj), 1):
            raise InputError(
                f"{found}: its constructor {_signature(obj) or '(?)'} does not take the "
                f"parallel environment alone (accepted: {CALLABLE_FORMS})",
                **where,
            )
        return obj, "class"
    if inspect.isfunction(obj) or (inspect.ismethod(obj) and inspect.isfunction(obj.__func__)):
        sig = _signature(obj)
        if _binds(sig, 2):
            return obj, "act"
        if _binds(sig, 1):
            return obj, "factory"
        raise InputError(
            f"{found} takes {sig or '(?)'}: neither factory(env) nor act(agent, observation) "
            f"(accepted: {CALLABLE_FORMS})",
            **where,
        )
    raise InputError(f"{found} is not a policy (accepted: {CALLABLE_FORMS})", **where)


def _describe(obj: Any) -> str:
    """What an object is, in a few words (``builtin_function_or_method eval``)."""
    name = getattr(obj, "__qualname__", None) or getattr(obj, "__name__", None)
    kind = "a class" if inspect.isclass(obj) else f"a {type(obj).__name__}"
    if inspect.isbuiltin(obj):
        kind = "a built-in function"
    elif inspect.ismodule(obj):
        kind = "a module"
    return f"{kind} {name}" if isinstance(name, str) else kind


def callable_policy(spec: str, parallel_env: Any) -> Any:
    """The policy of ``--policy module:callable`` (see the module docstring).

    The object is checked first (:func:`resolve_callable`: its type and call signature), and
    only a class or factory that fits is called with ``parallel_env``; what it returns must be a
    policy, ``policy(observations, infos)``.

    Raises
    ------
    InputError
        If the spec names no policy (:func:`resolve_callable`), the class or factory raises, or
        it returns something that is not a policy.
    """
    obj, form = resolve_callable(spec)
    attr = spec.partition(":")[2]
    where = {"field": "--policy", "file": spec}
    agents = tuple(parallel_env.possible_agents)
    if form == "act":
        return AgentFunctionPolicy(obj, agents, name=attr)
    try:
        policy = obj(parallel_env)
    except Exception as err:  # noqa: BLE001  the user's code: say what it raised
        raise InputError(
            f"{attr}(env) raised {type(err).__name__}: {str(err)[:200]}", **where
        ) from err
    sig = _signature(policy) if callable(policy) else None
    if not _binds(sig, 2):
        raise InputError(
            f"{attr}(env) returned {_describe(policy)}, not a policy "
            "(a callable policy(observations, infos))",
            **where,
        )
    if not hasattr(policy, "reset"):
        policy.reset = lambda seed=None: None  # type: ignore[attr-defined]
    if not getattr(policy, "name", None):
        policy.name = attr  # type: ignore[attr-defined]
    return policy


def load_decentralized(spec: str, parallel_env: Any) -> Any:
    """``shared:PATH`` or ``per-agent:AGENT=PATH,...`` as a :class:`DecentralizedSB3Policy`."""
    from secmarl.rl.algos import load_model

    kind, _, rest = spec.partition(":")
    agents = tuple(parallel_env.possible_agents)
    if kind == "shared":
        model = load_model(rest, "ppo" if _is_ppo(rest) else None)
        return DecentralizedSB3Policy(
            dict.fromkeys(agents, model), parallel_env, name=f"shared-{Path(rest).parent.name}"
        )
    models = {}
    for item in rest.split(","):
        agent, eq, path = item.partition("=")
        if not eq or agent not in agents:
            raise InputError(
                f"expected AGENT=PATH with AGENT in {list(agents)}, got {item!r}",
                field="--policy",
                file=spec,
            )
        models[agent] = load_model(path)
    return DecentralizedSB3Policy(models, parallel_env, name="per-agent")


def _is_ppo(path: str) -> bool:
    from secmarl.rl.records import read_train_record

    return (read_train_record(path) or {}).get("algo") == "ppo"

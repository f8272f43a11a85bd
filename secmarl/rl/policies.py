"""The policies a comparison scores: reference planner, uniform random, trained SB3 models.

Every policy speaks the raw parallel API of the environment, ``actions = policy(observations,
infos)`` with actions in the scenario's input box, and has ``reset(seed)`` (called at the start
of every episode) and a ``name``.  A policy that knows its execution is a lasso (the reference
planner loops its plan's suffix) may also have ``lasso_loop(n_records) -> int | None``: the
record at which execution continues after the last of ``n_records`` records, so its rollout is
verified as the infinite run it is.

``load_policy("reference" | "random" | PATH, ...)`` builds one from the CLI's ``--policy``.
``load_model``, ``ALGOS`` (:mod:`secmarl.rl.algos`) and ``read_train_record``
(:mod:`secmarl.rl.records`) are importable from here too.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from secmarl.errors import InputError
from secmarl.rl.algos import ALGOS, load_model
from secmarl.rl.records import read_train_record

__all__ = [
    "Policy",
    "RandomPolicy",
    "ReferencePolicy",
    "SB3Policy",
    "load_policy",
    "load_model",
    "ALGOS",
]


@runtime_checkable
class Policy(Protocol):
    """What the evaluator needs from a policy."""

    name: str

    def reset(self, seed: int | None = None) -> None: ...

    def __call__(
        self, observations: Mapping[str, Any], infos: Mapping[str, Any]
    ) -> dict[str, np.ndarray]: ...


class RandomPolicy:
    """Inputs drawn uniformly from every agent's action box, seeded per episode.

    Examples
    --------
    >>> from gymnasium.spaces import Box
    >>> pol = RandomPolicy({"a": Box(-1.0, 1.0, (2,))})
    >>> pol.reset(seed=3); first = pol({}, {})["a"]
    >>> pol.reset(seed=3); bool(np.all(pol({}, {})["a"] == first))
    True
    """

    name = "random"

    def __init__(self, action_spaces: Mapping[str, Any]) -> None:
        self._spaces = dict(action_spaces)
        self._rng = np.random.default_rng()

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)

    def __call__(
        self, observations: Mapping[str, Any], infos: Mapping[str, Any]
    ) -> dict[str, np.ndarray]:
        return {
            agent: self._rng.uniform(space.low, space.high).astype(space.dtype)
            for agent, space in self._spaces.items()
        }


class ReferencePolicy:
    """The synthesized secure planner (:class:`secmarl.envs.reference.SecurePlannerPolicy`).

    Parameters
    ----------
    scenario
        Scenario path, packaged name or loaded :class:`~secmarl.scenario.Scenario`.
    security
        ``"none"``, ``"A"``, ``"B"`` or ``"AB"`` (default: the scenario's task).
    **kwargs
        Passed on to ``SecurePlannerPolicy`` (``wts``, ``plan``, ``feedback``, ``opacity``,
        ``policy``, ...).  With a randomised plan every :meth:`reset` draws the run from the
        episode's seed, so the evaluator's episodes fly the mixture's runs with their
        probabilities.
    """

    name = "reference"

    def __init__(self, scenario: Any, security: str | None = None, **kwargs: Any) -> None:
        from secmarl.envs.reference import SecurePlannerPolicy

        self._inner = SecurePlannerPolicy(scenario, security=security, **kwargs)

    @property
    def planner(self) -> Any:
        """The wrapped :class:`SecurePlannerPolicy`."""
        return self._inner

    def reset(self, seed: int | None = None) -> None:
        """Restart the plan; a randomised plan (``opacity=theta`` or ``policy=``) draws the
        episode's run from ``seed`` (same seed, same run; :class:`SecurePlannerPolicy`)."""
        self._inner.reset(seed)

    def __call__(
        self, observations: Mapping[str, Any], infos: Mapping[str, Any]
    ) -> dict[str, np.ndarray]:
        return self._inner(observations, infos)

    def lasso_loop(self, n_records: int) -> int | None:
        """Loop record of a rollout of ``n_records`` records, if it ends on a lap boundary."""
        fn = getattr(self._inner, "lasso_loop", None)
        return None if fn is None else fn(n_records)


class SB3Policy:
    """A trained stable-baselines3 model acting through the centralized layout.

    Parameters
    ----------
    model
        A loaded SB3 algorithm (``PPO``, ``SAC``, ``TD3``).
    layout
        A :class:`~secmarl.rl.centralized.CentralizedEnv` over the evaluation environment; only
        its observation flattening and action splitting are used.
    name
        Label in tables.
    deterministic
        Act by the policy's mode (default) instead of sampling.
    """

    def __init__(
        self, model: Any, layout: Any, *, name: str = "sb3", deterministic: bool = True
    ) -> None:
        self.model = model
        self.layout = layout
        self.name = name
        self.deterministic = deterministic
        if model.observation_space.shape != layout.observation_space.shape:
            raise InputError(
                f"the model observes {model.observation_space.shape} values but this "
                f"environment gives {layout.observation_space.shape}: evaluate it in the "
                "environment it was trained in (see its train.json)",
                field="policy",
            )

    def reset(self, seed: int | None = None) -> None:
        # Deterministic actions need no seed; reseeding the model would reseed torch's global
        # generator, which the learning-curve callback must not do in the middle of training.
        return None

    def __call__(
        self, observations: Mapping[str, Any], infos: Mapping[str, Any]
    ) -> dict[str, np.ndarray]:
        obs = self.layout.flatten_observations(observations)
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        return self.layout.split_action(action)


def model_spec_kind(spec: str) -> str:
    """``"reference"``, ``"random"``, ``"shared"``, ``"per-agent"``, ``"options"``,
    ``"callable"`` or ``"centralized"`` (a model path) for a ``--policy`` value."""
    if spec in ("reference", "random"):
        return spec
    for kind in ("shared", "per-agent", "options"):
        if spec.startswith(kind + ":"):
            return kind
    if Path(spec).is_dir() and (Path(spec) / "rllib_checkpoint.json").is_file():
        return "rllib"
    if ":" in spec and not Path(spec).exists():
        module, _, attr = spec.partition(":")
        if (
            module
            and attr
            and all(p.isidentifier() for p in (*module.split("."), *attr.split(".")))
        ):
            return "callable"
    return "centralized"


def spec_model_path(spec: str) -> str | None:
    """The model file whose ``train.json`` describes a ``--policy`` value (``None``: none)."""
    kind = model_spec_kind(spec)
    if kind in ("centralized", "rllib"):
        return spec
    if kind in ("shared", "options"):
        return spec.partition(":")[2]
    if kind == "per-agent":
        first = spec.partition(":")[2].split(",")[0]
        return first.partition("=")[2] or None
    return None


def load_policy(spec: str, parallel_env: Any, *, scenario: str, security: str | None = None) -> Any:
    """The policy named by the CLI's ``--policy``: ``reference``, ``random`` or a model path.

    Parameters
    ----------
    spec
        ``"reference"``, ``"random"``, the path of a model zip saved by ``secmarl rl train``
        (centralized), ``"shared:PATH"`` (one SB3 model acting for every drone on its own
        observation, e.g. from :func:`secmarl.rl.shared.train_shared`),
        ``"per-agent:AGENT=PATH,..."`` (one model per drone), ``"options:PATH"`` (the
        option-level learner of :mod:`secmarl.rl.options`; a plain PATH whose ``train.json``
        says ``controller: "options"`` is the same) or ``"module:callable"`` (a
        user's policy, see :func:`secmarl.rl.shared.callable_policy`) or an RLlib checkpoint
        folder from ``secmarl rl train --engine rllib``.
    parallel_env
        The evaluation environment (for action spaces and the centralized layout).
    scenario
        Scenario path or packaged name (for the reference planner).
    security
        Security requirement for the reference planner (default: the scenario's task).
    """
    if spec == "reference":
        from secmarl.rl.factory import scenario_and_wts

        sc, wts = scenario_and_wts(scenario) if isinstance(scenario, str) else (scenario, None)
        return ReferencePolicy(sc, security=security, wts=wts)
    if spec == "random":
        return RandomPolicy({a: parallel_env.action_space(a) for a in parallel_env.possible_agents})
    kind = model_spec_kind(spec)
    if kind in ("shared", "per-agent"):
        from secmarl.rl.shared import load_decentralized

        return load_decentralized(spec, parallel_env)
    if kind == "options" or (
        kind == "centralized" and (read_train_record(spec) or {}).get("controller") == "options"
    ):
        from secmarl.rl.options import load_option_policy

        path = spec.partition(":")[2] if kind == "options" else spec
        return load_option_policy(path, parallel_env)
    if kind == "callable":
        from secmarl.rl.shared import callable_policy

        return callable_policy(spec, parallel_env)
    if kind == "rllib":
        from secmarl.rl.rllib import RLlibPolicy

        record = read_train_record(Path(spec) / "model") or {}
        return RLlibPolicy(
            spec, parallel_env, normalize_actions=record.get("normalize_actions", True)
        )
    from secmarl.rl.centralized import CentralizedEnv

    model = load_model(spec)
    return SB3Policy(model, CentralizedEnv(parallel_env), name=Path(spec).stem)

"""The environment every RL run trains and is scored in, built from one JSON-able config.

A trained model is only meaningful in the environment it was trained in (the observation layout
depends on the scenario, on whether the intruder's belief is observed, ...), so the config is
saved beside every model (``train.json``) and evaluation rebuilds exactly that environment.

Examples
--------
>>> cfg = EnvConfig(scenario="two_drones", max_cycles=400)
>>> EnvConfig.from_dict(cfg.to_dict()) == cfg
True
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from secmarl.errors import InputError

__all__ = [
    "EnvConfig",
    "make_parallel_env",
    "make_centralized_env",
    "scenario_and_wts",
    "REWARDS",
    "DEFAULT_REWARD",
    "DEFAULT_INVALID_MOVE_PENALTY",
]

REWARDS = ("abstraction", "progress", "acceptance")
DEFAULT_REWARD = "abstraction"
#: Reward subtracted from a drone at a step where its region switch is not a move of its WTS
#: (``invalid_move_penalty`` of the environment).  Cutting a corner through a vertex saves at
#: most one move of the abstraction, worth at most about 1 in the potential of
#: ``reward="abstraction"``, so a penalty of 2 makes every cut a net loss.
DEFAULT_INVALID_MOVE_PENALTY = 2.0


@dataclass(frozen=True)
class EnvConfig:
    """How to build the (intruder-wrapped) ``secure_drones_v0`` parallel environment.

    Attributes
    ----------
    scenario : str
        Scenario file path or packaged name.
    max_cycles : int
        Episode length in control periods (truncation).
    reward : str
        The environment's reward mode (see ``envs/secure_drones.py``): ``"abstraction"``
        (default: potential-based shaping with the distance in the abstraction x automaton
        product, :mod:`secmarl.envs.shaping`), ``"progress"`` (automaton distance only, the
        environment's own default) or ``"acceptance"``; all with the acceptance bonus and the
        obstacle penalty.
    security_penalty : float
        Weight of the intruder wrapper's security penalty added to the rewards (0: none).
    intruder_in_observation : bool
        Append the intruder's belief to the observations (so a policy can react to it).  Both
        PPO variants of a comparison use the same value, so they differ only in the penalty.
    process_noise, input_disturbance : float
        Noise levels passed to the environment (0: the deterministic case study).
    invalid_move_penalty : float
        The environment's ``invalid_move_penalty``: subtracted from a drone's reward at a step
        where it switches region by a move that is not a transition of its WTS (e.g. through a
        point where two regions only touch), a step that makes the log no run of the
        abstraction.  Default :data:`DEFAULT_INVALID_MOVE_PENALTY`; 0 turns it off.  Configs
        saved before this field existed load with the default.
    shield : bool
        Wrap the environment in :class:`secmarl.rl.shield.SecurityShield` (every input is
        filtered so that the run stays in the secure product; training and evaluation).
    """

    scenario: str = "two_drones"
    max_cycles: int = 480
    reward: str = "abstraction"
    security_penalty: float = 0.0
    intruder_in_observation: bool = True
    process_noise: float = 0.0
    input_disturbance: float = 0.0
    invalid_move_penalty: float = DEFAULT_INVALID_MOVE_PENALTY
    shield: bool = False

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, file: str | None = None) -> EnvConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an :class:`InputError`."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise InputError(f"unknown keys {unknown}", file=file, field="env")
        return cls(**dict(data))

    def with_(self, **changes: Any) -> EnvConfig:
        """A copy with some fields changed."""
        return replace(self, **changes)


def make_parallel_env(config: EnvConfig, *, render_mode: str | None = None) -> Any:
    """The parallel environment of ``config``: ``secure_drones_v0`` inside the intruder wrapper.

    Actions are in the scenario's input box (``normalize_actions=False``); the centralized
    wrapper does the ``[-1, 1]`` mapping, so the reference policy and the learned ones act on one
    and the same environment.
    """
    if config.max_cycles < 1:
        raise InputError(f"must be >= 1, got {config.max_cycles}", field="max_cycles")
    if config.reward not in REWARDS:
        raise InputError(
            f"unknown reward {config.reward!r}, expected one of {REWARDS}", field="reward"
        )
    if config.security_penalty < 0:
        raise InputError(f"must be >= 0, got {config.security_penalty}", field="security_penalty")
    if not config.invalid_move_penalty >= 0:  # also rejects NaN
        raise InputError(
            f"must be >= 0, got {config.invalid_move_penalty}", field="invalid_move_penalty"
        )
    from secmarl.envs import secure_drones_v0
    from secmarl.envs.intruder import IntruderObservationWrapper

    scenario, wts = scenario_and_wts(config.scenario)
    env = secure_drones_v0.parallel_env(
        scenario=scenario,
        normalize_actions=False,
        max_cycles=config.max_cycles,
        process_noise=config.process_noise,
        input_disturbance=config.input_disturbance,
        reward=config.reward,
        render_mode=render_mode,
        wts=wts,
        invalid_move_penalty=config.invalid_move_penalty,
    )
    wrapped = IntruderObservationWrapper(
        env,
        security_penalty=config.security_penalty,
        in_observation=config.intruder_in_observation,
        wts=wts,
    )
    if config.shield:
        from secmarl.rl.shield import SecurityShield

        return SecurityShield(wrapped, wts=wts)
    return wrapped


_CACHE: dict[str, tuple[Any, tuple[Any, ...]]] = {}


def scenario_and_wts(source: str) -> tuple[Any, tuple[Any, ...]]:
    """The loaded scenario and its agents' WTSs, built once per process and scenario.

    Building the abstraction solves one QP per candidate transition, so every environment,
    evaluator and verifier call of a run shares one copy.
    """
    import os

    from secmarl.abstraction import build_wts
    from secmarl.scenario import load_scenario

    key = os.path.abspath(source) if os.path.exists(source) else source
    hit = _CACHE.get(key)
    if hit is None:
        scenario = load_scenario(source)
        hit = (scenario, tuple(build_wts(scenario)))
        _CACHE[key] = hit
    return hit


def make_centralized_env(config: EnvConfig, *, render_mode: str | None = None) -> Any:
    """:class:`~secmarl.rl.centralized.CentralizedEnv` over :func:`make_parallel_env`."""
    from secmarl.rl.centralized import CentralizedEnv

    return CentralizedEnv(make_parallel_env(config, render_mode=render_mode))

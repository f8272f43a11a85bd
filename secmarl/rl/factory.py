"""The environment every RL run trains and is scored in, built from one JSON-able config.

A trained model is only meaningful in the environment it was trained in (the observation layout
depends on the scenario, on whether the intruder's belief is observed, ...), so the config is
saved beside every model (``train.json``) and evaluation rebuilds exactly that environment.

A config made for a registered task (:func:`task_config`, ``secmarl rl ... --task ID``) records
the task id beside the scenario and the task's options (random starts, observation noise), and
its environment carries the cost channel (:mod:`secmarl.envs.cost`) too.

Examples
--------
>>> cfg = EnvConfig(scenario="two_drones", max_cycles=400)
>>> EnvConfig.from_dict(cfg.to_dict()) == cfg
True
>>> task_config("SecureDrones-L1-v0").scenario
'secure_drones_l1'
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from secmarl.errors import InputError

__all__ = [
    "EnvConfig",
    "task_config",
    "make_parallel_env",
    "make_centralized_env",
    "scenario_and_wts",
    "REWARDS",
    "DEFAULT_REWARD",
    "DEFAULT_INVALID_MOVE_PENALTY",
]

REWARDS = ("abstraction", "progress", "acceptance", "secure-abstraction")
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
    task : str or None
        The registered task (``secmarl.envs.tasks()``) this config flies, ``None`` for a bare
        scenario.  With a task, ``scenario`` is the task's packaged scenario and the
        environment also reports the cost channel (``infos[agent]["cost"]``).
    split, layout : str or None, int or None
        With a task: a generated layout (``make(task, split=..., layout=...)``); ``scenario``
        is then its file (``secmarl.envs.tasks.layout_path``), written again if missing.
    random_start : bool
        The environment's ``random_start`` (initial region and position drawn at each reset;
        the tasks' default).
    sensor_noise : float
        The environment's observation noise (``sensor_noise``).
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
    task: str | None = None
    split: str | None = None
    layout: int | None = None
    random_start: bool = False
    sensor_noise: float = 0.0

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

    def absolute(self) -> EnvConfig:
        """A copy whose ``scenario``, if it is a file, is an absolute path (so that records and
        rollout headers still find it from another folder); a packaged name is kept."""
        import os

        if os.path.isfile(self.scenario):
            return replace(self, scenario=os.path.abspath(self.scenario))
        return self

    def with_(self, **changes: Any) -> EnvConfig:
        """A copy with some fields changed."""
        return replace(self, **changes)


def task_config(
    task_id: str, *, split: str | None = None, layout: int | None = None, **changes: Any
) -> EnvConfig:
    """The :class:`EnvConfig` of a registered task: its scenario, id and default options.

    Without ``split`` the task's packaged scenario; with ``split="train" | "test"`` (and
    ``layout``, default 0) the generated layout's file (``secmarl.envs.tasks.layout_path``).

    ``max_cycles``, ``process_noise``, ``input_disturbance``, ``sensor_noise``,
    ``random_start`` and ``reward`` come from the task's ``TaskSpec.options()``; ``changes``
    (fields of :class:`EnvConfig`, ``None`` values ignored) override them.

    Raises
    ------
    InputError
        Unknown task (naming ``task``), split or layout, a generated layout whose file cannot
        be written, or a change of ``scenario`` (a task fixes it).
    """
    from secmarl.envs.tasks import layout_path, spec, task_scenario

    task = spec(task_id)
    opts = task.options()
    scenario = task.scenario
    task_scenario(task.id, split, layout)  # checks split and layout
    if split is not None:
        layout = 0 if layout is None else layout
        path = layout_path(task.id, split, layout)
        if path is None:
            raise InputError(
                f"cannot write the layout file in {layout_path.__module__}.layout_dir()",
                field="layout",
            )
        scenario = str(path)
    changes = {k: v for k, v in changes.items() if v is not None}
    if "scenario" in changes and changes["scenario"] != scenario:
        raise InputError(
            f"{task.id} flies in {scenario!r}; give a task or a scenario, not both",
            field="scenario",
        )
    base = {
        "scenario": scenario,
        "task": task.id,
        "split": split,
        "layout": layout,
        **{
            k: opts[k]
            for k in (
                "max_cycles",
                "process_noise",
                "input_disturbance",
                "sensor_noise",
                "random_start",
                "reward",
            )
        },
    }
    return EnvConfig(**{**base, **changes})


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
    if not config.sensor_noise >= 0:
        raise InputError(f"must be >= 0, got {config.sensor_noise}", field="sensor_noise")
    from secmarl.envs import secure_drones_v0
    from secmarl.envs.intruder import IntruderObservationWrapper

    if config.task is not None:  # a known task in its own scenario; a layout file rewritten
        task_config(config.task, split=config.split, layout=config.layout, scenario=config.scenario)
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
        random_start=config.random_start,
        sensor_noise=config.sensor_noise,
    )
    if config.task is not None:
        env.task_id, env.task_split, env.task_layout = config.task, config.split, config.layout
    wrapped = IntruderObservationWrapper(
        env,
        security_penalty=config.security_penalty,
        in_observation=config.intruder_in_observation,
        wts=wts,
    )
    if config.task is not None:
        from secmarl.envs.cost import CostWrapper

        wrapped = CostWrapper(wrapped)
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

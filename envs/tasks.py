"""Registered task levels of growing difficulty: ``secmarl.envs.tasks()`` and ``make(task_id)``.

* ``SecureDrones-L0-v0``: one drone, reach-avoid ``F goal_1 & G !obs``, no secrets;
* ``SecureDrones-L1-v0``: two drones patrol, ``G F a_1 & G F b_1 & G F c_2 & G F d_2``, one
  secret each (``a`` for drone 1, ``c`` for drone 2);
* ``SecureDrones-L2-v0``: two drones, sequencing ``G F (a_1 & F (b_2 & F c_1)) & G !obs``,
  secrets ``a`` (drone 1) and ``b`` (drone 2), two obstacle cells;
* ``SecureDrones-L3-v0``: the paper's case study (``two_drones``).

``make(task_id, split=None, layout=None, **options)`` returns the PettingZoo ``ParallelEnv``
``CostWrapper(IntruderObservationWrapper(raw_env(...)))``: the drone environment with the
intruder's online Type-A/B monitor and the cost channel (:mod:`secmarl.envs.cost`).  Without
``split`` the level's packaged scenario (``TaskSpec.scenario``); with ``split="train"`` or
``"test"`` the ``layout``-th generated layout of that split (:func:`layout_text`), drawn by
:func:`secmarl.scenario.generate.task_grid_text` and assigned to a split by its content
(:func:`split_of`), so no test layout is ever a train layout.  A generated layout is kept only if
the planner finds a secure plan (the task's ``security``) from *every* combination of initial
regions (:func:`starts_achievable`), so every start that ``reset`` draws leaves the task and the
security achievable.  The packaged scenarios are checked the same way by
``tests/test_env_tasks.py``.

Options (``TaskSpec.defaults`` give each task's values; any other keyword goes to
:class:`~secmarl.envs.secure_drones.raw_env`): ``max_cycles``, ``process_noise``,
``input_disturbance``, ``sensor_noise`` (observation noise), ``random_start`` (default True:
initial region uniform from the scenario's initial set, position uniform in it),
``reward`` (default ``"abstraction"``), ``intruder_in_observation`` (default False),
``security_penalty`` (default 0) and ``cost_weights`` (:class:`~secmarl.envs.cost.CostWrapper`).

Examples
--------
>>> tasks()
['SecureDrones-L0-v0', 'SecureDrones-L1-v0', 'SecureDrones-L2-v0', 'SecureDrones-L3-v0']
>>> spec("SecureDrones-L1-v0").level
1
"""

from __future__ import annotations

import functools
import itertools
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from secmarl.errors import InputError

__all__ = [
    "TaskSpec",
    "LayoutSpec",
    "SPLITS",
    "tasks",
    "spec",
    "make",
    "task_scenario",
    "layout_text",
    "layout_path",
    "layout_dir",
    "split_of",
    "starts_achievable",
    "register",
]

SPLITS = ("train", "test")
#: Seeds ``k * SEED_BLOCK .. (k + 1) * SEED_BLOCK - 1`` are tried, in order, for layout ``k``.
SEED_BLOCK = 256
#: One layout in ``TEST_SHARE`` (by content hash) belongs to the test split, the rest to train.
TEST_SHARE = 4

#: Defaults shared by every level (``TaskSpec.defaults`` adds the level's own).
COMMON_DEFAULTS: tuple[tuple[str, Any], ...] = (
    ("process_noise", 0.01),
    ("input_disturbance", 0.1),
    ("sensor_noise", 0.02),
    ("random_start", True),
    ("reward", "abstraction"),
    ("intruder_in_observation", False),
    ("security_penalty", 0.0),
)


@dataclass(frozen=True)
class LayoutSpec:
    """How the generated layouts of a task are drawn (:func:`task_grid_text`'s arguments).

    Attributes
    ----------
    rows, cols : int
        The grid of square cells (side 2).
    ltl : str
        The task formula.
    labels : tuple of str
        One cell per label.
    secrets : tuple of tuple of str
        Per agent, the labels whose cells are its secret regions.
    n_obstacles, n_initial : int
        Obstacle cells (``obs``) and initial cells (shared initial set ``Q_0``).
    security : str
        ``task.security``.
    """

    rows: int
    cols: int
    ltl: str
    labels: tuple[str, ...]
    secrets: tuple[tuple[str, ...], ...] = ()
    n_obstacles: int = 0
    n_initial: int = 2
    security: str = "AB"


@dataclass(frozen=True)
class TaskSpec:
    """One registered task.

    Attributes
    ----------
    id : str
        ``SecureDrones-L<level>-v0``.
    level : int
        Difficulty level, 0 (easiest) to 3 (the paper's case study).
    description : str
        One line.
    scenario : str
        Packaged scenario of ``make(id)`` (no ``split``).
    agents : int
        Number of drones.
    layouts : LayoutSpec
        How ``split="train" | "test"`` layouts are generated.
    defaults : tuple of (str, object)
        The task's option defaults (:meth:`options`), after :data:`COMMON_DEFAULTS`.
    """

    id: str
    level: int
    description: str
    scenario: str
    agents: int
    layouts: LayoutSpec
    defaults: tuple[tuple[str, Any], ...] = ()

    def options(self) -> dict[str, Any]:
        """The default options of :func:`make` for this task."""
        return {**dict(COMMON_DEFAULTS), **dict(self.defaults)}


_SPECS = (
    TaskSpec(
        id="SecureDrones-L0-v0",
        level=0,
        description="one drone, reach-avoid: reach the goal cell, never enter an obstacle",
        scenario="secure_drones_l0",
        agents=1,
        layouts=LayoutSpec(
            3, 4, "F goal_1 & G !obs", ("goal",), n_obstacles=2, n_initial=3, security="none"
        ),
        defaults=(("max_cycles", 200),),
    ),
    TaskSpec(
        id="SecureDrones-L1-v0",
        level=1,
        description="two drones patrol two cells each (G F); each one's first cell is its secret",
        scenario="secure_drones_l1",
        agents=2,
        layouts=LayoutSpec(
            2,
            4,
            "G F a_1 & G F b_1 & G F c_2 & G F d_2",
            ("a", "b", "c", "d"),
            secrets=(("a",), ("c",)),
            n_initial=2,
        ),
        defaults=(("max_cycles", 900),),
    ),
    TaskSpec(
        id="SecureDrones-L2-v0",
        level=2,
        description="two drones, sequencing a_1 then b_2 then c_1 forever, secrets, obstacles",
        scenario="secure_drones_l2",
        agents=2,
        layouts=LayoutSpec(
            3,
            4,
            "G F (a_1 & F (b_2 & F c_1)) & G !obs",
            ("a", "b", "c"),
            secrets=(("a",), ("b",)),
            n_obstacles=2,
            n_initial=2,
        ),
        defaults=(("max_cycles", 800),),
    ),
    TaskSpec(
        id="SecureDrones-L3-v0",
        level=3,
        description="the paper's case study: scan, encode, transmit, inspect; secrets; obstacle",
        scenario="two_drones",
        agents=2,
        layouts=LayoutSpec(
            3,
            4,
            "G F (scan_1 & F (encode_1 & F transmit_2)) & F inspect_2 & G !obs",
            ("scan", "encode", "transmit", "inspect"),
            secrets=(("scan", "inspect"), ("scan", "inspect")),
            n_obstacles=2,
            n_initial=2,
        ),
        defaults=(("max_cycles", 600),),
    ),
)
_BY_ID = {s.id: s for s in _SPECS}


def tasks() -> list[str]:
    """The registered task ids, by level."""
    return [s.id for s in _SPECS]


def spec(task_id: str) -> TaskSpec:
    """The :class:`TaskSpec` of ``task_id`` (an :class:`InputError` naming ``task`` if unknown)."""
    try:
        return _BY_ID[task_id]
    except (KeyError, TypeError):
        raise InputError(
            f"unknown task {task_id!r}; the tasks are {', '.join(tasks())}", field="task"
        ) from None


def split_of(text: str) -> str:
    """The split a generated layout belongs to, by its content (``layout_key``).

    ``"test"`` for one layout in :data:`TEST_SHARE`, ``"train"`` for the others: a function of
    the layout alone, so the two splits never share a layout whatever seeds drew them.
    """
    from secmarl.scenario.generate import layout_key

    return "test" if int(layout_key(text)[:12], 16) % TEST_SHARE == 0 else "train"


def _check_split(split: Any, layout: Any) -> tuple[str | None, int | None]:
    if split is None:
        if layout is not None:
            raise InputError("a layout needs split='train' or 'test'", field="layout")
        return None, None
    if split not in SPLITS:
        raise InputError(f"unknown split {split!r}; use one of {SPLITS}", field="split")
    layout = 0 if layout is None else layout
    if isinstance(layout, bool) or not isinstance(layout, int) or layout < 0:
        raise InputError(f"must be an integer >= 0, got {layout!r}", field="layout")
    return split, layout


def _layout_kwargs(task: TaskSpec) -> dict[str, Any]:
    lay = task.layouts
    return {
        "ltl": lay.ltl,
        "labels": lay.labels,
        "secrets": lay.secrets,
        "n_obstacles": lay.n_obstacles,
        "n_initial": lay.n_initial,
        "security": lay.security,
    }


@functools.lru_cache(maxsize=256)
def layout_text(task_id: str, split: str, layout: int) -> str:
    """TOML text of layout ``layout`` of ``split`` for ``task_id``.

    The first seed ``s`` of ``layout * SEED_BLOCK, layout * SEED_BLOCK + 1, ...`` whose
    :func:`~secmarl.scenario.generate.task_grid_text` layout belongs to ``split``
    (:func:`split_of`) and passes :func:`starts_achievable`.

    Raises
    ------
    InputError
        Unknown task, split or layout; no seed of the block gives a valid layout.
    """
    from secmarl.scenario import loads_scenario
    from secmarl.scenario.generate import task_grid_text

    task = spec(task_id)
    split, layout = _check_split(split, layout)
    if split is None:
        raise InputError("generated layouts need split='train' or 'test'", field="split")
    lay = task.layouts
    name = f"{task.id}-{split}-{layout}"
    for seed in range(layout * SEED_BLOCK, (layout + 1) * SEED_BLOCK):
        text = task_grid_text(
            lay.rows, lay.cols, task.agents, seed=seed, name=name, **_layout_kwargs(task)
        )
        if split_of(text) != split:
            continue
        if starts_achievable(loads_scenario(text, source=f"<{name}>")):
            return text
    raise InputError(f"no valid {split} layout {layout} of {task_id}", field="layout")


def starts_achievable(scenario: Any, wts: Any = None) -> bool:
    """Whether a secure satisfying plan exists from every combination of initial regions.

    For each combination ``(q_1, ..., q_M)`` of the agents' initial regions the planner
    (:func:`secmarl.plan.plan`, the scenario's ``task.security``) runs on the WTSs with
    ``Q_0^i = {q_i}``.  A plan found there is also secure under the scenario's larger initial
    sets (its copy paths start in ``Q_0^i`` too), so this is a sufficient check.
    """
    from secmarl.abstraction import build_wts
    from secmarl.errors import NoPlanError
    from secmarl.plan import plan

    wts = tuple(build_wts(scenario)) if wts is None else tuple(wts)
    for starts in itertools.product(*(w.initial for w in wts)):
        own = [replace(w, initial=(q,)) for w, q in zip(wts, starts, strict=True)]
        try:
            plan(scenario, wts=own, diagnose=False)
        except NoPlanError:
            return False
    return True


def layout_dir() -> Path:
    """The folder generated layouts are written to: ``$SECMARL_LAYOUT_DIR``, else
    ``$XDG_CACHE_HOME/secmarl/layouts``, else ``~/.cache/secmarl/layouts``."""
    given = os.environ.get("SECMARL_LAYOUT_DIR")
    if given:
        return Path(given)
    cache = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(cache) / "secmarl" / "layouts"


def layout_path(task_id: str, split: str, layout: int) -> Path | None:
    """The layout's TOML file in :func:`layout_dir` (written once, atomically), or ``None``.

    A file lets every tool that takes a scenario path (the RL configs, rollout headers, ``secmarl
    verify``) name a generated layout; ``None`` when the folder cannot be written (the layout
    is then used from memory).  The file's text is :func:`layout_text`, so a deleted or stale
    file is simply written again.
    """
    text = layout_text(task_id, split, layout)
    path = layout_dir() / f"{task_id}-{split}-{layout}.toml"
    try:
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, path)
    except OSError:
        return None
    return path.resolve()


@functools.lru_cache(maxsize=64)
def _scenario_and_wts(task_id: str, split: str | None, layout: int | None):
    from secmarl.abstraction import build_wts
    from secmarl.scenario import load_scenario, loads_scenario

    task = spec(task_id)
    if split is None:
        sc = load_scenario(task.scenario)
    else:
        text = layout_text(task_id, split, layout)
        path = layout_path(task_id, split, layout)
        source = str(path) if path is not None else f"<{task_id} {split} {layout}>"
        sc = loads_scenario(text, source=source, path=path)
    return sc, tuple(build_wts(sc))


def task_scenario(task_id: str, split: str | None = None, layout: int | None = None) -> Any:
    """The :class:`~secmarl.scenario.Scenario` ``make(task_id, split=..., layout=...)`` flies in
    (cached per process).  A generated layout's ``path`` is its :func:`layout_path` file (so
    rollout headers name it and ``secmarl verify`` finds it), or ``None`` if none could be
    written: then pass the scenario to ``secmarl.verify`` yourself."""
    split, layout = _check_split(split, layout)
    return _scenario_and_wts(task_id, split, layout)[0]


def make(
    task_id: str, *, split: str | None = None, layout: int | None = None, **options: Any
) -> Any:
    """The task's PettingZoo ``ParallelEnv`` (module docstring).

    Parameters
    ----------
    task_id : str
        One of :func:`tasks`.
    split : {"train", "test"}, optional
        Fly in a generated layout of that split; default: the task's packaged scenario.
    layout : int, optional
        Which layout of the split (default 0).
    **options
        Override :meth:`TaskSpec.options`; other keywords go to ``raw_env``.

    Returns
    -------
    CostWrapper
        Around :class:`~secmarl.envs.intruder.IntruderObservationWrapper` around ``raw_env``;
        ``env.task_id``, ``env.split``, ``env.layout`` say which task and layout it is.
    """
    from secmarl.envs.cost import CostWrapper
    from secmarl.envs.intruder import IntruderObservationWrapper
    from secmarl.envs.secure_drones import raw_env

    task = spec(task_id)
    split, layout = _check_split(split, layout)
    scenario, wts = _scenario_and_wts(task.id, split, layout)
    opts = {**task.options(), **options}
    if "wts" in opts or "scenario" in opts:
        raise InputError("a task fixes its scenario and WTSs", field="scenario")
    weights = opts.pop("cost_weights", None)
    in_obs = bool(opts.pop("intruder_in_observation"))
    penalty = opts.pop("security_penalty")
    base = raw_env(scenario, wts=wts, **opts)
    base.task_id, base.task_split, base.task_layout = task.id, split, layout
    intruder = IntruderObservationWrapper(
        base, security_penalty=penalty, in_observation=in_obs, wts=wts
    )
    env = CostWrapper(intruder, weights=weights)
    env.task_id, env.split, env.layout = task.id, split, layout
    return env


def register() -> None:
    """Register every task with PettingZoo's registry as ``secmarl/<id>`` (parallel API)."""
    import pettingzoo

    for task in _SPECS:
        name = f"secmarl/{task.id}"
        if name not in pettingzoo.parallel_registry:
            pettingzoo.register(
                "parallel", name, entry_point="secmarl.envs.tasks:make", kwargs={"task_id": task.id}
            )

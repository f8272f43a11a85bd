"""The scenario model: the paper's setting (Sections 2.2 and 5) as frozen dataclasses.

A :class:`Scenario` holds the workspace and its regions (:class:`Region`), the agents with their
dynamics, input boxes, initial regions, secrets and observations (:class:`Agent`), the task
(:class:`Task`: LTL formula, security kind, ``beta``) and the control parameters of the
feasibility QPs (:class:`Control`).  Scenarios are built by :mod:`secmarl.scenario.load` from
TOML files (``docs/scenario-format.md``), never half-valid.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

if TYPE_CHECKING:
    from secmarl.geometry import Partition, Polytope

__all__ = [
    "FORMAT",
    "SECURITY_KINDS",
    "WEIGHT_KINDS",
    "CONTROL_DEFAULTS",
    "FrozenMap",
    "Region",
    "TransitionSpec",
    "Agent",
    "Task",
    "Control",
    "Scenario",
]


FORMAT = "secmarl.scenario/1"
SECURITY_KINDS = ("none", "A", "B", "AB")
WEIGHT_KINDS = ("energy", "distance")

CONTROL_DEFAULTS: dict[str, Any] = {
    "horizon": 4.0,
    "steps": 40,
    "crossing": 0.5,
    "gamma": 1.0,
    "epsilon": 0.01,
    "weight": "energy",
}


# ---------------------------------------------------------------------------------- models
class FrozenMap(Mapping[str, str]):
    """A read-only, hashable, picklable mapping (per-agent observation tables)."""

    __slots__ = ("_data",)

    def __init__(self, data: Mapping[str, str]) -> None:
        object.__setattr__(self, "_data", dict(data))

    def __getitem__(self, key: str) -> str:
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(frozenset(self._data.items()))

    def __setattr__(self, name, value):
        raise AttributeError("FrozenMap is read-only")

    def __reduce__(self):
        return (FrozenMap, (self._data,))

    def __repr__(self) -> str:
        return f"FrozenMap({self._data!r})"


@dataclass(frozen=True)
class Region:
    """A region ``q``: labels ``L(q)``, observation ``H(q)``, secret flag, optional polytope."""

    name: str
    labels: frozenset[str]
    observation: str
    secret: bool
    polytope: Polytope | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class TransitionSpec:
    """Abstract transitions ``source -> t`` for every ``t`` in ``targets`` (weight or None)."""

    source: str
    targets: tuple[str, ...]
    weight: float | None = None


@dataclass(frozen=True, eq=False)
class Agent:
    """One agent: initial regions, ``Q_S^i``, ``H_i`` (after overrides) and dynamics.

    ``A, B, b, u_min, u_max`` are read-only arrays for geometric scenarios and ``None`` for
    abstract ones; ``transitions`` is the agent's own list (abstract) or ``None`` (use the
    scenario's shared list).
    """

    name: str
    initial: tuple[str, ...]
    secret: frozenset[str]
    observation: Mapping[str, str]
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    b: np.ndarray | None = None
    u_min: np.ndarray | None = None
    u_max: np.ndarray | None = None
    transitions: tuple[TransitionSpec, ...] | None = None

    def dynamics_key(self) -> bytes | None:
        """Bytes identifying the dynamics (agents with equal keys share QP results)."""
        if self.A is None:
            return None
        parts = (self.A, self.B, self.b, self.u_min, self.u_max)
        return (
            b"|".join(np.ascontiguousarray(p, dtype=float).tobytes() for p in parts)
            + repr(tuple(p.shape for p in parts)).encode()
        )


@dataclass(frozen=True)
class Task:
    """``[task]``: the LTL formula (Spot syntax), the security kind and ``beta``.

    ``allow_unknown`` lets ``ltl`` use propositions no region carries (false everywhere);
    without it they are an error at load time.
    """

    ltl: str
    security: Literal["none", "A", "B", "AB"] = "none"
    beta: float = 0.5
    allow_unknown: bool = False


@dataclass(frozen=True)
class Control:
    """``[control]``: QP horizon ``t_f``, samples, ``t_c / t_f``, CBF ``gamma``, ``epsilon``."""

    horizon: float = 4.0
    steps: int = 40
    crossing: float = 0.5
    gamma: float = 1.0
    epsilon: float = 0.01
    weight: Literal["energy", "distance"] = "energy"

    @property
    def dt(self) -> float:
        """Sampling period ``horizon / steps``."""
        return self.horizon / self.steps

    @property
    def crossing_index(self) -> int:
        """Sample index ``k_c = round(crossing * steps)`` of the facet crossing."""
        return int(round(self.crossing * self.steps))


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario; see the module docstring and ``docs/architecture.md``."""

    name: str
    path: Path | None
    kind: Literal["geometric", "abstract"]
    workspace: Polytope | None
    regions: tuple[Region, ...]
    agents: tuple[Agent, ...]
    transitions: tuple[TransitionSpec, ...]
    task: Task
    control: Control
    _partition: Partition | None = field(default=None, repr=False, compare=False)
    #: SHA-256 (hex) of the file's bytes as read, ``None`` for text given in memory.
    sha256: str | None = field(default=None, repr=False, compare=False)

    @cached_property
    def _region_indices(self) -> dict[str, int]:
        return {r.name: i for i, r in enumerate(self.regions)}

    def region_index(self, name: str) -> int:
        """Index of region ``name`` (``KeyError`` if unknown); a dict lookup."""
        return self._region_indices[name]

    @property
    def region_names(self) -> tuple[str, ...]:
        """Region names in file order."""
        return tuple(r.name for r in self.regions)

    @property
    def dim(self) -> int | None:
        """State dimension ``n`` (``None`` for abstract scenarios)."""
        return None if self.workspace is None else self.workspace.dim

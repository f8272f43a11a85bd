"""The drones' world: a geometric scenario's regions, agents and workspace as arrays.

The physical layer of the drone environment (:mod:`secmarl.envs.secure_drones`), MPE2's
``core.py``: :class:`DroneWorld` holds what the environment reads once from the scenario, the
exact zero-order-hold dynamics and noise (:mod:`secmarl.envs.dynamics`), the input boxes, the
labelled regions with their centroids and the workspace's bounding box; it builds the pymunk
layer (:mod:`secmarl.envs.physics`) and draws the drones' initial states.
:func:`load_geometric_scenario` reads the scenario the world is made of, and
:func:`scenario_state` / :func:`scenario_from_state` let an environment holding it pickle.

Examples
--------
>>> from secmarl.geometry.partition import partition_of
>>> sc = load_geometric_scenario("two_drones")
>>> world = DroneWorld.from_scenario(sc, partition_of(sc))
>>> world.n_agents, world.n, world.m, len(world.region_names)
(2, 2, 2, 7)
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from secmarl.envs.checks import real_vector
from secmarl.envs.dynamics import AffineZOH, NoiseModel
from secmarl.envs.physics import PhysicsLayer
from secmarl.errors import InputError

__all__ = [
    "OBSTACLE_LABEL",
    "START_SHRINK",
    "DroneWorld",
    "uniform_point",
    "load_geometric_scenario",
    "scenario_state",
    "scenario_from_state",
]

OBSTACLE_LABEL = "obs"


def load_geometric_scenario(scenario: Any) -> Any:
    """The scenario, loaded if given as a path or packaged name, checked to be geometric.

    Parameters
    ----------
    scenario : str, os.PathLike or Scenario
        A scenario file, a packaged scenario's name (``"two_drones"``) or a loaded scenario.

    Returns
    -------
    Scenario
        A scenario of kind ``"geometric"`` (workspace, regions with geometry, agent dynamics).

    Raises
    ------
    InputError
        If the scenario is not geometric (or not a scenario).
    """
    from secmarl.scenario import load_scenario

    if isinstance(scenario, str | os.PathLike):
        scenario = load_scenario(scenario)
    if getattr(scenario, "kind", None) != "geometric":
        raise InputError(
            "the drone environment needs a geometric scenario (workspace, regions with geometry, "
            f"agent dynamics); {getattr(scenario, 'name', scenario)!r} is "
            f"{getattr(scenario, 'kind', 'not a scenario')}",
            file=getattr(scenario, "path", None),
            field="kind",
        )
    return scenario


def scenario_state(scenario: Any) -> Any:
    """The scenario with its read-only mapping views as dicts (``mappingproxy`` cannot pickle)."""
    agents = tuple(dataclasses.replace(a, observation=dict(a.observation)) for a in scenario.agents)
    return dataclasses.replace(scenario, agents=agents)


def scenario_from_state(scenario: Any) -> Any:
    """The inverse of :func:`scenario_state`: the mapping views restored."""
    agents = tuple(
        dataclasses.replace(a, observation=MappingProxyType(dict(a.observation)))
        for a in scenario.agents
    )
    return dataclasses.replace(scenario, agents=agents)


@dataclass(frozen=True, eq=False)
class DroneWorld:
    """What the drone environment reads once from a geometric scenario.

    Built by :meth:`from_scenario`; arrays are indexed by agent (``M``) and region (``p``) in
    the scenario's order.  The world does not hold the scenario itself (its mapping views do
    not pickle, see :func:`scenario_state`).

    Attributes
    ----------
    partition : Partition
        The workspace partition (``secmarl.geometry.partition.partition_of``).
    n_agents : int
        ``M``.
    dt : float
        The control period, ``control.horizon / control.steps``.
    dynamics : AffineZOH
        The agents' exact zero-order-hold dynamics over ``dt``.
    noise : NoiseModel
        Process noise and input disturbance.
    n, m : int
        State and input dimensions.
    u_min, u_max : numpy.ndarray
        The agents' input boxes, shape ``(M, m)``.
    region_names : tuple of str
        The regions' names.
    region_labels : tuple of frozenset of str
        Each region's labels.
    label_names : tuple of str
        The sorted label vocabulary (``L`` labels).
    label_matrix : numpy.ndarray
        Multi-hot labels, float32 of shape ``(p, L)``.
    is_obstacle : numpy.ndarray
        Whether a region is labelled :data:`OBSTACLE_LABEL`, boolean of shape ``(p,)``.
    centroids : numpy.ndarray
        The regions' centroids, shape ``(p, n)``.
    x_low, x_high : numpy.ndarray
        The workspace's bounding box, shape ``(n,)``.
    """

    partition: Any
    n_agents: int
    dt: float
    dynamics: AffineZOH
    noise: NoiseModel
    n: int
    m: int
    u_min: np.ndarray
    u_max: np.ndarray
    region_names: tuple[str, ...]
    region_labels: tuple[frozenset[str], ...]
    label_names: tuple[str, ...]
    label_matrix: np.ndarray
    is_obstacle: np.ndarray
    centroids: np.ndarray
    x_low: np.ndarray
    x_high: np.ndarray

    @classmethod
    def from_scenario(
        cls,
        scenario: Any,
        partition: Any,
        *,
        process_noise: float = 0.0,
        input_disturbance: float = 0.0,
    ) -> DroneWorld:
        """The world of a geometric ``scenario`` and its ``partition``.

        Parameters
        ----------
        scenario : Scenario
            A geometric scenario (:func:`load_geometric_scenario`).
        partition : Partition
            Its partition (``secmarl.geometry.partition.partition_of``).
        process_noise, input_disturbance : float
            Gaussian standard deviations (:class:`~secmarl.envs.dynamics.NoiseModel`).

        Returns
        -------
        DroneWorld

        Raises
        ------
        ValueError
            If a noise level is negative or not finite.
        """
        sc = scenario
        dt = float(sc.control.horizon) / int(sc.control.steps)
        dynamics = AffineZOH.from_agents(sc.agents, dt)
        noise = NoiseModel(float(process_noise), float(input_disturbance))
        region_names = tuple(r.name for r in sc.regions)
        label_names = tuple(sorted({lab for r in sc.regions for lab in r.labels}))
        label_matrix = np.array(
            [[lab in r.labels for lab in label_names] for r in sc.regions], dtype=np.float32
        ).reshape(len(region_names), len(label_names))
        verts = np.asarray(partition.workspace.vertices, dtype=float)
        return cls(
            partition=partition,
            n_agents=len(sc.agents),
            dt=dt,
            dynamics=dynamics,
            noise=noise,
            n=int(dynamics.Ad.shape[1]),
            m=int(dynamics.Bd.shape[2]),
            u_min=np.stack([np.asarray(a.u_min, dtype=float) for a in sc.agents]),
            u_max=np.stack([np.asarray(a.u_max, dtype=float) for a in sc.agents]),
            region_names=region_names,
            region_labels=tuple(frozenset(r.labels) for r in sc.regions),
            label_names=label_names,
            label_matrix=label_matrix,
            is_obstacle=np.array([OBSTACLE_LABEL in r.labels for r in sc.regions]),
            centroids=np.stack(
                [np.asarray(poly.centroid, dtype=float) for poly in partition.regions]
            ),
            x_low=verts.min(axis=0),
            x_high=verts.max(axis=0),
        )

    def physics_layer(
        self,
        drone_radius: float,
        *,
        solid_obstacles: bool,
        drone_contact: bool,
        render_mode: str | None = None,
    ) -> PhysicsLayer:
        """The pymunk layer: the workspace walls, optionally solid obstacles and drone contact.

        Parameters
        ----------
        drone_radius : float
            The drones' radius, positive.
        solid_obstacles : bool
            Whether the regions labelled :data:`OBSTACLE_LABEL` are solid.
        drone_contact : bool
            Whether drones collide with each other.
        render_mode : str or None
            The environment's; rendering, like the pymunk layer, needs a 2-D workspace.

        Returns
        -------
        PhysicsLayer
            With walls only in a 2-D workspace (elsewhere a pass-through).

        Raises
        ------
        InputError
            If solid obstacles, drone contact or rendering are asked for and ``n != 2``.
        ValueError
            If ``drone_radius`` is not positive.
        """
        if self.n != 2 and (solid_obstacles or drone_contact):
            raise InputError(
                f"solid obstacles and drone contact need a 2-D workspace, not n = {self.n}",
                field="solid_obstacles" if solid_obstacles else "drone_contact",
            )
        if self.n != 2 and render_mode is not None:
            raise InputError(
                f"rendering draws 2-D workspaces, not n = {self.n}", field="render_mode"
            )
        obstacles = [
            np.asarray(self.partition.regions[i].vertices, dtype=float)
            for i in np.flatnonzero(self.is_obstacle)
        ]
        workspace = np.asarray(self.partition.workspace.vertices, dtype=float)
        return PhysicsLayer(
            workspace if self.n == 2 else None,
            self.n_agents,
            float(drone_radius),
            obstacles,
            solid_obstacles=bool(solid_obstacles),
            drone_contact=bool(drone_contact),
        )

    def initial_states(
        self,
        agents: Sequence[Any],
        ids: Sequence[str],
        options: Any,
        rng: np.random.Generator,
        *,
        random_start: bool = False,
    ) -> np.ndarray:
        """The drones' states at the start of an episode.

        Parameters
        ----------
        agents : sequence of Agent
            The scenario's agents (their ``name`` and ``initial`` regions).
        ids : sequence of str
            The environment's agent ids, in the same order.
        options : mapping or None
            ``reset``'s options: ``"x"`` maps an agent (id or scenario name) to its state,
            ``"initial"`` to a region's name; other keys are ignored (PettingZoo's API tests
            pass one).
        rng : numpy.random.Generator
            Draws the initial region of an agent given neither (one of its ``initial``), and
            with ``random_start`` the point in it.
        random_start : bool
            Start an agent without a given state at a uniform point of its initial region
            shrunk by :data:`START_SHRINK` about its centroid (:func:`uniform_point`), not at
            the centroid.

        Returns
        -------
        numpy.ndarray
            Shape ``(M, n)``: the given state, else the centroid of the initial region (or a
            uniform point of it, ``random_start``).

        Raises
        ------
        InputError
            Naming ``options``, ``options.x`` or ``options.initial``: options that are not a
            mapping, an entry that is not a mapping of agents, an unknown
            agent (or one given twice, by id and by scenario name, or in both), a state that is
            not ``n`` finite real numbers or lies outside the workspace, an unknown region.
        """
        initial, given = _start_options(options, agents, ids)
        x = np.empty((self.n_agents, self.n))
        for i, agent in enumerate(agents):
            env_id = ids[i]
            if i in given:
                field = f"options.x.{given[i][0]}"
                what = f"initial state of {env_id}"
                xi = real_vector(given[i][1], self.n, field=field, what=what)
                if self.partition.locate(xi[None, :])[0] < 0:
                    raise InputError(
                        f"initial state {xi.tolist()} of {env_id} lies outside the workspace "
                        "(in no region)",
                        field=field,
                    )
                x[i] = xi
                continue
            if i in initial:
                key, name = initial[i]
                if not isinstance(name, str) or name not in self.region_names:
                    raise InputError(
                        f"unknown region {_short(name)}; the regions are "
                        f"{', '.join(self.region_names)}",
                        field=f"options.initial.{key}",
                    )
            else:
                name = agent.initial[int(rng.integers(len(agent.initial)))]
            q = self.region_names.index(name)
            if random_start:
                x[i] = uniform_point(self.partition.regions[q], self.centroids[q], rng)
            else:
                x[i] = self.centroids[q]
        return x


#: ``random_start`` draws a uniform point of the region scaled by this factor about its
#: centroid, so a drone never starts on a facet (where drift alone would switch its region).
START_SHRINK = 0.8


def uniform_point(
    polytope: Any, centroid: np.ndarray, rng: np.random.Generator, shrink: float = START_SHRINK
) -> np.ndarray:
    """A uniform point of the convex ``polytope`` scaled by ``shrink`` about ``centroid``.

    Rejection sampling in the polytope's bounding box (``A y <= b``), then
    ``x = c + shrink (y - c)``; the scaled polytope lies inside the original one because it
    is convex and contains ``c``.

    Examples
    --------
    >>> from secmarl.geometry.polytope import Polytope
    >>> square = Polytope(np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1]]), np.ones(4))
    >>> x = uniform_point(square, np.zeros(2), np.random.default_rng(0))
    >>> bool(np.all(np.abs(x) <= 0.8))
    True
    """
    verts = np.asarray(polytope.vertices, dtype=float)
    low, high = verts.min(axis=0), verts.max(axis=0)
    A, b = np.asarray(polytope.A, dtype=float), np.asarray(polytope.b, dtype=float)
    for _ in range(10_000):
        y = rng.uniform(low, high)
        if np.all(A @ y <= b):
            return centroid + shrink * (y - centroid)
    return np.array(centroid, dtype=float)  # a degenerate (zero-volume) region


#: The keys ``reset(options=...)`` accepts.
RESET_OPTIONS = ("initial", "x")


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _start_options(
    options: Any, agents: Sequence[Any], ids: Sequence[str]
) -> tuple[dict[int, tuple[str, Any]], dict[int, tuple[str, Any]]]:
    """``reset``'s options checked: ``(initial, x)``, each ``{agent index: (key, value)}``."""
    if options is None:
        return {}, {}
    if not isinstance(options, Mapping):
        raise InputError(
            f"must be a dict with keys {' and '.join(map(repr, RESET_OPTIONS))} or None, "
            f"got {type(options).__name__}",
            field="options",
        )
    # other keys are ignored: PettingZoo's API tests pass {"options": 1} and expect a reset
    index = {}
    for i, agent in enumerate(agents):
        index[ids[i]] = i
        index.setdefault(agent.name, i)
    out: dict[str, dict[int, tuple[str, Any]]] = {}
    for key in RESET_OPTIONS:
        entry = options.get(key)
        if entry is None:
            out[key] = {}
            continue
        if not isinstance(entry, Mapping):
            raise InputError(
                f"must map agents to {'regions' if key == 'initial' else 'states'}, "
                f"got {type(entry).__name__}",
                field=f"options.{key}",
            )
        chosen: dict[int, tuple[str, Any]] = {}
        for name, value in entry.items():
            i = index.get(name) if isinstance(name, str) else None
            if i is None:
                raise InputError(
                    f"unknown agent {_short(name)}; the agents are {', '.join(ids)}",
                    field=f"options.{key}",
                )
            if i in chosen:
                raise InputError(
                    f"agent {ids[i]} given twice ({chosen[i][0]!r} and {name!r})",
                    field=f"options.{key}",
                )
            chosen[i] = (name, value)
        out[key] = chosen
    both = sorted(set(out["initial"]) & set(out["x"]))
    if both:
        raise InputError(
            f"{', '.join(ids[i] for i in both)} given both a state (x) and a region (initial)",
            field="options",
        )
    return out["initial"], out["x"]

"""The physical layer of the drone environment: pymunk walls, solid obstacles, drone contact.

The affine dynamics (:mod:`secmarl.envs.dynamics`) say where each drone *wants* to be after a
control period; this layer decides where it *is*, given what it can bump into.  Every drone is a
pymunk circle of radius ``radius`` on a frictionless, inelastic body.  One period works as
follows:

1. each body is placed at its current state ``p`` and given the velocity
   ``v = (x_target - p) / dt`` that lands exactly on the affine solution ``x_target``;
2. ``space.step(dt)`` moves the bodies and lets pymunk detect and resolve contacts (the solver
   removes the velocity component that points into a wall, an obstacle or another drone);
3. a drone that touched nothing during the step is put **exactly** on ``x_target`` (so with no
   contact the environment is the exact zero-order-hold solution, bit for bit); a drone that
   touched something is pushed out of what it penetrates along pymunk's contact normals (the
   whole penetration depth against walls and obstacles, half of it against another drone, which
   takes the other half): it ends on the surface it hit and slides along it (frictionless,
   inelastic contact).

Geometry:

* **walls**: the workspace boundary is always solid.  The wall segments are offset outward by the
  drone radius, so a drone's *centre* can reach the workspace boundary but not cross it (the
  region partition covers exactly the workspace, so a centre on the boundary is still in a region);
* **solid obstacles** (option): regions labelled ``obs`` become static polygons with their true
  geometry; touching one (the drone's disc meets the polygon) is reported as a hit;
* **drone contact** (option): drones collide with each other; otherwise they pass through each
  other (one shape filter group).

pymunk is two-dimensional; for scenarios with ``n != 2`` the layer is a pass-through (targets are
taken as they are, no walls) and the environment terminates drones that leave the workspace.

Examples
--------
>>> import numpy as np
>>> box = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0], [0.0, 5.0]])
>>> layer = PhysicsLayer(box, n_agents=1, radius=0.15)
>>> res = layer.move(np.array([[5.0, 2.0]]), np.array([[5.3, 2.1]]), dt=0.05)
>>> res.x.tolist(), res.contacts.tolist()
([[5.3, 2.1]], [0])
>>> res = layer.move(np.array([[9.95, 2.0]]), np.array([[10.5, 2.0]]), dt=0.05)
>>> bool(res.x[0, 0] <= 10.0 + 1e-6), int(res.contacts[0])
(True, 1)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["PhysicsLayer", "MoveResult", "convex_polygon"]

_WALL = 1
_DRONE = 2
_OBSTACLE = 3
_WALL_THICKNESS = 1.0  # segment radius of the walls; thick so that nothing tunnels through


@dataclass(frozen=True)
class MoveResult:
    """Outcome of one period of :meth:`PhysicsLayer.move`.

    Attributes
    ----------
    x : ndarray, shape (M, 2)
        Positions at the end of the period.
    contacts : ndarray of int, shape (M,)
        Number of shapes (walls, obstacles, drones) each drone touched during the period.
    hit_obstacle : ndarray of bool, shape (M,)
        Whether the drone touched a solid obstacle during the period.
    """

    x: np.ndarray
    contacts: np.ndarray
    hit_obstacle: np.ndarray


def convex_polygon(points: np.ndarray) -> np.ndarray:
    """The vertices of a 2-D convex polygon in counter-clockwise order (duplicates removed).

    Examples
    --------
    >>> convex_polygon(np.array([[1.0, 1.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])).tolist()
    [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    """
    pts = np.unique(np.round(np.asarray(points, dtype=float), 12), axis=0)
    c = pts.mean(axis=0)
    ang = np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0])
    pts = pts[np.argsort(ang)]
    # start at the lowest-then-leftmost vertex, for a canonical order
    start = np.lexsort((pts[:, 0], pts[:, 1]))[0]
    return np.roll(pts, -start, axis=0)


def _halfspaces(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A, b)`` with unit rows, ``A x <= b`` inside a counter-clockwise convex polygon."""
    d = np.roll(poly, -1, axis=0) - poly
    normal = np.stack([d[:, 1], -d[:, 0]], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return normal, np.einsum("ij,ij->i", normal, poly)


class PhysicsLayer:
    """pymunk space with the workspace walls, optional obstacles and the drones.

    Parameters
    ----------
    workspace : ndarray, shape (K, 2), or None
        Vertices of the convex workspace polygon (any order); ``None`` disables the layer.
    n_agents : int
        Number of drones.
    radius : float
        Drone radius (> 0).
    obstacles : sequence of ndarray, optional
        Vertices of the solid obstacle polygons (only used when ``solid_obstacles``).
    solid_obstacles : bool
        Whether ``obstacles`` are solid.
    drone_contact : bool
        Whether drones collide with each other.
    """

    def __init__(
        self,
        workspace: np.ndarray | None,
        n_agents: int,
        radius: float = 0.15,
        obstacles: Sequence[np.ndarray] = (),
        *,
        solid_obstacles: bool = False,
        drone_contact: bool = False,
    ) -> None:
        if not radius > 0:
            raise ValueError(f"drone radius must be positive, got {radius!r}")
        self._args = (
            None if workspace is None else np.asarray(workspace, dtype=float),
            int(n_agents),
            float(radius),
            tuple(np.asarray(o, dtype=float) for o in obstacles),
            bool(solid_obstacles),
            bool(drone_contact),
        )
        self._build()

    # -- pickling: pymunk spaces hold C callbacks, so rebuild from the arguments ---------------
    def __getstate__(self) -> dict:
        return {"args": self._args}

    def __setstate__(self, state: dict) -> None:
        self._args = state["args"]
        self._build()

    @property
    def enabled(self) -> bool:
        """Whether a pymunk space is simulated (2-D workspace given)."""
        return self._space is not None

    @property
    def radius(self) -> float:
        """Drone radius."""
        return self._args[2]

    def _build(self) -> None:
        workspace, n_agents, radius, obstacles, solid, contact = self._args
        self._n = n_agents
        self._touch = np.zeros(n_agents, dtype=np.int64)
        self._hit = np.zeros(n_agents, dtype=bool)
        self._push = np.zeros((n_agents, 2))
        self._no_touch = np.zeros(n_agents, dtype=np.int64)
        self._no_hit = np.zeros(n_agents, dtype=bool)
        self._no_touch.flags.writeable = False
        self._no_hit.flags.writeable = False
        self._seen = set()
        if workspace is None:
            self._space = None
            self._bodies = []
            return
        import pymunk

        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.damping = 1.0
        space.collision_slop = 1e-6
        static = space.static_body
        poly = convex_polygon(workspace)
        self._ws_A, self._ws_b = _halfspaces(poly)
        self._ws_At = np.ascontiguousarray(self._ws_A.T)
        self._obstacle_h = [_halfspaces(convex_polygon(v)) for v in obstacles] if solid else []
        offset = radius + _WALL_THICKNESS
        for k in range(len(poly)):
            a, b = poly[k], poly[(k + 1) % len(poly)]
            d = (b - a) / np.linalg.norm(b - a)
            normal = np.array([d[1], -d[0]])  # outward for a counter-clockwise polygon
            a2 = a + offset * normal - offset * d
            b2 = b + offset * normal + offset * d
            seg = pymunk.Segment(static, tuple(a2), tuple(b2), _WALL_THICKNESS)
            seg.collision_type = _WALL
            seg.elasticity = 0.0
            seg.friction = 0.0
            space.add(seg)
        if solid:
            for verts in obstacles:
                shape = pymunk.Poly(static, [tuple(v) for v in convex_polygon(verts)])
                shape.collision_type = _OBSTACLE
                shape.elasticity = 0.0
                shape.friction = 0.0
                space.add(shape)
        self._bodies = []
        self._index: dict = {}
        group = 0 if contact else 1
        for i in range(n_agents):
            body = pymunk.Body(1.0, float("inf"))
            body.position = (0.0, 0.0)
            circle = pymunk.Circle(body, radius)
            circle.collision_type = _DRONE
            circle.elasticity = 0.0
            circle.friction = 0.0
            circle.filter = pymunk.ShapeFilter(group=group)
            self._index[circle] = i
            space.add(body, circle)
            self._bodies.append(body)
        space.on_collision(_DRONE, None, pre_solve=self._on_contact)
        self._space = space

    def _on_contact(self, arbiter, space, data) -> None:
        a, b = arbiter.shapes
        ia, ib = self._index.get(a), self._index.get(b)
        if ia is not None and ib is not None:
            key = (ia, ib) if ia < ib else (ib, ia)
            if key in self._seen:  # a drone-drone pair matches the handler from both sides
                return
            self._seen.add(key)
            share = 0.5
        else:
            share = 1.0
        cps = arbiter.contact_point_set
        depth = max((-p.distance for p in cps.points), default=0.0)
        n = cps.normal  # from shapes[0] towards shapes[1]
        push = share * max(depth, 0.0) * np.array([n.x, n.y])
        if ia is not None:
            self._touch[ia] += 1
            self._push[ia] -= push
            if b.collision_type == _OBSTACLE:
                self._hit[ia] = True
        if ib is not None:
            self._touch[ib] += 1
            self._push[ib] += push
            if a.collision_type == _OBSTACLE:
                self._hit[ib] = True
        arbiter.process_collision = False

    def _free(self, x: np.ndarray, target: np.ndarray) -> bool:
        """Broad phase: ``True`` when no drone can touch anything while moving ``x -> target``.

        Conservative tests (a ``False`` only means pymunk is stepped): both ends of every drone's
        straight move at least ``radius`` inside the (convex) workspace; for solid obstacles, both
        ends at least ``radius`` outside one common facet of each obstacle; with drone contact,
        the least distance between every pair of linearly moving centres above ``2 radius``.
        """
        r = self.radius + 1e-9
        pts = np.concatenate((x, target))
        if (pts @ self._ws_At > self._ws_b - r).any():
            return False
        M = self._n
        for A, b in self._obstacle_h:
            out = pts @ A.T >= b + r  # (2M, facets)
            if not (out[:M] & out[M:]).any(axis=1).all():
                return False
        if self._args[5] and self._n > 1:
            d0 = x[:, None, :] - x[None, :, :]
            dv = (target - x)[:, None, :] - (target - x)[None, :, :]
            vv = np.einsum("ijk,ijk->ij", dv, dv)
            s = np.clip(-np.einsum("ijk,ijk->ij", d0, dv) / np.where(vv > 0, vv, 1.0), 0.0, 1.0)
            closest = d0 + s[..., None] * dv
            dist2 = np.einsum("ijk,ijk->ij", closest, closest)
            np.fill_diagonal(dist2, np.inf)
            if np.any(dist2 <= (2 * r) ** 2):
                return False
        return True

    def move(self, x: np.ndarray, target: np.ndarray, dt: float) -> MoveResult:
        """Move the drones from ``x`` towards ``target`` for one period ``dt``.

        Parameters
        ----------
        x, target : ndarray, shape (M, n)
            Current positions and where the affine dynamics put the drones.
        dt : float
            Period.

        Returns
        -------
        MoveResult
            ``x`` equals ``target`` exactly for every drone that touched nothing.
        """
        if self._space is None or self._free(x, target):
            return MoveResult(np.array(target, dtype=float), self._no_touch, self._no_hit)
        self._touch[:] = 0
        self._hit[:] = False
        self._push[:] = 0.0
        self._seen: set[tuple[int, int]] = set()
        for i, body in enumerate(self._bodies):
            body.position = (float(x[i, 0]), float(x[i, 1]))
            body.velocity = (
                float((target[i, 0] - x[i, 0]) / dt),
                float((target[i, 1] - x[i, 1]) / dt),
            )
        self._space.step(dt)
        out = np.array(target, dtype=float, copy=True)
        touched = self._touch > 0
        out[touched] += self._push[touched]
        return MoveResult(out, self._touch.copy(), self._hit.copy())

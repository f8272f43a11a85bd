"""Convex polytopes in H- and V-representation (paper Section 2.1).

A :class:`Polytope` is the bounded set ``{x : A x <= b}`` with every row of ``A`` scaled to unit
length, so ``h_j(x) = b_j - A_j x`` is the Euclidean distance of ``x`` to the facet hyperplane
``j`` (positive inside).  The paper writes facets as ``p_j^T x + g_j >= 0``; here
``p_j = -A_j`` and ``g_j = b_j``.  Redundant rows are dropped, so every row is a facet.

Examples
--------
>>> square = Polytope.from_bounds([[0, 1], [0, 1]])
>>> square.centroid.round(6).tolist(), round(square.volume, 6)
([0.5, 0.5], 1.0)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, Delaunay, HalfspaceIntersection, QhullError

__all__ = ["Polytope", "chebyshev_ball", "TOL"]

TOL = 1e-7  # geometric tolerance (distances)


def chebyshev_ball(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray | None, float]:
    """Centre and radius of the largest ball in ``{x : A x <= b}`` (rows of ``A`` unit length).

    The radius is negative for an empty set (the LP lets it go below zero), ``inf`` for an
    unbounded one (capped at ``1e9``); ``(None, -inf)`` if the LP fails.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    b = np.asarray(b, dtype=float).reshape(-1)
    n = A.shape[1]
    norms = np.linalg.norm(A, axis=1)
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = linprog(
        c,
        A_ub=np.hstack([A, norms[:, None]]),
        b_ub=b,
        bounds=[(None, None)] * n + [(None, 1e9)],
        method="highs",
    )
    if res.status == 2:
        return None, -np.inf
    if res.status != 0:
        return None, -np.inf
    r = float(res.x[-1])
    return res.x[:n], (np.inf if r >= 1e9 - 1 else r)


@dataclass(frozen=True, eq=False)
class Polytope:
    """A bounded convex polytope ``{x : A x <= b}`` with unit-length, non-redundant rows.

    Build one with :meth:`from_halfspaces`, :meth:`from_vertices` or :meth:`from_bounds`; the
    constructors check that the set is bounded and full-dimensional and raise ``ValueError``
    otherwise (the scenario loader turns that into a :class:`~secmarl.errors.ScenarioError`).

    Attributes
    ----------
    A : ndarray, shape (k, n)
        Facet normals (outward, unit length).
    b : ndarray, shape (k,)
        Offsets: ``A_j x = b_j`` is facet ``j``.
    """

    A: np.ndarray
    b: np.ndarray
    _vertices: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        A = np.atleast_2d(np.array(self.A, dtype=float))
        b = np.array(self.b, dtype=float).reshape(-1)
        if A.shape[0] != b.shape[0]:
            raise ValueError(f"A has {A.shape[0]} rows but b has {b.shape[0]} entries")
        norms = np.linalg.norm(A, axis=1)
        if np.any(norms < 1e-12):
            raise ValueError("a halfspace row of A is zero")
        if not np.allclose(norms, 1.0, rtol=0, atol=1e-12):
            A, b = A / norms[:, None], b / norms
        A.setflags(write=False)
        b.setflags(write=False)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "b", b)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_halfspaces(cls, A, b) -> Polytope:
        """Polytope ``{x : A x <= b}``; normalises rows and drops redundant ones."""
        A = np.atleast_2d(np.asarray(A, dtype=float))
        b = np.asarray(b, dtype=float).reshape(-1)
        if A.ndim != 2 or A.shape[0] != b.shape[0] or A.shape[1] < 1:
            raise ValueError(
                f"halfspaces need A of shape (k, n) and b of shape (k,), got "
                f"{A.shape} and {b.shape}"
            )
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise ValueError("halfspaces contain non-finite numbers")
        norms = np.linalg.norm(A, axis=1)
        if np.any(norms < 1e-12):
            raise ValueError("a halfspace row of A is zero")
        A, b = A / norms[:, None], b / norms
        centre, radius = chebyshev_ball(A, b)
        if centre is None or radius < -TOL:
            raise ValueError("the halfspaces have an empty intersection")
        if not np.isfinite(radius):
            raise ValueError("the halfspaces do not bound a polytope (unbounded)")
        if radius <= 1e3 * TOL:
            raise ValueError("the polytope is degenerate (no interior)")
        n = A.shape[1]
        if n == 1:
            lo = max((b[i] / A[i, 0] for i in range(len(b)) if A[i, 0] < 0), default=-np.inf)
            hi = min((b[i] / A[i, 0] for i in range(len(b)) if A[i, 0] > 0), default=np.inf)
            verts = np.array([[lo], [hi]])
        else:
            try:
                hs = HalfspaceIntersection(np.hstack([A, -b[:, None]]), centre)
            except QhullError as err:  # pragma: no cover - guarded by the radius test
                raise ValueError(f"halfspace intersection failed: {err}") from None
            verts = _unique_rows(hs.intersections)
        keep = _facet_rows(A, b, verts)
        return cls(A[keep], b[keep], verts)

    @classmethod
    def from_vertices(cls, vertices) -> Polytope:
        """Convex hull of ``vertices`` (shape ``(v, n)``).

        For 2-D input the vertices must be the corners of a convex polygon listed in order
        (either orientation); ``ValueError`` if the polygon is not convex or degenerate.
        """
        V = np.atleast_2d(np.asarray(vertices, dtype=float))
        if V.ndim != 2 or V.shape[0] < V.shape[1] + 1:
            raise ValueError(f"need at least n+1 vertices of dimension n, got shape {V.shape}")
        if not np.all(np.isfinite(V)):
            raise ValueError("vertices contain non-finite numbers")
        n = V.shape[1]
        if n == 2:
            _check_convex_polygon(V)
            return cls._from_polygon(V)
        try:
            hull = ConvexHull(V)
        except QhullError:
            raise ValueError("the polytope is degenerate (its vertices do not span it)") from None
        if hull.volume <= 1e3 * TOL:
            raise ValueError("the polytope is degenerate (zero volume)")
        A, b = hull.equations[:, :-1], -hull.equations[:, -1]
        depth = (b[None, :] - V @ A.T).min(axis=1)  # distance of each point to the boundary
        if np.any(depth > 1e-9 * max(1.0, float(np.abs(V).max()))):
            raise ValueError("some vertices lie inside the convex hull (not a convex polytope)")
        A, b = _dedupe_rows(A, b)
        return cls.from_halfspaces(A, b)

    @classmethod
    def _from_polygon(cls, V: np.ndarray) -> Polytope:
        """H-representation of a checked convex polygon (collinear corners dropped)."""
        area2 = float(
            np.sum(V[:, 0] * np.roll(V, -1, axis=0)[:, 1] - np.roll(V, -1, axis=0)[:, 0] * V[:, 1])
        )
        if area2 < 0:
            V = V[::-1]
        e_in = V - np.roll(V, 1, axis=0)
        e_out = np.roll(V, -1, axis=0) - V
        cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
        scale = float(np.max(np.linalg.norm(e_out, axis=1))) ** 2
        V = V[cross > 1e-9 * scale]
        e = np.roll(V, -1, axis=0) - V
        normals = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]
        b = np.einsum("ij,ij->i", normals, V)
        return cls(normals, b, V.copy())

    @classmethod
    def from_bounds(cls, bounds) -> Polytope:
        """Axis-aligned box ``[[lo_1, hi_1], ..., [lo_n, hi_n]]``."""
        B = np.asarray(bounds, dtype=float)
        if B.ndim != 2 or B.shape[1] != 2:
            raise ValueError(f"bounds must have shape (n, 2), got {B.shape}")
        if np.any(B[:, 0] >= B[:, 1]):
            raise ValueError("every bound needs lo < hi")
        n = B.shape[0]
        eye = np.eye(n)
        corners = np.array(np.meshgrid(*B, indexing="ij")).reshape(n, -1).T
        return cls(np.vstack([eye, -eye]), np.concatenate([B[:, 1], -B[:, 0]]), corners)

    # ------------------------------------------------------------------ properties
    @property
    def dim(self) -> int:
        """Dimension ``n`` of the ambient space."""
        return int(self.A.shape[1])

    @property
    def n_facets(self) -> int:
        """Number of facets (rows)."""
        return int(self.A.shape[0])

    @cached_property
    def vertices(self) -> np.ndarray:
        """Vertices, shape ``(v, n)``; for 2-D in counter-clockwise order."""
        if self._vertices is not None:
            V = self._vertices
        else:
            V = Polytope.from_halfspaces(self.A, self.b)._vertices
        if self.dim == 2:
            c = V.mean(axis=0)
            V = V[np.argsort(np.arctan2(V[:, 1] - c[1], V[:, 0] - c[0]))]
        return V

    @cached_property
    def _mass(self) -> tuple[float, np.ndarray]:
        V = self.vertices
        if self.dim == 1:
            lo, hi = float(V.min()), float(V.max())
            return hi - lo, np.array([(lo + hi) / 2])
        tri = Delaunay(V)
        simplices = V[tri.simplices]  # (s, n+1, n)
        edges = simplices[:, 1:, :] - simplices[:, :1, :]
        vols = np.abs(np.linalg.det(edges)) / float(np.prod(np.arange(1, self.dim + 1)))
        cents = simplices.mean(axis=1)
        total = float(vols.sum())
        return total, (vols[:, None] * cents).sum(axis=0) / total

    @property
    def volume(self) -> float:
        """Lebesgue measure (area in 2-D)."""
        return self._mass[0]

    @property
    def centroid(self) -> np.ndarray:
        """Centre of mass (uniform density), shape ``(n,)``."""
        return self._mass[1].copy()

    @cached_property
    def bbox(self) -> np.ndarray:
        """Bounding box, shape ``(n, 2)`` with columns lo, hi."""
        V = self.vertices
        return np.stack([V.min(axis=0), V.max(axis=0)], axis=1)

    def h(self, points) -> np.ndarray:
        """Facet distances ``h_j(x) = b_j - A_j x``, shape ``(..., k)`` (positive inside)."""
        X = np.asarray(points, dtype=float)
        return self.b - X @ self.A.T

    def contains(self, points, tol: float = 1e-9) -> np.ndarray:
        """Whether each point (shape ``(..., n)``) lies in the closed polytope (within ``tol``)."""
        return np.all(self.h(points) >= -tol, axis=-1)

    def facet_vertices(self, j: int) -> np.ndarray:
        """Vertices lying on facet ``j``."""
        V = self.vertices
        return V[np.abs(V @ self.A[j] - self.b[j]) <= 1e-6 * max(1.0, np.abs(V).max())]


def _unique_rows(X: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    out: list[np.ndarray] = []
    for x in X:
        if not any(np.linalg.norm(x - y) <= tol * max(1.0, np.abs(x).max()) for y in out):
            out.append(x)
    return np.array(out)


def _dedupe_rows(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    keepA: list[np.ndarray] = []
    keepb: list[float] = []
    for a, beta in zip(A, b, strict=True):
        if not any(
            np.allclose(a, a2, atol=1e-9) and abs(beta - b2) <= 1e-9 * max(1, abs(beta))
            for a2, b2 in zip(keepA, keepb, strict=True)
        ):
            keepA.append(a)
            keepb.append(float(beta))
    return np.array(keepA), np.array(keepb)


def _facet_rows(A: np.ndarray, b: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Indices of the rows that support an (n-1)-dimensional facet (first of duplicates)."""
    n = A.shape[1]
    scale = max(1.0, float(np.abs(V).max()))
    keep: list[int] = []
    for j in range(A.shape[0]):
        on = V[np.abs(V @ A[j] - b[j]) <= 1e-7 * scale]
        if len(on) < n:
            continue
        if n > 1 and np.linalg.matrix_rank(on[1:] - on[0], tol=1e-7 * scale) < n - 1:
            continue
        if any(
            np.allclose(A[j], A[i], atol=1e-9) and abs(b[j] - b[i]) <= 1e-9 * scale for i in keep
        ):
            continue
        keep.append(j)
    return np.array(keep, dtype=int)


def _check_convex_polygon(V: np.ndarray) -> None:
    """Raise ``ValueError`` unless ``V`` lists a strictly convex polygon in cyclic order."""
    k = len(V)
    e = np.roll(V, -1, axis=0) - V
    if np.any(np.linalg.norm(e, axis=1) <= 1e3 * TOL):
        raise ValueError("the polygon repeats a vertex (degenerate)")
    cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    scale = float(np.max(np.linalg.norm(e, axis=1))) ** 2
    area = 0.5 * float(
        np.sum(V[:, 0] * np.roll(V, -1, axis=0)[:, 1] - np.roll(V, -1, axis=0)[:, 0] * V[:, 1])
    )
    if np.any(cross > 1e-9 * scale) and np.any(cross < -1e-9 * scale):
        raise ValueError("the polygon is not convex (or its vertices are not in cyclic order)")
    if abs(area) <= 1e3 * TOL:
        raise ValueError("the polygon is degenerate (zero area)")
    # a convex turn everywhere can still wind around twice (a star); the angles must sum to 2pi
    ang = np.arctan2(e[:, 1], e[:, 0])
    turn = np.angle(np.exp(1j * (np.roll(ang, -1) - ang)))
    if abs(abs(turn.sum()) - 2 * np.pi) > 1e-6 or k < 3:
        raise ValueError("the polygon is self-intersecting (not convex)")

"""Polytopic partitions of a workspace (paper Section 2.3).

A :class:`Partition` is a workspace split into full-dimensional convex regions with disjoint
interiors.  Two regions are *adjacent* when they share an ``(n-1)``-dimensional facet piece;
:meth:`Partition.locate` maps points to regions with the facet rule of ``docs/architecture.md``.

Examples
--------
>>> from secmarl.geometry.polytope import Polytope
>>> left, right = Polytope.from_bounds([[0, 1], [0, 1]]), Polytope.from_bounds([[1, 2], [0, 1]])
>>> part = Partition(Polytope.from_bounds([[0, 2], [0, 1]]), (left, right))
>>> part.adjacent(0, 1), part.locate(np.array([[0.5, 0.5], [1.0, 0.5], [3.0, 0.0]])).tolist()
(True, [0, 0, -1])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from secmarl.geometry.polytope import Polytope, chebyshev_ball
from secmarl.util.budget import check_time

__all__ = ["Partition", "PartitionIssue", "partition_of", "FACET_TOL"]

# Points within FACET_TOL of a region count as inside it (closed regions) for point location.
# Larger than rounding of float32 inputs (~1e-8 after a transition) and far below every QP margin,
# so an agent sitting on its crossing facet is "on" it, whatever the rounding, for all agents alike.
FACET_TOL = 1e-6


class _Located(Protocol):
    polytope: Polytope | None


class Partitioned(Protocol):
    """What :func:`partition_of` reads of a scenario (a :class:`secmarl.scenario.Scenario`)."""

    name: str
    workspace: Polytope | None
    regions: Sequence[_Located]


@dataclass(frozen=True)
class PartitionIssue:
    """One problem found by :meth:`Partition.issues`: ``kind`` and the regions involved."""

    kind: str  # "overlap" | "outside" | "gap"
    regions: tuple[int, ...]
    message: str


class Partition:
    """A workspace partitioned into convex regions (paper Sec. 2.3: ``P = U q_j``).

    Parameters
    ----------
    workspace
        The workspace polytope ``P``.
    regions
        The regions ``q_0 .. q_{p-1}`` (scenario order).

    Notes
    -----
    The constructor does not validate; :meth:`issues` lists overlaps, regions outside the
    workspace and gaps (the scenario loader reports them as errors).
    """

    def __init__(self, workspace: Polytope, regions: Sequence[Polytope]) -> None:
        self.workspace = workspace
        self.regions: tuple[Polytope, ...] = tuple(regions)
        dims = {r.dim for r in self.regions} | {workspace.dim}
        if len(dims) != 1:
            raise ValueError(f"regions and workspace have different dimensions {sorted(dims)}")
        self.dim = workspace.dim
        self._facets: dict[tuple[int, int], int] = {}
        self._adjacency_done = False

    def __len__(self) -> int:
        return len(self.regions)

    # ------------------------------------------------------------------ validation
    def issues(self, tol: float = 1e-6) -> list[PartitionIssue]:
        """Overlaps, regions outside the workspace and gaps (empty list: a valid partition)."""
        out: list[PartitionIssue] = []
        ws = self.workspace
        for i, r in enumerate(self.regions):
            if not np.all(ws.contains(r.vertices, tol=tol)):
                worst = float(-ws.h(r.vertices).min())
                out.append(
                    PartitionIssue("outside", (i,), f"extends {worst:.3g} outside the workspace")
                )
        boxes = np.array([r.bbox for r in self.regions])
        for i in range(len(self.regions)):
            for j in range(i + 1, len(self.regions)):
                lo = np.maximum(boxes[i, :, 0], boxes[j, :, 0])
                hi = np.minimum(boxes[i, :, 1], boxes[j, :, 1])
                if np.any(hi - lo <= tol):
                    continue
                ri, rj = self.regions[i], self.regions[j]
                _, radius = chebyshev_ball(np.vstack([ri.A, rj.A]), np.concatenate([ri.b, rj.b]))
                if radius > tol:
                    out.append(
                        PartitionIssue("overlap", (i, j), f"overlaps with radius {radius:.3g}")
                    )
        if not any(p.kind in ("overlap", "outside") for p in out):
            total = sum(r.volume for r in self.regions)
            if total < ws.volume * (1 - 1e-7) - tol:
                out.append(
                    PartitionIssue(
                        "gap",
                        (),
                        f"regions cover {total:.6g} of the "
                        f"workspace's {ws.volume:.6g}: there are gaps",
                    )
                )
        return out

    # ------------------------------------------------------------------ adjacency
    def _compute_adjacency(self) -> None:
        if self._adjacency_done:
            return
        R = self.regions
        boxes = np.array([r.bbox for r in R]) if R else np.zeros((0, self.dim, 2))
        for i in range(len(R)):
            check_time("abstraction (adjacency)", i, "regions done")  # plan --timeout
            for j in range(i + 1, len(R)):
                lo = np.maximum(boxes[i, :, 0], boxes[j, :, 0])
                hi = np.minimum(boxes[i, :, 1], boxes[j, :, 1])
                if np.any(hi - lo < -1e-6):
                    continue
                pair = _shared_facet_rows(R[i], R[j])
                if pair is not None:
                    self._facets[(i, j)] = pair[0]
                    self._facets[(j, i)] = pair[1]
        self._adjacency_done = True

    def adjacent(self, i: int, j: int) -> bool:
        """Whether regions ``i != j`` share an ``(n-1)``-dimensional facet piece."""
        self._compute_adjacency()
        return (i, j) in self._facets

    def shared_facet(self, i: int, j: int) -> int:
        """Row of region ``i``'s H-representation whose facet touches region ``j``."""
        self._compute_adjacency()
        try:
            return self._facets[(i, j)]
        except KeyError:
            raise ValueError(f"regions {i} and {j} are not adjacent") from None

    def neighbours(self, i: int) -> tuple[int, ...]:
        """Regions adjacent to region ``i`` (sorted)."""
        self._compute_adjacency()
        return tuple(sorted(j for (a, j) in self._facets if a == i))

    @property
    def adjacency(self) -> tuple[tuple[int, int], ...]:
        """All adjacent pairs ``(i, j)`` with ``i < j``."""
        self._compute_adjacency()
        return tuple(sorted((i, j) for (i, j) in self._facets if i < j))

    # ------------------------------------------------------------------ point location
    def locate(self, points, previous=None, tol: float = FACET_TOL) -> np.ndarray:
        """Region index of every point (``-1`` outside every region).

        Parameters
        ----------
        points : array_like, shape (..., n)
        previous : array_like of int, shape (...), optional
            Region of the previous sample per point (``-1``: none).  A point in several closed
            regions keeps ``previous`` if it is among them, else gets the lowest index.
        tol : float
            Distance tolerance of the closed regions.

        Returns
        -------
        ndarray of int, shape (...)
        """
        X = np.asarray(points, dtype=float)
        if X.shape[-1] != self.dim:
            raise ValueError(f"points must have last dimension {self.dim}, got {X.shape}")
        flat = X.reshape(-1, self.dim)
        member = (
            np.stack([r.contains(flat, tol) for r in self.regions], axis=1)
            if self.regions
            else np.zeros((len(flat), 0), bool)
        )
        first = np.where(member.any(axis=1), member.argmax(axis=1), -1)
        if previous is not None:
            prev = np.broadcast_to(np.asarray(previous, dtype=int), X.shape[:-1]).reshape(-1)
            ok = (prev >= 0) & (prev < len(self.regions))
            keep = np.zeros(len(flat), bool)
            keep[ok] = member[np.nonzero(ok)[0], prev[ok]]
            first = np.where(keep, prev, first)
        return first.reshape(X.shape[:-1])


def _shared_facet_rows(p: Polytope, q: Polytope) -> tuple[int, int] | None:
    """Facet rows ``(j_p, j_q)`` on a common hyperplane whose pieces overlap in dim ``n-1``."""
    n = p.dim
    scale = max(1.0, float(np.abs(p.b).max()), float(np.abs(q.b).max()))
    for jp in range(p.n_facets):
        for jq in range(q.n_facets):
            if not (
                np.allclose(p.A[jp], -q.A[jq], atol=1e-7) and abs(p.b[jp] + q.b[jq]) <= 1e-7 * scale
            ):
                continue
            a, beta = p.A[jp], p.b[jp]
            if n == 2:  # facets are segments: compare their extents along the common line
                t = np.array([-a[1], a[0]])
                sp_, sq = p.facet_vertices(jp) @ t, q.facet_vertices(jq) @ t
                if min(sp_.max(), sq.max()) - max(sp_.min(), sq.min()) > 1e-6:
                    return jp, jq
                continue
            x0 = a * beta  # a point of the hyperplane (|a| = 1)
            A_rest = np.vstack([np.delete(p.A, jp, 0), np.delete(q.A, jq, 0)])
            b_rest = np.concatenate([np.delete(p.b, jp), np.delete(q.b, jq)])
            if n == 1:
                if np.all(A_rest @ x0 <= b_rest + 1e-9):
                    return jp, jq
                continue
            # orthonormal basis of the hyperplane
            _, _, vt = np.linalg.svd(a[None, :])
            basis = vt[1:].T  # (n, n-1)
            Ah = A_rest @ basis
            bh = b_rest - A_rest @ x0
            norms = np.linalg.norm(Ah, axis=1)
            parallel = norms < 1e-12
            if np.any(bh[parallel] < -1e-9):
                continue
            Ah, bh = Ah[~parallel] / norms[~parallel, None], bh[~parallel] / norms[~parallel]
            if len(Ah) == 0:
                return jp, jq
            _, radius = chebyshev_ball(Ah, bh)
            if radius > 1e-6:
                return jp, jq
    return None


def partition_of(scenario: Partitioned) -> Partition:
    """The :class:`Partition` of a geometric scenario (cached on the scenario)."""
    cached = getattr(scenario, "_partition", None)
    if cached is not None:
        return cached
    if scenario.workspace is None:
        raise ValueError(f"scenario {scenario.name!r} is abstract: it has no partition")
    return Partition(scenario.workspace, tuple(r.polytope for r in scenario.regions))

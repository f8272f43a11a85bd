"""Polytopes and partitions against independent oracles (shoelace, brute-force enumeration)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from secmarl.geometry import Partition, Polytope


def _shoelace(V):
    x, y = V[:, 0], V[:, 1]
    x2, y2 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y2 - x2 * y
    area = cross.sum() / 2
    cx = ((x + x2) * cross).sum() / (6 * area)
    cy = ((y + y2) * cross).sum() / (6 * area)
    return abs(area), np.array([cx, cy])


def _convex_polygon(rng, k):
    ang = np.sort(rng.uniform(0, 2 * np.pi, k))
    r = rng.uniform(0.5, 2.0)
    return np.stack(
        [r * np.cos(ang) + rng.uniform(-3, 3), r * np.sin(ang) + rng.uniform(-3, 3)], axis=1
    )


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(3, 9))
def test_polygon_area_centroid_and_contains(seed, k):
    rng = np.random.default_rng(seed)
    V = _convex_polygon(rng, k)
    edges = np.roll(V, -1, axis=0) - V
    if np.min(np.linalg.norm(edges, axis=1)) < 1e-3:
        return
    p = Polytope.from_vertices(V)
    area, cen = _shoelace(V)
    assert p.volume == pytest.approx(area, rel=1e-9)
    assert np.allclose(p.centroid, cen, atol=1e-9)
    pts = rng.uniform(V.min(0) - 0.5, V.max(0) + 0.5, size=(200, 2))
    # oracle: left of every counter-clockwise edge
    rel = pts[:, None, :] - V[None, :, :]
    inside = np.all(
        edges[None, :, 0] * rel[:, :, 1] - edges[None, :, 1] * rel[:, :, 0] >= 0, axis=1
    )
    got = p.contains(pts)
    margin = np.abs(p.h(pts)).min(axis=1) > 1e-9
    assert np.array_equal(got[margin], inside[margin])
    # rows are unit length and every vertex is on two facets
    assert np.allclose(np.linalg.norm(p.A, axis=1), 1.0)
    assert p.n_facets == k


def test_halfspace_vertices_by_brute_force():
    rng = np.random.default_rng(3)
    for _ in range(20):
        A = rng.normal(size=(7, 2))
        b = rng.uniform(0.5, 2.0, size=7)  # the origin is interior
        try:
            p = Polytope.from_halfspaces(A, b)
        except ValueError:
            continue  # unbounded draw
        # oracle: every pairwise intersection of boundary lines that satisfies all rows
        cand = []
        for i, j in itertools.combinations(range(7), 2):
            M = A[[i, j]]
            if abs(np.linalg.det(M)) < 1e-12:
                continue
            x = np.linalg.solve(M, b[[i, j]])
            if np.all(A @ x <= b + 1e-9):
                cand.append(x)
        cand = np.unique(np.round(cand, 9), axis=0)
        got = np.unique(np.round(p.vertices, 9), axis=0)
        assert np.allclose(cand, got, atol=1e-8)


def test_redundant_rows_are_dropped_and_bad_sets_rejected():
    A = [[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1]]
    p = Polytope.from_halfspaces(A, [1, 0, 1, 0, 5])  # x1 + x2 <= 5 is redundant
    assert p.n_facets == 4
    with pytest.raises(ValueError, match="unbounded"):
        Polytope.from_halfspaces([[1, 0], [0, 1]], [1, 1])
    with pytest.raises(ValueError, match="empty"):
        Polytope.from_halfspaces([[1, 0], [-1, 0], [0, 1], [0, -1]], [0, -1, 1, 0])
    with pytest.raises(ValueError, match="degenerate"):
        Polytope.from_halfspaces([[1, 0], [-1, 0], [0, 1], [0, -1]], [1, -1, 1, 0])
    with pytest.raises(ValueError, match="not convex"):
        Polytope.from_vertices([[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]])
    with pytest.raises(ValueError, match="not convex"):
        Polytope.from_vertices([[0, 0], [2, 0], [0, 2], [2, 2]])  # a bow tie


def test_simplex_in_3d():
    V = np.array([[0, 0, 0], [2, 0, 0], [0, 3, 0], [0, 0, 1.5]])
    p = Polytope.from_vertices(V)
    assert p.n_facets == 4
    assert p.volume == pytest.approx(abs(np.linalg.det(V[1:] - V[0])) / 6)
    assert np.allclose(p.centroid, V.mean(axis=0))  # centre of mass of a simplex


def _grid(rows, cols):
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    regions = tuple(Polytope.from_bounds([[c, c + 1], [r, r + 1]]) for r, c in cells)
    return cells, Partition(Polytope.from_bounds([[0, cols], [0, rows]]), regions)


def test_grid_adjacency_is_edge_sharing():
    cells, part = _grid(3, 4)
    assert part.issues() == []
    for (i, a), (j, b) in itertools.permutations(enumerate(cells), 2):
        expected = abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1  # corner contact is not adjacency
        assert part.adjacent(i, j) == expected
        if expected:
            k = part.shared_facet(i, j)
            normal = part.regions[i].A[k]
            assert np.allclose(normal, [b[1] - a[1], b[0] - a[0]])


def test_t_junction_adjacency():
    left = Polytope.from_bounds([[0, 1], [0, 2]])
    low = Polytope.from_bounds([[1, 2], [0, 1]])
    high = Polytope.from_bounds([[1, 2], [1, 2]])
    part = Partition(Polytope.from_bounds([[0, 2], [0, 2]]), (left, low, high))
    assert part.neighbours(0) == (1, 2)
    assert part.shared_facet(0, 1) == part.shared_facet(0, 2)
    assert np.allclose(left.A[part.shared_facet(0, 1)], [1, 0])


def test_locate_facet_rule_against_brute_force():
    cells, part = _grid(2, 3)
    rng = np.random.default_rng(7)
    pts = np.concatenate(
        [
            rng.uniform(-0.5, 3.5, size=(300, 2)),
            rng.integers(0, 4, size=(100, 2)).astype(float),  # grid points
            np.stack([rng.integers(0, 4, 100), rng.uniform(0, 2, 100)], 1),
        ]
    )
    prev = rng.integers(-1, len(cells), size=len(pts))

    def oracle(x, p):
        inside = [i for i, (r, c) in enumerate(cells) if c <= x[0] <= c + 1 and r <= x[1] <= r + 1]
        if not inside:
            return -1
        return p if p in inside else min(inside)

    assert part.locate(pts).tolist() == [oracle(x, -1) for x in pts]
    assert part.locate(pts, prev).tolist() == [oracle(x, p) for x, p in zip(pts, prev, strict=True)]
    # batch shapes are kept
    assert part.locate(pts[:12].reshape(3, 4, 2)).shape == (3, 4)


def test_issues_overlap_gap_outside():
    ws = Polytope.from_bounds([[0, 2], [0, 1]])
    a = Polytope.from_bounds([[0, 1], [0, 1]])
    kinds = {
        "overlap": (a, Polytope.from_bounds([[0.5, 2], [0, 1]])),
        "gap": (a, Polytope.from_bounds([[1.5, 2], [0, 1]])),
        "outside": (a, Polytope.from_bounds([[1, 2.5], [0, 1]])),
    }
    for kind, regions in kinds.items():
        issues = Partition(ws, regions).issues()
        assert [i.kind for i in issues] == [kind]


def test_boxes_in_3d_adjacency_and_locate():
    boxes = [
        [[0, 1], [0, 1], [0, 1]],
        [[1, 2], [0, 1], [0, 1]],
        [[0, 2], [1, 2], [0, 1]],
        [[0, 1], [0, 1], [1, 2]],
    ]
    regions = tuple(Polytope.from_bounds(b) for b in boxes)
    ws = Polytope.from_bounds([[0, 2], [0, 2], [0, 2]])
    part = Partition(ws, regions)
    kinds = [i.kind for i in part.issues()]
    assert kinds == ["gap"]  # [1,2]x[0,2]x[1,2] and [0,1]x[1,2]x[1,2] are not covered
    assert part.neighbours(0) == (1, 2, 3)  # face contact
    assert not part.adjacent(1, 3)  # they meet in an edge only
    assert part.adjacent(1, 2) and part.adjacent(2, 0)
    pts = np.array([[0.5, 0.5, 0.5], [1.0, 0.5, 0.5], [1.5, 1.5, 0.5], [1.5, 1.5, 1.5]])
    assert part.locate(pts).tolist() == [0, 0, 2, -1]
    assert part.locate(pts, previous=np.array([-1, 1, 0, 0])).tolist() == [0, 1, 2, -1]
    cube = Polytope.from_vertices(
        np.array(list(itertools.product([0, 1], repeat=3)) + [[0.5, 0.5, 0.0]])
    )  # a point on a face is fine
    assert cube.n_facets == 6
    with pytest.raises(ValueError, match="inside"):
        Polytope.from_vertices(
            np.array(list(itertools.product([0, 1], repeat=3)) + [[0.5, 0.5, 0.5]])
        )

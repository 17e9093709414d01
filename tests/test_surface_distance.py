"""The slicer's shortcuts give the answers of the plain computations, checked against other libraries.

`sim.slicing.SurfaceDistance` (the distance to a fixed surface, bounds
tightened, candidates from a tree) against coal's distance from a point;
`sim.mesh.unique_rows` (rows as one integer key) against numpy's
``unique(axis=0)``.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.mesh import unique_rows
from sim.slicing import SurfaceDistance
from tests.test_slicing import torus


def torus_and_a_sail() -> np.ndarray:
    """The test torus's triangles and one triangle far larger than the rest, over its hole (a cap's fan is such)."""
    mesh = torus()
    sail = np.array([[[-6.0, -6.0, 3.0], [6.0, -6.0, 3.0], [0.0, 7.0, 3.0]]])
    return np.concatenate([mesh.vertices[mesh.faces], sail])


def coal_distance(tri: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Each point's distance to the triangle soup: coal's, from a sphere of (almost) no radius at the point."""
    import coal

    model = coal.BVHModelOBBRSS()
    model.beginModel(len(tri), 3 * len(tri))
    model.addVertices(tri.reshape(-1, 3))
    model.addTriangles(np.arange(3 * len(tri)).reshape(-1, 3))
    model.endModel()
    dot = coal.Sphere(1e-12)
    out = []
    for p in points:
        at = coal.Transform3s()
        at.setTranslation(np.asarray(p, dtype=np.float64))
        out.append(coal.distance(model, coal.Transform3s(), dot, at, coal.DistanceRequest(), coal.DistanceResult()))
    return np.array(out) + 1e-12


def test_the_distance_to_a_fixed_surface_is_coals_with_the_large_triangle_too() -> None:
    tri = torus_and_a_sail()
    near = SurfaceDistance(tri)
    assert len(near.large) == 1  # the sail is measured always, not found in the tree
    rng = np.random.default_rng(3)
    points = np.concatenate([rng.uniform(-13.0, 13.0, (400, 3)), rng.uniform([-3, -3, 2.5], [3, 3, 4.0], (100, 3))])
    truth = coal_distance(tri, points)
    # any upper bound will do: the distance to one corner of the mesh, or far more than needed
    corner = np.linalg.norm(points - tri[rng.integers(len(tri)), 0], axis=1)
    for upper in (corner, np.full(len(points), 1e3)):
        assert np.allclose(near.distance(points, upper), truth, rtol=0.0, atol=1e-7)
    # the points over the hole are nearest to the sail, 0.5 from it at the least
    assert np.all(truth[400:] <= 1.0)


@pytest.mark.parametrize(
    "rows",
    [
        np.array([[3, 1], [0, 2], [3, 1], [0, 0], [2, 9]]),
        np.array([[5, 1, 2], [1, 2, 5], [5, 1, 2], [0, 0, 7]]),
        np.array([[-1, 2], [4, -3], [-1, 2]]),  # negative: numpy's own unique
        np.array([[2**40, 1], [3, 2**40], [2**40, 1]]),  # too wide for one key: numpy's own unique
        np.zeros((0, 2), dtype=np.int64),
    ],
)
def test_unique_rows_are_numpys(rows: np.ndarray) -> None:
    want = np.unique(rows, axis=0, return_index=True, return_inverse=True, return_counts=True)
    got = unique_rows(rows)
    assert got[0].shape == want[0].shape
    for a, b in zip(got, want):
        assert np.array_equal(a, np.asarray(b).reshape(a.shape))


def test_unique_rows_of_a_meshs_edges_are_numpys() -> None:
    f = torus().faces
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    want = np.unique(edges, axis=0, return_index=True, return_inverse=True, return_counts=True)
    got = unique_rows(edges)
    for a, b in zip(got, want):
        assert np.array_equal(a, np.asarray(b).reshape(a.shape))

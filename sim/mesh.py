"""Triangle meshes: the `TriMesh` type, loading from files, hulls, volume and point-in-mesh tests.

The core geometry every other mesh module builds on: `sim.mesh_repair` turns
broken exports into closed components, `sim.decompose` splits concave meshes
into convex pieces (and caches them), `sim.footprint` cuts planar slabs into
convex prisms exactly. Vertices are in scene units; faces are counter-clockwise
seen from outside.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sim.errors import SceneError

Vertices = NDArray[np.float64]
Faces = NDArray[np.int64]


@dataclass(frozen=True)
class TriMesh:
    """A triangle mesh as arrays.

    Attributes:
        vertices: N x 3 vertex positions [scene units].
        faces: M x 3 vertex indices, counter-clockwise seen from outside.
    """

    vertices: Vertices
    faces: Faces

    @property
    def volume(self) -> float:
        """Enclosed volume [scene units^3] (signed tetrahedra; exact for a closed mesh)."""
        return mesh_volume(self.vertices, self.faces)


def mesh_volume(vertices: Vertices, faces: Faces) -> float:
    """Volume [scene units^3] enclosed by a closed, outward-oriented triangle mesh."""
    v = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


def load_mesh(path: Path, scale: Sequence[float] = (1.0, 1.0, 1.0), *, field: str = "mesh") -> TriMesh:
    """A mesh file (`.obj`, `.stl`, `.dae`, ...) as one triangle mesh, scaled per axis.

    Args:
        path: The file.
        scale: Per-axis scale applied to the vertices.
        field: The scene-file field that named it, for error messages.

    Raises:
        SceneError: missing, unreadable or empty file.
    """
    import trimesh

    if not path.is_file():
        raise SceneError(f"{field}: mesh file {str(path)!r} does not exist")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as e:  # trimesh raises many kinds on a bad file
        raise SceneError(f"{field}: cannot read mesh {str(path)!r}: {e}") from None
    verts = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
    if len(verts) < 4 or len(faces) < 4:
        raise SceneError(
            f"{field}: mesh {str(path)!r} has no closed surface ({len(verts)} vertices, {len(faces)} faces)"
        )
    if not np.all(np.isfinite(verts)):
        raise SceneError(f"{field}: mesh {str(path)!r} has non-finite vertices")
    verts = verts * np.asarray(scale, dtype=np.float64)
    if np.prod(scale) < 0:  # a mirroring scale turns the faces inside out
        faces = faces[:, ::-1].copy()
    return TriMesh(verts, faces)


def convex_hull(mesh: TriMesh) -> TriMesh:
    """The convex hull of a mesh's vertices, outward-oriented."""
    from scipy.spatial import ConvexHull

    try:
        hull = ConvexHull(mesh.vertices)
    except Exception as e:  # qhull: flat or degenerate input
        raise SceneError(f"a mesh is flat or degenerate (no convex hull): {e}") from None
    faces = np.asarray(hull.simplices, dtype=np.int64).copy()
    v = mesh.vertices
    centre = v[hull.vertices].mean(axis=0)
    normals = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    flip = np.einsum("ij,ij->i", normals, v[faces[:, 0]] - centre) < 0
    faces[flip] = faces[flip][:, ::-1]
    used = np.unique(faces)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return TriMesh(v[used].copy(), remap[faces])


def is_convex(mesh: TriMesh, *, tolerance: float | None = None) -> bool:
    """Whether the mesh's surface lies on its convex hull's boundary, so the hull is the mesh exactly.

    Every triangle must lie in the plane of a hull facet (within ``tolerance``
    [scene units], default 1e-6 of the bounding-box diagonal). The test reads
    no winding, so it holds for meshes whose export left faces misoriented.
    """
    from scipy.spatial import ConvexHull

    v = np.asarray(mesh.vertices, dtype=np.float64)
    diag = float(np.linalg.norm(np.ptp(v, axis=0)))
    tol = tolerance if tolerance is not None else max(diag, 1e-12) * 1e-6
    try:
        eq = ConvexHull(v).equations
    except Exception:  # qhull: flat or degenerate input
        return False
    # planes of the hull, each once (qhull splits a facet into triangles)
    _, first = np.unique(np.round(eq / tol), axis=0, return_index=True)
    eq = eq[first]
    tri = v[mesh.faces]
    for s in range(0, len(tri), 4096):
        t = tri[s : s + 4096]
        dist = np.abs(np.einsum("fjk,pk->fpj", t, eq[:, :3]) + eq[None, :, 3, None]).max(axis=2)
        if not np.all(dist.min(axis=1) <= tol):
            return False
    return True


def inradius_bound(vertices: NDArray[np.float64]) -> float:
    """Distance [scene units] from the vertex mean of a convex point set to its hull's nearest face.

    A lower bound of the hull's inradius: eroding by less than it keeps the vertex mean inside.
    """
    from scipy.spatial import ConvexHull

    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    try:
        hull = ConvexHull(v)
    except Exception as e:  # qhull: flat or degenerate input
        raise SceneError(f"a convex piece is flat or degenerate (no convex hull): {e}") from None
    centre = v[hull.vertices].mean(axis=0)
    return float(-np.max(hull.equations[:, :3] @ centre + hull.equations[:, 3]))


def erode_convex(vertices: NDArray[np.float64], depth: float) -> TriMesh:
    """The convex hull of ``vertices`` with every face moved ``depth`` [scene units] inwards.

    The eroded piece is the set of points at least ``depth`` inside the hull
    (a Minkowski erosion), so a part made of eroded pieces that touches an
    obstacle overlaps the original part by at most about ``depth``.

    Raises:
        SceneError: ``depth`` is negative or not below `inradius_bound` (nothing would be left).
    """
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    limit = inradius_bound(v)
    if not (0.0 <= depth < limit):
        raise SceneError(f"cannot erode a convex piece by {depth:g}: must be in [0, {limit:.4g})")
    if depth == 0.0:
        return convex_hull(TriMesh(v, np.zeros((0, 3), dtype=np.int64)))
    hull = ConvexHull(v)
    centre = v[hull.vertices].mean(axis=0)
    halfspaces = hull.equations.copy()
    halfspaces[:, 3] += depth  # n.x + b <= 0  ->  n.x + b + depth <= 0
    inter = HalfspaceIntersection(halfspaces, centre)
    return convex_hull(TriMesh(np.asarray(inter.intersections, dtype=np.float64), np.zeros((0, 3), dtype=np.int64)))


def parity_inside(
    mesh: TriMesh,
    points: NDArray[np.float64],
    chunk: int = 256,
    *,
    direction: Sequence[float] = (0.5783502691896258, 0.5753502691896258, 0.5776502691896258),
) -> NDArray[np.bool_]:
    """Whether each point is inside the mesh: a ray from it crosses the surface an odd number of times.

    Reads no winding, so misoriented faces do not matter; the default ray
    ``direction`` is oblique so it rarely grazes an edge.
    """
    tri = mesh.vertices[mesh.faces]
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-300
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    out = np.empty(len(points), dtype=bool)
    for s in range(0, len(points), chunk):
        o = points[s : s + chunk]
        sv = o[:, None, :] - tri[None, :, 0, :]
        u = np.einsum("pfk,fk->pf", sv, p) * inv
        q = np.cross(sv, e1[None, :, :])
        w = (q @ d) * inv
        t = np.einsum("fk,pfk->pf", e2, q) * inv
        hits = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0)
        out[s : s + chunk] = hits.sum(axis=1) % 2 == 1
    return out


def winding_inside(mesh: TriMesh, points: NDArray[np.float64], chunk: int = 2048) -> NDArray[np.bool_]:
    """Whether each point is inside the closed mesh (generalised winding number > 0.5)."""
    tri = mesh.vertices[mesh.faces]
    out = np.empty(len(points), dtype=bool)
    for s in range(0, len(points), chunk):
        p = points[s : s + chunk]
        a = tri[None, :, 0, :] - p[:, None, :]
        b = tri[None, :, 1, :] - p[:, None, :]
        c = tri[None, :, 2, :] - p[:, None, :]
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        det = np.einsum("ijk,ijk->ij", a, np.cross(b, c))
        div = (
            la * lb * lc
            + np.einsum("ijk,ijk->ij", a, b) * lc
            + np.einsum("ijk,ijk->ij", a, c) * lb
            + np.einsum("ijk,ijk->ij", b, c) * la
        )
        w = np.arctan2(det, div).sum(axis=1) / (2.0 * math.pi)
        out[s : s + chunk] = w > 0.5
    return out


def convex_inside(piece: TriMesh, points: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether each point is inside the convex, outward-oriented piece."""
    v = piece.vertices
    f = piece.faces
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    off = np.einsum("ij,ij->i", n, v[f[:, 0]])
    return np.all(points @ n.T <= off[None, :] + 1e-9 * np.linalg.norm(n, axis=1)[None, :], axis=1)

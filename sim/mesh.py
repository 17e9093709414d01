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


def face_cross(tri: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each triangle's ``(b - a) x (c - a)``: normal to it by its winding, twice its area long.

    Args:
        tri: Triangles' corners ``a, b, c``, shape ``(..., 3, 3)`` (one triangle: ``(3, 3)``).
    """
    return np.cross(tri[..., 1, :] - tri[..., 0, :], tri[..., 2, :] - tri[..., 0, :])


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
    normals = face_cross(v[faces])
    flip = np.einsum("ij,ij->i", normals, v[faces[:, 0]] - centre) < 0
    faces[flip] = faces[flip][:, ::-1]
    used = np.unique(faces)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return TriMesh(v[used].copy(), remap[faces])


#: How many face-plane pairs `is_convex` measures at once (bounds its memory on a big hull).
CONVEX_CHUNK = 1 << 20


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
    used = v[np.unique(np.asarray(mesh.faces, dtype=np.int64))]
    step = max(1, min(4096, CONVEX_CHUNK // len(eq)))  # points or faces x planes at a time: memory bounded
    for s in range(0, len(used), step):  # a corner inside the hull (a dent) answers at once
        if np.any((used[s : s + step] @ eq[:, :3].T + eq[:, 3]).max(axis=1) < -tol):
            return False
    tri = v[mesh.faces]
    tri = tri[~_on_nearest_plane(tri, eq, tol, diag)]  # most faces: the hull plane nearest their own
    for s in range(0, len(tri), step):
        t = tri[s : s + step]
        dist = np.abs(np.einsum("fjk,pk->fpj", t, eq[:, :3]) + eq[None, :, 3, None]).max(axis=2)
        if not np.all(dist.min(axis=1) <= tol):
            return False
    return True


def _on_nearest_plane(tri: NDArray[np.float64], eq: NDArray[np.float64], tol: float, size: float) -> NDArray[np.bool_]:
    """Which triangles lie within ``tol`` of the hull plane nearest their own plane (either winding).

    A plane is a point (normal, offset / size) in four dimensions, and a k-d
    tree finds its nearest hull plane; only that plane's distance to the
    three corners decides. A face it does not clear (a sliver, whose own
    normal is ill-defined) is left to the test against every plane.
    """
    from scipy.spatial import cKDTree

    n = face_cross(tri)
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 0.0
    n = np.where(ok[:, None], n / np.where(ok, norm, 1.0)[:, None], 0.0)
    off = -np.einsum("ij,ij->i", n, tri[:, 0])
    scale = max(size, 1e-300)
    tree = cKDTree(np.column_stack([eq[:, :3], eq[:, 3] / scale]))
    near = np.zeros(len(tri), dtype=bool)
    for sign in (1.0, -1.0):
        _, k = tree.query(np.column_stack([sign * n, sign * off / scale]))
        plane = eq[k]
        dist = np.abs(np.einsum("fjk,fk->fj", tri, plane[:, :3]) + plane[:, 3:4]).max(axis=1)
        near |= ok & (dist <= tol)
    return near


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


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.cross`` over the last axis, broadcast, without its axis bookkeeping (a hot path)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


class RayParity:
    """Ray parity against a triangle soup along one direction, testing only triangles a ray can reach.

    The triangles are boxed in a frame whose third axis is the ray, and the
    boxes are binned in a grid across the ray: a point is tested only
    against the triangles of its cell whose boxes hold it and reach past it
    along the ray. Moller-Trumbore per point and triangle; a point counts
    as inside when its ray crosses the surface an odd number of times
    (windings are not read). Batches of any size cost about the same per
    point: the few probes of a slicer's part as much as a Monte Carlo cloud.
    """

    #: At most this many (triangle, cell) entries in the grid, or four per triangle if more.
    MAX_ENTRIES = 2_000_000
    #: At most about this many (point, triangle) pairs tested at once.
    MAX_PAIRS = 500_000

    def __init__(self, tri: NDArray[np.float64], direction: Sequence[float]) -> None:
        d = np.asarray(direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        u = np.cross(d, (1.0, 0.0, 0.0) if abs(d[0]) < 0.9 else (0.0, 1.0, 0.0))
        u /= np.linalg.norm(u)
        self.frame = np.array([u, np.cross(d, u), d])  # rows: u, v, the ray
        tri = np.asarray(tri, dtype=np.float64).reshape(-1, 3, 3)
        local = tri @ self.frame.T
        size = float(np.max(np.ptp(tri.reshape(-1, 3), axis=0))) if len(tri) else 1.0
        slack = 1e-9 * max(size, 1e-300)
        self.lo, self.hi = local.min(axis=1) - slack, local.max(axis=1) + slack
        self.a = tri[:, 0]
        self.e1 = tri[:, 1] - tri[:, 0]
        self.e2 = tri[:, 2] - tri[:, 0]
        self.pv = np.cross(d, self.e2)
        det = np.einsum("ij,ij->i", self.e1, self.pv)
        ok = np.abs(det) > 1e-300
        self.inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        self.d = d
        self.g0, self.cell, self.g, self.entries, self.start = self._grid(np.flatnonzero(ok))

    def _grid(
        self, live: NDArray[np.int64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], int, NDArray[np.int64], NDArray[np.int64]]:
        """Bin the boxes of the triangles a ray can hit (``live``) in a grid across the ray.

        Returns:
            The grid's low corner (2,), its cell size (2,), its cells per side, the
            triangles of each cell one after another, and where each cell starts in them.
        """
        lo, hi = self.lo[live, :2], self.hi[live, :2]
        g0 = lo.min(axis=0) if len(live) else np.zeros(2)
        span = (hi.max(axis=0) - g0) if len(live) else np.ones(2)
        g = int(min(256, max(1, round(2.0 * math.sqrt(len(live))))))
        cap = max(self.MAX_ENTRIES, 4 * len(live))  # every triangle takes one entry at least
        while True:
            cell = np.maximum(span, 1e-300) / g
            c0 = np.minimum((lo - g0) // cell, g - 1).astype(np.int64)
            c1 = np.minimum((hi - g0) // cell, g - 1).astype(np.int64)
            n = (c1 - c0 + 1).prod(axis=1)
            if g == 1 or int(n.sum()) <= cap:
                break
            g = max(1, g // 2)
        total = int(n.sum())
        owner = np.repeat(np.arange(len(live)), n)
        k = np.arange(total) - np.repeat(np.cumsum(n) - n, n)  # the entry's rank within its triangle's cells
        w = (c1 - c0 + 1)[owner, 1]
        cells = (c0[owner, 0] + k // w) * g + c0[owner, 1] + k % w
        order = np.argsort(cells, kind="stable")
        return g0, cell, g, live[owner[order]], np.searchsorted(cells[order], np.arange(g * g + 1))

    def odd(self, points: NDArray[np.float64], *, pairs: int | None = None) -> NDArray[np.bool_]:
        """Whether each point's ray crosses the surface an odd number of times.

        ``pairs``: test at most about this many (point, triangle) pairs at once
        (default ``MAX_PAIRS``; a point's own pairs are never split), so that
        cells crowded with long thin triangles (a cap's fan) bound the memory.
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(points), dtype=bool)
        if not len(points) or not len(self.entries):
            return out
        local = points @ self.frame.T
        c = np.floor((local[:, :2] - self.g0) / self.cell)
        held = np.all((c >= 0) & (c < self.g), axis=1)
        cell = np.where(held, c[:, 0] * self.g + c[:, 1], 0).astype(np.int64)
        first, count = self.start[cell], np.where(held, self.start[cell + 1] - self.start[cell], 0)
        total = np.cumsum(count)
        step = max(1, self.MAX_PAIRS if pairs is None else pairs)
        cuts = np.searchsorted(total, np.arange(step, int(total[-1]) + step, step), side="right")
        lo = 0
        for hi in [*np.unique(np.clip(cuts, 1, len(points))).tolist(), len(points)]:
            if hi > lo:
                out[lo:hi] = self._odd(points[lo:hi], local[lo:hi], first[lo:hi], count[lo:hi])
                lo = hi
        return out

    def _odd(
        self,
        points: NDArray[np.float64],
        local: NDArray[np.float64],
        first: NDArray[np.int64],
        count: NDArray[np.int64],
    ) -> NDArray[np.bool_]:
        p = np.repeat(np.arange(len(points)), count)
        t = self.entries[np.repeat(first - (np.cumsum(count) - count), count) + np.arange(int(count.sum()))]
        lp = local[p]
        reach = (
            (self.hi[t, 2] >= lp[:, 2])
            & (self.lo[t, 0] <= lp[:, 0])
            & (self.hi[t, 0] >= lp[:, 0])
            & (self.lo[t, 1] <= lp[:, 1])
            & (self.hi[t, 1] >= lp[:, 1])
        )
        p, t = p[reach], t[reach]
        sv = points[p] - self.a[t]
        inv = self.inv[t]
        u = np.einsum("ij,ij->i", sv, self.pv[t]) * inv
        q = cross(sv, self.e1[t])
        w = (q @ self.d) * inv
        h = np.einsum("ij,ij->i", self.e2[t], q) * inv
        hits = (u >= 0) & (w >= 0) & (u + w <= 1) & (h > 0)
        return np.asarray(np.bincount(p[hits], minlength=len(points)) % 2 == 1)


#: Oblique ray directions for a majority-of-three inside test: they rarely graze an edge of an axis-aligned mesh.
RAYS: tuple[tuple[float, float, float], ...] = (
    (0.5783502691896258, 0.5753502691896258, 0.5776502691896258),
    (-0.6123, 0.2711, 0.7428),
    (0.3371, -0.8563, 0.3912),
)


class ParityVote:
    """Inside by ray parity, the majority of several directions (`RayParity` each, built once).

    Exact on a closed surface whatever its windings; through a hole or crack
    in an open one a single ray may escape, so several vote.
    """

    def __init__(self, tri: NDArray[np.float64], rays: Sequence[Sequence[float]] = RAYS) -> None:
        self.rays = [RayParity(tri, r) for r in rays]

    def inside(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether more than half of the rays from each point cross the surface an odd number of times.

        A ray is cast only from the points its vote can still turn: of
        three, the third only where the first two disagree.
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        n = len(self.rays)
        votes = np.zeros(len(points), dtype=np.int64)
        open_ = np.arange(len(points))
        for k, r in enumerate(self.rays):
            if not len(open_):
                break
            votes[open_] += r.odd(points[open_])
            left = n - k - 1  # rays still to vote
            v = votes[open_]
            open_ = open_[(2 * v <= n) & (2 * (v + left) > n)]
        return np.asarray(2 * votes > n)


class PointParity:
    """Inside a closed surface by ray parity, the majority of the three `RAYS`, for a few points at a time.

    `ParityVote` bins each ray's triangles in a grid (about 0.1 s to build on
    bugtrap's 2,600 faces) and spends about a millisecond a call on its
    steps, which pays on many points; for a handful, asked many times (the
    certificate's freeing moves), this tests every triangle at once with each
    ray's terms made once: 2.7 ms to build there and some 30 us a call. A
    point outside the triangles' box is outside.
    """

    def __init__(self, tri: NDArray[np.float64]) -> None:
        d = np.asarray(RAYS, dtype=np.float64)
        self.d = d / np.linalg.norm(d, axis=1)[:, None]
        self.a = tri[:, 0]
        self.e1 = tri[:, 1] - self.a
        self.e2 = tri[:, 2] - self.a
        self.pv = cross(self.d[:, None, :], self.e2[None, :, :])  # rays x triangles x 3
        det = np.einsum("fj,rfj->rf", self.e1, self.pv)
        ok = np.abs(det) > 1e-300
        self.inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None, :]  # 0: that ray misses the triangle
        flat = tri.reshape(-1, 3)
        self.lo, self.hi = flat.min(axis=0), flat.max(axis=0)

    def inside(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether more than half of the rays from each point cross the surface an odd number of times."""
        out = np.zeros(len(points), dtype=bool)
        boxed = np.all((points >= self.lo) & (points <= self.hi), axis=1)
        if not boxed.any():
            return out
        sv = points[boxed][:, None, :] - self.a[None, :, :]  # points x triangles x 3
        u = np.einsum("kfj,rfj->rkf", sv, self.pv) * self.inv
        q = cross(sv, self.e1[None, :, :])
        w = np.einsum("kfj,rj->rkf", q, self.d) * self.inv
        t = np.einsum("fj,kfj->kf", self.e2, q)[None, :, :] * self.inv
        hits = (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0)
        out[boxed] = 2 * np.sum(hits.sum(axis=2) % 2, axis=0) > len(self.d)
        return out


def unique_rows(
    x: NDArray[np.int64],
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """``np.unique(x, axis=0)`` for rows of non-negative integers (edges, faces): the rows, first indices, inverse, counts.

    Each row is read as one int64 key (its digits in base max + 1), so the
    sort is of one column, not of rows: the same answers, in the same order,
    several times faster (the 97,000 edges of escape's robot: 22 ms against
    290 ms). Rows too wide for one key are left to ``np.unique``.
    """
    x = np.asarray(x, dtype=np.int64)
    m, width = x.shape
    base = int(x.max()) + 1 if x.size else 1
    if x.size and (int(x.min()) < 0 or width * math.log2(base) > 62):
        rows, first, inverse, counts = np.unique(x, axis=0, return_index=True, return_inverse=True, return_counts=True)
        return rows, first, inverse.reshape(-1), counts
    key = np.zeros(m, dtype=np.int64)
    for k in range(width):
        key = key * base + x[:, k]
    uniq, first, inverse, counts = np.unique(key, return_index=True, return_inverse=True, return_counts=True)
    digits = []
    for _ in range(width):
        uniq, digit = np.divmod(uniq, base)
        digits.append(digit)
    rows = np.column_stack(digits[::-1]) if width else np.zeros((len(uniq), 0), dtype=np.int64)
    return rows.reshape(-1, width), first, inverse.reshape(-1), counts


def pair_distance(
    p: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance from each point ``p[i]`` to the triangle ``(a[i], b[i], c[i])``."""
    ab, ac, ap = b - a, c - a, p - a
    n = cross(ab, ac)
    nn = np.einsum("ij,ij->i", n, n)
    ok = nn > 0.0
    inv = np.where(ok, 1.0 / np.where(ok, nn, 1.0), 0.0)
    v = np.einsum("ij,ij->i", cross(ap, ac), n) * inv
    w = np.einsum("ij,ij->i", cross(ab, ap), n) * inv
    inside = ok & (v >= 0) & (w >= 0) & (v + w <= 1)
    best = np.where(inside, np.abs(np.einsum("ij,ij->i", ap, n)) * np.sqrt(inv), np.inf)
    for x, y in ((a, b), (b, c), (c, a)):
        e = y - x
        ee = np.einsum("ij,ij->i", e, e)
        t = np.clip(np.einsum("ij,ij->i", p - x, e) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
        d = p - (x + t[:, None] * e)
        best = np.minimum(best, np.sqrt(np.einsum("ij,ij->i", d, d)))
    return best


def point_triangle_distance(
    points: NDArray[np.float64],
    tri: NDArray[np.float64],
    upper: NDArray[np.float64] | None = None,
    chunk: int = 200_000,
) -> NDArray[np.float64]:
    """Each point's distance to the nearest of the triangles (to their closed surfaces, not planes).

    ``upper``, when given, bounds each point's distance from above (e.g. its
    distance to a vertex); only triangles whose bounding sphere comes that
    close are measured.
    """
    from scipy.spatial.distance import cdist

    centre = tri.mean(axis=1)
    radius = np.max(np.linalg.norm(tri - centre[:, None, :], axis=2), axis=1)
    near = cdist(points, centre) - radius[None, :]
    bound = near.min(axis=1) + 2.0 * radius.max() if upper is None else upper
    ii, jj = np.nonzero(near <= bound[:, None] * (1.0 + 1e-9) + 1e-12)
    out = np.full(len(points), np.inf)
    for lo in range(0, len(ii), chunk):
        i, j = ii[lo : lo + chunk], jj[lo : lo + chunk]
        np.minimum.at(out, i, pair_distance(points[i], tri[j, 0], tri[j, 1], tri[j, 2]))
    return out


def parity_inside(
    mesh: TriMesh,
    points: NDArray[np.float64],
    *,
    direction: Sequence[float] = (0.5783502691896258, 0.5753502691896258, 0.5776502691896258),
) -> NDArray[np.bool_]:
    """Whether each point is inside the mesh: a ray from it crosses the surface an odd number of times.

    Reads no winding, so misoriented faces do not matter; the default ray
    ``direction`` is oblique so it rarely grazes an edge (see `RayParity`).
    """
    return RayParity(mesh.vertices[mesh.faces], direction).odd(np.asarray(points, dtype=np.float64))


def half_solid_angles(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]) -> NDArray[np.float64]:
    """Half the signed solid angle of each triangle seen from the origin (Van Oosterom and Strackee).

    ``a``, ``b``, ``c``: its corners relative to the point, any leading shape, 3 along the last axis.
    Their sum over a closed outward surface, divided by 2 pi, is the winding number.
    """
    la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
    det = np.einsum("...k,...k->...", a, np.cross(b, c))
    div = (
        la * lb * lc
        + np.einsum("...k,...k->...", a, b) * lc
        + np.einsum("...k,...k->...", a, c) * lb
        + np.einsum("...k,...k->...", b, c) * la
    )
    return np.asarray(np.arctan2(det, div))


def winding_inside(mesh: TriMesh, points: NDArray[np.float64], chunk: int = 2048) -> NDArray[np.bool_]:
    """Whether each point is inside the closed mesh (generalised winding number > 0.5)."""
    tri = mesh.vertices[mesh.faces]
    out = np.empty(len(points), dtype=bool)
    for s in range(0, len(points), chunk):
        p = points[s : s + chunk]
        a, b, c = (tri[None, :, k, :] - p[:, None, :] for k in range(3))
        w = half_solid_angles(a, b, c).sum(axis=1) / (2.0 * math.pi)
        out[s : s + chunk] = w > 0.5
    return out


def convex_inside(piece: TriMesh, points: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether each point is inside the convex, outward-oriented piece."""
    v = piece.vertices
    f = piece.faces
    n = face_cross(v[f])
    off = np.einsum("ij,ij->i", n, v[f[:, 0]])
    return np.all(points @ n.T <= off[None, :] + 1e-9 * np.linalg.norm(n, axis=1)[None, :], axis=1)

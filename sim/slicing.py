"""Approximate convex decomposition by plane slicing, for meshes too finely curved to cut exactly.

A finely tessellated curved solid (a bent tube, a curved shell) has a face
plane for almost every triangle, and an exact cut along them (`sim.bsp`)
grows to tens of thousands of cells. This module cuts such a solid by a
few well-chosen planes instead, until every part is nearly convex, and takes
each part's convex hull as a piece:

- A part is the set of the surface's triangles clipped to it, plus the
  corners where three of its cuts meet inside the solid. Every vertex of a
  part of the solid is one of these, so the hull of them contains the part.
  The pieces thus cover the solid (nothing is *missed*) and add volume only
  where a part is still concave.
- A part's *depth* (its bulge) is how far points of its hull that ray
  parity puts outside the solid lie from the solid's surface: 0 for a convex
  part, the sagitta for a bent tube's segment, the inner radius for a ring.
- The deepest part is cut next, by one of a few planes: through its deepest
  point, across each of its principal axes, or through its middle; they
  are ranked by the two sides' summed hull volume. Parts that a cut leaves
  disconnected are separated when their hulls lie apart and still hold the
  solid between them (a ring's inner and outer walls, a thick arc, stay one).
- It stops when every part is at most ``depth`` deep, or at ``max_pieces``.
  A part that cut after cut stays as deep (`STALLS`) is kept as it is, and
  its depth is reported: the candidate planes all pass through its deepest
  point, and some pockets stay in both sides of every one.
- The cuts go in rounds: the `ROUND` deepest parts are cut side by side, in
  forked worker processes on a multi-core machine (`slice_pieces`'s
  ``workers``). Each part's cut draws its random probes from a stream of its
  own, so the pieces are the same however many processes cut.

It reads the faces as a soup (windings, cracks and duplicates do not matter)
and takes a few seconds on meshes of tens of thousands of triangles.
"""

from __future__ import annotations

import heapq
import math
import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError, cKDTree
from scipy.spatial.distance import cdist

from sim.bsp import open_edges
from sim.mesh import (
    ParityVote,
    TriMesh,
    convex_hull,
    face_cross,
    half_solid_angles,
    pair_distance,
    point_triangle_distance,
)
from sim.mesh_stitch import crowded_edges

Tris = NDArray[np.float64]  # (m, 3, 3): triangles' corners

#: Parts cut side by side in one round: the deepest few. Fixed, so that the pieces do not depend
#: on how many processes cut them.
ROUND = 4
#: A mesh of fewer triangles is cut in the calling process: its cuts take less than the workers' start.
PARALLEL_FACES = 500
#: A part is kept as it is after `STALLS` cuts in a row that each left every side no more than
#: `STALL_GAIN` shallower than the least depth of the part's ancestors. A pocket of the hull that every candidate plane passes
#: through stays in both sides, and a few facets of a curved surface bulge as much however they
#: are cut, up to the probes' noise: cutting on would spend the piece budget on slivers.
STALLS = 6
STALL_GAIN = 0.01
#: Each part's cut draws its random probes from a stream seeded by this and the part's number.
SEED = 0
#: Probes on a part's hull facets, per probe in its volume. The lens of a bent part lies under the
#: facets: with as many as in the volume, a fat arc's pieces bulged 0.34 at a 0.3 limit; with four
#: times as many, 0.30 (and 27 pieces, not 46). Most are dropped by a distance bound before any test.
FACET_SAMPLES = 4
#: Behind a sheet, candidates for a part's deepest point asked of the winding number at a time: on escape's
#: robot the deepest is most often confirmed at once, and 2 took 10-15 % less of the slicing than 8.
WINDING_BATCH = 2
Plane = tuple[tuple[float, float, float], float]  # the half-space n.x >= d


@dataclass(frozen=True)
class Surface:
    """A surface clipped to a cell: convex polygons, and loose points (the cell's corners inside the solid).

    Each polygon is what is left of one of the mesh's triangles, kept whole:
    a triangle cut into a quad and cut again stays one polygon, where a
    quad split into two triangles would be cut along its diagonal too, and
    a part cut a dozen times across long thin triangles would hold ten times
    the triangles the mesh had.

    Attributes:
        poly: (m, k, 3) the polygons' vertices in order, each padded to ``k``
            by repeating its last vertex.
        size: (m,) each polygon's number of vertices (at least 3).
        corners: (c, 3) loose points, carried with the surface into hulls.
    """

    poly: NDArray[np.float64]
    size: NDArray[np.int64]
    corners: NDArray[np.float64]

    @staticmethod
    def of(tri: Tris, corners: NDArray[np.float64] | None = None) -> Surface:
        """A surface of triangles (and loose points)."""
        tri = np.asarray(tri, dtype=np.float64).reshape(-1, 3, 3)
        extra = np.zeros((0, 3)) if corners is None else np.asarray(corners, dtype=np.float64).reshape(-1, 3)
        return Surface(tri, np.full(len(tri), 3, dtype=np.int64), extra)

    def __len__(self) -> int:
        return len(self.poly) + len(self.corners)

    def take(self, which: NDArray[np.bool_] | NDArray[np.int64], corners: NDArray[np.float64] | None = None) -> Surface:
        """Some of the polygons, with the given loose points (default none)."""
        poly, size = self.poly[which], self.size[which]
        k = int(size.max()) if len(size) else 3
        return Surface(poly[:, :k], size, np.zeros((0, 3)) if corners is None else corners)

    def with_corners(self, corners: NDArray[np.float64]) -> Surface:
        """The surface with more loose points."""
        return Surface(self.poly, self.size, np.concatenate([self.corners, corners]))

    def fan(self) -> Tris:
        """The polygons as triangles (a fan from each one's first vertex)."""
        k = self.poly.shape[1]
        if not len(self.poly) or k < 3:
            return np.zeros((0, 3, 3))
        i = np.arange(1, k - 1)
        real = i[None, :] < (self.size[:, None] - 1)  # fan triangles (0, i, i + 1) with i + 1 < size
        tri = np.stack(
            [np.broadcast_to(self.poly[:, :1], (len(self.poly), k - 2, 3)), self.poly[:, 1:-1], self.poly[:, 2:]],
            axis=2,
        )
        return np.asarray(tri[real])

    def vertices(self) -> NDArray[np.float64]:
        """Every vertex, repeats and padding included, and the loose points."""
        return np.concatenate([self.poly.reshape(-1, 3), self.corners])


@dataclass(frozen=True)
class SliceResult:
    """An approximate convex decomposition by plane slicing.

    Attributes:
        pieces: The parts' convex hulls (closed meshes), which together cover the solid.
        depth: The deepest bulge left [scene units]: 0 when every part is within the limit,
            else (at ``max_pieces``) the worst part's.
        cuts: How many plane cuts were made.
    """

    pieces: tuple[TriMesh, ...]
    depth: float
    cuts: int


@dataclass(frozen=True)
class _Part:
    """A part: its clipped surface, with the corners of its cell inside the solid, and the cuts bounding it."""

    surface: Surface
    depth: float
    deepest: NDArray[np.float64]
    planes: tuple[Plane, ...] = ()
    stalls: int = 0  # cuts in a row, down to this part, that left every side no shallower than its ancestors
    floor: float = math.inf  # the least depth of its ancestors


def _corners(planes: tuple[Plane, ...], eps: float) -> NDArray[np.float64]:
    """Where the last plane meets two others within all the half-spaces ``n.x >= d``: new corners of a cell.

    Where three cuts meet inside the solid, the part has a vertex that is not
    on the surface; without it the hull of the clipped surface would miss the
    solid around that corner.
    """
    if len(planes) < 3:
        return np.zeros((0, 3))
    n = np.array([p[0] for p in planes])
    d = np.array([p[1] for p in planes])
    last = len(planes) - 1
    pairs = np.array([(i, j) for i in range(last) for j in range(i + 1, last)])
    a = np.stack([n[pairs[:, 0]], n[pairs[:, 1]], np.repeat(n[last][None, :], len(pairs), axis=0)], axis=1)
    b = np.column_stack([d[pairs[:, 0]], d[pairs[:, 1]], np.full(len(pairs), d[last])])
    ok = np.abs(np.linalg.det(a)) > 1e-9
    if not ok.any():
        return np.zeros((0, 3))
    x = np.linalg.solve(a[ok], b[ok][:, :, None])[:, :, 0]
    return np.asarray(x[np.all(x @ n.T - d >= -eps, axis=1)])


class _Probe:
    """The bulge of a part's hull: how far its points outside the solid are from the solid's surface.

    Outside means outside by ray parity, the majority of three oblique rays:
    real exports leave holes (a tube's open ends, cracks between strips)
    through which one ray may escape. The probes are the hull's facet
    centroids, random points in its volume and random points on its facets:
    the bulge of a bent part is a thin lens between its surface and its hull,
    deepest on the hull's facets, where points in the volume seldom fall.
    A point is only as deep as its distance to the whole solid's surface, so
    a facet probe that lies on the surface (where parity has no answer) or
    near another part's surface reads no deeper than it is. On a surface
    left open after the caps (``facets`` False) there are no facet probes:
    its inside is not defined, and parity through its holes reads as bulge
    (spirelli's open robot component, 918 of its 1,824 edges open: the 256-piece cap with
    them, 134 pieces without). A solid with sheets inside it (edges of three
    faces or more, `sim.mesh_stitch.crowded_edges`; escape's robot has 854) reads outside behind each sheet,
    where a ray crosses one face too many: there a probe counts as outside
    only if the generalised winding number (`FastWinding`) agrees. Without
    that, escape's deepest parts read up to 1.9 deep where the winding
    number finds them inside, and the cap was spent on them.
    """

    def __init__(self, solid: TriMesh, depth: float, samples: int, seed: int = 0, *, facets: bool = True) -> None:
        self.depth = depth
        self.samples = samples
        self.facets = facets
        self.rng = np.random.default_rng(seed)
        tri = np.asarray(solid.vertices, dtype=np.float64)[np.asarray(solid.faces, dtype=np.int64)]
        self.tri = tri
        self.nearest = SurfaceDistance(tri)
        self.inside = ParityVote(tri).inside
        #: With sheets inside the solid, the winding number that confirms parity's outside (`_outside`).
        self.winding = FastWinding(tri) if len(crowded_edges(np.asarray(solid.faces, dtype=np.int64))) else None
        self._hulls: dict[bytes, ConvexHull | None] = {}

    def _outside(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Of points parity puts outside, those the generalised winding number does too (all without sheets)."""
        if self.winding is None or not len(points):
            return np.ones(len(points), dtype=bool)
        return ~self.winding.inside(points)

    def _deepest_outside(self, points: NDArray[np.float64], gap: NDArray[np.float64], deep: NDArray[np.int64]) -> int:
        """Of the candidates ``deep`` (parity's outside), the deepest by ``gap`` that the winding number confirms; -1 if none.

        Behind a sheet only the winding number's outside counts (`_outside`); it
        is asked deepest first, a few at a time, and only until one is
        confirmed: the answer is the one the whole set would give.
        """
        order = deep[np.argsort(-gap[deep], kind="stable")]
        if self.winding is None:
            return int(order[0]) if len(order) else -1
        for start in range(0, len(order), WINDING_BATCH):
            take = order[start : start + WINDING_BATCH]
            confirmed = take[self._outside(points[take])]
            if len(confirmed):
                return int(confirmed[0])
        return -1

    def hull(self, pts: NDArray[np.float64]) -> ConvexHull | None:
        """The hull of a point set, None when it is flat; the last few are kept.

        A cut asks for the same set's hull up to four times: to rank the cut,
        to split a side into parts, to check that the parts cover it, and to
        measure each part.
        """
        pts = np.ascontiguousarray(pts, dtype=np.float64).reshape(-1, 3)
        key = pts.tobytes()  # (n, 3) float64 always: equal bytes are equal point sets
        if key not in self._hulls:
            try:
                hull: ConvexHull | None = ConvexHull(pts)
            except (QhullError, ValueError):
                hull = None
            if len(self._hulls) >= 64:
                del self._hulls[next(iter(self._hulls))]
            self._hulls[key] = hull
        return self._hulls[key]

    def equations(self, pts: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """A point set's hull facets as rows (n, offset) with n.x + offset <= 0 inside; None when flat."""
        hull = self.hull(pts)
        return None if hull is None else np.asarray(hull.equations)

    def part(self, surface: Surface, planes: tuple[Plane, ...] = ()) -> _Part | None:
        """A part with its depth (0 when at most ``self.depth``) and deepest point; None when it is flat.

        Only probes that may lie deeper than the limit are measured: the
        distance to the nearest surface sample bounds a probe's distance to the
        part's surface from above, and that bounds its distance to the solid's
        surface. Probes go deepest bound first; the inside test and the
        distance to the solid run on them in batches until no bound left
        exceeds the deepest found.
        """
        pts = _points(surface)
        hull = self.hull(pts)
        if hull is None or hull.volume <= 0.0:
            return None
        facets = pts[hull.simplices]
        probe = np.vstack([facets.mean(axis=1), self._in_hull(pts, hull.equations), self._on_hull(facets)])
        face = surface.fan()
        if not len(face):
            return None
        upper, _ = cKDTree(np.vstack([face.reshape(-1, 3), face.mean(axis=1)])).query(probe)
        probe = probe[upper > self.depth]
        if not len(probe):
            return _Part(surface, 0.0, pts[0], planes)
        dist = point_triangle_distance(probe, face, upper[upper > self.depth])
        order = np.argsort(-dist, kind="stable")
        order = order[dist[order] > self.depth]
        best, deepest = 0.0, pts[0]
        start, batch = 0, 32  # a batch's inside test costs about the same for 8 probes as for 32
        while start < len(order) and dist[order[start]] > max(best, self.depth):
            take = order[start : start + batch]
            take = take[dist[take] > max(best, self.depth)]
            out = take[~self.inside(probe[take])] if len(take) else take
            if len(out):
                gap = self.nearest.distance(probe[out], dist[out])
                deep = np.flatnonzero(gap > max(best, self.depth))
                k = self._deepest_outside(probe[out], gap, deep)
                if k >= 0:
                    best, deepest = float(gap[k]), probe[out[k]]
            start, batch = start + batch, 4 * batch
        return _Part(surface, best, deepest, planes)

    def _on_hull(self, facets: NDArray[np.float64]) -> NDArray[np.float64]:
        """`FACET_SAMPLES` times ``samples`` points uniform on a hull's facets (by area)."""
        n = FACET_SAMPLES * self.samples if self.facets else 0
        area = np.linalg.norm(face_cross(facets), axis=1) if n else np.zeros(0)
        if not n or not area.sum() > 0.0:
            return np.zeros((0, 3))
        k = self.rng.choice(len(facets), size=n, p=area / area.sum())
        u = self.rng.random((n, 2))
        fold = u.sum(axis=1) > 1.0
        u[fold] = 1.0 - u[fold]
        f = facets[k]
        return np.asarray(f[:, 0] + u[:, :1] * (f[:, 1] - f[:, 0]) + u[:, 1:] * (f[:, 2] - f[:, 0]))

    def covers(self, whole: Surface, parts: list[Surface]) -> bool:
        """Whether the parts' hulls hold every sampled point of the solid in the hull of ``whole``."""
        pts = _points(whole)
        eq = self.equations(pts)
        if eq is None:
            return True
        x = self._in_hull(pts, eq, 4 * self.samples)
        held = np.zeros(len(x), dtype=bool)
        for part in parts:
            pe = self.equations(_points(part))
            if pe is not None:
                held |= np.all(x @ pe[:, :3].T + pe[:, 3] <= 1e-9 * np.abs(pe[:, 3]).max(), axis=1)
        # only a point of the solid that no part holds breaks the cover: the inside test (the costly
        # one) runs on the points left over
        return not bool(self.inside(x[~held]).any())

    def _in_hull(self, pts: NDArray[np.float64], eq: NDArray[np.float64], count: int = 0) -> NDArray[np.float64]:
        """Up to ``count`` (default ``samples``) points uniform in the hull (rejection from its box, a few rounds)."""
        count = count or self.samples
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        got: list[NDArray[np.float64]] = []
        n = 0
        for _ in range(4):
            x = self.rng.uniform(lo, hi, size=(4 * count, 3))
            x = x[np.all(x @ eq[:, :3].T + eq[:, 3] <= 0.0, axis=1)]
            got.append(x)
            n += len(x)
            if n >= count:
                break
        return np.concatenate(got)[:count]


def _rows(x: NDArray[np.float64]) -> NDArray[np.void]:
    """Each row of ``x`` as one opaque value: ``np.unique`` on these is several times faster than with ``axis=0``."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    return x.view(np.dtype((np.void, 8 * x.shape[1]))).ravel()


def _points(surface: Surface) -> NDArray[np.float64]:
    """The distinct vertices of a surface, sorted by (x, y, z): ``np.unique(axis=0)``, bit for bit, faster.

    The order matters: the hulls' facets, and so the probes and the cuts, follow it.
    """
    x = surface.vertices()
    if not len(x):
        return np.asarray(x)
    xs = x[np.lexsort(x.T[::-1])]
    return np.asarray(xs[np.r_[True, np.any(xs[1:] != xs[:-1], axis=1)]])


def _lex_less(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Row-wise ``a < b`` in lexicographic order of (x, y, z)."""
    return np.asarray(
        (a[:, 0] < b[:, 0])
        | ((a[:, 0] == b[:, 0]) & ((a[:, 1] < b[:, 1]) | ((a[:, 1] == b[:, 1]) & (a[:, 2] < b[:, 2]))))
    )


def _keep(poly: NDArray[np.float64], size: NDArray[np.int64], s: NDArray[np.float64], eps: float) -> Surface:
    """The parts of crossing polygons where ``s >= -eps`` (Sutherland-Hodgman), each one convex polygon.

    The crossing point of an edge is computed from its endpoints in a fixed
    order, so two polygons sharing the edge get the very same point.
    """
    m, k = poly.shape[:2]
    pts = np.empty((m, 2 * k, 3))
    ok = np.zeros((m, 2 * k), dtype=bool)
    rows = np.arange(m)
    for i in range(k):
        j = np.where(i + 1 < size, i + 1, 0)  # the edge from vertex i to the next, the last one closing the polygon
        real = i < size
        p, q, sp, sq = poly[:, i], poly[rows, j], s[:, i], s[rows, j]
        pts[:, 2 * i] = p
        ok[:, 2 * i] = real & (sp >= -eps)
        strict = real & (((sp > eps) & (sq < -eps)) | ((sp < -eps) & (sq > eps)))
        swap = _lex_less(q, p)
        a = np.where(swap[:, None], q, p)
        b = np.where(swap[:, None], p, q)
        sa = np.where(swap, sq, sp)
        sb = np.where(swap, sp, sq)
        t = sa / np.where(strict, sa - sb, 1.0)
        pts[:, 2 * i + 1] = a + (b - a) * t[:, None]
        ok[:, 2 * i + 1] = strict
    order = np.argsort(~ok, axis=1, kind="stable")
    pts = np.take_along_axis(pts, order[:, :, None], axis=1)
    count = ok.sum(axis=1)
    width = int(count.max()) if m else 3
    return Surface(_padded(pts, count, width), count.astype(np.int64), np.zeros((0, 3)))


def _padded(poly: NDArray[np.float64], size: NDArray[np.int64], width: int) -> NDArray[np.float64]:
    """The polygons' first ``width`` slots, each padded past its last vertex by repeating it."""
    if poly.shape[1] == width:
        return poly
    pad = np.minimum(np.arange(width)[None, :], size[:, None] - 1)
    return np.take_along_axis(poly, pad[:, :, None], axis=1)


def _joined(a: Surface, b: Surface) -> Surface:
    """Two surfaces' polygons (padded to the wider) and loose points together."""
    k = max(a.poly.shape[1], b.poly.shape[1])
    return Surface(
        np.concatenate([_padded(a.poly, a.size, k), _padded(b.poly, b.size, k)]),
        np.concatenate([a.size, b.size]),
        np.concatenate([a.corners, b.corners]),
    )


def clip(surface: Surface, normal: NDArray[np.float64], offset: float, eps: float) -> tuple[Surface, Surface]:
    """The surface's parts in front of (``n.x >= d``) and behind the plane; polygons and points in it go to both."""
    s = surface.poly @ normal - offset  # a polygon's padding repeats its last vertex, and so its sign
    pos = np.asarray((s > eps).any(axis=1))
    neg = np.asarray((s < -eps).any(axis=1))
    cross = pos & neg
    c, sc, size = surface.poly[cross], s[cross], surface.size[cross]
    sq = surface.corners @ normal - offset
    front = _joined(surface.take(~neg, surface.corners[sq >= -eps]), _keep(c, size, sc, eps))
    back = _joined(surface.take(~pos, surface.corners[sq <= eps]), _keep(c, size, -sc, eps))
    return front, back


def _components(surface: Surface, probe: _Probe, quantum: float, gap: float) -> list[Surface]:
    """``surface`` split into parts that come no closer than ``gap`` and whose hulls lie that far apart.

    A cut can leave one side in pieces (a ring cut across: two arcs), and
    each piece is a part of its own. Surfaces that share no vertex but whose
    hulls overlap stay one part: a ring's inner and outer walls bound one
    solid, and the strips of an export with cracks between them are one tube.
    Still, two surfaces can bound one solid with their hulls apart (a thick
    ring's arc: the inner wall lies beyond the outer wall's chord), so the
    split is kept only when the parts' hulls cover the solid between them
    (`_Probe.covers`); else the side stays one part, for a later cut.
    """
    if len(surface.corners):
        corners, surface = surface.corners, replace(surface, corners=np.zeros((0, 3)))
        if not len(surface):
            return []
        groups = _components(surface, probe, quantum, gap)
        if len(groups) == 1:
            return [groups[0].with_corners(corners)]
        trees = [cKDTree(g.vertices()) for g in groups]
        near = np.argmin(np.column_stack([t.query(corners)[0] for t in trees]), axis=1)
        return [g.with_corners(corners[near == k]) for k, g in enumerate(groups)]
    m, k = surface.poly.shape[:2]
    if not m:
        return []
    # a polygon's padding repeats its last vertex: it joins nothing that vertex does not
    snapped = np.round(surface.poly.reshape(-1, 3) / quantum) + 0.0  # + 0.0: no -0.0 beside 0.0
    _, first, inv = np.unique(_rows(snapped), return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    nv = len(first)
    near = cKDTree(snapped[first] * quantum).query_pairs(gap, output_type="ndarray")  # across a crack
    rows = np.concatenate([np.repeat(np.arange(m), k), m + near[:, 0]])
    cols = np.concatenate([m + inv, m + near[:, 1]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(m + nv, m + nv))
    _, labels = connected_components(graph, directed=False)
    labels = labels[:m]
    ids = np.unique(labels)
    groups = [surface.take(labels == g) for g in ids]
    if len(groups) == 1:
        return groups
    pts = [_points(g) for g in groups]
    eqs = [probe.equations(p) for p in pts]
    parent = list(range(len(groups)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(groups)):
        for j in range(i + 1, len(groups)):
            if not (_apart(pts[j], eqs[i], gap) or _apart(pts[i], eqs[j], gap)):
                parent[root(j)] = root(i)
    joined: dict[int, list[int]] = {}
    for i in range(len(groups)):
        joined.setdefault(root(i), []).append(i)
    parts = [surface.take(np.isin(labels, ids[ix])) for ix in joined.values()]
    if len(parts) > 1 and not probe.covers(surface, parts):
        return [surface]
    return parts


def _apart(pts: NDArray[np.float64], eq: NDArray[np.float64] | None, gap: float) -> bool:
    """Whether all of ``pts`` lie more than ``gap`` beyond one facet plane of the hull ``eq``."""
    if eq is None:
        return False
    return bool(np.any(np.all(pts @ eq[:, :3].T + eq[:, 3] > gap, axis=0)))


def _hull_volume(surface: Surface, probe: _Probe) -> float:
    hull = probe.hull(_points(surface))
    return 0.0 if hull is None else float(hull.volume)


def _split(part: _Part, probe: _Probe, eps: float, quantum: float, gap: float) -> list[_Part] | None:
    """The best cut of a part, or None when no candidate plane cuts it.

    Candidates are planes through the part's deepest point across each of its
    principal axes, and through its middle across the first two. They are
    ranked by the summed hull volume of the two sides (the least bulge
    left), a cheap stand-in for their depth; the best that yields parts wins.
    """
    # every corner of the part's triangles, as many times as a triangle has it
    pts = np.concatenate([part.surface.fan().reshape(-1, 3), np.repeat(part.surface.corners, 3, axis=0)])
    centre = pts.mean(axis=0)
    _, _, axes = np.linalg.svd(pts - centre, full_matrices=False)
    planes = [(a, float(a @ part.deepest)) for a in axes] + [(a, float(np.median(pts @ a))) for a in axes[:2]]
    ranked: list[tuple[float, int, Surface, Surface]] = []
    for k, (n, d) in enumerate(planes):
        front, back = clip(part.surface, n, d, eps)
        if not len(front) or not len(back) or len(front) == len(back) == len(part.surface):
            continue
        ranked.append((_hull_volume(front, probe) + _hull_volume(back, probe), k, front, back))
    for _, k, front, back in sorted(ranked, key=lambda r: (r[0], r[1])):
        n, d = planes[k]
        pieces = []
        for side, sign in ((front, 1.0), (back, -1.0)):
            m = sign * n
            cut: Plane = ((float(m[0]), float(m[1]), float(m[2])), float(sign * d))
            cuts = (*part.planes, cut)
            new = _corners(cuts, 1e3 * eps)
            new = new[probe.inside(new)] if len(new) else new
            side = side.with_corners(new) if len(new) else side
            pieces += [p for g in _components(side, probe, quantum, gap) if (p := probe.part(g, cuts)) is not None]
        if pieces:
            return pieces
    return None


class SurfaceDistance:
    """`sim.mesh.point_triangle_distance` to one fixed set of triangles, with what it needs made once.

    The slicer asks the distance from a few probes to the whole solid's
    surface some thousand times; on escape's robot (32,414 faces) making the
    triangles' bounding spheres again each time, and measuring every probe
    against every sphere, was a third of the slicing. Here the spheres are
    made once, a probe's bound is tightened to its nearest vertex, and only
    the triangles whose sphere comes that close are measured (found in a
    tree of the spheres' centres; the few large triangles, a cap's fan, are
    measured always). The nearest triangle is always among them, so the
    answers are those of `point_triangle_distance`, bit for bit.
    """

    #: A triangle whose bounding sphere is this many times the median's is measured always, not found in the tree.
    LARGE = 8.0

    def __init__(self, tri: Tris) -> None:
        self.tri = np.asarray(tri, dtype=np.float64).reshape(-1, 3, 3)
        centre = self.tri.mean(axis=1)
        self.radius = np.max(np.linalg.norm(self.tri - centre[:, None, :], axis=2), axis=1)
        self.corners = cKDTree(self.tri.reshape(-1, 3))
        large = self.radius > self.LARGE * float(np.median(self.radius)) if len(self.tri) else np.zeros(0, bool)
        self.small, self.large = np.flatnonzero(~large), np.flatnonzero(large)
        self.centres = cKDTree(centre[self.small])
        self.reach = float(self.radius[self.small].max()) if len(self.small) else 0.0
        self.centre = centre

    def distance(self, points: NDArray[np.float64], upper: NDArray[np.float64]) -> NDArray[np.float64]:
        """Each point's distance to the nearest triangle, given an upper bound on it for each."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if not len(points):
            return np.zeros(0)
        corner, _ = self.corners.query(points)
        bound = np.minimum(upper, corner) * (1.0 + 1e-9) + 1e-12
        found = self.centres.query_ball_point(points, bound + self.reach)
        count = np.array([len(f) for f in found], dtype=np.int64)
        ii = np.repeat(np.arange(len(points)), count)
        jj = self.small[np.concatenate([np.asarray(f, dtype=np.int64) for f in found])] if count.sum() else ii[:0]
        d = points[ii] - self.centre[jj]
        keep = np.sqrt(np.einsum("ij,ij->i", d, d)) - self.radius[jj] <= bound[ii]  # the sphere comes that close
        ii, jj = ii[keep], jj[keep]
        if len(self.large):
            near = cdist(points, self.centre[self.large]) - self.radius[self.large][None, :]
            bi, bj = np.nonzero(near <= bound[:, None])
            ii, jj = np.concatenate([ii, bi]), np.concatenate([jj, self.large[bj]])
        out = np.full(len(points), np.inf)
        tri = self.tri
        np.minimum.at(out, ii, pair_distance(points[ii], tri[jj, 0], tri[jj, 1], tri[jj, 2]))
        return out


class FastWinding:
    """The generalised winding number about a triangle soup, far clusters of triangles taken as dipoles.

    The triangles are split at the median of their centroids, along the
    longest side, down to `LEAF` each. A cluster farther from the point than
    `FAR` times its radius contributes its dipole (its area-weighted normal
    sum seen from the point); the others, their triangles' solid angles
    exactly (`sim.mesh.half_solid_angles`, as `sim.mesh.winding_inside`). On escape's robot (32,414
    faces), one point at a time: 1.2 ms against 15.6 ms exact, the same verdict (> 1/2)
    on 599 of 600 points, half of them within 0.05 of the surface.
    """

    #: Triangles per leaf cluster.
    LEAF = 64
    #: A cluster is far beyond this many of its radii.
    FAR = 2.0

    def __init__(self, tri: Tris) -> None:
        self.tri = np.asarray(tri, dtype=np.float64).reshape(-1, 3, 3)
        c = self.tri.mean(axis=1)
        groups: list[NDArray[np.int64]] = []
        stack = [np.arange(len(self.tri))]
        while stack:
            g = stack.pop()
            if len(g) <= self.LEAF:
                groups.append(g)
                continue
            axis = int(np.argmax(np.ptp(c[g], axis=0)))
            g = g[np.argsort(c[g, axis], kind="stable")]
            stack += [g[: len(g) // 2], g[len(g) // 2 :]]
        self.groups = groups
        #: The triangles cluster by cluster, and where each cluster starts in them.
        self.order = np.concatenate(groups) if groups else np.zeros(0, dtype=np.int64)
        self.start = np.concatenate([[0], np.cumsum([len(g) for g in groups])]).astype(np.int64)
        half_normals = face_cross(self.tri) / 2.0
        self.centre = np.array([c[g].mean(axis=0) for g in groups]).reshape(-1, 3)
        self.dipole = np.array([half_normals[g].sum(axis=0) for g in groups]).reshape(-1, 3)
        self.radius = np.array(
            [np.max(np.linalg.norm(self.tri[g].reshape(-1, 3) - m, axis=1)) for g, m in zip(groups, self.centre)]
        )

    def winding(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """The winding number at each point (1 inside a closed outward surface, 0 outside)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        d = self.centre[None, :, :] - pts[:, None, :]
        r = np.linalg.norm(d, axis=2)
        far = r > self.FAR * self.radius[None, :]
        dip = np.einsum("cj,pcj->pc", self.dipole, d) / np.where(far, r, 1.0) ** 3
        w = np.where(far, dip, 0.0).sum(axis=1) / (4.0 * math.pi)
        p, k = np.nonzero(~far)
        if len(p):
            size = self.start[k + 1] - self.start[k]
            owner = np.repeat(p, size)
            first = np.repeat(self.start[k] - (np.cumsum(size) - size), size)
            t = self.tri[self.order[first + np.arange(int(size.sum()))]] - pts[owner][:, None, :]
            w += np.bincount(owner, half_solid_angles(t[:, 0], t[:, 1], t[:, 2]), minlength=len(pts)) / (2.0 * math.pi)
        return np.asarray(w)

    def inside(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether each point's winding number exceeds 1/2."""
        return np.asarray(self.winding(points) > 0.5)


def boundary_loops(mesh: TriMesh) -> list[list[int]]:
    """The closed loops of a surface's open edges (vertex indices, in order); rims that branch are left out."""
    adj: dict[int, list[int]] = {}
    for a, b, _ in open_edges(mesh.faces):
        adj.setdefault(a, []).append(b)
        adj.setdefault(b, []).append(a)
    loops: list[list[int]] = []
    seen: set[int] = set()
    for start in adj:
        if start in seen or len(adj[start]) != 2:
            continue
        loop, prev, cur = [start], -1, start
        seen.add(start)
        while True:
            nxt = [x for x in adj[cur] if x != prev]
            if len(adj[cur]) != 2 or not nxt:
                loop = []
                break
            prev, cur = cur, nxt[0]
            if cur == start:
                break
            if cur in seen:
                loop = []
                break
            seen.add(cur)
            loop.append(cur)
        if len(loop) >= 3:
            loops.append(loop)
    return loops


def capped(mesh: TriMesh) -> TriMesh:
    """``mesh`` with each flat, convex hole (a tube's open end) closed by a fan from its centre.

    Without the caps, a ray from inside an open tube end escapes through it
    and the inside test calls the tube's core outside. Other rims are left
    open: a crack's or a seam's two sides (rims that run along each other),
    and rims that are not flat and convex (a crack that follows a bend); a
    fan across them would be a false wall.
    """
    loops = boundary_loops(mesh)
    if not loops:
        return mesh
    v = [np.asarray(mesh.vertices, dtype=np.float64)]
    loops = [loop for loop in loops if not _crack(v[0], loop, loops)]
    faces = [np.asarray(mesh.faces, dtype=np.int64)]
    n = len(v[0])
    for loop in loops:
        idx = np.array(loop)
        if not _convex_rim(v[0][idx]):
            continue
        v.append(v[0][idx].mean(axis=0)[None, :])
        faces.append(np.column_stack([np.full(len(idx), n), idx, np.roll(idx, -1)]))
        n += 1
    return TriMesh(np.vstack(v), np.vstack(faces))


def _crack(v: NDArray[np.float64], loop: list[int], loops: list[list[int]]) -> bool:
    """Whether a rim runs along another one (the two sides of a crack or seam), not round an opening."""
    others = [i for other in loops if other is not loop for i in other]
    if not others:
        return False
    rim = v[loop]
    size = float(np.max(np.linalg.norm(rim - rim.mean(axis=0), axis=1)))
    near, _ = cKDTree(v[others]).query(rim)
    return bool(np.median(near) < 0.05 * size)


def _convex_rim(rim: NDArray[np.float64], tol: float = 0.02) -> bool:
    """Whether a closed rim is flat and convex: within ``tol`` of its size of its plane, and of its 2D hull's area."""
    centre = rim.mean(axis=0)
    _, sv, axes = np.linalg.svd(rim - centre, full_matrices=False)
    size = float(np.max(np.linalg.norm(rim - centre, axis=1)))
    flat = (rim - centre) @ axes.T
    if size <= 0.0 or float(np.max(np.abs(flat[:, 2]))) > tol * size:
        return False
    xy = flat[:, :2]
    area = 0.5 * abs(float(np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])))
    try:
        hull = ConvexHull(xy).volume  # a 2D hull's "volume" is its area
    except (QhullError, ValueError):
        return False
    return area >= (1.0 - tol) * hull


def slice_pieces(
    mesh: TriMesh, *, depth: float, max_pieces: int = 256, samples: int = 128, workers: int | None = None
) -> SliceResult:
    """Cut ``mesh``'s solid by planes until each part is at most ``depth`` deep; the parts' hulls.

    Args:
        mesh: The solid's surface (a soup is fine: windings and cracks are not read).
        depth: How deep a part may stay concave [scene units] (see the module doc).
        max_pieces: Stop cutting at this many parts.
        samples: Random points in each hull for the bulge (besides its facets' centroids, and
            `FACET_SAMPLES` times as many on its facets).
        workers: Processes that cut (default: one per core, up to `ROUND`, for a mesh of at
            least `PARALLEL_FACES` triangles; else 1). The pieces do not depend on it.
    """
    mesh = capped(mesh)
    tri = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.faces, dtype=np.int64)]
    v = tri.reshape(-1, 3)
    size = float(np.max(v.max(axis=0) - v.min(axis=0))) if len(v) else 1.0
    eps = 1e-9 * max(size, 1e-300)
    quantum = 1e-7 * max(size, 1e-300)
    gap = 1e-3 * max(size, 1e-300)
    # on a surface still open after the caps, parity leaks through the holes and the facet probes,
    # which lie where the part's hull is close to it, read the leaks as bulge
    probe = _Probe(mesh, depth, samples, facets=not open_edges(mesh.faces))
    first = probe.part(Surface.of(tri))
    if first is None:
        return SliceResult((), 0.0, 0)
    heap: list[tuple[float, int, _Part]] = [(-first.depth, 0, first)]
    done: list[_Part] = []
    counter, cuts = 1, 0
    with _Cutter(probe, (eps, quantum, gap), _workers(workers, len(tri))) as cutter:
        while heap and len(heap) + len(done) < max_pieces:
            batch: list[tuple[int, _Part]] = []
            room = min(ROUND, max_pieces - len(heap) - len(done))
            while heap and len(batch) < room and -heap[0][0] > depth:  # the deepest few, each cut apart
                _, key, part = heapq.heappop(heap)
                if part.stalls >= STALLS:
                    done.append(part)  # cutting it only makes slivers of the same bulge
                else:
                    batch.append((key, part))
            if not batch:
                break
            for (_, part), pieces in zip(batch, cutter.split(batch)):
                if pieces is None:
                    done.append(part)
                    continue
                cuts += 1
                floor = min(part.floor, part.depth)
                stalls = part.stalls + 1 if max(p.depth for p in pieces) >= (1.0 - STALL_GAIN) * floor else 0
                for p in pieces:
                    p = replace(p, stalls=stalls, floor=floor)
                    heapq.heappush(heap, (-p.depth, counter, p))
                    counter += 1
    parts = done + [p for _, _, p in heap]
    hulls = tuple(convex_hull(TriMesh(_points(p.surface), np.zeros((0, 3), np.int64))) for p in parts)
    return SliceResult(hulls, max((p.depth for p in parts), default=0.0), cuts)


def _workers(asked: int | None, faces: int) -> int:
    """How many processes cut: ``asked``, else one per core (at most `ROUND`) for a mesh worth the start-up."""
    if asked is not None:
        return max(1, asked)
    if faces < PARALLEL_FACES:
        return 1
    return max(1, min(ROUND, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1))


def _split_keyed(probe: _Probe, part: _Part, key: int, tol: tuple[float, float, float]) -> list[_Part] | None:
    """`_split` with the probe's random stream set from the part's key, so the cut does not depend on the order."""
    probe.rng = np.random.default_rng((SEED, key))
    return _split(part, probe, *tol)


#: The probe and tolerances of a worker process (set once, by `_start_worker`).
_WORKER: tuple[_Probe, tuple[float, float, float]] | None = None


def _start_worker(probe: _Probe, tol: tuple[float, float, float]) -> None:
    """A forked worker's start: it keeps the caller's probe, inside test built, as the fork copied it."""
    global _WORKER
    _WORKER = (probe, tol)


def _split_in_worker(job: tuple[int, _Part]) -> list[_Part] | None:
    assert _WORKER is not None, "a worker process is started by _start_worker"
    probe, tol = _WORKER
    return _split_keyed(probe, job[1], job[0], tol)


class _Cutter:
    """Cuts a round of parts, in this process or in ``workers`` forked ones: the same pieces either way."""

    def __init__(self, probe: _Probe, tol: tuple[float, float, float], workers: int) -> None:
        self.probe, self.tol = probe, tol
        self.pool: ProcessPoolExecutor | None = None
        if workers > 1 and "fork" in mp.get_all_start_methods():
            # forked: the workers need no import of the caller's main module, start in milliseconds, and
            # share the probe (a fork copies it, nothing is pickled) instead of building its inside test again
            self.pool = ProcessPoolExecutor(
                workers, mp_context=mp.get_context("fork"), initializer=_start_worker, initargs=(probe, tol)
            )

    def __enter__(self) -> _Cutter:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)

    def split(self, batch: list[tuple[int, _Part]]) -> list[list[_Part] | None]:
        """Each part's best cut (`_split`), None where no plane cuts it."""
        if self.pool is None or len(batch) == 1:
            return [_split_keyed(self.probe, part, key, self.tol) for key, part in batch]
        # the largest parts first, so that no worker starts a large one last while the others wait
        order = sorted(range(len(batch)), key=lambda i: -len(batch[i][1].surface.poly))
        futures = {i: self.pool.submit(_split_in_worker, batch[i]) for i in order}
        return [futures[i].result() for i in range(len(batch))]

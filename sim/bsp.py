"""Exact convex decomposition by binary space partition of a mesh's faces.

A polyhedral solid is cut, plane by plane, by the planes of its own faces
(an *autopartition*): each cut splits the cell it is made in and the face
fragments in it; a cell that no face fragment crosses any more lies wholly
inside or wholly outside the solid, and is a convex polytope. The cells found
inside are the solid itself, cut into convex pieces *exactly*: no volume is
added (no false collisions) and none is lost (no missed ones). Adjacent
pieces whose union is still convex are merged again, so a box-like part
comes out in about as many pieces as a designer would draw.

Unlike a tetrahedralizer or a mesh-boolean library, the partition reads the
faces as a polygon soup: it needs no manifold input, so the T-junctions,
internal faces and duplicated triangles of real CAD exports (OMPL.app's
SketchUp meshes) do not stop it. Which cells are inside is decided by ray
parity from a point in the cell, the majority of three oblique rays.

The partition's size grows with how much the faces' planes cut each other:
box-like meshes (walls, plates, furniture) give tens of cells in well under a
second, finely curved ones (a twisted tube) thousands. `bsp_pieces` gives up
beyond ``max_cells`` and the caller falls back to an approximate decomposer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from sim.mesh import RAYS, ParityVote, TriMesh, convex_hull, face_cross, unique_rows

Points = NDArray[np.float64]

#: More directions for open meshes, spread over the sphere (a golden-angle spiral, 15 of them).
_OPEN_RAYS = tuple(
    (
        math.sqrt(1.0 - z * z) * math.cos(2.399963229728653 * k + 0.1),
        math.sqrt(1.0 - z * z) * math.sin(2.399963229728653 * k + 0.1),
        z,
    )
    for k, z in enumerate(1.0 - (2.0 * i + 1.0) / 15.0 for i in range(15))
)


#: Two cells merge only if each lies within this much (a fraction of the mesh's size) of every
#: facet plane of the other but the one they share: their union is then convex to within it. On
#: alpha's tube (1,567 cells, 240 across) 1e-5 gives 1,132 pieces, 1e-4 gives 1,062.
MERGE_FLATNESS = 1e-5


class TooManyCellsError(Exception):
    """The partition grew past its cell limit (the mesh is too finely curved for an exact cut)."""


@dataclass(frozen=True)
class BspResult:
    """An exact convex decomposition.

    Attributes:
        pieces: Convex pieces (closed hull meshes) whose union is the solid.
        volume: The solid's volume, the sum of the pieces' [scene units^3].
        cells: Leaf cells of the partition (inside and outside).
        inside_cells: Leaf cells found inside, before merging.
    """

    pieces: tuple[TriMesh, ...]
    volume: float
    cells: int
    inside_cells: int


def _hull_eq(points: Points) -> tuple[Points, float, Points] | None:
    """The hull's vertices, volume and facet planes (rows n, offset: n.x + offset <= 0 inside)."""
    try:
        h = ConvexHull(points)
    except (QhullError, ValueError):
        return None
    return points[h.vertices], float(h.volume), np.asarray(h.equations)


def _hull(points: Points) -> tuple[Points, float] | None:
    """The hull's vertices and volume; None when the points are flat."""
    hv = _hull_eq(points)
    return None if hv is None else (hv[0], hv[1])


def _plane(poly: Points) -> tuple[Points, float]:
    """Unit normal and offset of a planar polygon (Newell's method)."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    n = np.array(
        [
            np.sum((a[:, 1] - b[:, 1]) * (a[:, 2] + b[:, 2])),
            np.sum((a[:, 2] - b[:, 2]) * (a[:, 0] + b[:, 0])),
            np.sum((a[:, 0] - b[:, 0]) * (a[:, 1] + b[:, 1])),
        ]
    )
    n /= np.linalg.norm(n)
    return n, float(n @ poly.mean(axis=0))


def _split_polygon(poly: Points, n: Points, d: float, eps: float) -> tuple[Points | None, Points | None]:
    """The parts of ``poly`` in front of and behind the plane; (None, None) when it lies in the plane."""
    s = poly @ n - d
    front = s > eps
    back = s < -eps
    if not back.any():
        return (poly, None) if front.any() else (None, None)
    if not front.any():
        return None, poly
    fr: list[Points] = []
    bk: list[Points] = []
    m = len(poly)
    for i in range(m):
        j = (i + 1) % m
        if s[i] >= -eps:
            fr.append(poly[i])
        if s[i] <= eps:
            bk.append(poly[i])
        if (front[i] and back[j]) or (back[i] and front[j]):
            x = poly[i] + (poly[j] - poly[i]) * (s[i] / (s[i] - s[j]))
            fr.append(x)
            bk.append(x)
    return (np.array(fr) if len(fr) >= 3 else None), (np.array(bk) if len(bk) >= 3 else None)


def _split_cell(points: Points, n: Points, d: float, eps: float) -> tuple[Points, Points]:
    """The vertex sets of a convex cell's two halves (hull of each side plus the cross-section)."""
    s = points @ n - d
    front = points[s >= -eps]
    back = points[s <= eps]
    i = np.flatnonzero(s > eps)
    j = np.flatnonzero(s < -eps)
    if len(i) and len(j):
        a = points[i][:, None, :]
        b = points[j][None, :, :]
        sa = s[i][:, None, None]
        sb = s[j][None, :, None]
        cut = (a + (b - a) * (sa / (sa - sb))).reshape(-1, 3)
        front = np.vstack([front, cut])
        back = np.vstack([back, cut])
    return front, back


#: A cell to cut: its vertices, its volume, the face fragments in it, and the face each came from.
_Job = tuple[Points, float, list[Points], NDArray[np.int64]]


def _choose_plane(
    polys: list[Points], planes: NDArray[np.float64], areas: NDArray[np.float64], eps: float, rng: np.random.Generator
) -> tuple[Points, float]:
    """The splitting plane: of a few candidate faces' planes, the one that cuts the fewest others.

    A plane that cuts no other face (a face of a convex region) is free: it
    carves the cell without fragmenting anything. Candidates are the largest
    faces (by their original triangle's area) and a few at random. ``planes``
    holds each fragment's plane (its original face's: rows n, d).
    """
    verts = np.concatenate(polys)
    starts = np.cumsum([0] + [len(p) for p in polys[:-1]])
    largest = np.argsort(-areas)[:4]
    extra = rng.choice(len(polys), size=min(len(polys), 8), replace=False)
    best: tuple[int, float, Points, float] | None = None
    for c in dict.fromkeys(int(i) for i in (*largest, *extra)):
        n, d = planes[c, :3], float(planes[c, 3])
        s = verts @ n - d
        hi = np.maximum.reduceat(s, starts)
        lo = np.minimum.reduceat(s, starts)
        cuts = int(np.sum((hi > eps) & (lo < -eps)))
        if best is None or (cuts, -areas[c]) < (best[0], best[1]):
            best = (cuts, -float(areas[c]), n, d)
        if cuts == 0:
            break
    assert best is not None
    return best[2], best[3]


def bsp_cells(mesh: TriMesh, *, max_cells: int = 4000, seed: int = 0) -> tuple[list[Points], list[float]]:
    """Leaf cells (vertex sets) of the autopartition of ``mesh``'s faces, and their volumes.

    Raises:
        TooManyCellsError: more than ``max_cells`` leaves would be needed.
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    size = float(np.max(hi - lo))
    pad = 0.01 * size + 1e-9
    lo, hi = lo - pad, hi + pad
    eps = 1e-9 * max(size, 1e-9) * 100.0
    tri = v[np.asarray(mesh.faces, dtype=np.int64)]
    area2 = np.linalg.norm(face_cross(tri), axis=1)
    keep = area2 > 1e-12 * max(size, 1e-9) ** 2
    walls = _gap_walls(mesh, 2.0 * size)
    box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    min_vol = 1e-12 * float(np.prod(hi - lo))
    rng = np.random.default_rng(seed)
    leaves: list[Points] = []
    volumes: list[float] = []
    area = area2 / 2.0
    polys0 = list(tri[keep]) + walls
    areas0 = np.concatenate([area[keep], np.zeros(len(walls))])  # walls are tried after real faces
    # a fragment lies in its original face's plane: each plane is computed once
    planes0 = np.array([(*n, d) for n, d in map(_plane, polys0)]) if polys0 else np.zeros((0, 4))
    box_hull = _hull(box)
    assert box_hull is not None
    stack: list[_Job] = [(box_hull[0], box_hull[1], polys0, np.arange(len(polys0)))]
    while stack:
        cell, vol, polys, ids = stack.pop()
        if not polys:
            leaves.append(cell)
            volumes.append(vol)
            continue
        if len(leaves) + len(stack) >= max_cells:
            raise TooManyCellsError(f"more than {max_cells} cells")
        n, d = _choose_plane(polys, planes0[ids], areas0[ids], eps, rng)
        # each fragment's side at once; only those the plane crosses are split one by one
        sv = np.concatenate(polys) @ n - d
        starts = np.cumsum([0] + [len(p) for p in polys[:-1]])
        side = (np.maximum.reduceat(sv, starts) > eps).astype(np.int8) - 2 * (np.minimum.reduceat(sv, starts) < -eps)
        front: list[Points] = []
        back: list[Points] = []
        front_ids: list[int] = []
        back_ids: list[int] = []
        for poly, k, face in zip(polys, side.tolist(), ids.tolist()):
            if k == 1:  # wholly in front
                front.append(poly)
                front_ids.append(face)
            elif k == -2:  # wholly behind
                back.append(poly)
                back_ids.append(face)
            elif k == -1:  # crossing
                a, b = _split_polygon(poly, n, d, eps)
                if a is not None:
                    front.append(a)
                    front_ids.append(face)
                if b is not None:
                    back.append(b)
                    back_ids.append(face)
        halves = _split_cell(cell, n, d, eps)
        for half, inner, inner_ids in zip(halves, (front, back), (front_ids, back_ids)):
            hv = _hull(half)
            if hv is not None and hv[1] > min_vol:
                stack.append((hv[0], hv[1], inner, np.asarray(inner_ids, dtype=np.int64)))
    return leaves, volumes


def _inside(mesh: TriMesh, points: Points, *, closed: bool) -> NDArray[np.bool_]:
    """Which points are inside: by ray parity, the majority of 3 rays on a closed mesh, of 15 on an open one.

    Parity is exact on a closed surface whatever its windings (the windings of
    real exports are not to be trusted: a repaired component can be wound
    inside out in parts). Through a gap in an open surface it depends on the
    ray, so more rays, spread over the sphere, vote.
    """
    return ParityVote(mesh.vertices[mesh.faces], RAYS if closed else _OPEN_RAYS).inside(points)


def open_edges(faces: NDArray[np.int64]) -> list[tuple[int, int, int]]:
    """Edges used by an odd number of faces (a gap's rim), each with one face that uses it."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(f)), 3)
    uniq, first, _, count = unique_rows(e)
    odd = count % 2 == 1
    return [(int(a), int(b), int(owner[i])) for (a, b), i in zip(uniq[odd], first[odd])]


def _gap_walls(mesh: TriMesh, size: float) -> list[Points]:
    """Virtual walls where an open mesh lacks faces: through each open edge, across its face.

    A gap (a missing side wall of a hole) leaves no face to cut along, so
    the cells on both sides of it would merge; these walls cut there too.
    They split cells but are no surface.
    """
    v = mesh.vertices
    walls = []
    for a, b, face in open_edges(mesh.faces):
        t = v[mesh.faces[face]]
        n = face_cross(t)
        norm = float(np.linalg.norm(n))
        if norm <= 0.0 or np.linalg.norm(v[b] - v[a]) <= 0.0:
            continue
        n = n / norm * size
        walls.append(np.array([v[a] - n, v[b] - n, v[b] + n, v[a] + n]))
    return walls


def _may_join(points: Points, eq: Points, slack: float) -> bool:
    """Whether a cell of these vertices may make a convex union with the cell of facets ``eq``.

    Only if it lies beyond one facet plane and within all the others: every
    other facet stays on the union's boundary, so its plane must support the
    union too.
    """
    s = points @ eq[:, :3].T + eq[:, 3]  # > 0: beyond the facet
    beyond = s.min(axis=0) >= -slack
    within = s.max(axis=0) <= slack
    return bool(np.any(beyond) and np.all(beyond | within))


def merge_convex(cells: list[Points], volumes: list[float], *, rel_tol: float = 1e-7) -> list[tuple[Points, float]]:
    """Greedily merge touching convex cells whose union is convex (its hull adds no volume).

    Two interior-disjoint convex cells have a convex union only if one lies
    beyond a facet plane of the other and within all its other facet planes
    (`_may_join`). That test, a product of vertices and planes, rules out
    most touching pairs before their hull is computed: alpha's tube, 1,567
    cells, took 34,000 hulls without it.
    """
    none = np.zeros((0, 4))
    pieces = [
        (c, v, h[2] if (h := _hull_eq(c)) is not None else none, k) for k, (c, v) in enumerate(zip(cells, volumes))
    ]
    fresh = len(pieces)  # the next piece's name: a merged piece gets a new one
    failed: set[tuple[int, int]] = set()  # pairs of pieces found not to merge, not tried again
    total = sum(volumes)
    merged = True
    while merged and len(pieces) > 1:
        merged = False
        lo = np.array([p[0].min(axis=0) for p in pieces])
        hi = np.array([p[0].max(axis=0) for p in pieces])
        size = float(np.max(hi.max(axis=0) - lo.min(axis=0)))
        slack, flat = 1e-7 * size, MERGE_FLATNESS * size
        order = np.argsort([-p[1] for p in pieces], kind="stable")
        rank = np.empty(len(pieces), dtype=np.int64)
        rank[order] = np.arange(len(pieces))
        used = np.zeros(len(pieces), dtype=bool)
        out: list[tuple[Points, float, Points, int]] = []
        for a in order:
            a = int(a)
            if used[a]:
                continue
            used[a] = True
            pa, va, eq_a, name_a = pieces[a]
            touch = np.all((lo <= hi[a] + slack) & (hi >= lo[a] - slack), axis=1)
            after = -1  # the rank of the last cell tried: each pass tries the cells in one order
            while True:
                cand = np.flatnonzero(touch & ~used & (rank > after))
                if not len(cand):
                    break
                b = int(cand[np.argmin(rank[cand])])
                after = int(rank[b])
                pb, vb, eq_b, name_b = pieces[b]
                pair = (min(name_a, name_b), max(name_a, name_b))
                if pair in failed:
                    continue
                hv = _hull_eq(np.vstack([pa, pb])) if _may_join(pb, eq_a, flat) and _may_join(pa, eq_b, flat) else None
                if hv is None or hv[1] > va + vb + rel_tol * max(total, 1e-300):
                    failed.add(pair)
                else:
                    pa, va, eq_a = hv
                    name_a, fresh = fresh, fresh + 1
                    used[b] = True
                    merged = True
                    lo[a], hi[a] = pa.min(axis=0), pa.max(axis=0)
                    touch = np.all((lo <= hi[a] + slack) & (hi >= lo[a] - slack), axis=1)
            out.append((pa, va, eq_a, name_a))
        pieces = out
    return [(p, v) for p, v, _, _ in pieces]


def bsp_pieces(mesh: TriMesh, *, max_cells: int = 4000) -> BspResult:
    """The solid bounded by ``mesh``'s faces, cut exactly into merged convex pieces.

    Raises:
        TooManyCellsError: the partition would need more than ``max_cells`` cells.
    """
    mesh = surface(mesh)
    planes = distinct_planes(mesh)
    if planes > max_cells // 2:  # each plane cuts at least one cell: give up before the work
        raise TooManyCellsError(f"{planes} distinct face planes for at most {max_cells} cells")
    cells, volumes = bsp_cells(mesh, max_cells=max_cells)
    centres = np.array([_interior_point(c) for c in cells])
    inside = _inside(mesh, centres, closed=not open_edges(mesh.faces))
    kept = [c for c, k in zip(cells, inside) if k]
    kept_vol = [v for v, k in zip(volumes, inside) if k]
    merged = merge_convex(kept, kept_vol)
    pieces = tuple(convex_hull(TriMesh(p, np.zeros((0, 3), dtype=np.int64))) for p, _ in merged)
    return BspResult(pieces, float(sum(v for _, v in merged)), len(cells), len(kept))


def distinct_planes(mesh: TriMesh) -> int:
    """How many distinct planes the faces lie in (either orientation, to about 1e-6 of the mesh's size)."""
    v = mesh.vertices
    t = v[mesh.faces]
    n = face_cross(t)
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 0
    n = n[ok] / norm[ok, None]
    d = np.einsum("ij,ij->i", n, t[ok, 0])
    flip = (n[:, 0] < 0) | ((n[:, 0] == 0) & ((n[:, 1] < 0) | ((n[:, 1] == 0) & (n[:, 2] < 0))))
    n[flip], d[flip] = -n[flip], -d[flip]
    size = float(np.max(v.max(axis=0) - v.min(axis=0))) if len(v) else 1.0
    key = np.round(np.column_stack([n * 1e6, d / max(size, 1e-300) * 1e6]))
    return len(np.unique(key, axis=0))


def surface(mesh: TriMesh) -> TriMesh:
    """``mesh`` with coincident vertices merged and each face kept once, whatever its winding.

    A double-sided export has every face twice; counted twice, every ray
    would cross the surface an even number of times.
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    first, inverse = weld(v)
    f = inverse[np.asarray(mesh.faces, dtype=np.int64)]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    _, keep, _, _ = unique_rows(np.sort(f, axis=1))
    return TriMesh(v[first], f[np.sort(keep)])


def weld(vertices: Points) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Coincident vertices (to 1e-9 of the mesh's size) as one: each distinct one's first index, and each vertex's distinct one.

    ``vertices[first][inverse]`` is every vertex again, its coincident copies made one.
    """
    v = np.asarray(vertices, dtype=np.float64)
    size = float(np.max(v.max(axis=0) - v.min(axis=0))) if len(v) else 1.0
    _, first, inverse = np.unique(
        np.round(v / (1e-9 * max(size, 1e-300))), axis=0, return_index=True, return_inverse=True
    )
    return first, inverse.reshape(-1)


def _interior_point(cell: Points) -> Points:
    """A point well inside a convex cell: its vertices' mean (never on a face for a full-dimensional cell)."""
    return np.asarray(cell.mean(axis=0))

"""Repair of broken mesh exports: double-sided, mis-wound or soup meshes as closed components.

CAD exports (SketchUp's COLLADA among them) write every face twice, once per
winding, and every vertex once per face; `repair_components` merges, drops
copies, stitches seams (`sim.mesh_stitch`), splits into components, winds
each consistently and turns it outwards.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.mesh import (
    Faces,
    ParityVote,
    TriMesh,
    Vertices,
    face_cross,
    mesh_volume,
    point_triangle_distance,
    unique_rows,
)
from sim.mesh_stitch import distinct_faces, open_edge_count, stitch_seams


@dataclass(frozen=True)
class Repair:
    """What `repair_components` did to a mesh.

    Attributes:
        components: The closed, outward-oriented connected components, largest volume first.
        merged_vertices: Vertices merged into another (same position within the tolerance).
        duplicate_faces: Faces dropped as a copy of another (either winding: double-sided exports).
        degenerate_faces: Faces dropped as having no area.
        open_components: Components with a boundary (holes), kept by their convex hull.
        flat_components: Components dropped as enclosing no volume (a flat sheet or a line).
        nested_components: Components found inside another and joined to it (a hollow part's
            inner wall, a cavity), wound inwards where they bound a cavity.
        stitched_vertices: Rim vertices merged into a facing rim's vertex (`stitch_seams`).
        inserted_vertices: Rim vertices inserted into a facing rim's edge (`stitch_seams`).
        seam_edges: Open edges the stitch closed.
        open_edges: Open edges left after it (a tube's open ends, real holes).
    """

    components: tuple[TriMesh, ...]
    merged_vertices: int
    duplicate_faces: int
    degenerate_faces: int
    open_components: int
    flat_components: int
    nested_components: int = 0
    stitched_vertices: int = 0
    inserted_vertices: int = 0
    seam_edges: int = 0
    open_edges: int = 0

    def summary(self) -> dict[str, int]:
        """A JSON-ready summary for `SceneSpec.extra`."""
        return {
            "components": len(self.components),
            "merged_vertices": self.merged_vertices,
            "duplicate_faces": self.duplicate_faces,
            "degenerate_faces": self.degenerate_faces,
            "open_components": self.open_components,
            "flat_components": self.flat_components,
            "nested_components": self.nested_components,
            "stitched_vertices": self.stitched_vertices,
            "inserted_vertices": self.inserted_vertices,
            "seam_edges": self.seam_edges,
            "open_edges": self.open_edges,
        }


def _merge_vertices(mesh: TriMesh, tol: float) -> tuple[Vertices, Faces]:
    key = np.round(mesh.vertices / tol).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return mesh.vertices[first], inverse.reshape(-1)[mesh.faces]


def face_components(faces: Faces) -> tuple[int, NDArray[np.int64]]:
    """Components of faces joined across shared edges (scipy, no graph library)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(faces)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(m), 3)
    _, _, edge_id, _ = unique_rows(edges)
    # faces -> edges incidence; faces sharing an edge are joined through the edge node
    graph = coo_matrix((np.ones(3 * m), (owner, m + edge_id)), shape=(m + edge_id.max() + 1,) * 2)
    _, labels = connected_components(graph, directed=False)
    face_labels = labels[:m]
    _, compact = np.unique(face_labels, return_inverse=True)
    return int(compact.max()) + 1, compact.reshape(-1).astype(np.int64)


def component_vertices(vertices: Vertices, faces: Faces) -> NDArray[np.float64]:
    """One vertex of each connected component of the faces (`face_components`), in component order.

    Where two surfaces do not meet, each component of one lies wholly inside
    or wholly outside the other's solid, so this one point decides it.
    """
    _, labels = face_components(faces)
    _, first = np.unique(labels, return_index=True)
    return np.asarray(vertices[faces[first, 0]], dtype=np.float64)


def _islands(faces: Faces) -> tuple[Faces, NDArray[np.int64]]:
    """Faces wound consistently across every two-face edge, and the island (consistently wound patch) of each.

    Each face is a node twice (as wound, and flipped); two faces sharing an
    edge join the nodes that agree on the edge's direction. The two mirror
    components of each patch hold one node of every face: the one with the
    smaller label is kept.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(faces)
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    owner = np.tile(np.arange(m), 3)
    _, _, edge_id, counts = unique_rows(np.sort(directed, axis=1))
    slots = np.argsort(edge_id, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)])
    two = np.flatnonzero(counts == 2)
    a, b = slots[starts[two]], slots[starts[two] + 1]
    fa, fb = owner[a], owner[b]
    same = directed[a, 0] == directed[b, 0]  # same direction along the edge: one of the two must flip
    rows = np.concatenate([fa, fa + m])
    cols = np.concatenate([np.where(same, fb + m, fb), np.where(same, fb, fb + m)])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(2 * m, 2 * m))
    _, labels = connected_components(graph, directed=False)
    keep, flip = labels[:m], labels[m:]
    out = faces.copy()
    flipped = flip < keep
    out[flipped] = out[flipped][:, ::-1]
    return out, np.minimum(keep, flip).astype(np.int64)


def _ray_hits(origins: Vertices, directions: Vertices, tri: NDArray[np.float64], eps: float) -> NDArray[np.int64]:
    """How many triangles each ray crosses beyond ``eps`` (Moller-Trumbore, vectorised)."""
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    out = np.zeros(len(origins), dtype=np.int64)
    for i, (o, d) in enumerate(zip(origins, directions)):
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        ok = np.abs(det) > 1e-14
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = o - tri[:, 0]
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = (q @ d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        out[i] = int(np.sum(ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > eps)))
    return out


def _outward(verts: Vertices, faces: Faces, islands: NDArray[np.int64], diag: float) -> Faces:
    """Each island turned so its normals point out of the component (ray parity, which needs no winding).

    A ray leaving a face along its normal crosses the closed surface an even
    number of times when the normal points outwards. Each island votes with
    rays from up to five of its largest faces, nudged off axis to miss edges.
    """
    tri = verts[faces]
    cross = face_cross(tri)
    area = np.linalg.norm(cross, axis=1)
    normal = cross / np.maximum(area, 1e-300)[:, None]
    centre = tri.mean(axis=1)
    rng = np.random.default_rng(0)
    out = faces.copy()
    for island in np.unique(islands):
        members = np.flatnonzero(islands == island)
        chosen = members[np.argsort(-area[members])[:5]]
        d = normal[chosen] + rng.normal(scale=1e-3, size=(len(chosen), 3))
        d /= np.linalg.norm(d, axis=1)[:, None]
        o = centre[chosen] + d * diag * 1e-7
        odd = _ray_hits(o, d, tri, diag * 1e-9) % 2 == 1
        if 2 * int(np.sum(odd)) > len(chosen):
            out[members] = out[members][:, ::-1]
    return out


def repair_components(mesh: TriMesh, *, tolerance: float | None = None) -> Repair:
    """A mesh as closed, outward-oriented connected components, whatever its export did to it.

    CAD exports (SketchUp's COLLADA among them) write every face twice, once
    per winding, and every vertex once per face: such a mesh encloses no
    volume. This merges vertices closer than ``tolerance``, drops degenerate
    faces and every copy of a face after the first (in either winding),
    stitches seams whose rims face each other a hair apart (`stitch_seams`:
    strips exported without shared vertices), splits the rest into components
    joined across edges, winds each consistently and turns it outwards
    (positive volume). A component with a boundary left is kept as it is
    (counted in ``open_components``); one without volume (a sheet) is dropped.

    Args:
        mesh: Any triangle soup.
        tolerance: Vertex merge distance [scene units] (default: 1e-6 of the
            mesh's bounding-box diagonal).
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))) if len(v) else 0.0
    tol = tolerance if tolerance is not None else max(diag, 1e-12) * 1e-6
    verts, faces = _merge_vertices(TriMesh(v, np.asarray(mesh.faces, dtype=np.int64)), tol)
    merged = len(v) - len(verts)
    tri = verts[faces]
    area2 = np.linalg.norm(face_cross(tri), axis=1)
    good = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    good &= area2 > (tol * diag)
    degenerate = int(np.sum(~good))
    faces = faces[good]
    kept = distinct_faces(faces)
    duplicates = len(faces) - len(kept)
    faces = kept
    if len(faces) == 0:
        return Repair((), merged, duplicates, degenerate, 0, 0)
    seam = stitch_seams(verts, faces)
    faces = seam.faces
    stitched = (seam.snapped, seam.inserted, seam.open_before - seam.open_after, seam.open_after)
    count, labels = face_components(faces)
    out: list[TriMesh] = []
    open_count = flat = 0
    for c in range(count):
        f = faces[labels == c]
        used = np.unique(f)
        remap = np.full(len(verts), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        cv, cf = verts[used], remap[f]
        centre = cv.mean(axis=0)
        if np.linalg.svd(cv - centre, compute_uv=False)[-1] <= tol:  # a sheet or a line
            flat += 1
            continue
        if open_edge_count(cf):  # a hole, or a T-junction of the export the stitch left
            open_count += 1
        cf, islands = _islands(cf)
        size = max(float(np.ptp(cv, axis=0).max()), 1e-12)
        part = TriMesh(cv, _outward(cv, cf, islands, size))
        vol = mesh_volume(cv - centre, part.faces)  # about its centre: an open surface reads least wrong
        if abs(vol) <= 1e-9 * size**3:
            flat += 1
            continue
        if vol < 0:  # parity failed (an open surface): the larger reading wins
            part = TriMesh(cv, part.faces[:, ::-1].copy())
        out.append(part)
    out.sort(key=lambda m: -m.volume)
    joined, nested = _join_nested(out)
    return Repair(joined, merged, duplicates, degenerate, open_count, flat, nested, *stitched)


def _area(tri: NDArray[np.float64]) -> float:
    return float(np.linalg.norm(face_cross(tri), axis=1).sum() / 2.0)


def _lines(
    inner: TriMesh, outer: NDArray[np.float64], *, thickness: float = 0.1, area: float = 0.5, samples: int = 400
) -> bool:
    """Whether ``inner`` runs along the surface ``outer`` (triangles), as a hollow wall's inner side does.

    Every sampled vertex must lie within ``thickness`` of ``inner``'s size of
    ``outer``, and its area be at least ``area`` of ``outer``'s. A separate
    body inside (a plate in a room, a box sunk into a larger part) has
    vertices far from it or a small share of its area: on OMPL.app's meshes,
    inner walls have 0.82-0.84 of their outer wall's area, sunk bodies 0.07 at most.
    """
    if _area(inner.vertices[inner.faces]) < area * _area(outer):
        return False
    v = inner.vertices
    if len(v) > samples:
        v = v[np.random.default_rng(0).choice(len(v), samples, replace=False)]
    size = float(np.linalg.norm(np.ptp(inner.vertices, axis=0)))
    return bool(np.max(point_triangle_distance(v, outer)) <= thickness * size)


def _join_nested(parts: list[TriMesh]) -> tuple[tuple[TriMesh, ...], int]:
    """Inner walls joined to the outer surface that holds them; the count joined.

    A hollow part (a trap's wall, a pipe) is exported as an outer and an inner
    surface that share no edge; decomposed apart, the inner one would be a
    solid filling the hollow. Joined, the solid is what ray parity says: inside
    an odd number of the surfaces. A surface inside an odd number of others
    bounds a cavity and is wound inwards, so the signed volume subtracts it.
    Only a surface inside another and running along it (`_lines`) is an
    inner wall: a body inside another (a plate in a room) stays a component.
    """
    if len(parts) < 2:
        return tuple(parts), 0
    lo = [p.vertices.min(axis=0) for p in parts]
    hi = [p.vertices.max(axis=0) for p in parts]
    inside: list[list[int]] = [[] for _ in parts]  # containers of each part
    votes: dict[int, ParityVote] = {}  # built once per container
    for i, p in enumerate(parts):
        for j, q in enumerate(parts):
            if i == j or not (np.all(lo[j] <= lo[i]) and np.all(hi[i] <= hi[j])):
                continue
            tri = q.vertices[q.faces]
            if j not in votes:
                votes[j] = ParityVote(tri)
            if votes[j].inside(p.vertices[:1])[0] and _lines(p, tri):
                inside[i].append(j)
    groups: dict[int, list[TriMesh]] = {}
    nested = 0
    for i, p in enumerate(parts):
        if not inside[i]:
            groups.setdefault(i, []).append(p)
            continue
        nested += 1
        root = next(j for j in inside[i] if not inside[j]) if any(not inside[j] for j in inside[i]) else inside[i][0]
        wall = p if len(inside[i]) % 2 == 0 else TriMesh(p.vertices, p.faces[:, ::-1].copy())
        groups.setdefault(root, []).append(wall)
    out = []
    for members in groups.values():
        verts, faces, n = [], [], 0
        for m in members:
            verts.append(m.vertices)
            faces.append(m.faces + n)
            n += len(m.vertices)
        out.append(TriMesh(np.vstack(verts), np.vstack(faces)) if len(members) > 1 else members[0])
    return tuple(out), nested

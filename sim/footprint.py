"""Exact convex pieces of planar slabs: an outline extruded along z cut into convex prisms.

For planar problems the decomposer is not needed: a slab's footprint is tiled
by its cap triangles, which merge into convex polygons exactly.
"""

from __future__ import annotations

import numpy as np

from sim.mesh import TriMesh, convex_hull, face_cross


def footprint_prisms(mesh: TriMesh, low: float, high: float) -> list[TriMesh] | None:
    """A slab-like component's x-y footprint cut exactly into convex prisms spanning ``low..high`` in z.

    For planar problems, whose obstacles are outlines extruded along z (and
    sometimes tilted a little by the export): the faces facing up or down form
    two caps; the fuller cap's triangles (exports leave one open at times),
    projected to x-y, tile the footprint.
    They are merged greedily across shared edges while the union stays convex
    (Hertel-Mehlhorn), and each convex polygon is extruded. None when the
    mesh is no slab (faces neither upright nor facing up or down).
    """
    from scipy.spatial import ConvexHull

    v = mesh.vertices
    tri = v[mesh.faces]
    cross = face_cross(tri)
    area = np.linalg.norm(cross, axis=1) / 2.0
    nz = np.abs(cross[:, 2]) / np.maximum(2.0 * area, 1e-300)
    cap = nz > 0.5
    if np.any((nz > 0.1) & ~cap) or not np.any(cap):
        return None  # slanted sides: not an extrusion along z
    # the mid-surface: a least-squares plane z = a x + b y + c through the vertices
    coef, *_ = np.linalg.lstsq(np.c_[v[:, :2], np.ones(len(v))], v[:, 2], rcond=None)
    centre = tri.mean(axis=1)
    upper = cap & (centre[:, 2] > centre[:, :2] @ coef[:2] + coef[2])
    lower = cap & ~upper
    a_up = float(np.sum(area[upper] * nz[upper]))
    a_low = float(np.sum(area[lower] * nz[lower]))
    # CAD exports leave slabs open at the bottom (or the top): the fuller cap is the footprint
    upper = upper if a_up >= a_low else lower
    xy = v[:, :2]
    faces = mesh.faces[upper]
    parent = list(range(len(faces)))
    members: list[set[int]] = [set(map(int, f)) for f in faces]
    areas = [float(a * n) for a, n in zip(area[upper], nz[upper])]

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    edges: dict[tuple[int, int], list[int]] = {}
    for i, f in enumerate(faces):
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            edges.setdefault((int(min(a, b)), int(max(a, b))), []).append(i)
    for owners in edges.values():
        if len(owners) != 2:
            continue
        i, j = root(owners[0]), root(owners[1])
        if i == j:
            continue
        union = sorted(members[i] | members[j])
        if ConvexHull(xy[union]).volume <= (areas[i] + areas[j]) * (1.0 + 1e-9):
            parent[j] = i
            members[i] = set(union)
            areas[i] += areas[j]
    pieces = []
    for i in {root(k) for k in range(len(faces))}:
        ids = sorted(members[i])
        p = xy[ids]
        pieces.append(
            convex_hull(
                TriMesh(np.vstack([np.c_[p, np.full(len(p), low)], np.c_[p, np.full(len(p), high)]]), faces[:0])
            )
        )
    return pieces

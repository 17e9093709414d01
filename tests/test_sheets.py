"""A sheet inside a solid (edges of three faces): parity reads the solid behind it as outside; the winding number does not.

escape's robot has 854 such edges. The oracles are analytic: a box's and a
sphere's inside.
"""

from __future__ import annotations

import numpy as np
import trimesh

from sim.mesh import TriMesh, point_triangle_distance
from sim.mesh_stitch import crowded_edges
from sim.slicing import FastWinding, Surface, _Probe

#: Where the sheet crosses the box [-1, 1]^3.
SHEET_X = 0.3


def box_with_sheet() -> TriMesh:
    """The box [-1, 1]^3 as two boxes glued at x = SHEET_X, the face between them kept once: a sheet inside."""
    ys = zs = (-1.0, 1.0)
    xs = (-1.0, SHEET_X, 1.0)
    v = np.array([[x, y, z] for x in xs for y in ys for z in zs])

    def at(i: int, j: int, k: int) -> int:
        return i * 4 + j * 2 + k

    quads = []
    for i in range(2):  # the two boxes' sides: y and z walls
        quads += [
            (at(i, 0, 0), at(i + 1, 0, 0), at(i + 1, 0, 1), at(i, 0, 1)),
            (at(i, 1, 0), at(i, 1, 1), at(i + 1, 1, 1), at(i + 1, 1, 0)),
            (at(i, 0, 0), at(i, 1, 0), at(i + 1, 1, 0), at(i + 1, 0, 0)),
            (at(i, 0, 1), at(i + 1, 0, 1), at(i + 1, 1, 1), at(i, 1, 1)),
        ]
    quads += [
        (at(0, 0, 0), at(0, 0, 1), at(0, 1, 1), at(0, 1, 0)),
        (at(2, 0, 0), at(2, 1, 0), at(2, 1, 1), at(2, 0, 1)),
    ]
    quads.append((at(1, 0, 0), at(1, 1, 0), at(1, 1, 1), at(1, 0, 1)))  # the sheet
    faces = [f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))]
    return TriMesh(v, np.array(faces, dtype=np.int64))


def test_the_box_has_its_sheet_and_parity_alone_reads_a_phantom_bulge_the_winding_number_removes() -> None:
    mesh = box_with_sheet()
    assert len(crowded_edges(mesh.faces)) == 4  # the sheet's rim, each edge on two walls and the sheet
    tri = mesh.vertices[mesh.faces]
    probe = _Probe(mesh, depth=0.01, samples=256)
    assert probe.winding is not None
    part = probe.part(Surface.of(tri))
    assert part is not None
    # the box is convex: its hull bulges nowhere (the analytic truth), however parity reads behind the sheet
    assert part.depth == 0.0
    # parity alone: points of the box behind the sheet read outside, as deep as they lie from any face
    probe.winding = None
    phantom = probe.part(Surface.of(tri))
    assert phantom is not None and phantom.depth > 0.3


def test_the_fast_winding_number_agrees_with_a_spheres_inside() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=2.0)  # 5,120 faces: many clusters
    tri = np.asarray(sphere.vertices)[np.asarray(sphere.faces)]
    fw = FastWinding(tri)
    assert len(fw.groups) > 40
    rng = np.random.default_rng(3)
    pts = rng.uniform(-3.0, 3.0, (3000, 3))
    gap = point_triangle_distance(pts, tri, np.full(len(pts), np.inf))
    pts = pts[gap > 0.02]  # the faceted sphere lies within 0.01 of the round one
    truth = np.linalg.norm(pts, axis=1) < 2.0
    assert truth.sum() > 300 and (~truth).sum() > 300
    assert np.array_equal(fw.inside(pts), truth)
    # with the sheet: inside the box on both sides of it
    box = box_with_sheet()
    inner = rng.uniform(-0.9, 0.9, (500, 3))
    inner = inner[np.abs(inner[:, 0] - SHEET_X) > 0.2]  # near the sheet its own solid angle nears 1/2
    assert FastWinding(box.vertices[box.faces]).inside(inner).all()

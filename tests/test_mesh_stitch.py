"""Seams stitched (`sim.mesh_stitch`) on hand-built tubes: the oracle is the analytic prism the strips were cut from.

A tube exported as ring strips that share no vertex (OMPL.app's alpha
puzzle) has each strip's rim a hair from the next one's. Stitched, it must
be one closed surface whose volume is the prism's and whose inside (ray
parity) is the prism's; a hole wider than the tolerance must stay open, and
a surface with no open edge, or an edge that is not open, must not move.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.mesh import TriMesh, parity_inside
from sim.mesh_repair import repair_components
from sim.mesh_stitch import RATIO, open_edge_count, stitch_seams

SIDES, RADIUS, STRIPS, HEIGHT = 32, 1.0, 5, 1.0  # a 32-gon prism of 5 strips, each 1 tall
EDGE = 2.0 * RADIUS * math.sin(math.pi / SIDES)  # the rim's edge, the shortest edge of the strips
AREA = 0.5 * SIDES * RADIUS**2 * math.sin(2.0 * math.pi / SIDES)  # the 32-gon's area


def strip_tube(gap: float, *, twist: float = 0.0, wide: int = -1) -> TriMesh:
    """A capped prism about z cut into `STRIPS` ring strips, each with vertices of its own.

    Strip k spans z in [k + gap/2, k + 1 - gap/2]: each seam's two rims lie
    ``gap`` apart, vertex facing vertex; odd strips are turned by ``twist``
    of a side, so that their rim vertices face the middle of the next
    strip's edges. The seam below strip ``wide`` is opened 10 times wider.
    The two ends are capped by fans, so the stitched tube is closed.
    """
    verts: list[tuple[float, float, float]] = []
    faces: list[tuple[int, int, int]] = []
    for k in range(STRIPS):
        lo = k + (gap / 2.0 if k else 0.0) + (9.0 * gap if k == wide else 0.0)
        hi = k + 1 - (gap / 2.0 if k < STRIPS - 1 else 0.0)
        turn = twist if k % 2 else 0.0
        base = len(verts)
        for z in (lo * HEIGHT, hi * HEIGHT):
            for i in range(SIDES):
                a = 2.0 * math.pi * (i + turn) / SIDES
                verts.append((RADIUS * math.cos(a), RADIUS * math.sin(a), z))
        for i in range(SIDES):
            a, b = base + i, base + (i + 1) % SIDES
            faces += [(a, b, b + SIDES), (a, b + SIDES, a + SIDES)]
        for end, z, flip in ((0, 0.0, True), (STRIPS - 1, STRIPS * HEIGHT, False)):
            if k != end:
                continue
            ring = base if flip else base + SIDES
            centre = len(verts)
            verts.append((0.0, 0.0, z))
            for i in range(SIDES):
                a, b = ring + i, ring + (i + 1) % SIDES
                faces.append((centre, b, a) if flip else (centre, a, b))
    return TriMesh(np.array(verts), np.array(faces, dtype=np.int64))


def prism_inside(p: np.ndarray) -> np.ndarray:
    """Inside the analytic 32-gon prism (the tube's solid before it was cut into strips)."""
    ang = np.mod(np.arctan2(p[:, 1], p[:, 0]), 2.0 * math.pi / SIDES) - math.pi / SIDES
    apothem = RADIUS * math.cos(math.pi / SIDES)
    radial = np.hypot(p[:, 0], p[:, 1]) * np.cos(ang)
    return np.asarray((radial < apothem) & (p[:, 2] > 0.0) & (p[:, 2] < STRIPS * HEIGHT))


@pytest.mark.parametrize("twist", [0.0, 0.5])
def test_a_tube_of_strips_a_hair_apart_is_stitched_into_the_closed_prism(twist: float) -> None:
    gap = 0.2 * RATIO * EDGE
    tube = strip_tube(gap, twist=twist)
    assert open_edge_count(tube.faces) == 2 * SIDES * (STRIPS - 1)  # both rims of each of the 4 seams
    seam = stitch_seams(tube.vertices, tube.faces)
    assert seam.open_before == 2 * SIDES * (STRIPS - 1)
    assert seam.open_after == 0
    if twist:  # rim vertices facing an edge's middle are inserted into it
        assert seam.inserted > 0
    else:
        assert seam.snapped == SIDES * (STRIPS - 1) and seam.inserted == 0
    closed = TriMesh(tube.vertices, seam.faces)
    rng = np.random.default_rng(3)
    p = rng.uniform((-1.2, -1.2, -0.2), (1.2, 1.2, STRIPS * HEIGHT + 0.2), size=(4000, 3))
    far = np.min(np.abs(p[:, 2:3] - np.arange(1, STRIPS)[None, :] * HEIGHT), axis=1) > gap
    if twist:
        # a vertex inserted off an edge's chord tents its face out, towards the cylinder through
        # every vertex: the solid lies between the 32-gon prism and that cylinder
        assert AREA * STRIPS * HEIGHT - (STRIPS - 1) * gap * AREA <= closed.volume <= math.pi * RADIUS**2 * STRIPS
        r = np.hypot(p[:, 0], p[:, 1])
        apothem = RADIUS * math.cos(math.pi / SIDES)
        known = far & ((r < apothem) | (r > RADIUS)) & (p[:, 2] > 0.0) & (p[:, 2] < STRIPS * HEIGHT)
        truth = r[known] < apothem
    else:
        # each seam closed within the gap: the solid is the prism, up to a gap's slab per seam
        assert abs(closed.volume - AREA * STRIPS * HEIGHT) <= (STRIPS - 1) * gap * AREA
        known, truth = far, prism_inside(p[far])
    # ray parity, which leaks through a seam, now reads the analytic inside
    assert np.array_equal(parity_inside(closed, p[known]), truth)
    assert not np.array_equal(parity_inside(tube, p[known]), truth)  # the unstitched strips leak


def test_repair_stitches_the_strips_into_one_closed_component_and_counts_it() -> None:
    gap = 0.2 * RATIO * EDGE
    rep = repair_components(strip_tube(gap, twist=0.5))
    assert len(rep.components) == 1
    (solid,) = rep.components
    assert open_edge_count(solid.faces) == 0
    assert rep.open_components == 0 and rep.open_edges == 0
    assert rep.seam_edges == 2 * SIDES * (STRIPS - 1)
    assert rep.stitched_vertices + rep.inserted_vertices > 0
    assert AREA * STRIPS * HEIGHT - (STRIPS - 1) * gap * AREA <= solid.volume <= math.pi * RADIUS**2 * STRIPS
    summary = rep.summary()
    assert summary["seam_edges"] == rep.seam_edges and summary["open_edges"] == 0


def test_a_seam_wider_than_the_tolerance_stays_open() -> None:
    gap = 0.2 * RATIO * EDGE  # the wide seam below strip 2 is 10 gaps: twice the tolerance
    tube = strip_tube(gap, wide=2)
    seam = stitch_seams(tube.vertices, tube.faces)
    assert seam.open_after == 2 * SIDES  # the wide seam's two rims, and nothing else
    rims = {int(x) for face in seam.faces for x in face}
    wide_lo = [i for i, v in enumerate(tube.vertices) if abs(v[2] - (2 - gap / 2.0)) < 1e-12]
    wide_hi = [i for i, v in enumerate(tube.vertices) if abs(v[2] - (2 + 9.5 * gap)) < 1e-12]
    assert len(wide_lo) == len(wide_hi) == SIDES
    assert set(wide_lo) <= rims and set(wide_hi) <= rims  # neither rim was merged away


def test_a_closed_surface_is_returned_bit_for_bit() -> None:
    tube = strip_tube(0.0)  # gap 0: the rims coincide; merged by repair into a closed prism
    rep = repair_components(tube)
    (solid,) = rep.components
    assert open_edge_count(solid.faces) == 0
    seam = stitch_seams(solid.vertices, solid.faces)
    assert seam.faces is solid.faces or np.array_equal(seam.faces, solid.faces)
    assert seam.faces.dtype == solid.faces.dtype and seam.faces.tobytes() == solid.faces.tobytes()
    assert seam.snapped == seam.inserted == seam.open_before == seam.open_after == 0
    assert rep.seam_edges == rep.stitched_vertices == rep.inserted_vertices == 0


def test_vertices_of_edges_that_are_not_open_never_move() -> None:
    """An open sheet's rim a hair from a closed box: the box's edges are not open, so nothing is stitched to them."""
    box_v = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    box_f = np.array(
        [[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
         [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]],
        dtype=np.int64,
    )  # fmt: skip
    # a sheet beside the box's x = 1 face, a rim vertex 0.001 from the middle of the box's edge (x=1, y=0)
    sheet_v = np.array([[1.001, 0.0, 0.5], [2.0, 0.0, 0.0], [2.0, 0.0, 1.0]])
    v = np.vstack([box_v, sheet_v])
    f = np.vstack([box_f, np.array([[8, 9, 10]])])
    seam = stitch_seams(v, f)
    assert seam.snapped == seam.inserted == 0
    assert np.array_equal(seam.faces, f)


def test_a_lone_vertex_a_hair_from_a_long_open_edge_is_a_gap_not_a_seam() -> None:
    """A small open sheet's corner 0.01 from the middle of a wall's open rim: nothing faces it back, nothing is stitched."""
    wall_v = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 0.0, 10.0], [0.0, 0.0, 10.0]])
    wall_f = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
    sheet_v = np.array([[5.0, 0.01, 10.0], [5.5, 1.0, 10.0], [4.5, 1.0, 10.0]])  # its corner 0.01 from the rim z=10
    v = np.vstack([wall_v, sheet_v])
    f = np.vstack([wall_f, np.array([[4, 5, 6]])])
    assert RATIO * 1.0 > 0.01  # within the corner's tolerance (its shortest edge is ~1.1)
    seam = stitch_seams(v, f)
    assert seam.snapped == seam.inserted == 0
    assert np.array_equal(seam.faces, f)

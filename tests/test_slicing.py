"""The slicing decomposition (`sim.slicing`) against analytic solids: a torus, an open tube, a cracked export.

The oracle is the analytic shape, not the mesh the slicer read: points
inside the true torus must be inside some piece (nothing missed), and
points inside a piece must lie within the depth limit of the true torus (the
bulge is bounded). A slicer that bridged the ring's hole, or left a strip of
a cracked tube as a shell of its own, fails by several units.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import sim.slicing
from sim.decompose import DecompositionSettings, decompose
from sim.errors import SceneError
from sim.mesh import TriMesh, convex_inside, point_triangle_distance
from sim.slicing import STALLS, capped, slice_pieces

R_MAJOR, R_MINOR = 10.0, 2.0


def torus(nu: int = 48, nv: int = 12, *, strips: int = 1, gap: float = 0.0, twist: float = 0.0) -> TriMesh:
    """A closed torus about z (major radius 10, minor 2); with ``strips`` > 1, bands of its own vertices.

    Each band (a range of the tube's angle v) gets its own copy of its
    border vertices, moved ``gap`` along the tube's normal: a crack between
    bands, as in OMPL.app's alpha puzzle. With ``twist`` (one band only),
    ring i is turned by ``twist * i`` about the tube: every quad folds on its
    diagonal, half of them inwards, as alpha's tube does.
    """
    verts: list[tuple[float, float, float]] = []
    faces: list[tuple[int, int, int]] = []
    per = nv // strips
    if strips == 1:  # one closed surface: the last row is the first
        for j in range(nv):
            for i in range(nu):
                u = 2.0 * math.pi * i / nu
                v = 2.0 * math.pi * j / nv + twist * i
                r = R_MAJOR + R_MINOR * math.cos(v)
                verts.append((r * math.cos(u), r * math.sin(u), R_MINOR * math.sin(v)))
        for j in range(nv):
            for i in range(nu):
                a, b = j * nu + i, j * nu + (i + 1) % nu
                c, d = ((j + 1) % nv) * nu + i, ((j + 1) % nv) * nu + (i + 1) % nu
                faces += [(a, b, d), (a, d, c)]
        return TriMesh(np.array(verts), np.array(faces, dtype=np.int64))
    for s in range(strips):
        base = len(verts)
        rows = range(s * per, (s + 1) * per + 1)
        for j in rows:
            v = 2.0 * math.pi * j / nv
            r = R_MINOR + (gap if j in (s * per, (s + 1) * per) and strips > 1 else 0.0)
            for i in range(nu):
                u = 2.0 * math.pi * i / nu
                verts.append(
                    (
                        (R_MAJOR + r * math.cos(v)) * math.cos(u),
                        (R_MAJOR + r * math.cos(v)) * math.sin(u),
                        r * math.sin(v),
                    )
                )
        for jj in range(per):
            for i in range(nu):
                a = base + jj * nu + i
                b = base + jj * nu + (i + 1) % nu
                c = base + (jj + 1) * nu + i
                d = base + (jj + 1) * nu + (i + 1) % nu
                faces += [(a, b, d), (a, d, c)]
    return TriMesh(np.array(verts), np.array(faces, dtype=np.int64))


def torus_distance(p: np.ndarray) -> np.ndarray:
    """Signed distance to the analytic torus (negative inside)."""
    q = np.hypot(np.hypot(p[:, 0], p[:, 1]) - R_MAJOR, p[:, 2])
    return np.asarray(q - R_MINOR)


def inside_any(pieces: tuple[TriMesh, ...], pts: np.ndarray) -> np.ndarray:
    out = np.zeros(len(pts), dtype=bool)
    for pc in pieces:
        out |= convex_inside(pc, pts)
    return out


def check_cover(pieces: tuple[TriMesh, ...], depth: float, seed: int = 0) -> tuple[float, float]:
    """The fraction of the true torus outside every piece, and the deepest piece point outside the torus."""
    rng = np.random.default_rng(seed)
    box = R_MAJOR + R_MINOR
    pts = rng.uniform((-box, -box, -R_MINOR), (box, box, R_MINOR), size=(60_000, 3))
    d = torus_distance(pts)
    core = pts[d < -0.15]  # clear of the tessellation's chords (sagitta < 0.1 here)
    missed = float(np.mean(~inside_any(pieces, core)))
    covered = inside_any(pieces, pts)
    bulge = float(d[covered].max()) if covered.any() else 0.0
    return missed, bulge


def test_a_torus_is_cut_into_arcs_that_cover_it_and_bulge_at_most_the_depth() -> None:
    depth = 0.3
    cut = slice_pieces(torus(), depth=depth)
    missed, bulge = check_cover(cut.pieces, depth)
    assert missed == 0.0
    assert bulge <= depth + 0.1  # the limit, plus the tessellation's own chords
    # the ring's hole stays free: its axis is 8 from the tube
    assert not inside_any(cut.pieces, np.array([[0.0, 0.0, 0.0], [3.0, -3.0, 0.0]])).any()
    # bounded: a ring needs at least a dozen arcs at this depth, and no swarm of slivers
    assert 8 <= len(cut.pieces) <= 64


def test_the_pieces_are_the_same_whether_one_process_cuts_or_two() -> None:
    """The rounds' cuts run in forked workers; each part's probes have their own stream, so nothing differs."""
    ring = torus(strips=4, gap=0.01)  # cracked: a round's parts differ in size, and go to the workers out of order
    one = slice_pieces(ring, depth=0.3, workers=1)
    two = slice_pieces(ring, depth=0.3, workers=2)
    assert (one.cuts, one.depth, len(one.pieces)) == (two.cuts, two.depth, len(two.pieces))
    for a, b in zip(one.pieces, two.pieces):
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    missed, bulge = check_cover(two.pieces, 0.3)  # and the parallel pieces are a cover like the serial ones
    assert missed == 0.0 and bulge <= max(0.3, two.depth) + 0.1  # see the cracked export's test below


def test_a_part_that_cut_after_cut_stays_as_deep_is_kept_not_cut_into_slivers(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A pocket every candidate plane passes through stays in both sides: the cap is not spent on it.

    The cut is replaced by one that halves the part's first polygon off and
    leaves both sides as deep as the part, the way a stalled pocket reads.
    Without the rule the slicer would cut until the cap.
    """
    real = sim.slicing._split
    calls: list[float] = []

    def stalled(part: sim.slicing._Part, *args: object) -> list[sim.slicing._Part] | None:
        pieces = real(part, *args)  # type: ignore[arg-type]
        if pieces is None:
            return None
        calls.append(part.depth)
        return [dataclasses.replace(p, depth=max(part.depth, 0.5)) for p in pieces]

    monkeypatch.setattr(sim.slicing, "_split", stalled)
    cap = 256
    cut = slice_pieces(torus(), depth=0.3, max_pieces=cap, workers=1)
    # every cut stalls: each lineage is cut STALLS times, then kept (a cut may leave more than two sides)
    assert len(cut.pieces) < cap
    assert len(calls) < 2**STALLS + 2 ** (STALLS - 1)
    assert cut.depth == pytest.approx(max(calls))  # the depth left is reported, not hidden


def test_a_cracked_export_is_cut_as_one_solid_not_as_shells() -> None:
    """Four bands with their own border vertices 0.01 apart: the pieces still fill the tube's core.

    Their bulge is at most the limit, or the depth the slicer reports when a
    part stalled (plus the facets' chords). Which part stalls depends on the
    last bits of the probes' sums: on an AMD EPYC one does, reported 0.58 deep
    and truly 0.51, where an earlier machine cut every part within 0.4.
    """
    cut = slice_pieces(torus(strips=4, gap=0.01), depth=0.3)
    missed, bulge = check_cover(cut.pieces, 0.3)
    assert missed == 0.0
    assert bulge <= max(0.3, cut.depth) + 0.1  # the report is no lie
    assert cut.depth < 1.0  # a stall is a rare part, not the tube's inner radius (2)


def test_an_open_tube_is_capped_and_kept_whole() -> None:
    """A straight tube with open ends is convex once capped: one piece, its core inside."""
    n = 24
    ang = 2.0 * math.pi * np.arange(n) / n
    ring = np.column_stack([np.cos(ang), np.sin(ang)])
    verts = np.vstack([np.column_stack([ring, np.full(n, z)]) for z in (0.0, 10.0)])
    faces = [(i, (i + 1) % n, n + i) for i in range(n)] + [((i + 1) % n, n + (i + 1) % n, n + i) for i in range(n)]
    tube = TriMesh(verts, np.array(faces, dtype=np.int64))
    assert len(capped(tube).faces) == len(faces) + 2 * n
    cut = slice_pieces(tube, depth=0.05)
    assert len(cut.pieces) == 1
    assert convex_inside(cut.pieces[0], np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 9.5]])).all()


def test_point_triangle_distance_against_hand_values() -> None:
    tri = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    pts = np.array([[0.2, 0.2, 3.0], [2.0, 0.0, 0.0], [-1.0, -1.0, 0.0], [1.0, 1.0, 0.0]])
    want = [3.0, 1.0, math.sqrt(2.0), math.sqrt(0.5)]
    assert point_triangle_distance(pts, tri) == pytest.approx(want)


def test_decompose_slices_a_curved_mesh_when_the_exact_cut_gives_up(tmp_path: Path) -> None:
    mesh = torus()
    dec = decompose(mesh, DecompositionSettings(cache_dir=tmp_path, exact_cells=4, depth=0.3 / 24.0))
    assert dec.method == "slice" and not dec.cached
    assert dec.missed < 0.01 and dec.excess < 0.15
    again = decompose(mesh, DecompositionSettings(cache_dir=tmp_path, exact_cells=4, depth=0.3 / 24.0))
    assert again.cached and len(again.pieces) == len(dec.pieces)


def washer(n: int = 64, r_in: float = 6.0, r_out: float = 10.0, h: float = 1.0) -> TriMesh:
    """A closed thick ring about z: walls at radii 6 and 10, z in [-1, 1]."""
    ang = 2.0 * math.pi * np.arange(n) / n
    c, s = np.cos(ang), np.sin(ang)
    verts = np.vstack([np.column_stack([r * c, r * s, np.full(n, z)]) for r in (r_out, r_in) for z in (-h, h)])
    ob, ot, ib, it = (k * n for k in range(4))
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [(ob + i, ob + j, ot + j), (ob + i, ot + j, ot + i)]  # outer wall
        faces += [(ib + i, it + j, ib + j), (ib + i, it + i, it + j)]  # inner wall
        faces += [(ot + i, ot + j, it + j), (ot + i, it + j, it + i)]  # top
        faces += [(ob + i, ib + j, ob + j), (ob + i, ib + i, ib + j)]  # bottom
    return TriMesh(verts, np.array(faces, dtype=np.int64))


def test_a_thick_arc_cut_top_and_bottom_stays_one_part() -> None:
    """Its inner wall lies beyond the outer wall's chord: two hulls apart, one solid between them."""
    from sim.slicing import Surface, _components, _points, _Probe, clip

    mesh = washer()
    tri = Surface.of(mesh.vertices[mesh.faces])
    for n, d in (
        ((0.0, 0.0, 1.0), -0.5),
        ((0.0, 0.0, -1.0), -0.5),
        ((0.0, 1.0, 0.0), 0.0),
        ((-0.5, 0.866, 0.0), -1e-9),
    ):
        tri = clip(tri, np.array(n), d, 1e-9)[0 if d != -1e-9 else 1]
    probe = _Probe(mesh, depth=0.1, samples=128)
    parts = _components(tri, probe, 1e-7, 0.02)
    middle = np.array([[8.0 * math.cos(math.radians(15)), 8.0 * math.sin(math.radians(15)), 0.0]])
    assert probe.inside(middle).all()
    from sim.mesh import convex_hull

    hulls = [convex_hull(TriMesh(_points(p), np.zeros((0, 3), np.int64))) for p in parts]
    assert inside_any(tuple(hulls), middle).all()


def box_surface(half: float, centre: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> TriMesh:
    import trimesh

    m = trimesh.creation.box(extents=(2 * half,) * 3)
    return TriMesh(np.asarray(m.vertices, dtype=np.float64) + centre, np.asarray(m.faces, dtype=np.int64))


def join(*meshes: TriMesh) -> TriMesh:
    verts, faces, n = [], [], 0
    for m in meshes:
        verts.append(m.vertices)
        faces.append(m.faces + n)
        n += len(m.vertices)
    return TriMesh(np.vstack(verts), np.vstack(faces))


def test_a_hollow_part_keeps_its_cavity_and_a_sunk_body_stays_solid(tmp_path: Path) -> None:
    """Outer and inner wall (no shared edge) are one hollow solid; a small box inside a solid one is a body."""
    from sim.ompl_app import mesh_pieces

    settings = DecompositionSettings(cache_dir=tmp_path)
    hollow = mesh_pieces(join(box_surface(5.0), box_surface(4.5)), settings, label="a hollow box")
    assert hollow.repair.nested_components == 1 and len(hollow.repair.components) == 1
    pieces = tuple(p for d in hollow.decompositions for p in d.pieces)
    assert not inside_any(pieces, np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]])).any()  # the cavity is free
    assert inside_any(pieces, np.array([[4.75, 0.0, 0.0], [0.0, -4.75, 1.0], [2.0, 3.0, 4.8]])).all()  # the wall
    sunk = mesh_pieces(join(box_surface(5.0), box_surface(1.0, (2.0, 2.0, 2.0))), settings, label="a sunk box")
    assert sunk.repair.nested_components == 0 and len(sunk.repair.components) == 2
    pieces = tuple(p for d in sunk.decompositions for p in d.pieces)
    assert inside_any(pieces, np.array([[0.0, 0.0, 0.0], [2.0, 2.0, 2.0]])).all()


@pytest.mark.parametrize("count", [1, 8, 300, 25_000])
def test_ray_parity_agrees_with_the_analytic_torus_for_batches_of_any_size(count: int) -> None:
    """Inside the true torus or outside it, clear of the tessellation's chords: ray parity says the same.

    The batch sizes span one point (a probe) to tens of thousands, tested
    all at once and a few (point, triangle) pairs at a time; points outside
    the triangles' shadow across the ray, and points beyond the surface
    along it, must come out outside.
    """
    from sim.mesh import RAYS, ParityVote, RayParity

    mesh = torus()
    tri = mesh.vertices[mesh.faces]
    rng = np.random.default_rng(count)
    pts = rng.uniform((-15.0, -15.0, -4.0), (15.0, 15.0, 4.0), size=(4 * count + 50, 3))
    d = torus_distance(pts)
    pts, d = pts[np.abs(d) > 0.15], d[np.abs(d) > 0.15]  # the chords' sagitta is under 0.1
    pts, d = pts[:count], d[:count]
    for ray in RAYS:
        parity = RayParity(tri, ray)
        assert np.array_equal(parity.odd(pts), d < 0), ray
        # tested a few pairs at a time (fewer than one point's own: a point is never split), the same
        assert np.array_equal(parity.odd(pts, pairs=3), d < 0), ray
    assert np.array_equal(ParityVote(tri).inside(pts), d < 0)


def test_a_surface_cut_many_times_keeps_one_polygon_per_triangle() -> None:
    """Long thin triangles cut across a dozen times: each part holds at most the triangles it started from.

    With the clipped quads split into triangles, every later cut would cut
    their diagonals too, and the parts would hold many times the mesh's
    triangles (a slicer's part of bugtrap's wall grew from 1,554 to 14,357).
    """
    from sim.slicing import Surface, _points, clip

    n = 32
    ang = 2.0 * math.pi * np.arange(n) / n
    ring = np.column_stack([np.cos(ang), np.sin(ang)])
    verts = np.vstack([np.column_stack([ring, np.full(n, z)]) for z in (0.0, 10.0)])
    faces = [(i, (i + 1) % n, n + i) for i in range(n)] + [((i + 1) % n, n + (i + 1) % n, n + i) for i in range(n)]
    surf = Surface.of(verts[np.array(faces)])
    for k, z in enumerate(np.linspace(9.5, 0.5, 12)):
        tilt = np.array([0.05 * math.cos(k), 0.05 * math.sin(k), 1.0])
        above, below = clip(surf, tilt / np.linalg.norm(tilt), z / np.linalg.norm(tilt), 1e-9)
        assert len(above.poly) + len(below.poly) <= 2 * len(faces)
        assert (below.size >= 3).all() and len(below.poly) <= len(faces)
        # the wall above the plane is cut off: every vertex kept lies below it
        assert np.all(_points(below) @ tilt / np.linalg.norm(tilt) <= z / np.linalg.norm(tilt) + 1e-9)
        surf = below
    # the last band is the wall between z ~ 0 and ~0.5: its polygons' area is its height times the perimeter
    fan = surf.fan()
    area = 0.5 * np.linalg.norm(np.cross(fan[:, 1] - fan[:, 0], fan[:, 2] - fan[:, 0]), axis=1).sum()
    perimeter = n * 2.0 * math.sin(math.pi / n)
    assert area == pytest.approx(0.5 * perimeter, rel=0.02)


def test_a_static_mesh_the_exact_cut_gives_up_on_is_kept_as_its_own_triangles(tmp_path: Path) -> None:
    mesh = washer()
    volume = 0.5 * 64 * math.sin(2.0 * math.pi / 64) * (10.0**2 - 6.0**2) * 2.0  # the 64-gon ring, 2 high
    settings = DecompositionSettings(cache_dir=tmp_path, exact_cells=4)
    kept = decompose(mesh, settings, static=True)
    assert kept.method == "surface" and kept.pieces == (mesh,) and not kept.cached
    assert kept.mesh_volume == pytest.approx(volume) and kept.hull_volume == pytest.approx(volume)
    assert kept.excess == 0.0 and kept.missed == 0.0
    # asked for pieces, or not static: sliced as a part is, under the same key, which is not the surface's
    pieces = decompose(mesh, DecompositionSettings(cache_dir=tmp_path, exact_cells=4, static="pieces"), static=True)
    moving = decompose(mesh, settings)
    assert pieces.method == "slice" and len(pieces.pieces) > 1 and not pieces.cached
    assert moving.method == "slice" and moving.cached and moving.key == pieces.key != kept.key
    assert decompose(mesh, settings, static=True).method == "surface"  # the pieces cached do not replace it
    with pytest.raises(SceneError, match=r"unknown static obstacle kind 'hull'; valid: surface, pieces"):
        DecompositionSettings(static="hull")

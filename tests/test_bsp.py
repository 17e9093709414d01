"""The exact convex cut (sim.bsp) against analytic solids, on meshes as messy as real CAD exports."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.bsp import TooManyCellsError, _hull, _split_cell, bsp_pieces, merge_convex, open_edges, surface
from sim.decompose import DecompositionSettings, decompose
from sim.mesh import TriMesh, convex_inside, is_convex, point_triangle_distance, winding_inside
from tests.test_slicing import torus

#: The plate: |x|, |y| <= 5, 0 <= z <= 1, with a square hole |x|, |y| < 1 through it.
PLATE_VOLUME = 10.0 * 10.0 * 1.0 - 2.0 * 2.0 * 1.0


def in_plate(p: np.ndarray) -> np.ndarray:
    """The analytic plate with its hole (an independent model: no mesh, no parity)."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    frame = (np.abs(x) <= 5.0) & (np.abs(y) <= 5.0) & (z >= 0.0) & (z <= 1.0)
    hole = (np.abs(x) < 1.0) & (np.abs(y) < 1.0)
    return np.asarray(frame & ~hole)


def plate(*, hole_walls: bool = True, double_sided: bool = True) -> TriMesh:
    """The plate as a SketchUp export has it: a T-junction on one outer wall, every face twice.

    Without ``hole_walls`` the hole's four side walls are missing (an open
    mesh whose gap is the hole's rim).
    """
    outer = [(-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)]
    inner = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
    v = [(x, y, z) for z in (0.0, 1.0) for x, y in (*outer, *inner)]  # 0-7 bottom, 8-15 top
    v.append((5.0, 0.0, 1.0))  # 16: the T-junction on the top edge of the wall x = 5
    faces: list[tuple[int, int, int]] = []
    for k in range(4):  # top and bottom rings between the outer and inner squares
        o0, o1, i0, i1 = k, (k + 1) % 4, 4 + k, 4 + (k + 1) % 4
        faces += [(8 + o0, 8 + o1, 8 + i1), (8 + o0, 8 + i1, 8 + i0)]
        faces += [(o0, i1, o1), (o0, i0, i1)]
    for k in range(4):  # outer walls, outward; the wall x = 5 (k = 1) split at the T-junction
        a, b = k, (k + 1) % 4
        if k == 1:
            faces += [(a, b, 16), (a, 16, 8 + a), (b, 8 + b, 16)]
        else:
            faces += [(a, b, 8 + b), (a, 8 + b, 8 + a)]
    if hole_walls:
        for k in range(4):  # the hole's walls face the hole
            a, b = 4 + k, 4 + (k + 1) % 4
            faces += [(a, 8 + b, b), (a, 8 + a, 8 + b)]
    f = np.array(faces, dtype=np.int64)
    if double_sided:
        f = np.concatenate([f, f[:, ::-1]])
    return TriMesh(np.array(v, dtype=np.float64), f)


def covered(pieces: tuple[TriMesh, ...], pts: np.ndarray) -> np.ndarray:
    out = np.zeros(len(pts), dtype=bool)
    for pc in pieces:
        out |= convex_inside(pc, pts)
    return out


def samples(n: int = 20_000) -> np.ndarray:
    return np.random.default_rng(5).uniform([-6.0, -6.0, -0.5], [6.0, 6.0, 1.5], size=(n, 3))


def test_a_plate_with_a_hole_is_cut_exactly_into_few_convex_pieces() -> None:
    cut = bsp_pieces(plate())
    assert all(is_convex(p) for p in cut.pieces)
    # exact: the pieces' volumes add up to the analytic solid's (no bulge, nothing lost) ...
    assert cut.volume == pytest.approx(PLATE_VOLUME, rel=1e-9)
    assert sum(p.volume for p in cut.pieces) == pytest.approx(PLATE_VOLUME, rel=1e-9)
    # ... and they cover exactly the analytic plate, point by point
    pts = samples()
    assert np.array_equal(covered(cut.pieces, pts), in_plate(pts))
    # a square frame is four convex bars at the least; merging keeps it near that
    assert 4 <= len(cut.pieces) <= 8


def test_a_hole_whose_side_walls_are_missing_stays_free() -> None:
    mesh = plate(hole_walls=False)
    assert open_edges(surface(mesh).faces)  # once each face is kept once, the hole's rims are the gap
    cut = bsp_pieces(mesh)
    pts = samples()
    got = covered(cut.pieces, pts)
    hole = (np.abs(pts[:, 0]) < 1.0) & (np.abs(pts[:, 1]) < 1.0) & (pts[:, 2] > 0.0) & (pts[:, 2] < 1.0)
    assert not got[hole].any(), "the cut filled the hole"
    assert np.array_equal(got, in_plate(pts))


def l_prism() -> TriMesh:
    """An L (arms 6 x 2 and 2 x 6) 2 thick: volume 40, two convex pieces at the least."""
    import trimesh

    outline = np.array([(0, 0), (6, 0), (6, 2), (2, 2), (2, 6), (0, 6)], dtype=np.float64)
    tris = np.array([(0, 1, 2), (0, 2, 3), (0, 3, 4), (0, 4, 5)], dtype=np.int64)
    m = trimesh.creation.extrude_triangulation(outline, tris, 2.0)
    return TriMesh(np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64))


def test_the_cut_gives_up_beyond_its_cell_limit_and_decompose_falls_back(tmp_path: Path) -> None:
    mesh = l_prism()
    with pytest.raises(TooManyCellsError):
        bsp_pieces(mesh, max_cells=2)
    dec = decompose(mesh, DecompositionSettings(cache_dir=tmp_path, exact_cells=2))
    assert dec.method == "slice" and not dec.cached
    coacd = decompose(mesh, DecompositionSettings(cache_dir=tmp_path, exact_cells=2, method="coacd"))
    assert coacd.method == "coacd" and not coacd.cached
    exact = decompose(mesh, DecompositionSettings(cache_dir=tmp_path))
    assert exact.method == "bsp" and exact.excess == 0.0 and exact.missed == 0.0 and len(exact.pieces) == 2
    assert exact.mesh_volume == pytest.approx(40.0, rel=1e-9)
    again = decompose(mesh, DecompositionSettings(cache_dir=tmp_path))
    assert again.cached and again.method == "bsp" and len(again.pieces) == 2
    assert again.mesh_volume == pytest.approx(40.0, rel=1e-9)


def test_a_convex_solid_cut_by_random_planes_merges_back_into_one_piece() -> None:
    """Cells whose union is convex are merged: the pre-test rules out no true merge.

    The cuts are two families of parallel planes (a grid of cells, rows
    merging first); random planes in all directions can leave cells that no
    greedy order of pairwise merges joins.
    """
    rng = np.random.default_rng(3)
    solid = rng.normal(size=(40, 3))
    cells = [solid]
    families = [rng.normal(size=3) for _ in range(2)]
    for k in range(6):
        n = families[k % 2] / np.linalg.norm(families[k % 2])
        d = float(rng.uniform(-0.6, 0.6))
        halves = [_hull(half) for c in cells for half in _split_cell(c, n, d, 1e-12)]
        cells = [h[0] for h in halves if h is not None and h[1] > 1e-9]  # each half by its hull's vertices
    hulls = [h for c in cells if (h := _hull(c)) is not None]
    assert len(hulls) >= 9
    merged = merge_convex([h[0] for h in hulls], [h[1] for h in hulls])
    whole = _hull(solid)
    assert whole is not None
    assert len(merged) == 1 and merged[0][1] == pytest.approx(whole[1], rel=1e-9)


def test_two_cells_that_meet_at_a_slight_fold_stay_two() -> None:
    """A box and a slab beside it whose top rises 0.1 %: a reflex crease, their hull 0.002 above it."""
    box = np.array([[x, y, z] for x in (0.0, 4.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    tilt = 0.001  # the slab's top rises 0.004 over its length of 4: past MERGE_FLATNESS x 8 (the pair's size)
    slab = np.array([[x, y, z * (1.0 + tilt * (x - 4.0))] for x in (4.0, 8.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    level = np.array([[x, y, z] for x in (4.0, 8.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    for other, pieces in ((level, 1), (slab, 2)):
        hb, ho = _hull(box), _hull(other)
        assert hb is not None and ho is not None
        assert len(merge_convex([hb[0], ho[0]], [hb[1], ho[1]])) == pieces


def test_a_twisted_tube_part_is_cut_exactly_and_a_static_one_kept_as_its_triangles(tmp_path: Path) -> None:
    """Over 1,500 cells: the part is cut exactly when `exact_cells` allows, a world kept as it is, both exact.

    The oracle is the winding number of the tube's own triangles: every
    sample point it puts inside is in a piece, every one outside in none,
    but for points within a hair of the surface.
    """
    tube = torus(40, 10, twist=0.1)  # like alpha's tube: no two neighbouring triangles coplanar
    settings = DecompositionSettings(cache_dir=tmp_path, exact_cells=4000)
    part = decompose(tube, settings)
    world = decompose(tube, settings, static=True)  # STATIC_EXACT_CELLS: its triangles are as exact
    assert part.method == "bsp" and world.method == "surface"
    rng = np.random.default_rng(4)
    pts = rng.uniform((-12.5, -12.5, -2.5), (12.5, 12.5, 2.5), size=(8_000, 3))
    truth = winding_inside(tube, pts)
    held = covered(part.pieces, pts)
    wrong = pts[truth != held]
    tri = tube.vertices[tube.faces]
    near = point_triangle_distance(wrong, tri) if len(wrong) else np.zeros(0)
    assert truth.sum() > 800
    assert np.all(near < 1e-6)
    assert part.excess == 0.0 and part.missed == 0.0

"""`is_convex` and `decompose`'s branches against shapes whose convexity and volume are known by hand.

Cubes, an L, a box with a dent in its top, a washer, and the Schönhardt
twisted prism (every corner on the hull, yet not convex). Each test runs in
well under a second, so mutation testing can judge a mutant of these two
functions in seconds (`tests/mutation.py`), not through the slicer's
minute-long cuts of curved meshes.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import sim.bsp
import sim.decompose
from sim.decompose import DecompositionSettings, decompose
from sim.errors import SceneError
from sim.mesh import TriMesh, face_cross, is_convex
from tests.test_bsp import covered, l_prism
from tests.test_slicing import washer

#: The six faces of a box as corner quads (corner k has x = k & 1, y = k & 2, z = k & 4), outward.
_QUADS = ((0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5))


def box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> TriMesh:
    """An axis-aligned box: 8 corners, 12 outward triangles."""
    corners = np.array([[(hi if k >> a & 1 else lo)[a] for a in range(3)] for k in range(8)], dtype=np.float64)
    faces = [f for a, b, c, d in _QUADS for f in ((a, b, c), (a, c, d))]
    return TriMesh(corners, np.array(faces, dtype=np.int64))


def in_l(p: np.ndarray) -> np.ndarray:
    """The analytic L: [0, 6] x [0, 2] or [0, 2] x [0, 6], z in [0, 2]."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    slab = (z >= 0.0) & (z <= 2.0) & (x >= 0.0) & (y >= 0.0)
    return np.asarray(slab & (((x <= 6.0) & (y <= 2.0)) | ((x <= 2.0) & (y <= 6.0))))


def dented_box(depth: float) -> TriMesh:
    """The cube [-1, 1]^3 with its top's centre pushed ``depth`` down: volume 8 - 4 depth / 3."""
    cube = box((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))
    top = [f for f in cube.faces.tolist() if all(cube.vertices[i, 2] > 0 for i in f)]
    rest = [f for f in cube.faces.tolist() if f not in top]
    verts = np.vstack([cube.vertices, [(0.0, 0.0, 1.0 - depth)]])
    ring = (4, 5, 7, 6)  # the top's corners, counter-clockwise seen from above
    faces = rest + [(ring[i], ring[(i + 1) % 4], 8) for i in range(4)]
    return TriMesh(verts, np.array(faces, dtype=np.int64))


def in_dented_box(p: np.ndarray, depth: float) -> np.ndarray:
    """The analytic dented cube: inside the cube and below the dent's four planes."""
    x, y, z = np.abs(p[:, 0]), np.abs(p[:, 1]), p[:, 2]
    cube = (x <= 1.0) & (y <= 1.0) & (np.abs(z) <= 1.0)
    return np.asarray(cube & (z <= 1.0 - depth + depth * np.maximum(x, y)))


def fine_cube(k: int) -> TriMesh:
    """The cube [-1, 1]^3 with each face a k x k grid of quads (6 planes; for k = 27, 4,376 corners)."""
    t = np.linspace(-1.0, 1.0, k + 1)
    verts: list[np.ndarray] = []
    faces: list[tuple[int, int, int]] = []
    for axis in range(3):
        for side in (-1.0, 1.0):
            u, v = np.meshgrid(t, t, indexing="ij")
            grid = np.zeros((k + 1, k + 1, 3))
            grid[..., axis] = side
            grid[..., (axis + 1) % 3], grid[..., (axis + 2) % 3] = u, v
            base = sum(len(g) for g in verts)
            verts.append(grid.reshape(-1, 3))
            for i in range(k):
                for j in range(k):
                    a, b, c, d = (base + (i + di) * (k + 1) + j + dj for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)))
                    faces += [(a, b, c), (a, c, d)] if side > 0 else [(a, c, b), (a, d, c)]
    v = np.vstack(verts)
    # merge the shared edges' copies so each corner is one vertex (and the chunks see every index)
    unique, inverse = np.unique(np.round(v, 12), axis=0, return_inverse=True)
    return TriMesh(unique, inverse.reshape(-1)[np.array(faces, dtype=np.int64)])


def schonhardt(twist_deg: float) -> TriMesh:
    """A triangular prism whose top is turned ``twist_deg`` about z, each side split along one diagonal.

    Every corner lies on the hull whatever the split. Split along the
    diagonals from each bottom corner to the next top corner (for a positive
    twist) the sides fold inwards: Schönhardt's polyhedron, not convex. Split
    along the others, the mesh is its own hull.
    """
    ang = 2.0 * math.pi * np.arange(3) / 3
    turned = ang + math.radians(twist_deg)
    bottom = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(3)])
    top = np.column_stack([np.cos(turned), np.sin(turned), np.full(3, 1.5)])
    faces = [(0, 2, 1), (3, 4, 5)]
    for i in range(3):
        j = (i + 1) % 3
        faces += [(i, j, 3 + j), (i, 3 + j, 3 + i)]  # the diagonal i -> top j
    return TriMesh(np.vstack([bottom, top]), np.array(faces, dtype=np.int64))


def test_a_faces_cross_product_is_its_normal_by_its_winding_twice_its_area_long() -> None:
    # a right triangle with legs 3 and 4 in the plane z = 2: area 6, normal +z counter-clockwise seen from above
    tri = np.array([[1.0, 1.0, 2.0], [4.0, 1.0, 2.0], [1.0, 5.0, 2.0]])
    assert np.allclose(face_cross(tri), (0.0, 0.0, 12.0))
    assert np.allclose(face_cross(tri[[0, 2, 1]]), (0.0, 0.0, -12.0))  # the other winding
    # many at once, whatever leading shape: turned about x by a quarter turn, the normal turns with it
    turned = tri[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])  # (x, y, z) -> (x, -z, y)
    many = np.stack([tri, turned, tri[[1, 2, 0]]])
    assert face_cross(many).shape == (3, 3)
    assert np.allclose(face_cross(many), [(0.0, 0.0, 12.0), (0.0, -12.0, 0.0), (0.0, 0.0, 12.0)])
    assert face_cross(many.reshape(1, 3, 3, 3)).shape == (1, 3, 3)


def test_a_cube_is_convex_whatever_its_faces_winding_size_or_place() -> None:
    cube = box((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))
    assert is_convex(cube)
    flipped = cube.faces.copy()
    flipped[::2] = flipped[::2, ::-1]  # half the faces misoriented, as exports leave them
    assert is_convex(TriMesh(cube.vertices, flipped))
    # the default tolerance follows the mesh's size: a cube 10,000 wide far from the origin is still convex
    assert is_convex(TriMesh(cube.vertices * 5000.0 + (1e5, -3e4, 7e3), cube.faces))
    assert is_convex(TriMesh(cube.vertices * 1e-4, cube.faces))


def test_a_corner_used_by_no_face_does_not_make_a_cube_concave() -> None:
    cube = box((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))
    assert is_convex(TriMesh(np.vstack([cube.vertices, [(0.2, -0.1, 0.3)]]), cube.faces))


def test_an_l_a_washer_and_a_dented_box_are_not_convex() -> None:
    assert not is_convex(l_prism())
    assert not is_convex(washer())
    assert not is_convex(dented_box(0.5))
    assert not is_convex(TriMesh(dented_box(0.5).vertices * 1e4, dented_box(0.5).faces))


def test_a_dent_counts_beyond_the_tolerance_only() -> None:
    # the default tolerance is a millionth of the bounding box's diagonal (2 sqrt 3 here)
    tol = 2.0 * math.sqrt(3.0) * 1e-6
    assert is_convex(dented_box(0.8 * tol))
    assert not is_convex(dented_box(1.25 * tol))
    # on a mesh far smaller than a unit too (a cube 2e-4 wide, its dent 1e-8: 30 tolerances)
    tiny = dented_box(1e-4)
    assert not is_convex(TriMesh(tiny.vertices * 1e-4, tiny.faces))
    assert is_convex(TriMesh(dented_box(0.8 * tol).vertices * 1e-4, tiny.faces))
    # a tolerance given is in scene units
    assert is_convex(dented_box(0.01), tolerance=0.02)
    assert not is_convex(dented_box(0.01), tolerance=0.005)
    assert not is_convex(dented_box(0.2 * tol), tolerance=0.02 * tol)


def test_a_twisted_prism_with_every_corner_on_its_hull_is_convex_only_when_split_along_the_hulls_diagonals() -> None:
    folded = schonhardt(30.0)
    assert not is_convex(folded)
    assert folded.volume > 0  # outward, and smaller than its hull: the sides fold in
    assert is_convex(schonhardt(-30.0))  # the same split on a prism turned the other way: the hull's diagonals
    assert not is_convex(TriMesh(folded.vertices, folded.faces[::-1].copy()))  # face order does not matter


def folded_top_cube(rise: float, *, ridge: bool) -> TriMesh:
    """A unit cube with its top corner (1, 1, 1) raised by ``rise``, the top split along a ridge or a valley.

    Every corner is a hull vertex either way. Split along the diagonal
    through the raised corner (the ridge), the top lies on the hull. Split
    along the other one (the valley), the triangle of the three low corners
    lies ``rise`` below the hull's planes through the raised corner.
    """
    cube = box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    v = cube.vertices.copy()
    v[7, 2] += rise  # corner 7 = (1, 1, 1)
    faces = [f for f in cube.faces.tolist() if not all(v[i, 2] > 0.5 for i in f)]
    top = [(4, 5, 7), (4, 7, 6)] if ridge else [(4, 5, 6), (5, 7, 6)]
    return TriMesh(v, np.array(faces + top, dtype=np.int64))


def test_a_face_off_every_hull_plane_by_a_few_tolerances_makes_a_mesh_concave() -> None:
    """Each face is matched to the hull plane nearest its own; the match must hold within the tolerance."""
    tol = math.sqrt(3.0) * 1e-6
    assert is_convex(folded_top_cube(5 * tol, ridge=True))
    assert not is_convex(folded_top_cube(5 * tol, ridge=False))
    assert is_convex(folded_top_cube(0.5 * tol, ridge=False))  # within the tolerance: flat enough
    # a fine sphere (a hull of 2,000 points, about 4,000 faces) is convex, and stays so turned inside out
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(2000, 3))
    pts /= np.linalg.norm(pts, axis=1)[:, None]
    from scipy.spatial import ConvexHull

    sphere = TriMesh(pts, np.asarray(ConvexHull(pts).simplices, dtype=np.int64))
    assert is_convex(sphere)
    assert is_convex(TriMesh(pts, sphere.faces[:, ::-1].copy()))


def test_a_fine_mesh_is_judged_in_every_chunk_of_corners_and_faces() -> None:
    cube = fine_cube(27)
    assert len(cube.vertices) > 4096 and len(cube.faces) > 2 * 4096
    assert is_convex(cube)
    # a corner inside a face pushed into the cube, in the first and in the second chunk of 4,096 corners
    on_one_face = np.flatnonzero((np.abs(np.abs(cube.vertices) - 1.0) < 1e-12).sum(axis=1) == 1)
    for index in (on_one_face[on_one_face < 4096][0], on_one_face[on_one_face >= 4096][-1]):
        dented = cube.vertices.copy()
        axis = int(np.argmax(np.abs(dented[index])))
        dented[index, axis] *= 0.9
        assert not is_convex(TriMesh(dented, cube.faces)), index
    last = cube.faces.copy()
    last[-1] = last[-1, [0, 1, 1]]  # a degenerate face (a segment) still lies on its plane
    assert is_convex(TriMesh(cube.vertices, last))
    far = cube.faces[0, 0]
    opposite = int(np.argmin(cube.vertices @ cube.vertices[far]))  # the corner opposite
    for index in (0, 4100, len(cube.faces) - 1):  # a face through the inside: first, second, last chunk
        across = cube.faces.copy()
        across[index] = (far, opposite, cube.faces[index, 1])
        assert not is_convex(TriMesh(cube.vertices, across)), index


def test_a_flat_mesh_has_no_hull_and_is_not_convex() -> None:
    square = TriMesh(
        np.array([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (0.0, 1.0, 0.0)]), np.array([(0, 1, 2), (0, 2, 3)])
    )
    assert not is_convex(square)


def double_sided(mesh: TriMesh) -> TriMesh:
    """Every face twice, once each way, as SketchUp and OMPL.app's exports have them: signed volume 0."""
    return TriMesh(mesh.vertices, np.vstack([mesh.faces, mesh.faces[:, ::-1]]))


def is_hash(key: str) -> bool:
    return re.fullmatch(r"[0-9a-f]{32}", key) is not None


def test_a_convex_mesh_is_kept_as_its_hull_and_nothing_is_cached(tmp_path: Path) -> None:
    cube = box((-1.0, -2.0, -3.0), (1.0, 2.0, 3.0))
    for static in (False, True):
        dec = decompose(cube, DecompositionSettings(cache_dir=tmp_path), static=static)
        assert dec.method == "convex" and len(dec.pieces) == 1 and dec.cached is False and is_hash(dec.key)
        assert dec.mesh_volume == pytest.approx(48.0) and dec.hull_volume == pytest.approx(48.0)
        assert sorted(map(tuple, dec.pieces[0].vertices.tolist())) == sorted(map(tuple, cube.vertices.tolist()))
        assert dec.excess == 0.0 and dec.missed == 0.0
    assert not list(tmp_path.iterdir())
    assert decompose(cube).method == "convex"  # the default settings
    small = decompose(box((0.0, 0.0, 0.0), (0.5, 0.5, 0.5)), DecompositionSettings(cache_dir=tmp_path))
    assert small.method == "convex" and small.mesh_volume == pytest.approx(0.125)  # below a unit's volume too


def test_a_double_sided_cube_encloses_no_signed_volume_and_is_cut_exactly_with_its_true_volume(
    tmp_path: Path,
) -> None:
    cube = double_sided(box((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0)))
    assert cube.volume == pytest.approx(0.0) and is_convex(cube)
    dec = decompose(cube, DecompositionSettings(cache_dir=tmp_path))
    assert dec.method == "bsp" and len(dec.pieces) == 1
    assert dec.mesh_volume == pytest.approx(8.0) and dec.hull_volume == pytest.approx(8.0)
    assert dec.excess == 0.0 and dec.missed == 0.0


def test_a_concave_mesh_is_cut_exactly_cached_under_its_key_and_read_back(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    pts = rng.uniform((-1.0, -1.0, -1.0), (7.0, 7.0, 3.0), size=(20_000, 3))
    settings = DecompositionSettings(cache_dir=tmp_path)
    for static in (False, True):  # the exact cut serves a static obstacle too, under a key of its own
        first = decompose(l_prism(), settings, static=static)
        assert first.method == "bsp" and not first.cached and len(first.pieces) == 2
        assert first.mesh_volume == pytest.approx(40.0) and first.hull_volume == pytest.approx(40.0)
        assert first.excess == 0.0 and first.missed == 0.0
        assert np.array_equal(covered(first.pieces, pts), in_l(pts))
        assert (tmp_path / f"{first.key}.npz").is_file()
        again = decompose(l_prism(), settings, static=static)
        assert again.cached and again.method == "bsp" and again.key == first.key
        assert again.mesh_volume == pytest.approx(40.0) and again.hull_volume == pytest.approx(40.0)
        assert np.array_equal(covered(again.pieces, pts), in_l(pts))
    assert len(list(tmp_path.glob("*.npz"))) == 2
    assert decompose(l_prism(), settings).key != decompose(l_prism(), settings, static=True).key


def test_a_dented_box_is_cut_exactly_into_pieces_that_fill_it(tmp_path: Path) -> None:
    depth = 0.6
    dec = decompose(dented_box(depth), DecompositionSettings(cache_dir=tmp_path))
    assert dec.method == "bsp" and len(dec.pieces) > 1
    assert dec.mesh_volume == pytest.approx(8.0 - 4.0 * depth / 3.0)
    assert dec.hull_volume == pytest.approx(8.0 - 4.0 * depth / 3.0)
    pts = np.random.default_rng(5).uniform(-1.2, 1.2, size=(20_000, 3))
    assert np.array_equal(covered(dec.pieces, pts), in_dented_box(pts, depth))


def test_an_open_static_mesh_is_kept_as_its_faces_at_once_and_nothing_is_cached(tmp_path: Path) -> None:
    l_solid = l_prism()
    top = l_solid.vertices[l_solid.faces][:, :, 2].min(axis=1) > 1.99
    opened = TriMesh(l_solid.vertices, l_solid.faces[~top])
    dec = decompose(opened, DecompositionSettings(cache_dir=tmp_path), static=True)
    assert dec.method == "surface" and dec.pieces == (opened,) and dec.cached is False and is_hash(dec.key)
    assert dec.mesh_volume == pytest.approx(opened.volume) and dec.hull_volume == pytest.approx(opened.volume)
    assert dec.excess == 0.0 and dec.missed == 0.0
    assert not list(tmp_path.iterdir())
    # closed, the exact cut serves; open but not static, the cut closes the gap (a part needs pieces)
    assert decompose(l_solid, DecompositionSettings(cache_dir=tmp_path), static=True).method == "bsp"
    part = decompose(opened, DecompositionSettings(cache_dir=tmp_path))
    assert part.method == "bsp" and part.hull_volume == pytest.approx(40.0)
    asked = decompose(opened, DecompositionSettings(cache_dir=tmp_path, static="pieces"), static=True)
    assert asked.method == "bsp" and asked.hull_volume == pytest.approx(40.0)


def test_without_the_exact_cut_a_static_mesh_is_its_surface_and_a_part_goes_to_the_decomposer(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The stand-in slicer returns the washer's hull: the hole is its excess, 6^2 / (10^2 - 6^2) of the ring."""
    mesh = washer(16)
    volume = 0.5 * 16 * math.sin(2.0 * math.pi / 16) * (10.0**2 - 6.0**2) * 2.0  # the 16-gon ring, 2 high
    no_cut = DecompositionSettings(cache_dir=tmp_path, exact=False)
    kept = decompose(mesh, no_cut, static=True)
    assert kept.method == "surface" and kept.pieces == (mesh,) and kept.cached is False and is_hash(kept.key)
    assert kept.mesh_volume == pytest.approx(volume) and kept.hull_volume == pytest.approx(volume)
    assert kept.excess == 0.0 and kept.missed == 0.0
    assert not list(tmp_path.iterdir())
    calls: list[tuple[TriMesh, DecompositionSettings]] = []

    def hull_of_outer_wall(given: TriMesh, settings: DecompositionSettings) -> list[TriMesh]:
        calls.append((given, settings))
        return [TriMesh(given.vertices[:32], np.zeros((0, 3), dtype=np.int64))]  # the outer wall's corners

    monkeypatch.setitem(sim.decompose._RUNNERS, "slice", hull_of_outer_wall)
    sliced = decompose(mesh, no_cut)
    assert calls == [(mesh, no_cut)]
    assert sliced.method == "slice" and len(sliced.pieces) == 1 and sliced.cached is False
    assert sliced.mesh_volume == pytest.approx(volume) and sliced.hull_volume == pytest.approx(volume * 100 / 64)
    assert sliced.excess == pytest.approx(36.0 / 64.0, abs=0.03) and sliced.missed == 0.0
    assert (tmp_path / f"{sliced.key}.npz").is_file()
    # the slicer reads a mesh inside out too: its volume is then measured by ray parity
    inside_out = TriMesh(mesh.vertices, mesh.faces[:, ::-1].copy())
    turned = decompose(inside_out, no_cut)
    assert turned.method == "slice" and turned.mesh_volume == pytest.approx(volume, rel=0.05)
    both = decompose(double_sided(mesh), no_cut)  # and a double-sided export (signed volume 0)
    assert both.method == "slice" and both.mesh_volume == pytest.approx(volume, rel=0.05)
    assert both.excess == pytest.approx(36.0 / 64.0, abs=0.03) and both.missed == 0.0
    # a washer a tenth the size (volume below a unit) keeps its exact signed volume, not the Monte Carlo one
    small = TriMesh(mesh.vertices * 0.1, mesh.faces)
    assert decompose(small, no_cut).mesh_volume == pytest.approx(volume * 1e-3, rel=1e-9)


def test_the_decomposers_pieces_become_hulls_flat_ones_dropped_and_their_error_measured(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A stand-in decomposer returns the L's two boxes (as loose corner sets) and a flat scrap."""
    arm_x, arm_y = box((0.0, 0.0, 0.0), (6.0, 2.0, 2.0)), box((0.0, 2.0, 0.0), (2.0, 6.0, 2.0))
    tetra = TriMesh(
        np.array([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]), np.zeros((0, 3), dtype=np.int64)
    )
    scrap = TriMesh(np.array([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)]), np.zeros((0, 3), dtype=np.int64))
    loose = [TriMesh(b.vertices, np.zeros((0, 3), dtype=np.int64)) for b in (arm_x, arm_y)]
    monkeypatch.setitem(sim.decompose._RUNNERS, "coacd", lambda mesh, settings: [*loose, tetra, scrap])
    settings = DecompositionSettings(cache_dir=tmp_path, exact=False, method="coacd")
    dec = decompose(l_prism(), settings, label="world mesh 'l.obj'")
    assert dec.method == "coacd" and len(dec.pieces) == 3 and not dec.cached  # the tetrahedron's 4 corners kept
    assert all(len(p.faces) >= 4 for p in dec.pieces)  # each a hull with its faces
    assert dec.mesh_volume == pytest.approx(40.0) and dec.hull_volume == pytest.approx(40.0 + 1.0 / 6.0)
    assert dec.missed == 0.0 and dec.excess == 0.0  # the tetrahedron lies inside the L's arm
    assert decompose(l_prism(), settings).cached
    monkeypatch.setitem(sim.decompose._RUNNERS, "coacd", lambda mesh, settings: [scrap])
    with pytest.raises(SceneError, match=r"^coacd returned no convex piece for world mesh 'l\.obj' \(volume 40\)$"):
        decompose(
            l_prism(),
            DecompositionSettings(cache_dir=tmp_path / "none", exact=False, method="coacd"),
            label="world mesh 'l.obj'",
        )
    # only the slicer reads a mesh that encloses no volume (a soup); another decomposer is refused
    inside_out = TriMesh(l_prism().vertices, l_prism().faces[:, ::-1].copy())
    with pytest.raises(SceneError, match=r"^world mesh 'l\.obj' encloses no volume \(open, flat, or inside out\)"):
        decompose(inside_out, settings, label="world mesh 'l.obj'")
    with pytest.raises(SceneError, match=r"^a mesh encloses no volume"):  # double-sided: signed volume 0
        decompose(double_sided(l_prism()), settings)
    # a small L (volume 0.32) is no soup
    monkeypatch.setitem(sim.decompose._RUNNERS, "coacd", lambda mesh, settings: [*loose, tetra])
    small = TriMesh(l_prism().vertices * 0.2, l_prism().faces)
    assert decompose(small, settings).mesh_volume == pytest.approx(0.32)


def test_a_tube_open_at_its_ends_is_capped_before_its_exact_cut(tmp_path: Path) -> None:
    """A bent tube with its end caps missing is cut as the capped tube: nothing reaches past it.

    Left open, the cells across its mouths were voted in or out by ray parity
    through the holes (alpha's tube got slivers 21 past its surface).
    """
    from tests.test_slice_bulge import arc

    closed = arc(10.0, 2.0, math.pi, 6, 8)
    nv = 8
    open_tube = TriMesh(closed.vertices[:-2], closed.faces[: -2 * nv])  # no end caps, nor their centres
    assert sim.bsp.open_edges(open_tube.faces)
    settings = DecompositionSettings(cache_dir=tmp_path)
    dec = decompose(open_tube, settings)
    assert dec.method == "bsp"
    lo, hi = closed.vertices.min(axis=0), closed.vertices.max(axis=0)
    pts = np.vstack([pc.vertices for pc in dec.pieces])
    assert (pts >= lo - 1e-6).all() and (pts <= hi + 1e-6).all()
    assert dec.hull_volume == pytest.approx(closed.volume, rel=1e-6)  # the capped tube, exactly

"""A part in exact pieces and coarse ones: the planner's checks read the exact, the proxy moves the coarse."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sim import BoxShape, PartSpec, load_scene
from sim.decompose import covering
from sim.mesh import TriMesh, convex_hull, convex_inside
from sim.spec import SceneSpec, penetration_limit
from tests.test_virtual_user import cut_box


def box_mesh(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> TriMesh:
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return convex_hull(TriMesh(corners, np.zeros((0, 3), dtype=np.int64)))


def test_covering_grows_coarse_pieces_until_they_hold_every_exact_piece() -> None:
    """A cube cut into 27 cells, and two coarse slabs that miss its corners: grown, they hold every cell."""
    cells = [box_mesh((i, j, k), (i + 1.0, j + 1.0, k + 1.0)) for i in range(3) for j in range(3) for k in range(3)]
    coarse = [box_mesh((0.2, 0.2, 0.2), (1.5, 2.8, 2.8)), box_mesh((1.5, 0.2, 0.2), (2.8, 2.8, 2.8))]
    corners = np.vstack([c.vertices for c in cells])
    assert not all(any(convex_inside(pc, corners[i : i + 1])[0] for pc in coarse) for i in range(len(corners)))
    grown = covering(coarse, cells)
    assert len(grown) == 2
    for i in range(len(corners)):  # every cell's corner lies in a grown piece
        assert any(convex_inside(pc, corners[i : i + 1])[0] for pc in grown), corners[i]
    for before, after in zip(coarse, grown):  # each grown piece holds its own coarse piece
        assert convex_inside(after, before.vertices).all()
    # each cell went to the slab that holds its centre (x < 1.5 or above), so neither took the whole cube
    assert all(pc.volume < 27.0 * 0.75 for pc in grown)


def cut_l(scene: SceneSpec) -> SceneSpec:
    """lhole3d's L cut into 12 boxes (the exact pieces), its two arms as the coarse ones."""
    long_arm, short_arm = scene.part.shapes
    assert isinstance(long_arm, BoxShape) and isinstance(short_arm, BoxShape)
    exact = (*cut_box(long_arm, 6, 0), *cut_box(short_arm, 6, 1))
    return replace(scene, name="cut-L", part=PartSpec("L", exact, scene.part.color, feel=(long_arm, short_arm)))


def test_the_proxy_moves_the_coarse_pieces_and_its_limit_is_theirs() -> None:
    """The scene a person feels (`SceneSpec.for_feel`) has the coarse pieces; its limit is half their thinnest."""
    base = load_scene("lhole3d", {"radius": 5.0})
    scene = cut_l(base)
    felt = scene.for_feel()
    assert felt.part.shapes == scene.part.feel and felt.part.feel == ()
    assert (felt.name, felt.params, felt.start, felt.goal) == (scene.name, scene.params, scene.start, scene.goal)
    # the 12 exact boxes are 27/6/2 = 2.25 and 13/6/2 = 1.08 half-long; the two arms 2.25 half-thick
    assert penetration_limit(scene) == pytest.approx(0.9 * 2.25) == penetration_limit(base)
    exact_limit = 0.9 * min(min(b.half_extents) for b in scene.part.shapes if isinstance(b, BoxShape))
    assert exact_limit < 0.9 * 2.25 and not math.isclose(exact_limit, penetration_limit(scene))


def test_a_check_of_a_part_with_coarse_pieces_costs_the_coarse_pieces() -> None:
    """The purses count a check by the pieces the proxy moves: 12 exact boxes with 2 coarse cost as the L."""
    from planner.budget import REFERENCE_PIECES, check_cost

    scene = cut_l(load_scene("lhole3d", {"radius": 5.0}))
    assert check_cost(scene) == check_cost(scene.for_feel()) == REFERENCE_PIECES
    assert check_cost(replace(scene, part=replace(scene.part, feel=()))) == 12


def test_the_grown_coarse_pieces_are_cached_beside_both_cuts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A second load reads the grown pieces, their excess as measured: nothing is grown or measured again."""
    import sim.decompose as dec_mod
    from sim.decompose import DecompositionSettings, decompose, feel_cut
    from tests.test_slice_bulge import arc

    tube = arc(10.0, 2.0, math.pi, 6, 8)
    settings = DecompositionSettings(cache_dir=tmp_path, feel_pieces=1)
    exact = decompose(tube, settings)
    first = feel_cut(tube, exact, settings)
    assert exact.method == "bsp" and first is not None and not first.cached
    measured: list[int] = []
    real = dec_mod.coverage_error
    monkeypatch.setattr(dec_mod, "coverage_error", lambda *a, **k: measured.append(1) or real(*a, **k))
    again = feel_cut(tube, exact, settings)
    assert again is not None and again.cached and not measured
    assert (again.excess, again.missed, again.hull_volume) == (first.excess, first.missed, first.hull_volume)
    assert all(np.array_equal(a.vertices, b.vertices) for a, b in zip(again.pieces, first.pieces))

"""A part in exact pieces and coarse ones: the planner's checks read the exact, the proxy moves the coarse.

The world measures a part's coarse pieces (its cover) first and the exact
ones only where the cover touches something (`sim.world.World`). Checked
against the analytic model of lhole3d (`tests.geometry_model`), which shares
no code with the world, and against a world of the exact pieces alone.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim import BoxShape, PartSpec, World, load_scene
from sim.decompose import covering
from sim.mesh import TriMesh, convex_hull, convex_inside
from sim.spec import SceneSpec, penetration_limit
from tests.geometry_model import penetrations_3d
from tests.test_virtual_user import cut_box

#: Configurations within this of contact by the model are not judged (PyBullet's margins).
MARGIN = 0.05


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


def cut_l(scene: SceneSpec, grow: float) -> SceneSpec:
    """lhole3d's L cut into 12 boxes (the exact pieces), its two arms ``grow`` thicker as the coarse ones."""
    long_arm, short_arm = scene.part.shapes
    assert isinstance(long_arm, BoxShape) and isinstance(short_arm, BoxShape)
    exact = (*cut_box(long_arm, 6, 0), *cut_box(short_arm, 6, 1))
    feel = tuple(
        replace(b, half_extents=tuple(h + grow for h in b.half_extents))  # type: ignore[misc]
        for b in (long_arm, short_arm)
    )
    return replace(scene, name="cut-L", part=PartSpec("L", exact, scene.part.color, feel=feel))


def configs(n: int, rng: np.random.Generator) -> np.ndarray:
    """Random configurations about the plate and its hole, where both verdicts occur."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    pos = np.column_stack([rng.uniform(-25.0, 25.0, n), rng.uniform(-15.0, 15.0, n), rng.uniform(-15.0, 15.0, n)])
    return np.column_stack([pos, q])


def test_the_cover_answers_in_free_space_and_the_exact_pieces_near_contact() -> None:
    """Validity as the model of the L says; a distance never above the exact one; the exact one near contact."""
    scene = cut_l(load_scene("lhole3d", {"radius": 5.0}), grow=1.0)
    exact_only = replace(scene, part=replace(scene.part, feel=()))
    qs = configs(400, np.random.default_rng(11))
    depth = penetrations_3d(qs, 5.0)
    got, answered = [], []
    with World(scene) as two, World(exact_only) as one:
        assert two.cover is not None and one.cover is None
        for q in qs:
            before = two.cover_hits
            got.append(two.signed_distance(q))
            answered.append(two.cover_hits > before)
        valid = np.array([two.is_valid(q) for q in qs])
        exact = np.array([one.signed_distance(q) for q in qs])
    d, by_cover = np.array(got), np.array(answered)
    far = np.abs(depth) > MARGIN
    assert 0 < valid[far].sum() < far.sum()  # both verdicts occur
    assert (valid[far] == (depth[far] < 0)).all()  # the independent model's verdict
    # the cover answers where it is clear: a distance above the tolerance, never above the exact one
    assert 50 < by_cover.sum() < len(qs) - 50
    assert (d[by_cover] > scene.tolerance).all() and (d[by_cover] <= exact[by_cover] + 1e-6).all()
    assert (d[by_cover] < exact[by_cover] - 0.5).any()  # 1 thicker, it reads nearer than the part
    # elsewhere the exact pieces are measured: their answer, to the digit
    assert np.array_equal(d[~by_cover], exact[~by_cover])
    assert (depth[~by_cover] > 0).sum() > 20  # among them the configurations in collision


def test_a_world_without_coarse_pieces_measures_the_part_alone() -> None:
    scene = load_scene("lhole3d", {"radius": 5.0})
    assert scene.for_feel() is scene
    with World(scene) as world:
        world.signed_distance(scene.start)
        assert world.cover is None and world.cover_hits == 0


def test_the_proxy_moves_the_coarse_pieces_and_its_limit_is_theirs() -> None:
    """The scene a person feels (`SceneSpec.for_feel`) has the coarse pieces; its limit is half their thinnest."""
    base = load_scene("lhole3d", {"radius": 5.0})
    scene = cut_l(base, grow=0.0)
    felt = scene.for_feel()
    assert felt.part.shapes == scene.part.feel and felt.part.feel == ()
    assert (felt.name, felt.params, felt.start, felt.goal) == (scene.name, scene.params, scene.start, scene.goal)
    # the 12 exact boxes are 27/6/2 = 2.25 and 13/6/2 = 1.08 half-long; the two arms 2.25 half-thick
    assert penetration_limit(scene) == pytest.approx(0.9 * 2.25) == penetration_limit(base)
    exact_limit = 0.9 * min(min(b.half_extents) for b in scene.part.shapes if isinstance(b, BoxShape))
    assert exact_limit < 0.9 * 2.25 and not math.isclose(exact_limit, penetration_limit(scene))

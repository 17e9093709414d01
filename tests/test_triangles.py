"""A part kept as its own triangles: the planner checks them, as coal does, not hulls that bulge past them.

A ring (a torus of 2,048 triangles, inner radius 2.5) around a square post
(corners 2.404 from its axis) clears the post by 0.096. Hulls of the ring's
eight 45-degree sectors bulge 0.19 into the ring's hole, so checked as
hulls the ring could never sit around the post; checked as its triangles
(the post's triangles turned into thin wedges) it does, and coal, reading
the same triangles, agrees at every pose.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.certificate import certify
from sim import MeshShape, ObstacleSpec, PartSpec, SceneSpec, World
from sim.coal_scene import coal_scene
from tests.grid_meshes import grid_box, torus

IDENTITY = (0.0, 0.0, 0.0, 1.0)
#: The ring around the post, where it lies wholly inside the block, and above the post.
AROUND, INSIDE, ABOVE = (0.0, 0.0, 0.0), (25.0, 0.0, 0.0), (0.0, 0.0, 3.0)
#: Pushed towards the post's corner: the inner wall at 45 degrees comes to 2.5 - 0.17 < 2.404.
PUSHED = (0.12, 0.12, 0.0)


def _ring() -> tuple[np.ndarray, np.ndarray]:
    return torus(3.0, 0.5, 64, 16)


def _world_mesh() -> MeshShape:
    """The post (|x|, |y| < 1.7, |z| < 1) and a block (x in [20, 30], |y|, |z| < 5): one concave mesh of two boxes."""
    vp, fp = grid_box((-1.7, -1.7, -1.0), (1.7, 1.7, 1.0), 6)
    vb, fb = grid_box((20.0, -5.0, -5.0), (30.0, 5.0, 5.0), 4)
    return MeshShape.from_arrays("post.obj", np.vstack([vp, vb]), np.vstack([fp, fb + len(vp)]))


def _sector_hulls() -> tuple[MeshShape, ...]:
    """The ring's vertices in eight 45-degree sectors (centred on the post's corners), each as a convex piece."""
    v, _ = _ring()
    angle = np.mod(np.arctan2(v[:, 1], v[:, 0]) - math.pi / 8, 2 * math.pi)
    pieces = []
    for k in range(8):
        lo, hi = k * math.pi / 4, (k + 1) * math.pi / 4
        near = (angle >= lo - 1e-9) & (angle <= hi + 1e-9) | (np.abs(angle - hi) < 0.1) | (np.abs(angle - lo) < 0.1)
        pieces.append(MeshShape.from_arrays("sector.obj", v[near], np.zeros((0, 3), dtype=np.int64)))
    return tuple(pieces)


def _scene(shapes: tuple[MeshShape, ...], original: tuple[MeshShape, ...] = ()) -> SceneSpec:
    return SceneSpec(
        name="ring-post", params={}, space="se3", bounds_low=(-40.0,) * 3, bounds_high=(40.0,) * 3,
        start=(*ABOVE, *IDENTITY), goal=(*ABOVE, *IDENTITY),
        part=PartSpec("ring", shapes, original=original), obstacles=(ObstacleSpec("post", (_world_mesh(),)),),
        tolerance=3e-3, resolution=0.05,
    )  # fmt: skip


def _triangles_scene() -> SceneSpec:
    v, f = _ring()
    return _scene((MeshShape.from_arrays("ring.obj", v, f, triangles=True),))


def test_a_ring_kept_as_its_triangles_sits_around_the_post_where_its_hulls_would_not_and_coal_agrees() -> None:
    scene = _triangles_scene()
    geo = coal_scene(scene)
    with World(scene) as w:
        assert w.part_triangles
        for pose, free in ((AROUND, True), (ABOVE, True), (PUSHED, False)):
            q = (*pose, *IDENTITY)
            coal_free = geo.check(q, scene.tolerance)[1] is None
            assert w.is_valid(q) is free and coal_free is free, pose
        # sliding off the post: 1.0 of 0.096 clearance, checked densely by PyBullet and by coal
        path = [(*AROUND, *IDENTITY), (*ABOVE, *IDENTITY)]
        assert w.check_motion(*path).valid
    assert certify(scene, path).valid
    # the same ring as hulls of its sectors, the originals given for coal: the hulls hit the post
    v, f = _ring()
    hulls = _scene(_sector_hulls(), original=(MeshShape.from_arrays("ring.obj", v, f),))
    with World(hulls) as w:
        assert not w.part_triangles
        assert not w.is_valid((*AROUND, *IDENTITY))
        assert w.is_valid((*ABOVE, *IDENTITY))


def test_a_ring_kept_as_its_triangles_wholly_inside_a_block_is_in_collision() -> None:
    # no triangle of the ring crosses the block's: only the inside test finds it (all its probes inside)
    with World(_triangles_scene()) as w:
        assert not w.is_valid((*INSIDE, *IDENTITY))
        assert w.signed_distance((*INSIDE, *IDENTITY)) < -1.0
        assert w.is_valid((INSIDE[0] - 10.0, 0.0, 0.0, *IDENTITY))  # beside the block: free


def test_a_ring_touching_a_block_with_one_vertex_is_not_read_as_inside() -> None:
    # the ring's outermost vertex (3.5, 0, 0) a hair inside the block's face x = 20: a graze, not a ring inside
    scene = _triangles_scene()
    with World(scene) as w:
        q = (20.0 - 3.5 + 0.5 * scene.tolerance, 0.0, 0.0, *IDENTITY)
        assert w.signed_distance(q) > -2.0 * scene.tolerance
        assert w.is_valid(q)


@pytest.mark.parametrize("pose", [AROUND, (0.03, 0.03, 0.0), (0.0, 0.0, 1.7)])
def test_the_post_as_wedges_is_as_far_from_the_ring_as_its_triangles_are(pose: tuple[float, float, float]) -> None:
    # around the post, nearer its corner, and just above its top (z = 1, the ring's underside at 1.2)
    scene = _triangles_scene()
    geo = coal_scene(scene)
    q = (*pose, *IDENTITY)
    with World(scene) as w:
        d = w.signed_distance(q, 1.0)
    assert 0.0 < d == pytest.approx(geo.check(q, scene.tolerance)[0], abs=1.5e-3)  # the wedges' margin: 0.001
    if pose == AROUND:  # the inner ring of vertices 2.5 from the axis, at the post's corner 1.7 * sqrt(2)
        assert d == pytest.approx(2.5 - 1.7 * math.sqrt(2.0), abs=3e-3)

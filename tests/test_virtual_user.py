"""The virtual user's loosening: erosion of convex pieces, the margin ladder, planar slices in upright planes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from planner.virtual_user import VirtualUserParams, capture, loosen, shrink_part
from sim import ParameterError, SceneError, World, load_scene
from sim.mesh import erode_convex
from sim.planar import plane_slice
from sim.space import axis_angle_quaternion
from sim.spec import penetration_limit as penetration_budget

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def test_erode_convex_moves_every_face_inwards_by_the_depth() -> None:
    box = trimesh.creation.box(extents=[2.0, 4.0, 6.0])
    piece = erode_convex(np.asarray(box.vertices), 0.5)
    assert np.allclose(piece.vertices.min(axis=0), [-0.5, -1.5, -2.5])
    assert np.allclose(piece.vertices.max(axis=0), [0.5, 1.5, 2.5])
    assert math.isclose(piece.volume, 15.0)


def test_erode_convex_throws_error_if_nothing_would_be_left() -> None:
    box = trimesh.creation.box(extents=[2.0, 4.0, 6.0])
    with pytest.raises(SceneError, match="cannot erode"):
        erode_convex(np.asarray(box.vertices), 1.0)


def test_params_throw_error_if_margins_are_not_ascending_fractions() -> None:
    with pytest.raises(ParameterError, match="part_margins"):
        VirtualUserParams(part_margins=(0.5, 0.3))
    with pytest.raises(ParameterError, match="part_margins"):
        VirtualUserParams(part_margins=(0.5, 1.2))


def test_a_file_scene_is_loosened_by_eroding_the_part_within_the_penetration_budget() -> None:
    scene = load_scene(str(SCENES / "lhole3d_mesh.toml"), {})
    budget = penetration_budget(scene)
    assert math.isclose(budget, 0.9 * 2.25, rel_tol=1e-3)  # the obj is written to 7 digits
    params = VirtualUserParams()
    loose = loosen(scene, params, level=1)
    depth = params.part_margins[1] * budget
    assert loose.extra["loosening"] == {"part_erosion": depth}
    full = scene.part.points()
    small = loose.part.points()
    # the long arm's ends and the arms' thickness all shrink by the margin, not by a scale about the origin
    assert np.allclose(small.max(axis=0), full.max(axis=0) - depth, atol=1e-6)
    assert np.allclose(small.min(axis=0), full.min(axis=0) + depth, atol=1e-6)
    with World(scene) as real, World(loose) as lw:
        q = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)  # the L in the hole's plane: the arms overlap the plate
        assert lw.signed_distance(q) > real.signed_distance(q)
    with pytest.raises(ParameterError):
        shrink_part(scene, 0.0)


def test_upright_plane_slice_lifts_back_to_the_same_geometry() -> None:
    scene = load_scene(str(SCENES / "zslot" / "zslot.cfg"), {})
    frame = tuple(float(v) for v in axis_angle_quaternion([1.0, 0.0, 0.0], math.pi / 2))
    cut = plane_slice(scene, frame, frame)  # type: ignore[arg-type]
    assert cut is not None and cut.scene.space == "se2"
    assert np.allclose(cut.lift(cut.scene.start)[:3], scene.start[:3])
    rng = np.random.default_rng(3)
    with World(cut.scene) as w2, World(scene) as w3:
        for _ in range(40):
            q = (rng.uniform(-8.0, 8.0), rng.uniform(-8.0, 8.0), rng.uniform(-math.pi, math.pi))
            assert math.isclose(w2.signed_distance(q), w3.signed_distance(cut.lift(q)), abs_tol=1e-6)


def test_zslot_virtual_user_twists_the_part_through_within_the_teleop_limit() -> None:
    scene = load_scene(str(SCENES / "zslot" / "zslot.cfg"), {})
    vu = capture(scene, seed=1)
    assert vu.header.space == "se3"
    assert np.allclose(vu.samples[0].q, scene.start) and np.allclose(vu.samples[-1].q, scene.goal, atol=1e-6)
    # played back at full size it never sinks past the teleop limit: measured again here by a fresh world (the
    # capture's own depths are not trusted), and the header holds the deepest (0 when the least loosened
    # search found a way clear of the plate, as seed 1's does since the search is counted in checks)
    with World(scene) as world:
        depths = [world.penetration(s.q) for s in vu.samples]
    assert max(depths) <= penetration_budget(scene)
    assert vu.header.max_penetration == pytest.approx(max(depths), abs=scene.tolerance)
    # it went through the slot: the part passed the plate's plane
    xs = [s.q[0] for s in vu.samples]
    assert min(xs) < -5 and max(xs) > 5


def test_the_corridor_bounds_the_position_to_the_start_goal_box_padded_within_the_scene() -> None:
    from planner.virtual_user import corridor

    scene = load_scene("lhole3d", {"radius": 5.0})
    lane = corridor(scene, 4.0)
    k = len(scene.bounds_low)
    for q in (scene.start, scene.goal):
        assert all(lo <= v <= hi for v, lo, hi in zip(q[:k], lane.bounds_low, lane.bounds_high))
    for c in range(k):
        want_lo = max(scene.bounds_low[c], min(scene.start[c], scene.goal[c]) - 4.0)
        want_hi = min(scene.bounds_high[c], max(scene.start[c], scene.goal[c]) + 4.0)
        assert lane.bounds_low[c] == pytest.approx(want_lo) and lane.bounds_high[c] == pytest.approx(want_hi)
    assert lane.obstacles == scene.obstacles and lane.part == scene.part

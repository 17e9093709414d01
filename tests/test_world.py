"""The World: exact penetration on boxes, validity, contacts, motions, and release of the client."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from sim import BoxShape, MeshShape, ObstacleSpec, PartSpec, SceneError, SceneSpec, World, load_scene
from sim.space import interpolate
from sim.world import MotionCheck
from tests.geometry_model import obb_depths, path_penetration, penetrations_2d, rotation_matrices, signed_distance_2d
from tests.geometry_model import penetration as model_penetration

# The long arm spans x in [q.x - 13.5, q.x + 13.5]; the wall face is at x = -3.5.
FACE = -3.5


def test_overlap_of_1_3_reads_1_3(lhole5: World) -> None:
    # at y = 20 only the wall_top can be touched, by the long arm's +x end
    q = [FACE - 13.5 + 1.3, 20.0, 0.0]
    assert lhole5.signed_distance(q) == pytest.approx(-1.3, abs=1e-3)
    assert lhole5.penetration(q) == pytest.approx(1.3, abs=1e-3)


def test_separated_reads_the_gap(lhole5: World) -> None:
    q = [FACE - 13.5 - 0.5, 20.0, 0.0]
    assert lhole5.signed_distance(q) == pytest.approx(0.5, abs=1e-3)
    assert lhole5.penetration(q) == 0.0


def test_deep_overlap_is_measured_in_the_plane(lhole5: World) -> None:
    # long arm rotated to lie along y, centred in the wall: 2.25 + 3.5 = 5.75 to get out along x
    q = [0.0, 0.0, math.pi / 2]
    assert lhole5.penetration(q) == pytest.approx(5.75, abs=1e-3)
    assert not lhole5.is_valid(q)


def test_rotated_part_depth_matches_the_independent_model(lhole5: World) -> None:
    # a small rotation of the arm's tip into the wall; the SAT model gives the same depth
    q = [FACE - 13.5 + 0.8, 12.0, math.radians(5.0)]
    assert lhole5.penetration(q) == pytest.approx(model_penetration(q, 5.0), abs=2e-3)


def test_start_and_goal_are_valid(lhole5: World) -> None:
    assert lhole5.is_valid(lhole5.scene.start)
    assert lhole5.is_valid(lhole5.scene.goal)


def test_out_of_bounds_is_invalid(lhole5: World) -> None:
    assert not lhole5.is_valid([-50.0, 0.0, 0.0])


def test_contacts_name_the_obstacle_and_push_outwards(lhole5: World) -> None:
    q = [FACE - 13.5 + 1.3, 20.0, 0.0]
    contacts = lhole5.contacts(q)
    assert contacts and contacts[0].obstacle == "wall_top"
    assert contacts[0].depth == pytest.approx(1.3, abs=1e-3)
    # moving along the normal gets the part out: the normal points to -x here
    assert contacts[0].normal[0] < -0.99


def test_queries_are_counted(lhole5: World) -> None:
    before = lhole5.collision_checks
    lhole5.signed_distance([0.0, 0.0, 0.0])
    lhole5.is_valid([0.0, 0.0, 0.0])
    assert lhole5.collision_checks == before + 2


def test_query_log_records_each_query_and_replays_to_the_same_answer(lhole5: World) -> None:
    assert lhole5.query_log is None  # off unless asked for
    lhole5.query_log = []
    c0 = lhole5.collision_checks
    d = lhole5.signed_distance([0.0, 0.0, math.pi / 2], 0.0)
    m = lhole5.check_motion([-30.0, 0.0, 0.0], [-20.0, 0.0, 0.0])
    log, lhole5.query_log = lhole5.query_log, None
    assert len(log) == lhole5.collision_checks - c0 == 1 + m.checks
    pos, orn, cap = log[0]
    assert cap == 0.0
    # the logged pose is the pose queried: bare PyBullet there gives the same depth
    p.resetBasePositionAndOrientation(lhole5.part, pos, orn, physicsClientId=lhole5.client)
    pts = [
        pt for b in lhole5.obstacle_ids for pt in p.getClosestPoints(lhole5.part, b, cap, physicsClientId=lhole5.client)
    ]
    assert min(pt[8] for pt in pts) == pytest.approx(d)
    lhole5.signed_distance([0.0, 0.0, 0.0])
    assert len(log) == 1 + m.checks  # off again


def test_a_pose_asked_again_is_answered_as_the_model_says_whatever_the_cap_before(lhole5: World) -> None:
    # each pose asked with a short look after a long one, and a long look after a short one: the world
    # remembers what it measured, and must answer from memory only what it knows (an exact distance, or
    # one capped no shorter than asked)
    rng = np.random.default_rng(5)
    caps = (0.05, 4.0, 0.05, 0.0, 1.0, 4.0, 0.3, 0.05)
    poses = [
        [float(rng.uniform(-24, 24)), float(rng.uniform(-12, 12)), float(rng.uniform(-0.6, 0.6))] for _ in range(60)
    ]
    truth = [signed_distance_2d(q, 5.0) for q in poses]
    assert sum(t < 0 for t in truth) > 10 and sum(0.05 < t < 4.0 for t in truth) > 10  # in, near and farther out
    lhole5.query_log = []
    c0, h0 = lhole5.collision_checks, lhole5.memo_hits
    for k, cap in enumerate(caps):
        for i in rng.permutation(len(poses)) if k % 2 else range(len(poses)):
            assert lhole5.signed_distance(poses[i], cap) == pytest.approx(min(cap, truth[i]), abs=1e-3), (poses[i], cap)
    asked = len(caps) * len(poses)
    log, lhole5.query_log = lhole5.query_log, None
    # every question is counted and logged, those answered from memory too, and the memory answered many
    assert lhole5.collision_checks - c0 == len(log) == asked
    assert asked / 2 < lhole5.memo_hits - h0 < asked


def test_a_short_look_finds_the_same_steps_and_clearance_reports_the_true_distance(lhole5: World) -> None:
    a, b = [-30.0, 0.0, 0.0], [-25.0, 0.0, 0.0]  # free, about 3 units from the wall at the end
    short = lhole5.check_motion(a, b)
    full = lhole5.check_motion(a, b, clearance=True)
    assert short.valid and full.valid and short.checks == full.checks
    true_min = min(lhole5.signed_distance(q) for q in ([-30.0 + k * 0.05, 0.0, 0.0] for k in range(101)))
    assert full.min_distance == pytest.approx(true_min, abs=0.05)
    assert short.min_distance <= full.min_distance  # each check looked no further than the motion needed
    # a motion into the wall is rejected either way, at the same place
    into = lhole5.check_motion([-20.0, 12.0, 0.0], [5.0, 12.0, 0.0])
    assert not into.valid
    assert into.last_valid == lhole5.check_motion([-20.0, 12.0, 0.0], [5.0, 12.0, 0.0], clearance=True).last_valid


def test_motion_through_the_wall_is_rejected(lhole5: World) -> None:
    m = lhole5.check_motion([0.0, 20.0 - 40.0, math.pi / 2], [0.0, 20.0, math.pi / 2])
    assert not m.valid


def test_free_motion_is_accepted_with_few_checks(lhole5: World) -> None:
    m = lhole5.check_motion([-25.0, 0.0, 0.0], [-25.0, 0.0, 1.0])
    assert m.valid and m.checks < 30


def test_world_releases_its_client() -> None:
    w = World(load_scene("lhole", {"radius": 6.0}))
    cid = w.client
    assert p.isConnected(physicsClientId=cid)
    w.close()
    assert not p.isConnected(physicsClientId=cid)
    w.close()  # idempotent


@pytest.mark.parametrize("radius", [0.0, -1.0, 30.0, math.inf])
def test_throws_error_if_radius_invalid(radius: float) -> None:
    with pytest.raises(SceneError, match="radius"):
        load_scene("lhole", {"radius": radius})


def test_unknown_scene_lists_the_valid_ones() -> None:
    with pytest.raises(SceneError, match="lhole"):
        load_scene("nope")


def test_unknown_parameter_is_named() -> None:
    with pytest.raises(SceneError, match="'width'"):
        load_scene("lhole", {"width": 3.0})


def test_l_part_dimensions_match_design() -> None:
    scene = load_scene("lhole", {"radius": 5.0})
    pts = scene.part.points()
    assert np.allclose(pts[:, 0].min(), -13.5) and np.allclose(pts[:, 0].max(), 13.5)
    assert np.allclose(pts[:, 1].min(), -2.25) and np.allclose(pts[:, 1].max(), 2.25 + 8.5)
    assert pts[:, 2].max() >= 40.0


# --- motions and paths against the analytic model ---------------------------------------------
#
# At y = 20 only wall_top can be reached, by the long arm's +x end at x + 13.5: the part at (x, 20, 0)
# is at signed distance FACE - (x + 13.5) = -17 - x from the wall, and each unit further along +x
# is one unit deeper.
TOUCH = FACE - 13.5


def _along(a: list[float], b: list[float], t: float) -> list[float]:
    """The SE(2) configuration a fraction t from a to b (the yaw the short way round)."""
    dyaw = (b[2] - a[2] + math.pi) % (2 * math.pi) - math.pi
    return [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * dyaw]


def _random_motions(rng: np.random.Generator, n: int) -> list[tuple[list[float], list[float]]]:
    """Free-to-anywhere SE(2) motions across the lhole scene, many of them through the wall."""
    out = []
    while len(out) < n:
        a = [rng.uniform(-40.0, -20.0), rng.uniform(-28.0, 28.0), rng.uniform(-math.pi, math.pi)]
        b = [rng.uniform(-40.0, 40.0), rng.uniform(-28.0, 28.0), rng.uniform(-math.pi, math.pi)]
        if model_penetration(a, 5.0) < -0.1:  # starts free, by the model
            out.append((a, b))
    return out


def test_the_models_batch_depths_are_its_one_at_a_time_depths() -> None:
    # the motion tests below score thousands of configurations with the batch form of the model
    rng = np.random.default_rng(0)
    qs = np.column_stack([rng.uniform(-40, 40, 300), rng.uniform(-30, 30, 300), rng.uniform(-7, 7, 300)])
    batch = penetrations_2d(qs, 5.0)
    assert np.allclose(batch, [model_penetration(q, 5.0) for q in qs], atol=1e-9)
    assert 0.1 < float(np.mean(batch > 0)) < 0.9


def test_a_motion_is_valid_exactly_when_the_independent_model_finds_it_free(lhole5: World) -> None:
    tol, res = lhole5.scene.tolerance, lhole5.scene.resolution
    rng = np.random.default_rng(7)
    seen = {True: 0, False: 0}
    for a, b in _random_motions(rng, 30):
        m = lhole5.check_motion(a, b)
        worst = path_penetration([a, b], 5.0, step=0.05)
        seen[m.valid] += 1
        if m.valid:
            # nothing deeper than tolerance + resolution / 2 slips between two checks
            assert worst <= tol + res / 2 + 2e-3, (a, b)
            assert m.last_valid == 1.0 and m.min_distance >= -tol
        else:
            assert worst > tol, (a, b)
            # the motion is free up to where it stops being valid, and the check stopped in the wall
            assert path_penetration([a, _along(a, b, m.last_valid)], 5.0, step=0.05) <= tol + res / 2 + 2e-3
            assert 0.0 <= m.last_valid < 1.0 and m.min_distance < -tol
        assert m.checks >= 1
    assert min(seen.values()) >= 5  # both outcomes were tested


def test_a_motion_into_the_face_stops_one_resolution_past_the_last_valid_check(lhole5: World) -> None:
    tol = lhole5.scene.tolerance
    a, b = [TOUCH - 6.0, 20.0, 0.0], [TOUCH + 4.0, 20.0, 0.0]
    for res in (None, 1.0):
        step = lhole5.scene.resolution if res is None else res
        m = lhole5.check_motion(a, b, resolution=res)
        assert not m.valid
        x_last = a[0] + m.last_valid * (b[0] - a[0])
        depth_last = x_last - TOUCH
        assert depth_last <= tol + 1e-6  # the last valid check is at most touching
        # the rejecting check is one resolution further (from a valid check the step is max(d + tol, res))
        assert -m.min_distance == pytest.approx(depth_last + step, abs=1e-4)
        assert m.checks >= 2


def test_a_short_look_reports_only_what_the_step_needs_and_clearance_the_distance(lhole5: World) -> None:
    a, b = [TOUCH - 9.0, 20.0, 0.0], [TOUCH - 3.0, 20.0, 0.0]  # 9 to 3 from the face, all free
    short = lhole5.check_motion(a, b)
    assert short.valid and short.last_valid == 1.0
    # its last check, at the end, looks no further than one resolution
    assert short.min_distance == pytest.approx(lhole5.scene.resolution)
    full = lhole5.check_motion(a, b, clearance=True)
    assert full.valid and full.min_distance == pytest.approx(3.0, abs=1e-3)
    assert full.checks == short.checks


def test_a_motion_with_an_end_out_of_bounds_is_rejected_before_any_query(lhole5: World) -> None:
    inside, outside = [-30.0, 0.0, 0.0], [-46.0, 0.0, 0.0]
    for a, b in ((inside, outside), (outside, inside)):
        c0 = lhole5.collision_checks
        m = lhole5.check_motion(a, b)
        assert (m.valid, m.min_distance, m.checks, m.last_valid) == (False, -math.inf, 1, 0.0)
        assert lhole5.collision_checks == c0


def test_a_short_motion_is_checked_along_its_length_too(lhole5: World) -> None:
    # 0.8 of travel, from 0.1 off the face to 0.7 into the wall: rejected, however short
    into = lhole5.check_motion([TOUCH - 0.1, 20.0, 0.0], [TOUCH + 0.7, 20.0, 0.0])
    assert not into.valid and into.checks >= 2
    # a short free motion 3 from the wall looks only as far as it needs: its last look is one resolution
    free = lhole5.check_motion([TOUCH - 3.5, 20.0, 0.0], [TOUCH - 3.0, 20.0, 0.0])
    assert free.valid and free.min_distance == pytest.approx(lhole5.scene.resolution)


def test_a_motion_that_stays_put_is_one_full_look(lhole5: World) -> None:
    q = [TOUCH - 2.0, 20.0, 0.0]
    m = lhole5.check_motion(q, q)
    assert (m.valid, m.checks, m.last_valid) == (True, 1, 1.0)
    assert m.min_distance == pytest.approx(2.0, abs=1e-3)
    inside = [TOUCH + 1.0, 20.0, 0.0]
    m = lhole5.check_motion(inside, inside)
    assert (m.valid, m.checks, m.last_valid) == (False, 1, 0.0)
    assert m.min_distance == pytest.approx(-1.0, abs=1e-3)


def test_a_path_is_checked_segment_by_segment_and_says_where_it_fails(lhole5: World) -> None:
    tol, res = lhole5.scene.tolerance, lhole5.scene.resolution
    free = [[TOUCH - 8.0, 20.0, 0.0], [TOUCH - 4.0, 20.0, 0.0], [TOUCH - 2.0, 20.0, 0.0]]
    c0 = lhole5.collision_checks
    ok = lhole5.check_path(free)
    assert ok.checks == lhole5.collision_checks - c0  # every query it made, and only those
    assert ok.valid and ok.last_valid == 1.0
    assert ok.min_distance == pytest.approx(2.0, abs=1e-3)  # the full look, as a final path is verified
    assert ok.checks >= 3
    into = [free[0], free[1], [TOUCH + 2.0, 20.0, 0.0], free[2]]
    bad = lhole5.check_path(into)
    assert bad.valid is False
    # fails in the second of three segments, 4 units of its 6 in: last_valid = (1 + 4/6) / 3
    assert bad.last_valid == pytest.approx((1.0 + 4.0 / 6.0) / 3.0, abs=(res + tol) / 6.0 / 3.0)
    assert -tol - res - 1e-4 <= bad.min_distance < -tol
    assert bad.checks > lhole5.check_motion(into[0], into[1], clearance=True).checks
    # the resolution is passed on to every segment
    coarse = lhole5.check_path(into, resolution=1.0)
    assert not coarse.valid and coarse.min_distance < -tol - 0.5


def test_a_path_of_one_or_no_configuration(lhole5: World) -> None:
    assert lhole5.check_path([]) == MotionCheck(False, -math.inf, 0, 0.0)
    one = lhole5.check_path([[TOUCH - 2.0, 20.0, 0.0]])
    assert (one.valid, one.checks, one.last_valid) == (True, 1, 1.0)
    assert one.min_distance == pytest.approx(2.0, abs=1e-3)
    touching = lhole5.check_path([[TOUCH + 0.0005, 20.0, 0.0]])  # within the tolerance: contact, not collision
    assert touching.valid and touching.min_distance == pytest.approx(-0.0005, abs=2e-4)
    deep = lhole5.check_path([[TOUCH + 1.0, 20.0, 0.0]])
    assert not deep.valid and deep.min_distance == pytest.approx(-1.0, abs=1e-3)
    # free but out of bounds (far left of the scene, nothing near): not a valid path
    out = lhole5.check_path([[-46.0, 0.0, 0.0]])
    assert not out.valid


def test_an_se3_motion_is_valid_exactly_when_the_independent_model_finds_it_free(lhole3d: World) -> None:
    tol, res = lhole3d.scene.tolerance, lhole3d.scene.resolution
    rng = np.random.default_rng(11)
    seen = {True: 0, False: 0}
    tried = 0
    while tried < 16:
        a = np.array([rng.uniform(-40, -22), *rng.uniform(-20, 20, 2), *rng.normal(size=4)])
        b = np.array([rng.uniform(-40, 40), *rng.uniform(-20, 20, 2), *rng.normal(size=4)])
        a[3:] /= np.linalg.norm(a[3:])
        b[3:] /= np.linalg.norm(b[3:])
        if model_penetration(a, 5.0) > -0.1:
            continue
        tried += 1
        m = lhole3d.check_motion(a, b)
        worst = path_penetration([a, b], 5.0, step=0.05)
        seen[m.valid] += 1
        if m.valid:
            assert worst <= tol + res / 2 + 2e-3
            assert m.last_valid == 1.0
        else:
            assert worst > tol
            stop = np.asarray(interpolate("se3", a, b, m.last_valid))
            assert path_penetration([a, stop], 5.0, step=0.05) <= tol + res / 2 + 2e-3
            assert m.min_distance < -tol
    assert min(seen.values()) >= 3


def test_an_se3_motion_into_the_plate_stops_one_resolution_past_the_last_valid_check(lhole3d: World) -> None:
    # at y = 20 the part's +x end (x + 13.5) meets the plate's face at x = -3.5; identity orientation
    tol = lhole3d.scene.tolerance
    a, b = [TOUCH - 6.0, 20.0, 0.0, 0.0, 0.0, 0.0, 1.0], [TOUCH + 4.0, 20.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    for res in (None, 1.0):
        step = lhole3d.scene.resolution if res is None else res
        m = lhole3d.check_motion(a, b, resolution=res)
        assert not m.valid and 0.0 < m.last_valid < 1.0
        depth_last = a[0] + m.last_valid * (b[0] - a[0]) - TOUCH
        assert depth_last <= tol + 1e-6
        assert -m.min_distance == pytest.approx(depth_last + step, abs=1e-4)
    free = lhole3d.check_motion(a, [TOUCH - 3.0, 20.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    assert free.valid and free.last_valid == 1.0 and free.checks == 2
    assert free.min_distance == pytest.approx(lhole3d.scene.resolution)
    full = lhole3d.check_motion(a, [TOUCH - 3.0, 20.0, 0.0, 0.0, 0.0, 0.0, 1.0], clearance=True)
    assert full.min_distance == pytest.approx(3.0, abs=1e-3)
    assert lhole3d.check_motion(a, [-46.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]) == MotionCheck(False, -math.inf, 1, 0.0)
    still = lhole3d.check_motion(b, b)
    assert (still.valid, still.checks, still.last_valid) == (False, 1, 0.0)
    put = lhole3d.check_motion(a, a)
    assert (put.valid, put.checks, put.last_valid) == (True, 1, 1.0)
    short = lhole3d.check_motion(
        [TOUCH - 0.1, 20.0, 0.0, 0.0, 0.0, 0.0, 1.0], [TOUCH + 0.7, 20.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    )
    assert not short.valid


# --- the rest of the World's contract ---------------------------------------------------------


def test_contacts_are_deepest_first_with_the_points_on_each_surface(lhole5: World) -> None:
    # the long arm's tip 1.3 into wall_bottom (y <= -5) and the short arm's top 0.25 into wall_top (y >= 5)
    q = [TOUCH + 1.3, -5.5, 0.0]
    contacts = lhole5.contacts(q)
    depths = [c.depth for c in contacts]
    assert depths == sorted(depths, reverse=True)
    assert contacts[0].obstacle == "wall_bottom" and contacts[0].depth == pytest.approx(1.3, abs=1e-3)
    assert contacts[-1].obstacle == "wall_top" and contacts[-1].depth == pytest.approx(0.25, abs=1e-3)
    assert max(depths) == pytest.approx(model_penetration(q, 5.0), abs=1e-3)
    # the obstacle's point on its face x = -3.5, the part's at its tip x = -3.5 + 1.3
    for c in contacts:
        if c.obstacle == "wall_bottom":
            assert c.point[0] == pytest.approx(FACE, abs=1e-3)
            assert c.part_point[0] == pytest.approx(FACE + 1.3, abs=1e-3)


def test_contacts_look_no_further_than_asked(lhole5: World) -> None:
    q = [TOUCH - 0.5, 20.0, 0.0]  # 0.5 from the face
    c0 = lhole5.collision_checks
    assert lhole5.contacts(q) == []
    near = lhole5.contacts(q, max_distance=0.6)
    # both arms end at x + 13.5, so both are 0.5 away; separated pairs have a negative depth
    assert len(near) == 2 and all(c.obstacle == "wall_top" and c.depth == pytest.approx(-0.5, abs=1e-3) for c in near)
    assert lhole5.collision_checks == c0 + 2  # one query each


def test_an_out_of_bounds_check_is_counted_once(lhole5: World) -> None:
    lhole5.signed_distance([0.0, 0.0, 0.0])
    c0 = lhole5.collision_checks
    assert not lhole5.is_valid([-46.0, 0.0, 0.0])
    assert lhole5.collision_checks == c0 + 1


def test_the_bounds_are_inclusive(lhole5: World) -> None:
    low, high = lhole5.scene.bounds_low, lhole5.scene.bounds_high
    assert lhole5.in_bounds([low[0], low[1], 0.0]) and lhole5.in_bounds([high[0], high[1], 0.0])
    assert not lhole5.in_bounds([low[0] - 1e-9, 0.0, 0.0]) and not lhole5.in_bounds([0.0, high[1] + 1e-9, 0.0])


def test_a_new_world_counts_from_zero_and_holds_the_part_at_the_start_without_gravity() -> None:
    scene = load_scene("lhole", {"radius": 5.0})
    with World(scene) as w:
        assert w.collision_checks == 0 and w.query_log is None
        # the lever of a turn in the plane: the L's far corner (13.5, 10.75), not its 40 of height
        assert w.part_radius == pytest.approx(math.hypot(13.5, 10.75))
        assert list(w.part_links) == [-1]  # one compound: the base only
        pos, orn = p.getBasePositionAndOrientation(w.part, physicsClientId=w.client)
        assert np.allclose(pos, [-25.0, 0.0, 0.0]) and np.allclose(orn, [0.0, 0.0, 0.0, 1.0])
        # nothing pulls the part: a free part stays put when the physics runs
        for _ in range(20):
            p.stepSimulation(physicsClientId=w.client)
        assert np.allclose(p.getBasePositionAndOrientation(w.part, physicsClientId=w.client)[0], pos)
        # the obstacles are static: the part pushed into the wall moves, the wall does not
        wall = w.obstacle_ids[0]
        wall_pos = p.getBasePositionAndOrientation(wall, physicsClientId=w.client)[0]
        w.set_config([TOUCH + 1.0, 20.0, 0.0])
        for _ in range(20):
            p.stepSimulation(physicsClientId=w.client)
        assert p.getBasePositionAndOrientation(wall, physicsClientId=w.client)[0] == wall_pos
    # a start turned about z: the part is built turned so
    with World(replace(scene, start=(-25.0, 0.0, 0.5))) as w:
        orn = p.getBasePositionAndOrientation(w.part, physicsClientId=w.client)[1]
        assert np.allclose(orn, [0.0, 0.0, math.sin(0.25), math.cos(0.25)])


def test_a_short_query_distance_caps_every_answer() -> None:
    scene = load_scene("lhole", {"radius": 5.0})
    with World(scene, query_distance=0.5) as w:
        assert w.signed_distance([-40.0, 0.0, 0.0]) == 0.5
    for bad in (0.0, -1.0):
        with pytest.raises(SceneError, match=f"query_distance must be > 0, got {bad}"):
            World(scene, query_distance=bad)


def test_two_worlds_answer_for_their_own_scene() -> None:
    # every call names its client: with two worlds open, each query is answered by its own scene
    with World(load_scene("lhole", {"radius": 5.0})) as w5, World(load_scene("lhole", {"radius": 9.0})) as w9:
        # the long arm 7.75 to 12.25 in y: 7.25 into r5's wall_top, 3.25 into r9's; the start is free in both
        q, start = [0.0, 10.0, 0.0], [-25.0, 0.0, 0.0]
        for _ in range(2):
            assert w5.penetration(q) == pytest.approx(model_penetration(q, 5.0), abs=1e-3)
            assert w9.penetration(q) == pytest.approx(model_penetration(q, 9.0), abs=1e-3)
            assert model_penetration(q, 5.0) == pytest.approx(7.25) and model_penetration(q, 9.0) == pytest.approx(3.25)
            assert w5.signed_distance(start) > 0 and w9.signed_distance(start) > 0
            assert w5.check_motion(start, q).valid is False and w9.check_motion(start, q).valid is False
            assert {c.obstacle for c in w5.contacts(q)} == {c.obstacle for c in w9.contacts(q)} == {"wall_top"}
            assert w5.contacts(start) == [] and w9.contacts(start) == []


def test_a_closed_world_stays_closed_and_leaves_other_clients_alone() -> None:
    other = World(load_scene("lhole", {"radius": 5.0}))
    try:
        w = World(load_scene("lhole", {"radius": 6.0}))
        w.close()
        assert not w.connected and w.client < 0
        w.close()
        assert other.connected and p.isConnected(physicsClientId=other.client)
        assert other.penetration([0.0, 0.0, math.pi / 2]) == pytest.approx(5.75, abs=1e-3)
    finally:
        other.close()


def _l_mesh() -> tuple[np.ndarray, np.ndarray]:
    from sim.mesh import load_mesh

    m = load_mesh(Path(__file__).resolve().parent.parent / "scenes" / "l_part.obj")
    return np.asarray(m.vertices), np.asarray(m.faces)


def _mesh_scene(part: tuple, obstacle: tuple) -> SceneSpec:
    return SceneSpec(
        name="mesh-test", params={}, space="se3",
        bounds_low=(-20.0, -20.0, -20.0), bounds_high=(20.0, 20.0, 20.0),
        start=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), goal=(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        part=PartSpec("part", part), obstacles=(ObstacleSpec("obstacle", obstacle),),
    )  # fmt: skip


def test_a_concave_obstacle_keeps_its_notch_and_a_concave_part_is_measured_as_convex() -> None:
    verts, faces = _l_mesh()  # the L: long arm y in [-2.25, 2.25], short arm x in [9, 13.5]
    l_mesh = MeshShape.from_arrays("l_part.obj", verts, faces)
    small = BoxShape((1.0, 1.0, 1.0))
    # an obstacle of one concave mesh stays concave: a box in the L's notch (inside its hull) is free
    with World(_mesh_scene((small,), (l_mesh,))) as w:
        assert w.signed_distance([5.0, 6.0, 0.0, 0.0, 0.0, 0.0, 1.0]) == pytest.approx(2.75, abs=1e-2)
    # a part of one mesh is made convex (PyBullet gives no depth inside a concave mesh): a box deep in
    # the long arm reads as penetrating, not as free
    with World(_mesh_scene((l_mesh,), (small,))) as w:
        assert w.penetration([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]) > 2.0


#: The L of ``l_part.obj`` as two boxes (centre, half extents): the long arm, and the short arm's full height.
L_BOXES = (((0.0, 0.0, 0.0), (13.5, 2.25, 2.25)), ((11.25, 4.25, 0.0), (2.25, 6.5, 2.25)))


def test_a_concave_mesh_obstacle_agrees_with_the_boxes_of_its_l_inside_and_out() -> None:
    # the L kept as its own triangles; a small box part placed at random around it, often wholly inside
    # an arm, where PyBullet crosses no triangle: the separating-axis model of the L's two boxes decides
    verts, faces = _l_mesh()
    half = (1.0, 0.5, 0.75)
    scene = _mesh_scene((BoxShape(half),), (MeshShape.from_arrays("l_part.obj", verts, faces),))
    rng = np.random.default_rng(3)
    # 340 anywhere around the L, 60 wholly inside an arm whatever their turn (the box's radius is 1.35)
    centres = np.vstack(
        [
            rng.uniform((-16.0, -5.0, -4.0), (16.0, 13.0, 4.0), (340, 3)),
            rng.uniform((-12.0, -0.8, -0.8), (12.0, 0.8, 0.8), (40, 3)),
            rng.uniform((10.9, 3.5, -0.8), (11.6, 9.3, 0.8), (20, 3)),
        ]
    )
    quats = rng.normal(size=(len(centres), 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    rot = rotation_matrices(quats)
    depth = np.max([obb_depths(centres, rot, half, c, h) for c, h in L_BOXES], axis=0)
    clear = np.abs(depth) > 0.01  # away from contact, where margins decide
    with World(scene) as w:
        got = np.array([w.signed_distance([*c, *q], 0.0) for c, q in zip(centres, quats)])
        inside = np.arange(len(centres)) >= 340
        # the mesh adds no margin of its own: a box touching the long arm's top face reads 0, half a unit in 0.5
        touch = w.signed_distance([0.0, 2.25 + 0.5, 0.0, 0.0, 0.0, 0.0, 1.0], 0.0)
        half_in = w.signed_distance([0.0, 2.25, 0.0, 0.0, 0.0, 0.0, 1.0], 0.0)
        # inside the arm and touching its top face from within: deep, though the surfaces only touch
        touch_within = w.signed_distance([0.0, 2.25 - 0.5, 0.0, 0.0, 0.0, 0.0, 1.0], 0.0)
    assert np.all(depth[inside] > 1.0) and np.all(got[inside] < -1.0)  # deep, not free
    assert np.array_equal((got < -scene.tolerance)[clear], (depth > 0)[clear])
    assert clear.sum() > 350 and (depth[clear] > 0).sum() > 60
    assert touch == pytest.approx(0.0, abs=1e-6)
    assert half_in == pytest.approx(-0.5, abs=1e-6)
    assert touch_within < -1.0


def test_a_part_wholly_inside_the_l_next_to_each_face_of_its_box_reads_deep() -> None:
    # a box part's piece (half (1, 0.5, 0.75)) inside the L, 0.1 to 0.15 within the L's box at each of its
    # six faces; the piece sits 3.5 from the part's origin, so the origin is beyond the face and the reach
    # passes it: still inside by the L's two boxes, so deep
    verts, faces = _l_mesh()
    half, offset = np.array([1.0, 0.5, 0.75]), np.array([-2.0, -2.0, -2.0])
    piece = BoxShape(tuple(half), position=tuple(offset))
    scene = _mesh_scene((piece,), (MeshShape.from_arrays("l_part.obj", verts, faces),))
    centres = np.array(
        [
            [-13.5 + 1.1, 0.0, 0.0], [13.5 - 1.1, 0.0, 0.0],  # the long arm's ends, x = -13.5 and 13.5
            [0.0, -2.25 + 0.6, 0.0], [11.25, 10.75 - 0.6, 0.0],  # the long arm's floor, the short arm's top
            [0.0, 0.0, -2.25 + 0.9], [11.25, 6.0, 2.25 - 0.9],  # below and above
        ]
    )  # fmt: skip
    corners = centres[:, None, :] + half * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    lows, highs = (
        np.array([[-13.5, -2.25, -2.25], [9.0, -2.25, -2.25]]),
        np.array([[13.5, 2.25, 2.25], [13.5, 10.75, 2.25]]),
    )
    in_arm = [np.all((c > lows[:, None]) & (c < highs[:, None]), axis=2).all(axis=1) for c in corners]
    assert all(a.any() for a in in_arm)  # every corner within one arm: wholly inside the L
    with World(scene) as w:
        for c in centres:
            assert w.signed_distance([*(c - offset), 0.0, 0.0, 0.0, 1.0], 0.0) == pytest.approx(-w.part_radius)


def test_an_obstacle_of_vertices_alone_is_their_hull_and_one_of_one_triangle_is_that_triangle() -> None:
    # a box part of half 0.5: inside the hull of a cube's corners (half 2) it reads 2.5 deep (out through a
    # face); resting on one triangle in the plane z = 0 it reads 0 (no margin), a quarter above it 0.25
    corners = np.array([[x, y, z] for x in (-2.0, 2.0) for y in (-2.0, 2.0) for z in (-2.0, 2.0)])
    hull = MeshShape.from_arrays("corners", corners, np.zeros((0, 3), dtype=np.int64))
    flat = MeshShape.from_arrays(
        "floor", np.array([[-10.0, -10.0, 0.0], [10.0, -10.0, 0.0], [0.0, 10.0, 0.0]]), np.array([[0, 1, 2]])
    )
    part = (BoxShape((0.5, 0.5, 0.5)),)
    with World(_mesh_scene(part, (hull,))) as w:
        assert w.signed_distance([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], 0.0) == pytest.approx(-2.5, abs=1e-3)
    with World(_mesh_scene(part, (flat,))) as w:
        assert w.signed_distance([0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0], 0.0) == pytest.approx(0.0, abs=1e-6)
        assert w.signed_distance([0.0, 0.0, 0.75, 0.0, 0.0, 0.0, 1.0]) == pytest.approx(0.25, abs=1e-6)


def test_a_mesh_piece_is_asked_at_its_own_centre_not_its_frames_origin() -> None:
    # a part of one cube mesh (half 0.5) whose vertices lie 5 below its frame's origin in y: at (0, 5, 0)
    # the cube is wholly inside the L's long arm (|y| < 2.25) and the origin outside it
    verts, faces = _l_mesh()
    cube = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-5.5, -4.5) for z in (-0.5, 0.5)])
    piece = MeshShape.from_arrays("cube", cube, np.zeros((0, 3), dtype=np.int64))
    with World(_mesh_scene((piece,), (MeshShape.from_arrays("l_part.obj", verts, faces),))) as w:
        assert w.signed_distance([0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 1.0], 0.0) == pytest.approx(-w.part_radius)
        assert w.signed_distance([0.0, 8.0, 0.0, 0.0, 0.0, 0.0, 1.0], 0.0) == 0.0  # 0.25 above the arm: free


def test_a_part_at_the_low_corner_of_an_l_whose_first_triangle_lies_high_reads_deep() -> None:
    # the L's faces reordered so the first lies on the short arm's top (every corner at z = 2.25, two at
    # y = 10.75): the box that spares the inside test must still reach the L's low corner (-13.5, -2.25,
    # -2.25) in every axis; a cube of half 0.5 at (-12.8, -1.6, -1.6) is wholly inside the long arm
    verts, faces = _l_mesh()
    top = int(np.flatnonzero((verts[faces][:, :, 2] > 2.0).all(axis=1) & (verts[faces][:, :, 1] > 10.0).any(axis=1))[0])
    faces = np.roll(faces, -top, axis=0)
    lo, hi = np.array(L_BOXES[0][0]) - L_BOXES[0][1], np.array(L_BOXES[0][0]) + L_BOXES[0][1]
    assert np.all(verts[faces[0]].min(axis=1) > lo)  # the k-th corner's least coordinate above the low corner's k-th
    centre = np.array([-12.8, -1.6, -1.6])
    assert np.all(centre - 0.5 > lo) and np.all(centre + 0.5 < hi)  # inside the long arm, by its box
    with World(_mesh_scene((BoxShape((0.5, 0.5, 0.5)),), (MeshShape.from_arrays("l", verts, faces),))) as w:
        assert w.signed_distance([*centre, 0.0, 0.0, 0.0, 1.0], 0.0) == pytest.approx(-w.part_radius)
        assert w.signed_distance([-12.8, -1.6, -3.0, 0.0, 0.0, 0.0, 1.0], 0.0) == 0.0  # below the arm: free


def test_a_planar_part_whose_piece_sits_high_above_its_origin_is_found_inside_a_raised_mesh() -> None:
    # se2 measures the part's radius in the plane (0.71 here), but the box sits 3 above the part's origin,
    # inside the long arm of an L raised by 3 (z in [0.75, 5.25]): wholly inside, so deep, not free
    verts, faces = _l_mesh()
    raised = MeshShape.from_arrays("l_part.obj", verts, faces, position=(0.0, 0.0, 3.0))
    scene = SceneSpec(
        name="raised", params={}, space="se2", bounds_low=(-20.0, -20.0), bounds_high=(20.0, 20.0),
        start=(0.0, 15.0, 0.0), goal=(5.0, 15.0, 0.0),
        part=PartSpec("block", (BoxShape((0.5, 0.5, 0.5), position=(0.0, 0.0, 3.0)),)),
        obstacles=(ObstacleSpec("l", (raised,)),),
    )  # fmt: skip
    with World(scene) as w:
        assert w.part_radius < 0.75  # planar: below the raised L's floor at z = 0.75
        assert w.signed_distance([0.0, 0.0, 0.3], 0.0) == pytest.approx(-w.part_radius)  # inside the arm
        assert w.signed_distance([0.0, 15.0, 0.0]) > 3.0  # far from it (12.25 above the arm), free


def test_normalize_gives_the_worlds_own_configuration_form(lhole3d: World) -> None:
    q = lhole3d.normalize([1.0, 2.0, 3.0, 0.0, 0.0, 2.0, 0.0])  # a quaternion of length 2
    assert np.allclose(q, [1.0, 2.0, 3.0, 0.0, 0.0, 1.0, 0.0])


#: Run in a child process: a PyBullet segmentation fault then fails the test instead of ending the suite.
_MANY_POINTS = """
import sys
import numpy as np
from sim import BoxShape, MeshShape, ObstacleSpec, PartSpec, SceneSpec, World
from tests.grid_meshes import grid_box
va, fa = grid_box((0.0, 0.0, -4.0), (4.0, 4.0, 0.0), 40)  # top face at z = 0
vb, fb = grid_box((10.0, 0.0, -4.0), (14.0, 4.0, 0.0), 40)  # a second cube: one concave (two-part) mesh
mesh = MeshShape.from_arrays("cubes.obj", np.vstack([va, vb]), np.vstack([fa, fb + len(va)]))
boxes = tuple(BoxShape((0.2, 0.2, 0.2), position=(0.5 + i, 0.5 + j, 0.2)) for i in range(4) for j in range(4))
scene = SceneSpec(
    name="many-points", params={}, space="se3", bounds_low=(-20.0,) * 3, bounds_high=(20.0,) * 3,
    start=(0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 1.0), goal=(0.0, 0.0, 6.0, 0.0, 0.0, 0.0, 1.0),
    part=PartSpec("boxes", boxes), obstacles=(ObstacleSpec("cubes", (mesh,)),),
)
with World(scene) as w:
    far = w.contacts([0.0, 0.0, 2.3, 0.0, 0.0, 0.0, 1.0], 4.0, nearest_only=True)
    print(len(far), far[0].depth)
    print(w.signed_distance([0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0]), w.signed_distance([0.0, 0.0, 2.3, 0.0, 0.0, 0.0, 1.0]))
"""


def test_a_long_look_over_a_finely_cut_mesh_reads_the_gap_without_asking_for_every_triangle() -> None:
    # 16 boxes over a top face of 3,200 triangles: a 4.0 look asked PyBullet for ~50,000 points,
    # and PyBullet crashed past ~14,000 (escape's ring over its wall did so)
    root = Path(__file__).resolve().parents[1]
    run = subprocess.run(
        [sys.executable, "-c", _MANY_POINTS], capture_output=True, text=True, cwd=root, timeout=300,
        env={**os.environ, "PYTHONPATH": str(root)},
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    count, depth, near, far = (float(v) for v in run.stdout.split()[-4:])
    assert count == 1 and depth == pytest.approx(-2.3, abs=2e-3)  # the nearest pair, not the ~50,000 in reach
    # the boxes' bottoms at z = 0.3 and 2.3 over the top face at z = 0: gaps 0.3 and 2.3 (analytic)
    assert near == pytest.approx(0.3, abs=2e-3)
    assert far == pytest.approx(2.3, abs=2e-3)

"""The World: exact penetration on boxes, validity, contacts, motions, and release of the client."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from sim import SceneError, World, load_scene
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

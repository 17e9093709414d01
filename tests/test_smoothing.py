"""Greedy shortcuts, the deviation measure and the nearest pair of two trees: valid, shorter, exact."""

from __future__ import annotations

import gc
import itertools
import math
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from planner import smoothing
from planner.pipeline import InteractivePlanner
from planner.report import NO_DEVIATION
from planner.smoothing import RoughPath, deviation, part_corners, shortcut, smooth_within
from sim import World, load_scene
from sim.recording import load_recording
from sim.space import interpolate, normalize_config, place_points
from tests.geometry_model import PART_BOXES_3D, l_part, path_penetration, penetration, rotation_matrices
from tests.test_pipeline import RECORDINGS, SLIP


@pytest.fixture(scope="module")
def lhole8_m() -> Iterator[World]:
    """The radius-8 hole, one world for the fast tests of this file."""
    w = World(load_scene("lhole", {"radius": 8.0}))
    cid = w.client
    yield w
    w.close()
    gc.collect()
    assert not p.isConnected(physicsClientId=cid)


def _legs(*corners: Sequence[float], n: int = 10) -> list[list[float]]:
    """Straight legs between the corners, ``n`` vertices a leg, the last corner included."""
    out: list[list[float]] = []
    for a, b in zip(corners[:-1], corners[1:]):
        out.extend([float(u + (v - u) * i / n) for u, v in zip(a, b)] for i in range(n))
    out.append([float(v) for v in corners[-1]])
    return out


def _model_corners_2d(q: Sequence[float] | np.ndarray) -> np.ndarray:
    """The L's box corners at an (x, y, yaw), from the independent model (8 x 2, in a fixed order)."""
    return np.vstack(l_part(float(q[0]), float(q[1]), float(q[2])))


def _model_corners_3d(q: Sequence[float]) -> np.ndarray:
    """The L's box corners at an SE(3) configuration, from the model's boxes (16 x 3)."""
    rot = rotation_matrices(np.asarray(q[3:], dtype=float)[None, :])[0]
    local = [
        np.asarray(c) + np.asarray(h) * np.asarray(sign)
        for c, h in PART_BOXES_3D
        for sign in itertools.product((-1.0, 1.0), repeat=3)
    ]
    return np.asarray([rot @ x + np.asarray(q[:3]) for x in local])


def _corner_gap(a: np.ndarray, b: np.ndarray) -> float:
    """The largest displacement of a corner between two placements of the model's corners."""
    return float(np.linalg.norm(a - b, axis=1).max())


def _dense_path_through_the_hole(world: World) -> list[list[float]]:
    """A valid path through the r5 hole (the pipeline's, on the shipped recording), 8 vertices per motion."""
    rec = load_recording(RECORDINGS / "lhole_r5.jsonl")
    rep = InteractivePlanner(world, seed=1).plan(rec.samples, max_penetration=rec.header.max_penetration).report
    assert rep.success
    out: list[list[float]] = []
    for a, b in zip(rep.path, rep.path[1:]):
        out.extend(interpolate(world.space, a, b, k / 8).tolist() for k in range(8))
    out.append(list(rep.path[-1]))
    return out


def test_free_space_collapses_to_one_straight_motion(lhole5: World) -> None:
    path = [[-40.0, 30.0 - i, 0.0] for i in range(15)]  # far from the wall, all free
    assert lhole5.check_path(path).valid
    out = shortcut(lhole5, path)
    assert len(out) == 2
    assert np.allclose(out[0], path[0]) and np.allclose(out[-1], path[-1])


def test_shortcuts_stay_valid_and_never_cut_through_the_wall(lhole5: World) -> None:
    path = _dense_path_through_the_hole(lhole5)
    assert lhole5.check_path(path).valid
    out = shortcut(lhole5, path)
    assert 2 < len(out) < len(path)  # shortened, but start to goal is not one straight motion
    assert np.allclose(out[0], path[0]) and np.allclose(out[-1], path[-1])
    assert lhole5.check_path(out).valid
    # an independent model agrees: nothing deeper than what can slip between two checks
    assert path_penetration([list(q) for q in out], radius=5.0) <= SLIP
    # every kept vertex is one of the input's, in order
    idx = [next(i for i, q in enumerate(path) if np.allclose(q, v)) for v in out]
    assert idx == sorted(idx)


def test_smoothing_keeps_a_window_whose_shortcut_strays_from_the_user(lhole5: World) -> None:
    path = _dense_path_through_the_hole(lhole5)
    rough = RoughPath(lhole5, [s.q for s in load_recording(RECORDINGS / "lhole_r5.jsonl").samples])
    free = smooth_within(lhole5, path, rough, limit=1e9)
    tight = smooth_within(lhole5, path, rough, limit=0.0)
    assert len(free) < len(path)
    # a zero limit only takes shortcuts that add no deviation to their window
    assert rough.deviation(tight)["max"] <= rough.deviation(path)["max"] + 1e-9
    assert lhole5.check_path(tight).valid and lhole5.check_path(free).valid
    # a middle limit: every jump that is not one of the path's own motions stays within it
    mid = smooth_within(lhole5, path, rough, limit=1.0)
    own = {(tuple(a), tuple(b)) for a, b in zip(path[:-1], path[1:])}
    for a, b in zip(mid[:-1], mid[1:]):
        if (tuple(a), tuple(b)) not in own:
            assert rough.deviation([a, b])["max"] <= 1.0 + 1e-9


def test_nearest_pair_of_two_large_trees_is_the_brute_force_one() -> None:
    from planner.connect import nearest_pair, pairwise_distance

    rng = np.random.default_rng(5)
    for space, dim in (("se2", 3), ("se3", 7)):
        a, b = rng.normal(size=(1500, dim)) * 10, rng.normal(size=(1200, dim)) * 10  # 1.8M pairs: k-d tree path
        if space == "se3":
            for q in (a, b):
                q[:, 3:] /= np.linalg.norm(q[:, 3:], axis=1, keepdims=True)
        i, j = nearest_pair(space, 5.0, a, b)
        brute = min(float(pairwise_distance(space, 5.0, a[k : k + 300], b).min()) for k in range(0, len(a), 300))
        assert float(pairwise_distance(space, 5.0, a[i : i + 1], b[j : j + 1])[0, 0]) == pytest.approx(brute, abs=1e-12)


# -- fast: hand-made paths whose outcome follows from the geometry ------------------------------------


def test_a_two_leg_path_through_the_hole_shortcuts_to_its_corner(lhole8_m: World) -> None:
    # through the radius-8 hole at y = -4.5 (the L spans y -6.75 to 6.25 there), then up clear of the wall
    a, b, c = [-30.0, -4.5, 0.0], [25.0, -4.5, 0.0], [25.0, 20.0, 0.0]
    path = _legs(a, b, c)
    # clear by 1.25 at least (so a coarse look suffices), while the chord cuts the wall
    assert path_penetration(path, 8.0, step=0.25) < -1.0 and penetration([0.0, 8.9, 0.0], 8.0) > 3.0
    for rough, limit in ((None, math.inf), (RoughPath(lhole8_m, path), math.inf)):
        out = shortcut(lhole8_m, path, rough, limit)
        assert [q.tolist() for q in out] == [a, b, c]


def test_a_jump_is_taken_only_within_the_limit_of_the_rough_path(lhole8_m: World) -> None:
    # the path runs straight up x = -35; the user bulged out to x = -25 and back: the path itself is up
    # to 8.9 from the user's, and every jump along it as far as the piece it replaces
    path = _legs([-35.0, -20.0, 0.0], [-35.0, 20.0, 0.0], n=40)
    bulge = [[-35.0, -20.0, 0.0], [-25.0, 0.0, 0.0], [-35.0, 20.0, 0.0]]
    rough = RoughPath(lhole8_m, bulge)
    assert len(shortcut(lhole8_m, path, rough, 1e9)) == 2
    assert len(shortcut(lhole8_m, path, rough)) == 2  # no limit by default
    # a zero limit: no jump but the path's own motions (each one step, whatever its deviation)
    assert [q.tolist() for q in shortcut(lhole8_m, path, rough, 0.0)] == path
    mid = shortcut(lhole8_m, path, rough, 5.0)
    assert 2 < len(mid) < len(path)

    for qa, qb in zip(mid[:-1], mid[1:]):
        if np.linalg.norm(qb - qa) > 1.0 + 1e-9:  # a jump, not one of the path's own motions
            # every point of the jump within the limit of the user's path (the rough path's
            # configurations are compared every 1.0: half of that can add)
            worst = max(
                _off_polyline(qa + t * (qb - qa), [(x, y) for x, y, _ in bulge]) for t in np.linspace(0.0, 1.0, 41)
            )
            assert worst <= 5.0 + 0.5


def test_a_loop_held_beyond_the_limit_is_cut_by_a_jump_no_farther_than_its_ends(lhole8_m: World) -> None:
    # the user went straight up x = -35; the path runs 3 beside it (beyond the limit of 1, as where a wall
    # holds the part off the user's path) and doubles back on itself: up to y = 4, back to -4, up again
    rough = RoughPath(lhole8_m, [[-35.0, -12.0 + i, 0.0] for i in range(25)])
    path = _legs([-32.0, -10.0, 0.0], [-32.0, 4.0, 0.0], [-32.0, -4.0, 0.0], [-32.0, 10.0, 0.0], n=8)
    assert lhole8_m.check_path(path).valid
    out = shortcut(lhole8_m, path, rough, 1.0, slack=0.1)
    assert lhole8_m.check_path(out).valid
    ys = [float(q[1]) for q in out]
    assert ys == sorted(ys), ys  # the loop is gone: the part only goes up
    # by the other model: no kept point farther from the user's line than the path's 3 (every corner at
    # yaw 0, against the closest placement of the L on x = -35)
    dense = _along(np.asarray(out, dtype=float), 0.05)
    line = [_model_corners_2d((-35.0, y, 0.0)) for y in np.linspace(-12.0, 12.0, 241)]
    assert max(min(_corner_gap(_model_corners_2d(q), c) for c in line) for q in dense) <= 3.0 + 0.05
    # without a slack nothing bounds a jump by the piece it replaces: the limit alone holds, and so does the loop
    assert [q.tolist() for q in shortcut(lhole8_m, path, rough, 1.0)] == path


def test_the_deviation_of_a_turn_is_the_farthest_corner_displacement(lhole8_m: World) -> None:
    r = [-30.0, 0.0, 0.0]
    rough = RoughPath(lhole8_m, [r])
    for yaw in (0.3, -1.2):
        q = [-30.0, 0.0, yaw]
        dev = rough.deviation([q])
        assert dev["max"] == pytest.approx(_corner_gap(_model_corners_2d(q), _model_corners_2d(r)), abs=1e-9)
        assert dev["mean"] == pytest.approx(dev["max"])
        assert dev["origin_max"] == pytest.approx(0.0, abs=1e-12)  # the origin did not move
    # across the +-pi wrap the turn is the short one: at most its ends' 0.14 rad, never half a turn
    rough_pi = RoughPath(lhole8_m, [[-30.0, 0.0, math.pi]])
    end = _corner_gap(_model_corners_2d([-30.0, 0.0, 3.0]), _model_corners_2d([-30.0, 0.0, math.pi]))
    assert rough_pi.deviation([[-30.0, 0.0, 3.0], [-30.0, 0.0, -3.0]])["max"] == pytest.approx(end, abs=1e-9)


def test_the_deviation_is_measured_every_step_of_part_travel(lhole8_m: World) -> None:
    rough = RoughPath(lhole8_m, [[-30.0, 0.0, 0.0]])
    # a slide of 2 along y, looked at every 1.0: displacements 0, 1 and 2 of every corner and the origin
    dev = rough.deviation([[-30.0, 0.0, 0.0], [-30.0, 2.0, 0.0]])
    assert dev == pytest.approx({"mean": 1.0, "max": 2.0, "origin_mean": 1.0, "origin_max": 2.0}, abs=1e-9)
    assert rough.deviation([[-30.0, 0.0, 0.0], [-30.0, 2.0, 0.0]], origin=False) == pytest.approx(
        {"mean": 1.0, "max": 2.0}, abs=1e-9
    )
    # sliding past it from y = -2 to 2 in two motions: 2, 1, 0, 1, 2 off (mean 6 / 5); the origin's mean is
    # over its travel, that of |y| from -2 to 2, 1
    past = [[-30.0, -2.0, 0.0], [-30.0, 1.0, 0.0], [-30.0, 2.0, 0.0]]
    assert rough.deviation(past) == pytest.approx({"mean": 1.2, "max": 2.0, "origin_mean": 1.0, "origin_max": 2.0})
    # a finer step sees more of it: 2, 1.5, ... 0, ... 2 (mean 10 / 9)
    fine = RoughPath(lhole8_m, [[-30.0, 0.0, 0.0]], step=0.5).deviation(past)
    assert fine["mean"] == pytest.approx(10.0 / 9.0) and fine["max"] == pytest.approx(2.0)
    # the rough path is densified too: 3 off the middle of a 10-long rough segment, and of a second one
    line = [[-30.0, 0.0, 0.0], [-30.0, 10.0, 0.0], [-30.0, 30.0, 0.0]]
    for y in (5.0, 20.0):
        assert deviation(lhole8_m, [[-27.0, y, 0.0]], line) == pytest.approx(
            {"mean": 3.0, "max": 3.0, "origin_mean": 3.0, "origin_max": 3.0}, abs=1e-9
        )
    # against the vertices alone the middle would be sqrt(9 + 25) off
    assert RoughPath(lhole8_m, line, step=40.0).deviation([[-27.0, 5.0, 0.0]])["max"] == pytest.approx(math.sqrt(34.0))
    # a turn is looked at along the way too: the part's corners move about in proportion to the angle
    swing = RoughPath(lhole8_m, [[-30.0, 0.0, 0.0]]).deviation([[-30.0, 0.0, -0.5], [-30.0, 0.0, 0.5]])
    assert swing["mean"] < 0.6 * swing["max"]


def test_every_corner_counts_in_the_deviation(lhole8_m: World) -> None:
    # turned about the point (13.5, -2) of the part's frame: the corners far from it move most, and
    # the farthest is the long arm's end at (-13.5, 2.25)
    r = np.array([-30.0, 0.0, 0.0])
    pivot = r[:2] + np.array([13.5, -2.0])
    for yaw in (0.4, -0.4):
        c, s_ = math.cos(yaw), math.sin(yaw)
        origin = pivot - np.array([[c, -s_], [s_, c]]) @ np.array([13.5, -2.0])
        q = [float(origin[0]), float(origin[1]), yaw]
        gaps = np.linalg.norm(_model_corners_2d(q) - _model_corners_2d(r), axis=1)
        assert np.allclose(np.vstack(l_part(0.0, 0.0, 0.0))[int(np.argmax(gaps))], [-13.5, 2.25])
        assert RoughPath(lhole8_m, [r]).deviation([q])["max"] == pytest.approx(float(gaps.max()), abs=1e-9)


def test_integer_configurations_are_measured_as_floats(lhole8_m: World) -> None:
    # a recording or scene file may hold whole numbers: yaw 3 to -3 is the short turn through pi,
    # where the L is half a turn from yaw 0 and its far corner up to 2 x 17.26 away
    rough = RoughPath(lhole8_m, [[-30, 0, 0]])
    # (looked at every 1.0 of travel, the turn comes within 0.03 rad of pi: more than at its ends, yaw +-3)
    turn = rough.deviation([[-30, 0, 3], [-30, 0, -3]])["max"]
    r = lhole8_m.part_radius
    assert 2.0 * r * math.sin(1.5) + 0.05 < turn <= 2.0 * r + 1e-9
    path = [[-40, 15 - i, 0] for i in range(5)]
    for out in (shortcut(lhole8_m, path), smooth_within(lhole8_m, path, rough, limit=math.inf)):
        assert [q.tolist() for q in out] == [path[0], path[-1]]
        assert all(q.dtype == np.float64 for q in out)


def test_no_path_or_no_rough_path_has_no_deviation(lhole8_m: World) -> None:
    assert RoughPath(lhole8_m, []).deviation([[-30.0, 0.0, 0.0]]) == NO_DEVIATION
    assert RoughPath(lhole8_m, [[-30.0, 0.0, 0.0]]).deviation([]) == NO_DEVIATION
    assert RoughPath(lhole8_m, []).deviation([[-30.0, 0.0, 0.0]], origin=False) == {"mean": 0.0, "max": 0.0}


def test_the_deviation_in_3d_is_the_farthest_corner_displacement(lhole3d: World) -> None:
    r = [-30.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    rough = RoughPath(lhole3d, [r])
    slide = rough.deviation([r, [-30.0, 0.0, 2.0, 0.0, 0.0, 0.0, 1.0]])  # 2 along z
    assert slide == pytest.approx({"mean": 1.0, "max": 2.0, "origin_mean": 1.0, "origin_max": 2.0}, abs=1e-9)
    # past it from z = -2 to 2 in two motions: 2, 1, 0, 1, 2 off; every 0.5: mean 10 / 9; the origin's over its
    # travel, 1
    past = [[-30.0, 0.0, z, 0.0, 0.0, 0.0, 1.0] for z in (-2.0, 1.0, 2.0)]
    assert rough.deviation(past) == pytest.approx({"mean": 1.2, "max": 2.0, "origin_mean": 1.0, "origin_max": 2.0})
    fine = RoughPath(lhole3d, [r], step=0.5).deviation(past)
    assert fine["mean"] == pytest.approx(10.0 / 9.0) and fine["max"] == pytest.approx(2.0)
    s, c = math.sin(0.2), math.cos(0.2)  # a 0.4 rad turn about x, then one about z
    for quat in ([s, 0.0, 0.0, c], [0.0, 0.0, s, c]):
        q = [-30.0, 0.0, 0.0, *quat]
        dev = rough.deviation([q])
        assert dev["max"] == pytest.approx(_corner_gap(_model_corners_3d(q), _model_corners_3d(r)), abs=1e-9)
        assert dev["origin_max"] == pytest.approx(0.0, abs=1e-12)


def test_smoothing_shortcuts_window_by_window(lhole8_m: World) -> None:
    path = [[-40.0, 15.0 - i, 0.0] for i in range(15)]  # free: each window collapses to its ends
    rough = RoughPath(lhole8_m, path)
    out = smooth_within(lhole8_m, path, rough, limit=math.inf, window=4)
    assert [q.tolist() for q in out] == [path[i] for i in (0, 4, 8, 12, 14)]
    assert [q.tolist() for q in smooth_within(lhole8_m, path, rough, limit=math.inf)] == [path[0], path[12], path[14]]
    assert [q.tolist() for q in smooth_within(lhole8_m, path[:3], rough, limit=math.inf)] == [path[0], path[2]]
    assert [q.tolist() for q in smooth_within(lhole8_m, path[:2], rough, limit=math.inf)] == path[:2]
    # a last window of one motion still reaches the goal
    assert [q.tolist() for q in smooth_within(lhole8_m, path[:14], rough, limit=math.inf, window=4)] == [
        path[i] for i in (0, 4, 8, 12, 13)
    ]
    # the path itself as the user's: a zero limit still takes the jumps along it
    assert len(shortcut(lhole8_m, path, rough, 0.0)) == 2
    # each window keeps within the limit of the user's path: with the user 10 off, nothing is cut
    away = RoughPath(lhole8_m, [[-30.0, 15.0 - i, 0.0] for i in range(15)])
    assert [q.tolist() for q in smooth_within(lhole8_m, path, away, limit=9.0, window=4)] == path


@pytest.mark.parametrize("at", [20, 13, 27])
def test_a_detour_beyond_the_limit_is_cut_wherever_it_lies(lhole8_m: World, at: int) -> None:
    # the user's U in free space, connected along it with one vertex 8 up: at a window's end (20), or
    # where the halving of the jumps does not land; a path within the limit exists (the U itself)
    u = [(-35.0, -10.0), (-35.0, 0.0), (-25.0, 0.0), (-25.0, -10.0)]
    rough = [(x, y, 0.0) for (x, y) in np.vstack([np.linspace(a, b, 11) for a, b in zip(u[:-1], u[1:])])]
    rough = [q for k, q in enumerate(rough) if k == 0 or not np.allclose(q, rough[k - 1])]
    assert lhole8_m.check_path(rough).valid
    path = [*rough[:at], (rough[at][0], rough[at][1] + 8.0, 0.0), *rough[at + 1 :]]
    assert lhole8_m.check_path(path).valid
    rp = RoughPath(lhole8_m, rough)
    out = smooth_within(lhole8_m, path, rp, limit=1.0, window=20, slack=0.5)
    assert lhole8_m.check_path(out).valid
    assert rp.deviation(out)["max"] <= 1.0 + 1e-6, rp.deviation(out)
    # by the other model: every corner of every kept vertex within the limit of the closest rough placement
    dense = [np.vstack(l_part(*q)) for q in rp_dense(rough)]
    for q in out:
        c = np.vstack(l_part(float(q[0]), float(q[1]), float(q[2])))
        assert min(_corner_gap(c, d) for d in dense) <= 1.0 + 1e-6


def test_the_reported_origin_distance_is_to_the_users_polyline_not_to_its_samples(lhole8_m: World) -> None:
    # a straight rough path 10 long, densified every 1.0 of travel: a point on the line halfway between two
    # samples is 0 from it (it read up to 0.5 against the samples), one 0.3 across it 0.3 (it read 0.58)
    rough = RoughPath(lhole8_m, [(-30.0, 20.0, 0.0), (-20.0, 20.0, 0.0)])
    rng = np.random.default_rng(4)
    x = rng.uniform(-30.0, -20.0, 50)
    across = rng.uniform(-2.0, 2.0, 50)
    q = np.column_stack([x, 20.0 + across, np.zeros(50)])
    assert np.allclose(rough.polyline_distances(q), np.abs(across), atol=1e-9)
    beyond = np.array([[-17.0, 24.0, 0.0]])  # past the end: to the end point, 5 away
    assert rough.polyline_distances(beyond)[0] == pytest.approx(5.0)
    # the smoothing's quick measure, to the samples, is never below it and at most half a step above
    quick = rough.origin_distances(q)
    assert np.all(quick >= np.abs(across) - 1e-9) and np.all(quick <= np.hypot(across, 0.5) + 1e-9)
    on_line = [(-29.5, 20.0, 0.0), (-20.5, 20.0, 0.0)]
    assert rough.deviation(on_line)["origin_max"] == pytest.approx(0.0, abs=1e-9)


def test_the_reported_origin_mean_is_over_the_origins_travel_not_over_turns_in_place(lhole8_m: World) -> None:
    # along the user's line 10, then 2 up off its end, then a turn in place of 3 rad there (about 52 of
    # part travel at the L's rim, none of the origin's): over the origin's travel the mean distance is
    # (10 x 0 + 2 x 1) / 12 and the turn adds nothing; counted per configuration it read near 2
    rough = RoughPath(lhole8_m, [(-30.0, 20.0, 0.0), (-20.0, 20.0, 0.0)])
    path = [(-30.0, 20.0, 0.0), (-20.0, 20.0, 0.0), (-20.0, 22.0, 0.0), (-20.0, 22.0, 3.0)]
    dev = rough.deviation(path)
    assert dev["origin_mean"] == pytest.approx(2.0 / 12.0, abs=1e-6)
    assert dev["origin_max"] == pytest.approx(2.0)
    # the same path without the turn: the same mean
    assert rough.deviation(path[:3])["origin_mean"] == pytest.approx(dev["origin_mean"], abs=1e-9)


def test_the_pipelines_shortcuts_follow_a_users_curve(lhole8_m: World) -> None:
    """A user's arc in free space, the path along it: the pipeline's slack keeps every chord close to the arc.

    The shortcuts straighten the path; the slack is how much farther from the user a jump may go than the
    piece it replaces. Measured against the true arc (not the rough path the smoothing measures), every
    point of the smoothed path lies within 0.15 of it, while the path keeps a third of its vertices at most.
    With the old slack of 0.5 the chords of this arc strayed 0.38 from it (4 vertices kept; 0.1 keeps 11).
    """
    from planner.pipeline import PipelineParams

    slack = PipelineParams().smoothing_slack
    assert slack is not None
    centre, radius = np.array([-30.0, -20.0]), 20.0
    # vertices 0.26 apart, one window (the measure is to the rough path's points: far sparser ones cannot be
    # cut within a small slack, and a window of 20 such would cut no chord the slack matters for)
    angles = np.linspace(math.radians(60.0), math.radians(120.0), 81)
    path = [(float(centre[0] + radius * math.cos(a)), float(centre[1] + radius * math.sin(a)), 0.0) for a in angles]
    assert path_penetration([list(q) for q in path], 8.0) < -1.0  # free by the model, all along
    out = np.asarray(smooth_within(lhole8_m, path, RoughPath(lhole8_m, path), limit=3.0, window=100, slack=slack))
    assert len(out) <= len(path) // 3
    assert path_penetration([list(q) for q in out], 8.0) < -1.0
    dense = _along(out, 0.05)
    off = np.abs(np.linalg.norm(dense[:, :2] - centre, axis=1) - radius)
    assert off.max() <= 0.15, off.max()


def rp_dense(rough: Sequence[Sequence[float]], step: float = 0.05) -> list[tuple[float, float, float]]:
    """The rough polyline every ``step``, for the independent corner check."""
    out = [tuple(rough[0])]
    for a, b in zip(rough[:-1], rough[1:]):
        n = max(1, math.ceil(math.dist(a[:2], b[:2]) / step))
        out.extend(tuple(float(u + (v - u) * i / n) for u, v in zip(a, b)) for i in range(1, n + 1))
    return out  # type: ignore[return-value]


@pytest.mark.parametrize("few", [0, 32])
def test_the_corner_measure_of_a_mesh_part_is_that_of_all_its_points(monkeypatch: pytest.MonkeyPatch, few: int) -> None:
    # the L as a decomposed mesh: the measure runs over its hull's corners only, and must equal the
    # brute force over every point of every piece, the worst point per rough placement, then the closest;
    # with few = 0 the L's 10 hull corners count as many: the rough placements are pruned (k-d tree)
    monkeypatch.setattr(smoothing, "FEW_CORNERS", few)
    scene = load_scene("scenes/lhole3d_mesh.toml")
    rng = np.random.default_rng(2)
    rough = [normalize_config("se3", [x, 2.0 * math.sin(x / 7.0), 0.0, 0.1 * x, 0.0, 0.0, 1.0]) for x in range(-25, 26)]
    near = np.array([normalize_config("se3", q + rng.normal(scale=(2, 2, 2, 0.3, 0.3, 0.3, 0.3))) for q in rough[::2]])
    with World(scene) as world:
        every = scene.part.points()
        assert len(part_corners(world)) < len(np.unique(np.round(every, 9), axis=0))
        rp = RoughPath(world, rough, step=40.0)  # rough placements at its own vertices only
        got = rp.corner_distances(near)
        capped = {cap: rp.corner_capped(near, cap) for cap in (2.0, 5.0, 9.0, 16.0)}
    mine = place_points("se3", near, every)  # N x P x 3
    theirs = place_points("se3", np.asarray(rough), every)  # R x P x 3
    gap = np.linalg.norm(mine[:, None, :, :] - theirs[None, :, :, :], axis=3).max(axis=2).min(axis=1)
    assert np.allclose(got, gap, atol=1e-9)
    for cap, got_capped in capped.items():  # the capped query agrees with the brute force: the measure, or none
        ok = gap <= cap
        assert np.array_equal(np.isfinite(got_capped), ok), cap
        assert np.allclose(got_capped[ok], gap[ok], atol=1e-9) and np.isinf(got_capped[~ok]).all(), cap
    assert 0 < (gap <= 9.0).sum() < len(near)  # the caps split the configurations


@pytest.mark.parametrize("per_round", [1, smoothing.REFINE_ROUND])
def test_the_corner_measure_of_a_part_of_many_corners_is_that_of_all_its_points(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, per_round: int
) -> None:
    # an ellipsoid of 162 hull corners, far above FEW_CORNERS and BOUND_CORNERS: the rough placements are
    # pruned by the probe corners, the pairs by the bound corners, and only the rest measured in full, in
    # rounds (one pair per configuration a round: several rounds); the answers must be the brute force's
    # over every vertex, for the plain and the capped query
    import trimesh

    monkeypatch.setattr(smoothing, "REFINE_ROUND", per_round)
    ball = trimesh.creation.icosphere(subdivisions=2)
    ball.apply_scale((6.0, 2.0, 1.0))
    ball.export(tmp_path / "egg.obj")
    (tmp_path / "egg.toml").write_text(
        'name = "egg"\nspace = "se3"\nstart = [-25.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]\n'
        "goal = [25.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]\n"
        "[bounds]\nlow = [-45.0, -30.0, -30.0]\nhigh = [45.0, 30.0, 30.0]\n"
        '[part]\nname = "egg"\n[[part.shapes]]\nmesh = "egg.obj"\n'
        '[[obstacles]]\nname = "post"\n[[obstacles.shapes]]\nbox = [1.0, 1.0, 1.0]\nposition = [0.0, 20.0, 0.0]\n'
    )
    scene = load_scene(tmp_path / "egg.toml")
    rng = np.random.default_rng(5)
    rough = [
        normalize_config("se3", [x, 2.0 * math.sin(x / 7.0), 0.0, 0.1 * x, 0.05 * x, 0.0, 1.0]) for x in range(-25, 26)
    ]
    near = np.array([normalize_config("se3", q + rng.normal(scale=(1, 1, 1, 0.2, 0.2, 0.2, 0.2))) for q in rough])
    with World(scene) as world:
        assert len(part_corners(world)) > 4 * smoothing.BOUND_CORNERS > smoothing.FEW_CORNERS
        rp = RoughPath(world, rough, step=40.0)
        got = rp.corner_distances(near)
        capped = {cap: rp.corner_capped(near, cap) for cap in (1.0, 2.0, 3.0, 5.0)}
    every = np.asarray(ball.vertices)
    mine = place_points("se3", near, every)
    theirs = place_points("se3", np.asarray(rough), every)
    gap = np.linalg.norm(mine[:, None, :, :] - theirs[None, :, :, :], axis=3).max(axis=2).min(axis=1)
    assert np.allclose(got, gap, atol=1e-9)
    for cap, got_capped in capped.items():
        ok = gap <= cap
        assert np.array_equal(np.isfinite(got_capped), ok), cap
        assert np.allclose(got_capped[ok], gap[ok], atol=1e-9), cap
    assert 0 < (gap <= 3.0).sum() < len(near)  # the caps split the configurations


#: The user's way in free space left of the wall: straight along y = 0.
STRAIGHT = [(x, 0.0, 0.0) for x in np.linspace(-40.0, -22.0, 19)]


@pytest.mark.parametrize("slack", [math.inf, 1.0])
@pytest.mark.parametrize(
    ("path", "kept"),
    [
        ([(-40.0, 0.0, 0.0), (-31.0, 8.0, 0.0), (-22.0, 0.0, 0.0)], [0, 2]),  # the only inner vertex
        ([(-40.0, 0.0, 0.0), (-31.0, 4.5, 0.0), (-22.0, 0.0, 0.0)], [0, 2]),  # just beyond
        ([(-40.0, 0.0, 0.0), (-34.0, 8.0, 0.0), (-28.0, 0.0, 0.0), (-22.0, 0.0, 0.0)], [0, 2, 3]),  # the first
        ([(-40.0, 0.0, 0.0), (-31.0, 0.0, 0.0), (-25.0, 8.0, 0.0), (-22.0, 0.0, 0.0)], [0, 1, 3]),  # the last
        (  # a run of two
            [
                (-40.0, 0.0, 0.0),
                (-37.0, 0.0, 0.0),
                (-34.0, 8.0, 0.0),
                (-30.0, 8.0, 0.0),
                (-27.0, 0.0, 0.0),
                (-22.0, 0.0, 0.0),
            ],
            [0, 1, 4, 5],
        ),  # fmt: skip
    ],
    ids=["only", "just beyond", "first", "last", "run"],
)
def test_vertices_beyond_the_limit_are_cut_by_a_valid_jump_within_it(
    lhole8_m: World, path: list[tuple[float, float, float]], kept: list[int], slack: float
) -> None:
    from planner.smoothing import cut_beyond

    # by the model: 8 (4.5) off the user's line is beyond the limit of 4 for every corner, the rest on it
    assert penetration(path[0], 8.0) < 0 and path_penetration([list(q) for q in path], 8.0) < 0
    out = cut_beyond(lhole8_m, path, RoughPath(lhole8_m, STRAIGHT), limit=4.0, slack=slack)
    assert [tuple(float(v) for v in q) for q in out] == [path[i] for i in kept]
    assert path_penetration([list(q) for q in out], 8.0) < 0


def test_a_path_within_the_limit_or_too_short_is_not_cut(lhole8_m: World) -> None:
    from planner.smoothing import cut_beyond

    rough = RoughPath(lhole8_m, STRAIGHT)
    near = [(-40.0, 0.0, 0.0), (-31.0, 3.0, 0.0), (-22.0, 0.0, 0.0)]  # 3 off: within 4
    assert [tuple(q) for q in cut_beyond(lhole8_m, near, rough, limit=4.0)] == near
    two = [(-40.0, 8.0, 0.0), (-22.0, 8.0, 0.0)]
    assert [tuple(q) for q in cut_beyond(lhole8_m, two, rough, limit=4.0)] == two


def _off_polyline(q: Sequence[float] | np.ndarray, corners: Sequence[tuple[float, float]]) -> float:
    """The distance of ``q``'s origin (x, y) to the polyline through ``corners``, by plain point-to-segment geometry."""
    pt, best = np.asarray(q[:2], dtype=float), math.inf
    for a, b in zip(np.asarray(corners[:-1], dtype=float), np.asarray(corners[1:], dtype=float)):
        t = float(np.clip((pt - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))
        best = min(best, float(np.linalg.norm(pt - (a + t * (b - a)))))
    return best


def test_a_peak_inside_a_run_no_jump_cuts_is_cut_from_within_the_run(lhole8_m: World) -> None:
    from planner.smoothing import cut_beyond

    # the user went up x = -28, across y = 0 and down x = -21; the path runs 3 outside that U (beyond the
    # limit of 1), with one vertex up at y = 8 on top: no jump within the limit replaces the run (straight
    # across below the U's top it is 3.5 off), but the peak's two neighbours, both 3 off, see each other
    u = [(-28.0, -10.0), (-28.0, 0.0), (-21.0, 0.0), (-21.0, -10.0)]
    rough = RoughPath(
        lhole8_m, [[x, y, 0.0] for x, y in np.vstack([np.linspace(a, b, 21) for a, b in zip(u[:-1], u[1:])])]
    )
    left = _legs([-28.0, -10.0, 0.0], [-28.0, -4.0, 0.0], [-31.0, -2.0, 0.0], [-31.0, 3.0, 0.0], [-26.0, 3.0, 0.0], n=4)
    right = _legs(
        [-23.0, 3.0, 0.0], [-18.0, 3.0, 0.0], [-18.0, -2.0, 0.0], [-21.0, -4.0, 0.0], [-21.0, -10.0, 0.0], n=4
    )
    path = [*left, [-24.5, 8.0, 0.0], *right]
    assert lhole8_m.check_path(path).valid
    out = cut_beyond(lhole8_m, path, rough, limit=1.0, slack=0.1)
    assert lhole8_m.check_path(out).valid

    dense = _along(np.asarray(out, dtype=float), 0.05)
    assert max(float(q[1]) for q in dense) <= 3.0 + 1e-9  # the peak is gone
    # and nothing went farther than the path's own corners outside the U's (3 across and 3 up from them)
    assert max(_off_polyline(q, u) for q in dense) <= 3.0 * math.sqrt(2.0) + 1e-6
    # the vertices within the limit stay (the legs on the U), and so does the run's way round the U's top
    kept = [tuple(float(v) for v in q) for q in out]
    assert all(tuple(q) in kept for q in path if _off_polyline(q, u) <= 1.0)
    assert any(y == 3.0 and x < -24.5 for x, y, _ in kept) and any(y == 3.0 and x > -24.5 for x, y, _ in kept)


def test_a_peak_next_to_a_runs_first_vertex_is_cut_by_the_one_jump_that_keeps_to_the_users_corner(
    lhole8_m: World,
) -> None:
    from planner.smoothing import cut_beyond

    # the user went up x = -35 and turned right along y = 0; the path keeps its origin on the user's way but
    # turns the part 0.5 (beyond the limit of 1 by the corners) from A on, with one vertex P 3 off between A
    # and the user's corner B. Every jump from A past B cuts the corner, off the user's way where the piece
    # is on it; A to B is the one jump that removes P
    rough = RoughPath(
        lhole8_m,
        [[-35.0, y, 0.0] for y in np.arange(-12.0, 0.0, 0.5)] + [[x, 0.0, 0.0] for x in np.arange(-35.0, -20.0, 0.5)],
    )
    a, peak, b = (-35.0, -3.0, 0.5), (-32.0, -1.5, 0.5), (-35.0, 0.0, 0.5)
    path = [
        (-35.0, -10.0, 0.0), (-35.0, -6.0, 0.0), a, peak, b,
        *((x, 0.0, 0.5) for x in (-34.0, -33.0, -32.0, -31.0, -30.0, -29.0)), (-27.0, 0.0, 0.0), (-22.0, 0.0, 0.0),
    ]  # fmt: skip
    assert lhole8_m.check_path(path).valid
    corner = rough.corner_distances(np.asarray(path, dtype=float))
    assert corner[1] <= 1.0 < min(corner[2:11]) and corner[11] <= 1.0  # the run: A up to the last turned vertex
    out = [tuple(float(v) for v in q) for q in cut_beyond(lhole8_m, path, rough, limit=1.0, slack=0.1)]
    assert peak not in out and a in out and b in out, out
    assert lhole8_m.check_path(out).valid

    dense = _along(np.asarray(out, dtype=float), 0.05)
    way = [(-35.0, -12.0), (-35.0, 0.0), (-20.5, 0.0)]
    assert max(_off_polyline(q, way) for q in dense) <= 1e-9  # nothing left the user's way


def test_a_jump_over_a_vertex_within_the_limit_keeps_to_the_limit_though_its_ends_are_beyond(lhole8_m: World) -> None:
    from planner.smoothing import cut_beyond

    # the user went up x = -30 and right along y = 0; the path rounds the corner outside it (R1, R2, R3, up
    # to 1.47 off: a run beyond the limit of 1), comes back within it at M (0.98), strays again at C1 (1.04)
    # and comes back at D. A jump from R3 to C1 has both ends beyond the limit, but it would take away M, the
    # vertex the jump M to D that cuts C1 starts from (found by a review: it did)
    way = [(-30.0, -12.0), (-30.0, 0.0), (-20.0, 0.0)]
    rough = RoughPath(
        lhole8_m,
        [[-30.0, y, 0.0] for y in np.arange(-12.0, 0.0, 0.1)] + [[x, 0.0, 0.0] for x in np.arange(-30.0, -20.0, 0.1)],
    )
    r2, m, c1 = (-31.04, 1.04, 0.0), (-26.0, 0.98, 0.0), (-24.0, 1.04, 0.0)
    path = [
        (-30.0, -10.0, 0.0),
        (-30.0, -6.0, 0.0),
        (-31.04, -3.0, 0.0),
        r2,
        (-28.0, 1.04, 0.0),
        m,
        c1,
        (-22.0, 0.5, 0.0),
        (-21.0, 0.0, 0.0),
    ]
    assert lhole8_m.check_path(path).valid
    assert [_off_polyline(q, way) > 1.0 for q in path] == [False, False, True, True, True, False, True, False, False]
    for out in (
        cut_beyond(lhole8_m, path, rough, limit=1.0, slack=0.1),
        smooth_within(lhole8_m, path, rough, limit=1.0, slack=0.1),
    ):
        kept = [tuple(float(v) for v in q) for q in out]
        assert m in kept and c1 not in kept and r2 not in kept, kept
        assert lhole8_m.check_path(out).valid
        # by plain geometry: from M on, the path keeps within the limit of the user's way
        after = out[kept.index(m) :]
        dense = _along(np.asarray(after, dtype=float), 0.05)
        assert max(_off_polyline(q, way) for q in dense) <= 1.0


def test_a_loop_that_dips_within_the_limit_between_two_runs_is_cut_once_no_run_can_be(lhole8_m: World) -> None:
    from planner.smoothing import cut_beyond

    # the user went up x = -35, right along y = 0 and down x = -30; the path keeps its origin on the user's
    # way, turned 0.5 (beyond the limit by the corners) from the first corner to the second, but it doubles
    # back at W, turned back to the user's heading (within the limit). Every jump from a vertex within the
    # limit cuts one of the user's corners, so no run is cut; A to D, both beyond, passes over W
    way = [(-35.0, -12.0), (-35.0, 0.0), (-30.0, 0.0), (-30.0, -12.0)]
    rough = RoughPath(
        lhole8_m, [[x, y, 0.0] for x, y in np.vstack([np.linspace(a, b, 25) for a, b in zip(way[:-1], way[1:])])]
    )
    a, d, w = (-35.0, 0.0, 0.5), (-30.0, 0.0, 0.5), (-34.0, 0.0, 0.0)
    path = [
        (-35.0, -10.0, 0.0),
        (-35.0, -3.0, 0.0),
        a,
        (-33.0, 0.0, 0.5),
        w,
        (-32.0, 0.0, 0.5),
        d,
        (-30.0, -3.0, 0.0),
        (-30.0, -10.0, 0.0),
    ]
    assert lhole8_m.check_path(path).valid
    corner = rough.corner_distances(np.asarray(path, dtype=float))
    assert [c > 1.0 for c in corner] == [False, False, True, True, False, True, True, False, False]
    for out in (
        cut_beyond(lhole8_m, path, rough, limit=1.0, slack=0.1),
        smooth_within(lhole8_m, path, rough, limit=1.0, slack=0.1),
    ):
        kept = [tuple(float(v) for v in q) for q in out]
        assert w not in kept and a in kept and d in kept, kept
        assert lhole8_m.check_path(out).valid
        dense = _along(np.asarray(out, dtype=float), 0.05)
        assert max(_off_polyline(q, way) for q in dense) <= 1e-9  # on the user's way all along, by plain geometry
        along = [float(q[0]) for q in dense if abs(float(q[1])) < 1e-9]
        assert along == sorted(along)  # and no longer doubling back along y = 0


@pytest.mark.parametrize("space", ["se2", "se3"])
def test_each_draw_turns_swing_is_the_farthest_a_point_at_the_radius_moves(space: str) -> None:
    from planner.smoothing import _draw_moves, draw_swings

    # points 3 from the origin all round it (in the plane for se2; on the axes and diagonals for se3), each
    # move of a vertex at the origin turned by the draw's turns without moving: the swing is how far the
    # farthest of them goes, 2 r sin(a / 2), which a point across the turn's axis reaches
    r = 3.0
    if space == "se2":
        pts = np.array([[math.cos(t), math.sin(t), 0.0] for t in np.linspace(0.0, 2 * math.pi, 72, endpoint=False)])
        q = np.zeros(3)
    else:
        dirs = [d for d in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(d)]
        pts = np.array(dirs) / np.linalg.norm(dirs, axis=1)[:, None]
        q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    moves = _draw_moves(space, q, q[: 2 if space == "se2" else 3])
    swings = draw_swings(space, r)
    turned = place_points(space, moves[: len(swings)], r * pts)  # the first fraction's moves, one per turn
    moved = np.linalg.norm(turned - place_points(space, q[None], r * pts), axis=-1).max(axis=1)
    assert np.allclose(moved, swings, atol=1e-9), (moved, swings)
    assert swings[0] == 0.0 and swings.max() == pytest.approx(2 * r * math.sin(0.2))  # no turn; the largest, 0.4


@pytest.mark.parametrize("space", ["se2", "se3"])
def test_a_vertex_is_drawn_part_of_the_way_to_the_user_and_turned_about_each_axis(space: str) -> None:
    from scipy.spatial.transform import Rotation

    from planner.smoothing import DRAW_FRACTIONS, DRAW_TURNS, _draw_moves

    rng = np.random.default_rng(9)
    if space == "se2":
        q, target = np.array([1.0, 2.0, 3.0]), np.array([4.0, -2.0])  # yaw 3: turns past pi wrap
    else:
        q = np.concatenate([[1.0, 2.0, 3.0], Rotation.random(random_state=rng).as_quat()])
        target = np.array([4.0, -2.0, 0.5])
    k = len(target)
    moves = _draw_moves(space, q, target)
    axes = [np.array([0.0, 0.0, 1.0])] if space == "se2" else [np.eye(3)[2], np.eye(3)[0], np.eye(3)[1]]
    expected = []
    for f in DRAW_FRACTIONS:
        for a in DRAW_TURNS:
            for axis in axes if a != 0.0 else axes[:1]:
                expected.append((*(q[:k] + f * (target - q[:k])), *(a * axis)))
    got = []
    for m in moves:
        if space == "se2":
            turn = (0.0, 0.0, math.remainder(float(m[2] - q[2]), 2 * math.pi))
            assert -math.pi <= m[2] < math.pi
        else:  # the turn in the world frame, by an independent rotation library
            turn = tuple((Rotation.from_quat(m[3:]) * Rotation.from_quat(q[3:]).inv()).as_rotvec())
        got.append((*m[:k], *turn))

    def rows(x: list[tuple[float, ...]]) -> list[list[float]]:
        return sorted((np.round(np.asarray(x), 6) + 0.0).tolist())  # + 0.0: no -0.0

    assert rows(got) == rows(expected)


def _user_corner_gap(q: Sequence[float], user: Sequence[Sequence[float]]) -> float:
    """The model's corner deviation of ``q``: its farthest corner from the closest placement of the user's way."""
    at = _model_corners_2d(q)
    way = np.asarray(user, dtype=np.float64)
    dense = [a + (b - a) * t for a, b in zip(way[:-1], way[1:]) for t in np.linspace(0.0, 1.0, 41)]
    return min(_corner_gap(at, _model_corners_2d(u)) for u in dense)


def test_the_draw_keeps_the_ends_and_draws_every_far_vertex_past_a_near_one(lhole8_m: World) -> None:
    from planner.smoothing import DRAW_FROM, towards_user

    # in free space left of the wall: the path's ends 2 off the user's line y = 0, a vertex 0.5 off (within
    # DRAW_FROM: left as it is), then one 3 off
    path = [(-40.0, 2.0, 0.0), (-37.0, 0.5, 0.0), (-31.0, 3.0, 0.0), (-22.0, 2.0, 0.0)]
    assert 0.5 <= DRAW_FROM < 2.0
    limit = 4.0
    out = towards_user(lhole8_m, path, RoughPath(lhole8_m, STRAIGHT), limit=limit, checks=5000)
    assert [tuple(out[i]) for i in (0, 1, 3)] == [path[i] for i in (0, 1, 3)]
    # the far vertex is drawn all the way onto the user's line, no farther than the limit by the corners
    assert out[2][0] == -31.0 and abs(out[2][1]) < 1e-9
    assert _user_corner_gap(out[2], STRAIGHT) <= limit + 1e-6
    assert path_penetration([list(q) for q in out], 8.0) < 0


@pytest.mark.parametrize("limit", [0.5, 4.0, 12.0])
@pytest.mark.parametrize("yaw", [0.0, 0.2, -0.3])
def test_a_free_vertex_is_drawn_onto_the_users_own_placement_whatever_the_limit(
    lhole8_m: World, limit: float, yaw: float
) -> None:
    from planner.smoothing import towards_user

    # in free space left of the wall the user went along y = 0 at yaw 0; the path's one inner vertex lies 3 off
    # that line, turned by ``yaw``. Moved onto the line and turned back by -yaw (one of the draw's moves), the
    # part is where the user had it, corner deviation 0: nothing is in the way, so that is the move a user
    # expects, however much more deviation the limit would allow
    path = [(-40.0, 0.0, 0.0), (-31.0, 3.0, yaw), (-22.0, 0.0, 0.0)]
    assert path_penetration([list(q) for q in path], 8.0) < -1.0
    assert _user_corner_gap(path[1], STRAIGHT) >= 3.0
    rough = RoughPath(lhole8_m, STRAIGHT)
    # the capped measure of the one vertex (the draw's): the plain one's (every pair) under a cap above it, none
    # under a cap below it
    one = np.asarray(path[1:2])
    gap = float(rough.corner_distances(one)[0])
    assert rough.corner_capped(one, gap + 1.0)[0] == pytest.approx(gap, abs=1e-9)
    assert np.isinf(rough.corner_capped(one, gap - 0.1)).all()
    out = towards_user(lhole8_m, path, rough, limit=limit, checks=5000)
    assert out[1][0] == -31.0 and abs(out[1][1]) < 1e-9 and abs(out[1][2]) < 1e-9, out[1]
    assert _user_corner_gap(out[1], STRAIGHT) < 1e-6  # the independent model: every corner on the user's
    assert path_penetration([list(q) for q in out], 8.0) < -1.0


def test_a_vertex_the_wall_keeps_from_the_user_at_every_turn_still_moves_part_of_the_way(lhole8_m: World) -> None:
    from planner.smoothing import DRAW_TURNS, towards_user

    # the user pushed the L's end 2 into wall_top's face (x = -3.5) along x = -15; the path's vertex is 6 short
    # of that, at x = -21, clear. At the user's x (and three quarters of the way) the end is in the wall at
    # every turn of the draw's: the vertex still moves half the way, then a quarter of what is left, turned
    # by none (the smallest corner deviation), however many full moves the limit allows were tried first
    user = [(-15.0, 10.0, 0.0), (-15.0, 20.0, 0.0)]
    path = [(-21.0, 10.0, 0.0), (-21.0, 15.0, 0.0), (-21.0, 20.0, 0.0)]
    assert path_penetration([list(q) for q in path], 8.0) < -1.0
    assert min(penetration([x, 15.0, a], 8.0) for x in (-15.0, -16.5) for a in DRAW_TURNS) > 0.25
    out = towards_user(lhole8_m, path, RoughPath(lhole8_m, user), limit=12.0, checks=5000)
    assert [tuple(out[i]) for i in (0, 2)] == [path[0], path[2]]
    assert out[1].tolist() == pytest.approx([-17.25, 15.0, 0.0], abs=1e-9)
    assert path_penetration([list(q) for q in out], 8.0, step=0.05) < 0  # clear by the model


@pytest.mark.parametrize(
    ("user_y", "path", "drawn"),
    [
        # the user pushed through wall_top at y = 11.5; the path goes through the hole at y = -4. Drawn up alone,
        # the vertex at x = 19.5 (or -17.5) would be clear of the wall but its motion from (to) its neighbour
        # in the hole would cut wall_top's corner: no vertex reaches the user's line (some move part of the way)
        (11.5, [(-25.0, 11.5, 0.0), (-17.5, -4.0, 0.1), (-13.0, -4.5, 0.1), (-6.0, -4.0, 0.0), (19.5, -4.0, 0.1), (25.0, 11.5, 0.0)], []),
        # at y = 13.5, the last two vertices, past the wall, are drawn up onto the user's line; the first, whose
        # motion on would cut the wall, is not (part of the way at most)
        (13.5, [(-25.0, 13.5, 0.0), (-21.5, -5.0, 0.1), (16.0, -3.5, 0.05), (20.0, -4.5, -0.05), (21.0, -3.5, 0.1), (25.0, 13.5, 0.0)], [3, 4]),
    ],
    ids=["blocked on either side", "past the wall"],
)  # fmt: skip
def test_a_vertex_is_drawn_only_where_its_motions_from_and_to_its_neighbours_are_clear(
    monkeypatch: pytest.MonkeyPatch,
    lhole8_m: World,
    user_y: float,
    path: list[tuple[float, float, float]],
    drawn: list[int],
) -> None:
    from planner.smoothing import towards_user

    monkeypatch.setattr(smoothing, "DRAW_SPLITS", 0)  # the vertices as they are (the split: the next test)
    assert path_penetration([list(q) for q in path], 8.0, step=0.05) < 0  # valid by the model
    user = [(-25.0, user_y, 0.0), (25.0, user_y, 0.0)]
    rough = RoughPath(lhole8_m, [(float(x), user_y, 0.0) for x in np.linspace(-25.0, 25.0, 51)])
    out = towards_user(lhole8_m, path, rough, limit=30.0, checks=20000)
    assert path_penetration([list(q) for q in out], 8.0, step=0.05) < 0
    assert [tuple(out[i]) for i in (0, -1)] == [path[0], path[-1]]
    for i, (q, was) in list(enumerate(zip(out, path)))[1:-1]:
        if i in drawn:
            assert abs(q[1] - user_y) < 1e-9 and abs(q[0] - was[0]) < 1.0, (i, q)
        else:  # where the model says it was drawn from the wall is clear, and not onto the user's line
            assert abs(q[1] - user_y) > 1.0 and abs(q[1] - user_y) <= abs(was[1] - user_y), (i, q)
    assert _user_corner_gap(path[1], user) > 15.0  # the vertices left were far from the user


def test_a_vertex_its_motions_pin_gets_a_vertex_halfway_along_each_and_the_path_comes_nearer(
    monkeypatch: pytest.MonkeyPatch, lhole8_m: World
) -> None:
    """The vertices through the hole that no draw can move (their motions cut wall_top's corner) are split.

    Halfway along a motion lies a valid configuration free to move where the
    whole motion was not; with a split round the path comes nearer the user,
    by the model clear, and never farther.
    """
    from planner.smoothing import towards_user

    user_y = 11.5
    path = [(-25.0, 11.5, 0.0), (-17.5, -4.0, 0.1), (-13.0, -4.5, 0.1), (-6.0, -4.0, 0.0), (19.5, -4.0, 0.1), (25.0, 11.5, 0.0)]  # fmt: skip
    rough = RoughPath(lhole8_m, [(float(x), user_y, 0.0) for x in np.linspace(-25.0, 25.0, 51)])
    out = {}
    for splits in (0, 2):
        monkeypatch.setattr(smoothing, "DRAW_SPLITS", splits)
        out[splits] = np.asarray(towards_user(lhole8_m, path, rough, limit=30.0, checks=20000))
        assert path_penetration([list(q) for q in out[splits]], 8.0, step=0.05) < 0  # clear by the model
        assert [tuple(out[splits][i]) for i in (0, -1)] == [path[0], path[-1]]
    assert len(out[0]) == len(path) < len(out[2])
    gap = {k: np.abs(v[1:-1, 1] - user_y) for k, v in out.items()}
    assert gap[2].min() < gap[0].min() - 1.0  # a new vertex reached nearer the user than any before
    # along the path (every 0.25 of the origin's travel), nearer the user on the whole
    along = {k: rough.origin_distances(_along(v, 0.25)).mean() for k, v in out.items()}
    assert along[2] < along[0] - 0.5, along


def test_a_motion_is_split_only_where_both_its_halves_pass_the_worlds_check(lhole5: World) -> None:
    """A half is sampled at other points than its whole: the draw splits a motion only where both halves pass.

    The motion from ``a`` to ``b`` turns the L's arm past wall_bottom's face. The
    world's check passes it (its samples step past the graze), while by the
    separating-axis model it goes 0.01 deep between them, within the check's
    documented slip (tolerance + resolution / 2), and its midpoint itself is
    in the wall. Split there, the path would fail its own dense check (as a
    wrong side of lhole r5 seed 27 did, and its whole smoothing was dropped).
    """
    from planner.smoothing import _split_at

    a, b, c = (12.1034, -9.9473, 1.4488), (12.1427, -9.9181, 1.3942), (12.2, -9.5, 1.39)
    assert lhole5.check_motion(a, b).valid and lhole5.check_motion(b, c).valid
    assert path_penetration([list(a), list(b)], 5.0, step=0.001) > 0.005  # it does graze, by the other model
    mid_ab, mid_bc = (np.asarray(interpolate("se2", *m, 0.5)) for m in ((a, b), (b, c)))
    assert not lhole5.check_motion(a, mid_ab).valid  # the half the whole's samples passed by
    cfgs = [np.asarray(q, dtype=np.float64) for q in (a, b, c)]
    out, again = _split_at(lhole5, cfgs, [False, False, False], [1])  # vertex 1 pinned: both motions asked
    assert [tuple(q) for q in out] == [a, b, tuple(mid_bc), c] and again == [False, True, True, True]
    assert all(lhole5.check_motion(p, q).valid for p, q in zip(out[:-1], out[1:]))


def _along(path: np.ndarray, step: float) -> np.ndarray:
    """A planar path's configurations about every ``step`` of its origin's travel (N x 3)."""
    pts = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        k = max(1, int(np.ceil(np.linalg.norm(b[:2] - a[:2]) / step)))
        pts += [a + (b - a) * t for t in np.arange(1, k + 1) / k]
    return np.asarray(pts)


def test_a_run_beyond_the_limit_is_not_cut_by_a_jump_through_the_wall(lhole8_m: World) -> None:
    from planner.smoothing import cut_beyond

    # the user pushed straight through wall_top at y = 12; the path goes down through the hole, 16 off the
    # user's line. The jump back onto the line, within the limit, would go through the wall: not taken
    path = [(-25.0, 12.0, 0.0), (-20.0, -4.0, 0.0), (20.0, -4.0, 0.0), (25.0, 12.0, 0.0)]
    assert path_penetration([list(q) for q in path], 8.0, step=0.05) < 0
    assert path_penetration([list(path[0]), list(path[-1])], 8.0) > 1.0
    rough = RoughPath(lhole8_m, [(float(x), 12.0, 0.0) for x in np.linspace(-25.0, 25.0, 51)])
    for slack in (math.inf, 1.0):
        out = cut_beyond(lhole8_m, path, rough, limit=10.0, slack=slack)
        assert [tuple(q) for q in out] == path


@pytest.mark.parametrize(
    ("before", "q", "after", "blocked"),
    [
        ((-25.0, 12.0, 0.0), (-20.0, 12.0, 0.0), (25.0, 12.0, 0.0), "on"),  # the motion on crosses wall_top
        ((25.0, 12.0, 0.0), (-20.0, 12.0, 0.0), (-25.0, 12.0, 0.0), "from"),  # the motion to it does
        ((-25.0, 12.0, 0.0), (-20.0, 12.0, 0.0), (-22.0, 14.0, 0.1), ""),
    ],
)
def test_a_move_is_between_its_neighbours_where_the_model_finds_it_and_both_motions_clear(
    lhole8_m: World, before: tuple[float, ...], q: tuple[float, ...], after: tuple[float, ...], blocked: str
) -> None:
    from planner.smoothing import valid_between

    # the neighbours and the move are clear by the model, the blocked motion goes through the wall by it
    assert max(penetration(x, 8.0) for x in (before, q, after)) < -1.0
    assert (path_penetration([list(before), list(q)], 8.0, step=0.05) > 1.0) == (blocked == "from")
    assert (path_penetration([list(q), list(after)], 8.0, step=0.05) > 1.0) == (blocked == "on")
    c0 = lhole8_m.collision_checks
    assert valid_between(lhole8_m, before, q, after) == (not blocked)
    spent = lhole8_m.collision_checks - c0
    # the motion on is checked first: where it is blocked, the motion from ``before`` costs nothing
    if blocked == "on":
        assert spent == 1 + lhole8_m.check_motion(q, after).checks


def test_a_vertex_the_draw_cannot_move_is_tried_in_one_pass_only(
    monkeypatch: pytest.MonkeyPatch, lhole5: World
) -> None:
    from planner.smoothing import _draw_moves, towards_user

    # the path goes straight through the r5 hole, the user 12 above it, through wall_top: by the model, every
    # move the draw has for each inner vertex (towards the user's line, turned) puts the arm in the wall
    path = [(-3.0, 0.0, 0.0), (-1.5, 0.0, 0.0), (0.0, 0.0, 0.0), (1.5, 0.0, 0.0), (3.0, 0.0, 0.0)]
    assert path_penetration([list(q) for q in path], 5.0, step=0.05) < 0
    user = [(float(x), 12.0, 0.0) for x in np.linspace(-25.0, 25.0, 51)]
    for q in path[1:-1]:
        moves = _draw_moves("se2", np.asarray(q), np.array([q[0], 12.0]))
        assert min(penetration(m, 5.0) for m in moves) > 0.1
    rough = RoughPath(lhole5, user)
    spent = []
    for passes in (1, 2):
        monkeypatch.setattr(smoothing, "DRAW_PASSES", passes)
        c0 = lhole5.collision_checks
        out = towards_user(lhole5, path, rough, limit=30.0, checks=20000)
        spent.append(lhole5.collision_checks - c0)
        assert [tuple(q) for q in out] == path
    # nothing moved in the first pass, so the second asks nothing: each move would be answered the same
    assert spent[0] > 3 * 4 and spent[1] == spent[0]


def test_a_vertex_moved_in_the_first_pass_is_drawn_on_from_there_in_the_second(
    monkeypatch: pytest.MonkeyPatch, lhole8_m: World
) -> None:
    from planner.smoothing import towards_user

    # the path goes through the r8 hole, the user above it, through wall_top at y = 11: the last inner vertex,
    # past the wall, is drawn up part of the way in the first pass, and on from there in the second
    path = [
        (-26.0, 11.0, 0.0), (-18.026, -3.746, -0.043), (11.212, -3.217, 0.136), (16.656, -1.319, 0.19), (26.0, 11.0, 0.0)
    ]  # fmt: skip
    assert path_penetration([list(q) for q in path], 8.0, step=0.05) < 0
    rough = RoughPath(lhole8_m, [(float(x), 11.0, 0.0) for x in np.linspace(-26.0, 26.0, 53)])
    drawn = {}
    monkeypatch.setattr(smoothing, "DRAW_SPLITS", 0)  # the vertices as they are
    for passes in (1, 2):
        monkeypatch.setattr(smoothing, "DRAW_PASSES", passes)
        drawn[passes] = towards_user(lhole8_m, path, rough, limit=30.0, checks=20000)
        assert path_penetration([list(q) for q in drawn[passes]], 8.0, step=0.05) < 0  # clear by the model
    assert path[3][1] < drawn[1][3][1] < drawn[2][3][1] <= 11.0

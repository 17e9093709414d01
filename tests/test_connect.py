"""Connecting two seeds: the straight motion, RRTConnect in the tubes around the user's path, the split
and the failure's nearest pair, each outcome checked against the independent model of the scenes."""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Iterator, Sequence

import numpy as np
import pybullet as p
import pytest

from planner.connect import ConnectParams, connect, nearest_pair, pairwise_distance, tube_centres
from planner.ompl_setup import OmplContext, seed_ompl
from sim import ParameterError, World, load_scene
from tests.geometry_model import l_part, path_penetration, penetration
from tests.test_pipeline import SLIP

#: Above the hole on either side of the wall: the straight motion between them cuts the wall.
LEFT, RIGHT = (-25.0, 15.0, 0.0), (25.0, 15.0, 0.0)


def _ctx_world(radius: float) -> Iterator[tuple[World, OmplContext]]:
    seed_ompl(1)
    w = World(load_scene("lhole", {"radius": radius}))
    cid = w.client
    with OmplContext(w) as ctx:
        yield w, ctx
    w.close()
    gc.collect()
    assert not p.isConnected(physicsClientId=cid)


@pytest.fixture(scope="module")
def open14() -> Iterator[tuple[World, OmplContext]]:
    """The radius-14 hole: the L passes it straight at y = -4.5, and RRTConnect finds a way in milliseconds."""
    yield from _ctx_world(14.0)


@pytest.fixture(scope="module")
def shut22() -> Iterator[tuple[World, OmplContext]]:
    """The radius-2.2 hole, which the L's 4.5 arms cannot pass."""
    yield from _ctx_world(2.2)


def _guide(*corners: Sequence[float], n: int = 20) -> np.ndarray:
    """A rough path along straight legs between the corners, ``n`` samples a leg."""
    out = [
        np.asarray(a) + (np.asarray(b) - np.asarray(a)) * i / n
        for a, b in zip(corners[:-1], corners[1:])
        for i in range(n)
    ]
    return np.asarray([*out, np.asarray(corners[-1])], dtype=np.float64)


def _off_polyline(q: Sequence[float], pts: np.ndarray) -> float:
    """Distance of the origin of ``q`` to the polyline of ``pts``'s origins (x, y)."""
    best = math.inf
    x = np.asarray(q[:2], dtype=float)
    for u, v in zip(pts[:-1, :2], pts[1:, :2]):
        d = v - u
        t = 0.0 if not d.any() else float(np.clip((x - u) @ d / (d @ d), 0.0, 1.0))
        best = min(best, float(np.linalg.norm(x - (u + t * d))))
    return best


def _side(q: Sequence[float]) -> int:
    """-1 when no corner of the L (the model's) is past the wall's +x face, +1 when none is before its -x face.

    The radius-2.2 hole is narrower than the L's arms: a corner may poke into it, but whatever the
    start side's tree reaches stays -1 and the goal side's +1 (the part is longer than the wall is thick).
    """
    xs = np.vstack(l_part(float(q[0]), float(q[1]), float(q[2])))[:, 0]
    return -1 if xs.max() < 3.5 else (1 if xs.min() > -3.5 else 0)


# -- parameters and the metric ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"time_limit": 0.0}, "connection time limits must be > 0, got 0.0 and 0.05"),
        ({"quick_time_limit": 0.0}, "connection time limits must be > 0, got 0.3 and 0.0"),
        ({"retries": -1}, "connection retries and escalations must be >= 0"),
        ({"escalations": -1}, "connection retries and escalations must be >= 0"),
        ({"tube": (0.0, 8.0)}, "connection tube radii must be > 0 and ascending, got (0.0, 8.0)"),
        ({"tube": (8.0, 3.0)}, "connection tube radii must be > 0 and ascending, got (8.0, 3.0)"),
    ],
)
def test_bad_connection_parameters_are_parameter_errors(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ParameterError) as err:
        ConnectParams(**kwargs)  # type: ignore[arg-type]
    assert str(err.value) == message


def test_the_smallest_allowed_connection_parameters_are_accepted() -> None:
    c = ConnectParams(time_limit=1e-6, quick_time_limit=1e-6, retries=0, escalations=0, tube=())
    assert c.retries == c.escalations == 0 and c.tube == ()
    assert ConnectParams(tube=(3.0, 3.0)).tube == (3.0, 3.0)


def test_tube_centres_follow_the_guide_at_most_the_spacing_apart() -> None:
    guide = np.array([[0.0, 0.0, 1.0], [10.0, 0.0, -2.0], [10.0, 3.0, 0.0]])
    c = tube_centres("se2", guide, 3.0)
    # 10 in 4 pieces of 2.5, then 3 in one: only the origins count, not the yaw
    assert c.tolist() == [[0.0, 0.0], [2.5, 0.0], [5.0, 0.0], [7.5, 0.0], [10.0, 0.0], [10.0, 3.0]]
    g3 = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 4.0, 1.0, 0.0, 0.0, 0.0]])
    assert tube_centres("se3", g3, 1.5).tolist() == [[0.0, 0.0, z] for z in (0.0, 4 / 3, 8 / 3, 4.0)]


def test_the_pair_distance_is_travel_plus_radius_times_turn() -> None:
    r = 5.0
    a = np.array([[0.0, 0.0, 3.0]])
    b = np.array([[3.0, 4.0, -3.0], [0.0, 0.0, 3.0]])
    # the turn from 3 to -3 is the short way round, 2 pi - 6
    assert pairwise_distance("se2", r, a, b)[0].tolist() == pytest.approx([5.0 + r * (2 * math.pi - 6.0), 0.0])
    s, c = math.sin(0.3), math.cos(0.3)
    q3 = np.array([[1.0, 2.0, 2.0, 0.0, 0.0, 0.0, 1.0]])
    turned = np.array(
        [[1.0, 2.0, 2.0, 0.0, 0.0, s, c], [1.0, 2.0, 2.0, -0.0, -0.0, -s, -c], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0]]
    )
    # a 0.6 rad turn either sign of the quaternion; 3 of travel and no turn
    assert pairwise_distance("se3", r, q3, turned)[0].tolist() == pytest.approx([r * 0.6, r * 0.6, 3.0])


def test_the_nearest_pair_of_small_trees_wraps_the_yaw() -> None:
    a = np.array([[0.0, 0.0, 3.1], [5.0, 0.0, 0.0], [0.0, 9.0, 0.0]])
    b = np.array([[0.0, 0.3, -3.1], [6.0, 2.0, 0.0]])
    # (0, 0, 3.1) and (0, 0.3, -3.1) are 0.3 + 5 x 0.083 apart across pi: nearer than 2.24 for the other pair
    assert nearest_pair("se2", 5.0, a, b) == (0, 0)
    assert nearest_pair("se2", 0.1, a, b) == (0, 0)
    assert nearest_pair("se2", 50.0, a, b) == (1, 1)


# -- connecting -------------------------------------------------------------------------------------


def test_a_valid_straight_motion_is_the_connection(open14: tuple[World, OmplContext]) -> None:
    world, ctx = open14
    a, b = (-25.0, -4.5, 0.0), (25.0, -4.5, 0.0)
    assert path_penetration([a, b], 14.0, step=0.25) < -1.0
    c = connect(ctx, 4, a, b, ConnectParams(), np.random.default_rng(0))
    assert c.success and c.straight and c.path == (a, b) and c.segment == 4
    assert (c.q_a, c.q_b) == (a, b) and c.attempts == 0 and c.num_nodes == 0 and c.tube is None


def test_rrtconnect_joins_the_two_sides_through_the_hole(open14: tuple[World, OmplContext]) -> None:
    world, ctx = open14
    assert penetration((0.0, 15.0, 0.0), 14.0) > 3.0  # the straight motion cuts the wall
    for keep in (True, False):
        c = connect(ctx, 0, LEFT, RIGHT, ConnectParams(time_limit=5.0, keep_trees=keep), np.random.default_rng(0))
        assert c.success and not c.straight and c.attempts >= 1 and c.num_nodes > 0
        assert c.path[0] == LEFT and c.path[-1] == RIGHT and len(c.path) >= 3
        assert world.check_path(list(c.path)).valid
        if keep:  # the independent model, sampled every 0.1 of part travel (a few seconds for it in Python)
            assert path_penetration(list(c.path), 14.0, step=0.1) <= SLIP
        assert bool(c.start_tree) == keep and bool(c.goal_tree) == keep
    # the trees are the tree edges: the start tree's grow from the start, the goal tree's from the goal
    c = connect(ctx, 0, LEFT, RIGHT, ConnectParams(time_limit=5.0), np.random.default_rng(0))
    assert any(LEFT in e for e in c.start_tree) and any(RIGHT in e for e in c.goal_tree)


def test_with_a_guide_the_connection_is_searched_in_the_users_tube(open14: tuple[World, OmplContext]) -> None:
    world, ctx = open14
    guide = _guide(LEFT, (-25.0, 0.0, 0.0), (25.0, 0.0, 0.0), RIGHT)
    params = ConnectParams(time_limit=5.0)
    c = connect(ctx, 0, LEFT, RIGHT, params, np.random.default_rng(0), guide=guide)
    assert c.success and c.tube == params.tube[0] and c.attempts == 1
    assert world.check_path(list(c.path)).valid
    radius = params.tube[0]
    # the search space is the tube's box: every vertex within it
    lo, hi = guide[:, :2].min(axis=0) - radius, guide[:, :2].max(axis=0) + radius
    for q in c.path:
        assert np.all(lo - 1e-9 <= np.asarray(q[:2])) and np.all(np.asarray(q[:2]) <= hi + 1e-9)
    # the goal tree's states, each asked of the validity checker, all lie in the tube itself
    assert c.goal_tree and all(_off_polyline(q, guide) <= radius + 1e-9 for e in c.goal_tree for q in e)
    assert ctx._tube is None  # lifted afterwards


@pytest.mark.xfail(
    reason="RRTConnect checks a start-tree extension with the motion validator alone (OMPL's growTree), and "
    "WorldMotionValidator does not apply the tube: the start tree is bounded only by the tube's box",
    strict=False,
)
def test_the_start_tree_keeps_to_the_users_tube_too(open14: tuple[World, OmplContext]) -> None:
    world, ctx = open14
    guide = _guide(LEFT, (-25.0, 0.0, 0.0), (25.0, 0.0, 0.0), RIGHT)
    c = connect(ctx, 0, LEFT, RIGHT, ConnectParams(time_limit=5.0), np.random.default_rng(0), guide=guide)
    assert c.success and c.tube == 3.0
    assert all(_off_polyline(q, guide) <= 3.0 + 1e-9 for e in c.start_tree for q in e)
    assert all(_off_polyline(q, guide) <= 3.0 + 1e-9 for q in c.path)


def test_a_blocked_pair_fails_with_a_nearest_pair_one_on_each_side(shut22: tuple[World, OmplContext]) -> None:
    world, ctx = shut22
    params = ConnectParams(time_limit=0.05, retries=0)
    c = connect(ctx, 2, LEFT, RIGHT, params, np.random.default_rng(0))
    assert not c.success and c.path == () and c.attempts == 1 and c.num_nodes > 0 and c.tube is None
    assert c.nearest_pair is not None
    qa, qb = c.nearest_pair
    for q in (qa, qb):
        assert world.is_valid(q) and penetration(q, 2.2) <= world.scene.tolerance + 1e-6
    assert (_side(qa), _side(qb)) == (-1, 1)  # the start tree's vertex on the start's side
    assert world.distance_bound(qa, qb) < world.distance_bound(LEFT, RIGHT)
    assert c.start_tree and c.goal_tree


def test_a_blocked_pair_with_a_guide_searches_each_tube_then_the_whole_scene(shut22: tuple[World, OmplContext]) -> None:
    world, ctx = shut22
    guide = _guide(LEFT, (-25.0, 0.0, 0.0), (25.0, 0.0, 0.0), RIGHT)
    base = ConnectParams(time_limit=0.1, retries=0)
    c = connect(ctx, 0, LEFT, RIGHT, base, np.random.default_rng(0), guide=guide)
    assert not c.success and c.attempts == len(base.tube) + 1
    assert c.nearest_pair is not None and (_side(c.nearest_pair[0]), _side(c.nearest_pair[1])) == (-1, 1)
    # near where the user was blocked (the guide's samples in the wall, about y = 0), not anywhere
    stuck = guide[[not world.is_valid(q) for q in guide]]
    assert len(stuck) > 0
    # each tree's vertices within the margin (the narrow tube's radius) of its closest approach, which
    # is no farther than its root, the seed
    for q, seed in zip(c.nearest_pair, (LEFT, RIGHT)):
        assert _off_polyline(q, stuck) <= _off_polyline(seed, stuck) + base.tube[0] + 1e-9
    only_tubes = connect(
        ctx,
        0,
        LEFT,
        RIGHT,
        ConnectParams(time_limit=0.1, retries=0, whole_scene=False),
        np.random.default_rng(0),
        guide=guide,
    )
    assert not only_tubes.success and only_tubes.attempts == len(base.tube)
    no_tubes = connect(
        ctx, 0, LEFT, RIGHT, ConnectParams(time_limit=0.1, retries=0, tube=()), np.random.default_rng(0), guide=guide
    )
    assert not no_tubes.success and no_tubes.attempts == 1
    # past the deadline one attempt is still made, and no more
    late = connect(ctx, 0, LEFT, RIGHT, base, np.random.default_rng(0), guide=guide, deadline=time.perf_counter() - 1.0)
    assert not late.success and late.attempts == 1
    assert ctx._tube is None


def test_a_failed_pair_is_split_at_its_retracted_midpoint(shut22: tuple[World, OmplContext]) -> None:
    world, ctx = shut22
    # one split: the midpoint (0, 15, 0) in the wall is retracted out to one side; the half on that
    # side joins (straight, or by one search), the other half cannot: two or three searches in all
    c = connect(ctx, 0, LEFT, RIGHT, ConnectParams(time_limit=0.05, retries=1), np.random.default_rng(0))
    assert not c.success and c.path == () and c.attempts in (2, 3)
    assert c.nearest_pair is not None and (_side(c.nearest_pair[0]), _side(c.nearest_pair[1])) == (-1, 1)
    # out of time: no split
    late = connect(
        ctx,
        0,
        LEFT,
        RIGHT,
        ConnectParams(time_limit=0.05, retries=1),
        np.random.default_rng(0),
        deadline=time.perf_counter() - 1.0,
    )
    assert not late.success and late.attempts == 1

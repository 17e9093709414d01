"""Connecting two seeds: the straight motion, RRTConnect in the tubes around the user's path, the split
and the failure's nearest pair, each outcome checked against the independent model of the scenes."""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import replace

import numpy as np
import pybullet as p
import pytest

import planner.connect as connect_module
from planner.connect import ConnectParams, connect, nearest_pair, pairwise_distance, pull_towards, tube_centres
from planner.ompl_setup import OmplContext, reseed_ompl, seed_ompl
from planner.retraction import Retraction, RetractionParams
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
        ({"time_limit": 0.0}, "connection time limits must be > 0, got 0.0 and 1.0"),
        ({"quick_time_limit": 0.0}, "connection time limits must be > 0, got 5.0 and 0.0"),
        ({"check_limit": 0}, "connection check limits must be >= 1, got 0 and 600"),
        ({"quick_check_limit": 0}, "connection check limits must be >= 1, got 4000 and 0"),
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
    c = ConnectParams(
        time_limit=1e-6, quick_time_limit=1e-6, check_limit=1, quick_check_limit=1, retries=0, escalations=0, tube=()
    )
    assert c.retries == c.escalations == 0 and c.tube == () and c.check_limit == c.quick_check_limit == 1
    assert ConnectParams(tube=(3.0, 3.0)).tube == (3.0, 3.0)
    assert ConnectParams(tube=(0.5, 8.0)).tube == (0.5, 8.0)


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
    # about x as about z: the quaternion's x is no part of the travel
    about_x = np.array([[1.0, 2.0, 2.0, s, 0.0, 0.0, c]])
    assert pairwise_distance("se3", r, q3, about_x)[0].tolist() == pytest.approx([r * 0.6])
    # the same rotation is 0 apart, also where the unit quaternion's dot with itself rounds above 1
    rng = np.random.default_rng(3)
    quats = rng.normal(size=(200, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    assert (np.sum(quats * quats, axis=1) > 1.0).any()
    qs = np.column_stack([np.zeros((200, 3)), quats])
    same = np.diagonal(pairwise_distance("se3", r, qs, qs))
    assert np.all(np.isfinite(same)) and same.max() < 1e-6


@pytest.mark.parametrize("space", ["se2", "se3"])
def test_the_nearest_pair_of_large_trees_that_differ_mostly_in_turn_is_exact(space: str) -> None:
    # positions within 0.1 of each other, orientations anywhere: the pair is found by its turn, which
    # only the orientation part of the k-d tree's embedding sees (and in 3D a quaternion of either sign)
    rng = np.random.default_rng(11)
    a_pos, b_pos = (
        rng.uniform(0.0, 0.1, size=(1100, 2 if space == "se2" else 3)),
        rng.uniform(0.0, 0.1, size=(1000, 2 if space == "se2" else 3)),
    )
    if space == "se2":
        a = np.column_stack([a_pos, rng.uniform(-math.pi, math.pi, 1100)])
        b = np.column_stack([b_pos, rng.uniform(-math.pi, math.pi, 1000)])
    else:
        qa_, qb_ = rng.normal(size=(1100, 4)), rng.normal(size=(1000, 4))
        qa_ = qa_ / np.linalg.norm(qa_, axis=1, keepdims=True)
        a = np.column_stack([a_pos, qa_ * np.sign(qa_[:, 3:])])  # qw >= 0
        # b's with qw <= 0 (one rotation, two signs): its near pairs are with the k-d tree's negated copies of a
        qb_ = qb_ / np.linalg.norm(qb_, axis=1, keepdims=True)
        b = np.column_stack([b_pos, qb_ * -np.sign(qb_[:, 3:])])
    i, j = nearest_pair(space, 5.0, a, b)
    brute = min(float(pairwise_distance(space, 5.0, a[k : k + 200], b).min()) for k in range(0, len(a), 200))
    assert float(pairwise_distance(space, 5.0, a[i : i + 1], b[j : j + 1])[0, 0]) == pytest.approx(brute, abs=1e-12)


def test_the_vertices_near_the_blocked_place_are_within_the_margin_of_each_trees_closest() -> None:
    centres = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    pa = np.array([[0.0, 3.0, 0.0], [1.0, 4.0, 1.0], [2.0, 5.0, 0.0], [9.0, 3.0, 0.0]])  # 3, 4, 5 and 7 off
    pb = np.array([[1.0, -1.0, 0.0], [2.0, -2.0, 0.0], [5.0, 0.0, 0.0]])  # 1, 2 and 3 off
    sa, sb = connect_module._near_subsets((centres, 2.0), pa, pb)
    # each tree by its own closest approach: a's within 3 + 2 (the margin's edge included), b's within 1 + 2
    assert sa.tolist() == pa[:3].tolist() and sb.tolist() == pb.tolist()
    sa, sb = connect_module._near_subsets((centres, 1.0), pa, pb)
    assert sa.tolist() == pa[:2].tolist() and sb.tolist() == pb[:2].tolist()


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
    t0 = time.perf_counter()
    c = connect(ctx, 4, a, b, ConnectParams(), np.random.default_rng(0))
    assert 0.0 <= c.time_s <= time.perf_counter() - t0  # the call's own time
    assert c.success and c.straight and c.path == (a, b) and c.segment == 4
    assert (c.q_a, c.q_b) == (a, b) and c.attempts == 0 and c.num_nodes == 0 and c.tube is None


def test_rrtconnect_joins_the_two_sides_through_the_hole(open14: tuple[World, OmplContext]) -> None:
    world, ctx = open14
    assert penetration((0.0, 15.0, 0.0), 14.0) > 3.0  # the straight motion cuts the wall
    for keep in (True, False):
        t0 = time.perf_counter()
        c = connect(ctx, 7, LEFT, RIGHT, ConnectParams(time_limit=5.0, keep_trees=keep), np.random.default_rng(0))
        assert c.success and not c.straight and c.attempts >= 1 and c.num_nodes > 0
        assert (c.segment, c.q_a, c.q_b, c.tube, c.nearest_pair) == (7, LEFT, RIGHT, None, None)
        assert c.success is True and c.straight is False
        assert 0.0 < c.time_s <= time.perf_counter() - t0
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


def test_a_guide_that_grazes_the_wall_is_searched_in_the_tube_around_all_of_it(
    open14: tuple[World, OmplContext],
) -> None:
    # the user passed the hole at y = 3.5, the short arm's end scraping the hole's top edge: the blocked samples
    # (near the wall) pick the failure's nearest pair, but the tube is the whole guide's, which holds the way
    world, ctx = open14
    guide = _guide(LEFT, (-25.0, 3.5, 0.0), (25.0, 3.5, 0.0), RIGHT)
    assert 0 < sum(penetration(tuple(q), 14.0) > 0.0 for q in guide) < len(guide) // 4
    reseed_ompl(5)  # counts end each search, not the 5 s cap
    c = connect(ctx, 0, LEFT, RIGHT, ConnectParams(), np.random.default_rng(0), guide=guide)
    assert c.success and c.tube == 3.0 and c.attempts == 1
    assert all(_off_polyline(q, guide) <= 3.0 + 1e-9 for q in c.path)
    assert path_penetration(list(c.path), 14.0, step=0.1) <= SLIP


def test_the_start_tree_keeps_to_the_users_tube_too(open14: tuple[World, OmplContext]) -> None:
    world, ctx = open14
    guide = _guide(LEFT, (-25.0, 0.0, 0.0), (25.0, 0.0, 0.0), RIGHT)
    c = connect(ctx, 0, LEFT, RIGHT, ConnectParams(time_limit=5.0), np.random.default_rng(0), guide=guide)
    assert c.success and c.tube == 3.0
    assert all(_off_polyline(q, guide) <= 3.0 + 1e-9 for e in c.start_tree for q in e)
    assert all(_off_polyline(q, guide) <= 3.0 + 1e-9 for q in c.path)


def test_a_tube_holds_every_place_within_nearly_its_radius_of_the_users_path(
    open14: tuple[World, OmplContext], monkeypatch: pytest.MonkeyPatch
) -> None:
    # a guide of few samples (7.5 and 25 apart along its legs): the tube is the balls of its radius
    # around centres placed along the legs, which must leave no waist narrower than 0.95 of the radius
    world, ctx = open14
    guide = _guide(LEFT, (-25.0, 0.0, 0.0), (25.0, 0.0, 0.0), RIGHT, n=2)
    tubes: list[tuple[np.ndarray, float]] = []
    real = ctx.set_tube

    def record(centres: np.ndarray | None, radius: float = 0.0) -> None:
        if centres is not None:
            tubes.append((np.array(centres, dtype=float), radius))
        real(centres, radius)

    monkeypatch.setattr(ctx, "set_tube", record)
    c = connect(ctx, 0, LEFT, RIGHT, ConnectParams(time_limit=5.0, retries=0), np.random.default_rng(0), guide=guide)
    assert c.success and tubes and tubes[0][1] == 3.0
    for centres, radius in tubes:
        for a, b in zip(guide[:-1, :2], guide[1:, :2]):
            leg = b - a
            normal = np.array([-leg[1], leg[0]]) / np.linalg.norm(leg)
            for t in np.linspace(0.0, 1.0, 201):
                for side in (1.0, -1.0):
                    x = a + t * leg + side * 0.95 * radius * normal
                    assert np.sqrt(((centres[:, :2] - x) ** 2).sum(axis=1)).min() <= radius, (x, radius)


def test_pull_towards_moves_every_inner_vertex_out_of_the_tube_and_only_as_far_as_its_motions_stay_clear(
    open14: tuple[World, OmplContext],
) -> None:
    world, _ = open14
    # the tube: radius 2 about y = 0 from x = -38 to -20, left of the wall. The start lies outside it and stays
    # (only inner vertices move); the second vertex lies inside and stays; the third, 10 off, comes to the rim
    centres = tube_centres("se2", np.array([[-38.0, 0.0, 0.0], [-20.0, 0.0, 0.0]]), 1.0)
    path = [(-40.0, 5.0, 0.0), (-35.0, 1.0, 0.0), (-30.0, 10.0, 0.0), (-20.0, 0.0, 0.0)]
    assert path_penetration(path, 14.0, step=0.1) <= 0.0
    out = pull_towards(world, path, centres, 2.0)
    assert out[:2] == path[:2] and out[3] == path[3]
    assert out[2] == pytest.approx((-30.0, 2.0, 0.0), abs=1e-9)
    # a vertex whose move into the tube (right of the wall, at (10, -7)) would take the motion from the
    # previous vertex through the wall's bottom, by the model, though the motion to the next is clear
    prev, v, nxt, rim = (-39.0, -18.0, 0.0), (-6.0, -7.0, 0.0), (-30.0, -4.0, 0.0), (8.0, -7.0, 0.0)
    assert path_penetration([prev, v, nxt], 14.0, step=0.1) <= 0.0
    assert path_penetration([prev, rim], 14.0, step=0.1) > SLIP >= path_penetration([rim, nxt], 14.0, step=0.1)
    out = pull_towards(world, [prev, v, nxt], np.array([[10.0, -7.0]]), 2.0)
    assert (out[0], out[2]) == (prev, nxt) and path_penetration([list(q) for q in out], 14.0, step=0.1) <= SLIP
    moved = out[1]
    assert v[0] < moved[0] < rim[0] and moved[1:] == v[1:]  # part of the way, straight at the tube


def test_a_blocked_pair_fails_with_a_nearest_pair_one_on_each_side(shut22: tuple[World, OmplContext]) -> None:
    world, ctx = shut22
    # a count, not 0.05 s, ends the search, and OMPL's stream restarts here: the same trees in any
    # order of tests and at any load (a 0.05 s search on a loaded machine grew a different tree)
    reseed_ompl(22)
    params = ConnectParams(time_limit=60.0, check_limit=400, retries=0)
    t0 = time.perf_counter()
    c = connect(ctx, 2, LEFT, RIGHT, params, np.random.default_rng(0))
    assert 0.0 < c.time_s <= time.perf_counter() - t0
    assert not c.success and c.path == () and c.attempts == 1 and c.num_nodes > 0 and c.tube is None
    assert (c.segment, c.q_a, c.q_b) == (2, LEFT, RIGHT) and c.straight is False and c.success is False
    assert c.nearest_pair is not None
    qa, qb = c.nearest_pair
    for q in (qa, qb):
        assert world.is_valid(q) and penetration(q, 2.2) <= world.scene.tolerance + 1e-6
    assert (_side(qa), _side(qb)) == (-1, 1)  # the start tree's vertex on the start's side
    assert world.distance_bound(qa, qb) < world.distance_bound(LEFT, RIGHT)
    assert c.start_tree and c.goal_tree
    # without the trees kept (the pipeline's way without a logger) the same search names the same pair
    reseed_ompl(22)
    bare = connect(ctx, 2, LEFT, RIGHT, replace(params, keep_trees=False), np.random.default_rng(0))
    assert not bare.success and bare.start_tree == bare.goal_tree == () and bare.nearest_pair == c.nearest_pair


def test_a_blocked_pair_with_a_guide_searches_each_tube_then_the_whole_scene(shut22: tuple[World, OmplContext]) -> None:
    world, ctx = shut22
    reseed_ompl(22)  # counts end each search, not 0.1 s: the same trees at any load and in any order
    guide = _guide(LEFT, (-25.0, 0.0, 0.0), (25.0, 0.0, 0.0), RIGHT)
    base = ConnectParams(time_limit=60.0, check_limit=400, retries=0)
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
        ConnectParams(time_limit=60.0, check_limit=400, retries=0, whole_scene=False),
        np.random.default_rng(0),
        guide=guide,
    )
    assert not only_tubes.success and only_tubes.attempts == len(base.tube)
    no_tubes = connect(
        ctx, 0, LEFT, RIGHT, ConnectParams(time_limit=60.0, check_limit=400, retries=0, tube=()), np.random.default_rng(0),
        guide=guide,
    )  # fmt: skip
    assert not no_tubes.success and no_tubes.attempts == 1
    # past the deadline one attempt is still made, and no more
    late = connect(ctx, 0, LEFT, RIGHT, base, np.random.default_rng(0), guide=guide, deadline=time.perf_counter() - 1.0)
    assert not late.success and late.attempts == 1
    assert ctx._tube is None


def test_a_failed_pair_is_split_at_its_retracted_midpoint(shut22: tuple[World, OmplContext]) -> None:
    world, ctx = shut22
    reseed_ompl(22)  # counts end each search, not 0.05 s: the same trees at any load and in any order
    split = ConnectParams(time_limit=60.0, check_limit=400, retries=1)
    # one split: the midpoint (0, 15, 0) in the wall is retracted out to one side; the half on that
    # side joins (straight, or by one search), the other half cannot: two or three searches in all
    c = connect(ctx, 0, LEFT, RIGHT, split, np.random.default_rng(0))
    assert not c.success and c.path == () and c.attempts in (2, 3)
    assert c.nearest_pair is not None and (_side(c.nearest_pair[0]), _side(c.nearest_pair[1])) == (-1, 1)
    # out of time: no split
    late = connect(
        ctx,
        0,
        LEFT,
        RIGHT,
        split,
        np.random.default_rng(0),
        deadline=time.perf_counter() - 1.0,
    )
    assert not late.success and late.attempts == 1


def test_a_split_pairs_midpoint_retraction_ends_at_the_segments_budget(shut22: tuple[World, OmplContext]) -> None:
    world, ctx = shut22
    # short descent steps make the midpoint's retraction (out of the wall at (0, 15, 0)) take thousands of
    # checks; the first search spends 30 of the segment's 300, and the retraction must end at the rest
    slow = RetractionParams(step=0.002, min_step=0.002, max_step=0.004)
    c0 = world.collision_checks
    c = connect(
        ctx, 0, LEFT, RIGHT, ConnectParams(check_limit=30, tube=(), retries=1), np.random.default_rng(0),
        retraction=slow, check_deadline=c0 + 300,
    )  # fmt: skip
    assert not c.success
    assert world.collision_checks - c0 <= 300 + 2 + 30  # a trial and its landing at most past the budget
    # and no half is searched from the midpoint the descent left in the wall
    assert (
        c.attempts == 1
        and c.nearest_pair is not None
        and (_side(c.nearest_pair[0]), _side(c.nearest_pair[1])) == (-1, 1)
    )


class _SearchSpy:
    """`planner.connect._search` that fails the first ``fail`` pairs it is given (or the calls numbered in
    ``only``, from 0) and searches the rest for real (those numbered in ``whole`` without the tubes)."""

    def __init__(self, fail: int = 1, only: frozenset[int] | None = None, whole: frozenset[int] = frozenset()) -> None:
        self.fail = fail
        self.only = only
        self.whole = whole
        self.calls: list[tuple[tuple[float, ...], tuple[float, ...], tuple[object, int, int, float | None]]] = []
        self.real = connect_module._search

    def __call__(self, ctx: OmplContext, qa: tuple[float, ...], qb: tuple[float, ...], *args: object) -> object:
        if len(self.calls) in self.only if self.only is not None else len(self.calls) < self.fail:
            out: tuple[object, int, int, float | None] = (
                connect_module._Attempt(False, [], 5, (), (), (qa, qb)),
                5,
                1,
                None,
            )
        else:
            if len(self.calls) in self.whole:  # the tubes (the last argument) left out: the whole scene
                args = (*args[:-1], None)
            out = self.real(ctx, qa, qb, *args)  # type: ignore[arg-type]
        self.calls.append((qa, qb, out))
        return out


def test_a_split_pair_joins_its_halves_into_one_path(
    open14: tuple[World, OmplContext], monkeypatch: pytest.MonkeyPatch
) -> None:
    # the whole pair's search is made to fail: the midpoint (0, 15, 0) in the wall is retracted, and
    # each half searched for real
    world, ctx = open14
    guide = _guide(LEFT, (-25.0, 0.0, 0.0), (25.0, 0.0, 0.0), RIGHT)
    for g in (None, guide):
        spy = _SearchSpy()
        monkeypatch.setattr(connect_module, "_search", spy)
        t0 = time.perf_counter()
        c = connect(ctx, 3, LEFT, RIGHT, ConnectParams(time_limit=5.0, retries=1), np.random.default_rng(0), guide=g)
        assert 0.0 < c.time_s <= time.perf_counter() - t0
        assert [(qa, qb) for qa, qb, _ in spy.calls][0] == (LEFT, RIGHT) and len(spy.calls) == 3
        (_, _, _), (left_a, mid, left), (mid2, right_b, right) = spy.calls
        assert (
            (left_a, right_b) == (LEFT, RIGHT)
            and mid == mid2
            and world.is_valid(mid)
            and penetration(mid, 14.0) <= world.scene.tolerance + 1e-6
        )
        # the midpoint keeps the pair's progress: retracted across the way into the hole at the wall's
        # x = 0, halfway, not backed out to one side (a free descent of it ended at x = -3.7)
        assert abs(mid[0]) <= 1e-9 and abs(mid[1]) < 14.0
        assert c.success is True and c.straight is False and (c.segment, c.q_a, c.q_b) == (3, LEFT, RIGHT)
        # the halves' paths, joined at the midpoint once, re-checked by the model
        lp, rp = left[0].path, right[0].path  # type: ignore[attr-defined]
        assert list(c.path) == [*lp, *rp[1:]] and lp[-1] == rp[0] == mid and c.path.count(mid) == 1
        assert path_penetration(list(c.path), 14.0, step=0.1) <= SLIP
        # counted over the three searches; the trees shown are the last search's
        assert c.attempts == 1 + left[2] + right[2] and c.num_nodes == 5 + left[1] + right[1]
        assert c.start_tree == right[0].start_tree and c.goal_tree == right[0].goal_tree  # type: ignore[attr-defined]
        assert c.start_tree and c.goal_tree
        # the tube of a joined path is the wider of its halves' (none without a guide)
        assert c.tube == (None if g is None else max(left[3], right[3]))  # type: ignore[type-var]


def test_a_half_that_fails_is_split_again_and_the_quarters_join_into_one_path(
    open14: tuple[World, OmplContext], monkeypatch: pytest.MonkeyPatch
) -> None:
    # the whole pair's search and then its left half's are made to fail: with two retries the left half
    # is split at its own retracted midpoint, and the quarters and the right half are searched for real
    world, ctx = open14
    spy = _SearchSpy(fail=2)
    monkeypatch.setattr(connect_module, "_search", spy)
    c = connect(ctx, 2, LEFT, RIGHT, ConnectParams(time_limit=5.0, retries=2, tube=()), np.random.default_rng(0))
    pairs = [(qa, qb) for qa, qb, _ in spy.calls]
    assert len(pairs) == 5, pairs
    (top, half, quarter_a, quarter_b, right) = pairs
    mid, mid2 = half[1], quarter_a[1]
    assert top == (LEFT, RIGHT) and half == (LEFT, mid) and quarter_a == (LEFT, mid2)
    assert quarter_b == (mid2, mid) and right == (mid, RIGHT)
    for q in (mid, mid2):  # each midpoint retracted out of the wall, by the model too
        assert world.is_valid(q) and penetration(q, 14.0) <= world.scene.tolerance + 1e-6
    assert mid2 not in (LEFT, mid) and world.distance_bound(mid2, LEFT) > 1e-6 < world.distance_bound(mid2, mid)
    assert c.success is True and (c.segment, c.q_a, c.q_b) == (2, LEFT, RIGHT)
    paths = [out[0].path for _, _, out in spy.calls[2:]]  # type: ignore[attr-defined]
    assert list(c.path) == [*paths[0], *paths[1][1:], *paths[2][1:]]
    assert path_penetration(list(c.path), 14.0, step=0.1) <= SLIP
    real = [out for _, _, out in spy.calls[2:]]
    assert c.attempts == 2 + sum(o[2] for o in real) and c.num_nodes == 10 + sum(o[1] for o in real)  # type: ignore[index]
    # with one retry the left half may not be split again: the pair fails, with the whole pair's nearest
    # pair, and both failed searches counted
    spy = _SearchSpy(fail=2)
    monkeypatch.setattr(connect_module, "_search", spy)
    once = connect(ctx, 2, LEFT, RIGHT, ConnectParams(time_limit=5.0, retries=1, tube=()), np.random.default_rng(0))
    assert not once.success and len(spy.calls) == 2 and once.nearest_pair == (LEFT, RIGHT)
    assert (once.attempts, once.num_nodes) == (2, 10)
    # the right half failing instead is split at its own midpoint, and its quarters joined after the left half
    spy = _SearchSpy(only=frozenset({0, 2}))
    monkeypatch.setattr(connect_module, "_search", spy)
    c = connect(ctx, 2, LEFT, RIGHT, ConnectParams(time_limit=5.0, retries=2, tube=()), np.random.default_rng(0))
    pairs = [(qa, qb) for qa, qb, _ in spy.calls]
    assert len(pairs) == 5, pairs
    mid, mid3 = pairs[1][1], pairs[3][1]
    assert pairs == [(LEFT, RIGHT), (LEFT, mid), (mid, RIGHT), (mid, mid3), (mid3, RIGHT)]
    assert world.is_valid(mid3) and penetration(mid3, 14.0) <= world.scene.tolerance + 1e-6
    assert c.success is True and path_penetration(list(c.path), 14.0, step=0.1) <= SLIP
    paths = [spy.calls[k][2][0].path for k in (1, 3, 4)]  # type: ignore[attr-defined]
    assert list(c.path) == [*paths[0], *paths[1][1:], *paths[2][1:]]


def test_a_split_pair_whose_second_half_fails_reports_that_half(
    open14: tuple[World, OmplContext], monkeypatch: pytest.MonkeyPatch
) -> None:
    world, ctx = open14
    spy = _SearchSpy()
    monkeypatch.setattr(connect_module, "_search", spy)
    real = spy.real

    def second_fails(ctx_: OmplContext, qa: tuple[float, ...], qb: tuple[float, ...], *args: object) -> object:
        out = spy(ctx_, qa, qb, *args)
        if len(spy.calls) == 3:  # the second half: its real search replaced by a failure
            failed = (connect_module._Attempt(False, [], 7, ((qa, qa),), ((qb, qb),), (qa, qb)), 7, 2, None)
            spy.calls[-1] = (qa, qb, failed)
            return failed
        return out

    monkeypatch.setattr(connect_module, "_search", second_fails)
    assert real is not None
    t0 = time.perf_counter()
    c = connect(ctx, 1, LEFT, RIGHT, ConnectParams(time_limit=5.0, retries=1), np.random.default_rng(0))
    assert 0.0 < c.time_s <= time.perf_counter() - t0
    assert len(spy.calls) == 3
    (_, _, _), (_, _, left), (qa2, qb2, right) = spy.calls
    assert c.success is False and c.path == () and c.straight is False and (c.segment, c.q_a, c.q_b) == (1, LEFT, RIGHT)
    assert c.nearest_pair == (qa2, qb2) and qb2 == RIGHT  # where the failing half ended
    assert c.start_tree == ((qa2, qa2),) and c.goal_tree == ((RIGHT, RIGHT),)
    assert c.attempts == 1 + left[2] + 2 and c.num_nodes == 5 + left[1] + 7


def test_a_turn_in_place_is_split_at_a_midpoint_retracted_freely(
    open14: tuple[World, OmplContext], monkeypatch: pytest.MonkeyPatch
) -> None:
    # seeds at one place, 3 rad of turn apart: the short arm swings through the wall's top when turned
    # straight, and the pair's search is made to fail; no progress to hold (the origins coincide), so the
    # midpoint is retracted freely (it is free already: it stays) and the halves are searched for real
    world, ctx = open14
    qa, qb = (-18.0, 15.0, 0.0), (-18.0, 15.0, -3.0)
    assert world.is_valid(qa) and world.is_valid(qb) and not world.check_motion(qa, qb).valid
    assert max(penetration(qa, 14.0), penetration(qb, 14.0)) <= 0.0 < path_penetration([qa, qb], 14.0, step=0.1)
    spy = _SearchSpy()
    monkeypatch.setattr(connect_module, "_search", spy)
    c = connect(ctx, 0, qa, qb, ConnectParams(time_limit=5.0, retries=1, tube=()), np.random.default_rng(0))
    assert len(spy.calls) == 3
    mid = spy.calls[1][1]
    assert mid == pytest.approx((-18.0, 15.0, -1.5), abs=1e-9) and spy.calls[2][0] == mid
    assert c.success is True and c.path[0] == qa and c.path[-1] == qb and mid in c.path
    assert path_penetration(list(c.path), 14.0, step=0.1) <= SLIP


def _retracted_to(q: tuple[float, ...], success: bool = True) -> object:
    """A stand-in for `planner.connect.retract` whose every descent ends at ``q``."""

    def fake(world: World, mid: object, *args: object, **kwargs: object) -> Retraction:
        return Retraction(q, 0.0, 0.0, 0, 0, success, 0, ())

    return fake


def test_a_midpoint_retracted_onto_an_end_is_not_split_on_and_one_near_an_end_is(
    open14: tuple[World, OmplContext], monkeypatch: pytest.MonkeyPatch
) -> None:
    # the pair's search is made to fail and the midpoint's retraction made to end where the case says
    world, ctx = open14
    params = ConnectParams(time_limit=5.0, retries=1, tube=())
    near_left, near_right = (-24.5, 15.0, 0.0), (24.4, 15.2, 0.0)
    assert world.distance_bound(near_left, LEFT) < 1.0 and world.distance_bound(near_right, RIGHT) < 1.0
    for end in (LEFT, RIGHT):  # a split there would search the same pair again as its own half
        spy = _SearchSpy()
        monkeypatch.setattr(connect_module, "_search", spy)
        monkeypatch.setattr(connect_module, "retract", _retracted_to(end))
        c = connect(ctx, 4, LEFT, RIGHT, params, np.random.default_rng(0))
        assert len(spy.calls) == 1 and c.success is False and c.path == ()
        assert (c.attempts, c.num_nodes, c.nearest_pair, c.segment) == (1, 5, (LEFT, RIGHT), 4)
    # a descent that could not get the midpoint out of the wall: no half is searched from it either
    spy = _SearchSpy()
    monkeypatch.setattr(connect_module, "_search", spy)
    monkeypatch.setattr(connect_module, "retract", _retracted_to((0.0, 15.0, 0.0), success=False))
    c = connect(ctx, 4, LEFT, RIGHT, params, np.random.default_rng(0))
    assert len(spy.calls) == 1 and c.success is False and c.attempts == 1
    for mid in (near_left, near_right):  # near an end but not on it: split there, and the halves joined
        assert world.is_valid(mid) and penetration(mid, 14.0) <= 0.0
        spy = _SearchSpy()
        monkeypatch.setattr(connect_module, "_search", spy)
        monkeypatch.setattr(connect_module, "retract", _retracted_to(mid))
        c = connect(ctx, 4, LEFT, RIGHT, params, np.random.default_rng(0))
        assert [(a, b) for a, b, _ in spy.calls] == [(LEFT, RIGHT), (LEFT, mid), (mid, RIGHT)]
        assert c.success is True and c.path[0] == LEFT and c.path[-1] == RIGHT and c.path.count(mid) == 1
        assert path_penetration(list(c.path), 14.0, step=0.1) <= SLIP


def test_a_joined_path_of_which_one_half_left_the_tubes_is_reported_as_found_in_the_whole_scene(
    open14: tuple[World, OmplContext], monkeypatch: pytest.MonkeyPatch
) -> None:
    # the pair's search is made to fail; the left half is searched in the tubes, the right one (for real,
    # or a stand-in for a search the tubes could not satisfy) in the whole scene only
    world, ctx = open14
    guide = _guide(LEFT, (-25.0, 0.0, 0.0), (25.0, 0.0, 0.0), RIGHT)
    for whole, tubes in ((frozenset({2}), (3.0, None)), (frozenset({1}), (None, 3.0))):
        spy = _SearchSpy(whole=whole)
        monkeypatch.setattr(connect_module, "_search", spy)
        c = connect(
            ctx, 0, LEFT, RIGHT, ConnectParams(time_limit=5.0, retries=1), np.random.default_rng(0), guide=guide
        )
        assert len(spy.calls) == 3 and tuple(out[3] for _, _, out in spy.calls[1:]) == tubes  # type: ignore[index]
        assert c.success is True and c.tube is None
        assert path_penetration(list(c.path), 14.0, step=0.1) <= SLIP


class _AttemptSpy:
    """`planner.connect._rrtconnect` recording each attempt's budget, guide and outcome.

    The budget is the attempt's collision checks from its start (its `Stop`'s
    count less the world's count when it was called) and its wall-clock cap.
    """

    def __init__(self) -> None:
        self.calls: list[tuple[int, object, object]] = []
        self.seconds: list[float] = []
        self.real = connect_module._rrtconnect

    def __call__(
        self, ctx: OmplContext, qa: object, qb: object, stop: object, params: ConnectParams, near: object = None
    ) -> object:
        assert isinstance(stop, connect_module.Stop) and stop.checks is not None and stop.deadline is not None
        budget = stop.checks - ctx.world.collision_checks
        self.seconds.append(stop.deadline - time.perf_counter())
        att = self.real(ctx, qa, qb, stop, params, near)  # type: ignore[arg-type]
        self.calls.append((budget, near, att))
        return att


def test_the_time_limit_is_shared_between_the_tubes_and_the_whole_scene(
    shut22: tuple[World, OmplContext], monkeypatch: pytest.MonkeyPatch
) -> None:
    world, ctx = shut22
    guide = _guide(LEFT, (-25.0, 0.0, 0.0), (25.0, 0.0, 0.0), RIGHT)
    n = 800  # checks per search
    cases = [
        (ConnectParams(check_limit=n, retries=0), guide, [n // 4, n // 4, n // 2]),  # half the scene, the rest tubes
        (ConnectParams(check_limit=n, retries=0, whole_scene=False), guide, [n // 2, n // 2]),
        (ConnectParams(check_limit=n, retries=0, tube=(3.0,)), guide, [n // 2, n // 2]),
        (ConnectParams(check_limit=n, retries=0, tube=(3.0,), whole_scene=False), guide, [n]),
        (ConnectParams(check_limit=n, retries=0), None, [n]),
        (ConnectParams(check_limit=1, retries=0), guide, [1, 1, 1]),  # a share below one check is one
    ]
    for params, g, limits in cases:
        spy = _AttemptSpy()
        monkeypatch.setattr(connect_module, "_rrtconnect", spy)
        c = connect(ctx, 0, LEFT, RIGHT, params, np.random.default_rng(0), guide=g)
        assert [lim for lim, _, _ in spy.calls] == limits
        # and each attempt's wall-clock cap is at most the same share of the time limit
        if params.check_limit == n:
            assert all(s <= params.time_limit * lim / n for s, lim in zip(spy.seconds, limits))
        atts = [a for _, _, a in spy.calls]
        assert not c.success and c.attempts == len(limits)
        assert c.num_nodes == sum(a.num_nodes for a in atts)  # type: ignore[attr-defined]
        # the nearest pair of the whole search is the closest over its attempts
        pairs = [a.nearest_pair for a in atts]  # type: ignore[attr-defined]
        assert c.nearest_pair == min(pairs, key=lambda pq: world.distance_bound(*pq))
        # with a guide, every attempt's pair is taken near the blocked samples, with the narrow tube as margin
        assert all((n is None) == (g is None) for _, n, _ in spy.calls)
        if g is not None:
            stuck = guide[[not world.is_valid(q) for q in guide]]
            for _, near, _ in spy.calls:
                assert isinstance(near, tuple)
                centres: np.ndarray = near[0]
                assert near[1] == params.tube[0]
                assert max(_off_polyline(list(x), stuck) for x in centres) <= params.tube[0] / 2 + 1e-9
    # a segment's check deadline 300 checks away cuts the first attempt's budget to what is left
    spy = _AttemptSpy()
    monkeypatch.setattr(connect_module, "_rrtconnect", spy)
    connect(
        ctx,
        0,
        LEFT,
        RIGHT,
        ConnectParams(retries=0),
        np.random.default_rng(0),
        check_deadline=world.collision_checks + 300,
    )
    assert 0 < spy.calls[0][0] <= 300
    # with a guide, the first tube's attempt spends what the straight motion and the guide's samples left of
    # the segment's 300 checks, and no other tube is tried
    spy = _AttemptSpy()
    monkeypatch.setattr(connect_module, "_rrtconnect", spy)
    c0 = world.collision_checks
    c = connect(
        ctx, 0, LEFT, RIGHT, ConnectParams(retries=0), np.random.default_rng(0), check_deadline=c0 + 300, guide=guide
    )
    assert not c.success and c.attempts == len(spy.calls) == 1 and 0 < spy.calls[0][0] < 300


def test_a_path_found_only_in_the_wide_tube_is_pulled_back_towards_the_user_where_the_way_allows(
    open14: tuple[World, OmplContext], monkeypatch: pytest.MonkeyPatch
) -> None:
    # the user pushed straight through the wall's top at y = 15: the narrow tube (origins within 3 of it) has
    # no way past the wall (the L's arms clear the hole's top edge only with the origin below y = 11.75),
    # the wide one (8) has
    world, ctx = open14
    guide = _guide(LEFT, RIGHT)
    reseed_ompl(2)  # counts end each search, not the 5 s cap: the same trees at any load and in any order
    spy = _AttemptSpy()
    monkeypatch.setattr(connect_module, "_rrtconnect", spy)
    c = connect(ctx, 0, LEFT, RIGHT, ConnectParams(), np.random.default_rng(0), guide=guide)
    assert [a.success for _, _, a in spy.calls] == [False, True] and c.success and c.tube == 8.0  # type: ignore[attr-defined]
    raw = spy.calls[-1][2].path  # type: ignore[attr-defined]
    assert path_penetration(list(c.path), 14.0, step=0.1) <= SLIP
    assert len(c.path) == len(raw) and (c.path[0], c.path[-1]) == (raw[0], raw[-1]) == (LEFT, RIGHT)
    off = [_off_polyline(q, guide) for q in raw]
    back = [_off_polyline(q, guide) for q in c.path]
    # no vertex farther from the user's path than the search left it, each turned as it was, and of those
    # beyond the narrow tube's radius one moved towards it (as far as the wall lets it: not into the tube)
    assert all(b <= o + 1e-9 for o, b in zip(off, back)) and [q[2] for q in c.path] == [q[2] for q in raw]
    assert any(b < o - 0.5 for o, b in zip(off, back) if o > 3.0)

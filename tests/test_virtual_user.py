"""The virtual user's loosening: erosion of convex pieces, the margin ladder, planar slices in upright planes."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh

from planner.virtual_user import (
    NoRoughPathError,
    OutOfChecksError,
    Purse,
    VirtualUserParams,
    capture,
    loosen,
    shrink_part,
)
from sim import BoxShape, ParameterError, PartSpec, SceneError, World, load_scene
from sim.mesh import erode_convex
from sim.planar import plane_slice
from sim.space import axis_angle_quaternion
from sim.spec import penetration_limit as penetration_budget
from tests.geometry_model import penetration as model_penetration

SCENES = Path(__file__).resolve().parent.parent / "scenes"
_TIMES = "virtual user plan_timeout and probe_timeout must be > 0, probe <= plan, escalations >= 0"
_RATES = "virtual user speed and rates must be > 0, contact_rate >= free_rate"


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
    # the last margin at the last level and past it
    for level in (2, 5):
        assert loosen(scene, params, level=level).extra["loosening"] == {"part_erosion": 0.7 * budget}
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


# --- the loosening ladder, the capture's hand, and the parameters ---------------------------------


def test_a_hole_scene_is_loosened_by_widening_the_hole_half_a_margin_more_each_level() -> None:
    scene = load_scene("lhole", {"radius": 5.0})
    params = VirtualUserParams(hole_margin=1.5)
    for level, radius in ((0, 6.5), (1, 7.25), (2, 8.0)):
        loose = loosen(scene, params, level)
        assert loose.name == "lhole-loosened" and loose.params["radius"] == pytest.approx(radius)
        assert loose.extra["loosening"] == {"hole_margin": pytest.approx(radius - 5.0)}
        # the walls themselves moved: the long arm 0.2 inside the loosened hole's edge is free there only
        q = (0.0, radius - 2.25 - 0.2, 0.0)
        with World(loose) as lw, World(scene) as real:
            assert lw.is_valid(q) and not real.is_valid(q)
            assert lw.penetration(q) == 0.0
            assert real.penetration(q) == pytest.approx(model_penetration(q, 5.0), abs=1e-3)


def test_the_user_tries_the_first_widening_with_half_the_time_and_a_file_scene_the_small_margins_briefly() -> None:
    from planner.virtual_user import _attempts

    hole = load_scene("lhole", {"radius": 5.0})
    assert _attempts(hole, VirtualUserParams()) == [(0, 15.0), (1, 7.5), (2, 7.5)]
    assert _attempts(hole, VirtualUserParams(escalations=4)) == [(0, 15.0), *((k, 3.75) for k in range(1, 5))]
    assert _attempts(hole, VirtualUserParams(escalations=0)) == [(0, 30.0)]
    mesh = load_scene(str(SCENES / "lhole3d_mesh.toml"), {})
    assert _attempts(mesh, VirtualUserParams()) == [(0, 3.0), (1, 3.0), (2, 24.0)]
    # the largest margin gets at least one probe's time
    tight = VirtualUserParams(plan_timeout=4.0, probe_timeout=3.0, part_margins=(0.2, 0.4))
    assert _attempts(mesh, tight) == [(0, 3.0), (1, 3.0)]


def test_a_capture_moves_like_a_hand_from_the_start_to_the_goal_and_measures_the_real_scene() -> None:
    scene = load_scene("lhole", {"radius": 8.0})
    params = VirtualUserParams()
    vu = capture(scene, seed=3, device="gamepad")
    assert vu.samples[0].q == scene.start and vu.samples[-1].q == scene.goal
    assert vu.header.device == "gamepad" and vu.header.space == "se2" and vu.header.scene == scene.describe()
    assert vu.loosened.params["radius"] == 9.0 and vu.user_s > 0
    depths = []
    with World(scene) as world:
        for a, b in zip(vu.samples[:-1], vu.samples[1:]):
            dt = b.t - a.t
            # denser near the obstacles (by a fresh world's distance), sparser in free space
            near = world.signed_distance(a.q) < params.contact_margin
            assert dt == pytest.approx(1.0 / (params.contact_rate if near else params.free_rate), abs=2e-6)
            # at most 1.4 times the mean speed, plus the hand's slow drift (<= 0.8 Hz, jitter amplitude)
            drift = 2 * 2 * math.pi * 0.8 * params.jitter * dt
            assert world.distance_bound(a.q, b.q) <= 1.4 * params.speed * dt + drift + 1e-9
        for s in vu.samples:
            # measured in the real scene, not the loosened one (PyBullet's depth moves by ~1e-4 with the query's
            # reach, so the same reach as the capture's)
            depths.append(max(0.0, -world.signed_distance(s.q)))
            assert s.penetration == pytest.approx(depths[-1], abs=1e-9)
            assert s.penetration == pytest.approx(max(0.0, model_penetration(s.q, 8.0)), abs=2e-3)
        # on average the hand moves at about the mean speed (uneven, 0.6 to 1.4 times it), in the travel
        # bound's measure (a turn counts at the part's reach), whatever way the planner found
        travel = sum(world.distance_bound(a.q, b.q) for a, b in zip(vu.samples[:-1], vu.samples[1:]))
    assert 0.75 * params.speed < travel / vu.samples[-1].t < 1.25 * params.speed
    assert vu.header.max_penetration == pytest.approx(max(depths) + 1e-6, abs=1e-6)


class _SlowWorld(World):
    """A world whose every PyBullet query really takes a millisecond longer: a machine ten times slower."""

    queries = 0

    def _distance_at(
        self, pos: tuple[float, float, float], orn: tuple[float, float, float, float], cap: float
    ) -> float:
        type(self).queries += 1
        time.sleep(1e-3)
        return super()._distance_at(pos, orn, cap)


def test_a_slow_machine_gives_the_same_take_for_the_seed_as_a_quick_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every search is counted in checks: a machine ten times slower finds the same way, later.

    With the old wall-clock guard (four times each search's share) the slow
    machine's first searches stopped short, and the user found no way.
    """
    import planner.virtual_user as vu_mod

    scene = load_scene("lhole", {"radius": 8.0})
    params = VirtualUserParams(plan_timeout=0.1, probe_timeout=0.1)  # 1,500 checks, then 750 at each widening
    quick = capture(scene, seed=1, params=params)
    monkeypatch.setattr(vu_mod, "World", _SlowWorld)
    slow = capture(scene, seed=1, params=params)
    assert _SlowWorld.queries > 1000  # the slow worlds did the searching and the measuring
    assert slow.samples == quick.samples and slow.loosened == quick.loosened
    assert slow.samples[0].q == scene.start and slow.samples[-1].q == scene.goal


class _CountingWorld(World):
    """A world that adds up, over every instance, the collision checks it made."""

    total = 0

    def close(self) -> None:
        if self.connected:
            type(self).total += self.collision_checks
        super().close()


def test_all_the_searches_of_a_hopeless_capture_spend_at_most_the_plan_timeout_in_checks(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Every search of the capture spends from one purse of plan_timeout in checks.

    At each of three widenings the user tries the flat slice, five other
    slices of 0.75 s (11,250 checks) each and six dimensions: some 170,000
    checks without the purse, 1,500 with it.
    """
    import planner.virtual_user as vu_mod

    monkeypatch.setattr(vu_mod, "World", _CountingWorld)
    scene = load_scene("lhole3d", {"radius": 2.2})
    params = VirtualUserParams(plan_timeout=0.1, probe_timeout=0.1)
    with pytest.raises(NoRoughPathError, match="even loosened within 0.1 s"):
        capture(scene, seed=1, params=params)
    cap = vu_mod.CHECKS_PER_S * params.plan_timeout
    # the last search may overrun its share by a motion check and its ends' checks, not by a search
    assert cap <= _CountingWorld.total <= 2 * cap


def cut_box(box: BoxShape, k: int, axis: int) -> list[BoxShape]:
    """``box`` cut into ``k`` equal boxes along ``axis``: the same solid in more convex pieces."""
    h, c = list(box.half_extents), list(box.position)
    out = []
    for i in range(k):
        hh, cc = list(h), list(c)
        hh[axis] = h[axis] / k
        cc[axis] = c[axis] - h[axis] + (2 * i + 1) * h[axis] / k
        out.append(BoxShape((hh[0], hh[1], hh[2]), (cc[0], cc[1], cc[2]), box.orientation))
    return out


def test_a_part_of_more_pieces_gets_as_many_fewer_checks_from_the_same_purse(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each collision check tests every convex piece of the part: the purse counts checks times pieces.

    The L of lhole3d cut into 12 boxes (the same solid) in a hole too narrow
    for it even eroded: the capture spends a quarter of the checks the L of
    two boxes (counted as `REFERENCE_PIECES`) spends, as counted by the worlds.
    """
    import planner.virtual_user as vu_mod

    monkeypatch.setattr(vu_mod, "World", _CountingWorld)
    scene = load_scene("lhole3d", {"radius": 2.2})
    long_arm, short_arm = scene.part.shapes
    assert isinstance(long_arm, BoxShape) and isinstance(short_arm, BoxShape)
    params = VirtualUserParams(plan_timeout=0.1, probe_timeout=0.1)
    spent = {}
    for shapes in ((long_arm, short_arm), (*cut_box(long_arm, 6, 0), *cut_box(short_arm, 6, 1))):
        # not a built-in hole scene (whose loosening reloads the scene's own L): the part is eroded instead
        cut = replace(scene, name="cut-L", part=PartSpec("L", shapes, scene.part.color))
        assert np.allclose(cut.part.points().min(axis=0), scene.part.points().min(axis=0))
        _CountingWorld.total = 0
        with pytest.raises(NoRoughPathError):
            capture(cut, seed=1, params=params)
        spent[len(shapes)] = _CountingWorld.total
    purse = 3 * 1500  # 0.1 s of checks of a part of up to three pieces, each three piece checks
    assert vu_mod.REFERENCE_PIECES == 3 and Purse.of(0.1) == Purse(purse)
    # each overruns its last share by a motion check and its ends' checks at most, not by a search
    assert purse <= 3 * spent[2] <= 2 * purse
    assert purse <= 12 * spent[12] <= 2 * purse


def test_a_purse_shares_its_piece_checks_out_as_whole_checks_of_the_part() -> None:
    purse = Purse.of(0.1)  # 1,500 checks of a small part: 4,500 piece checks
    assert purse.left == 4500
    assert purse.checks_for(0.05, 3) == 750  # a small part's share: int(15,000 x 0.05), as before the pieces
    assert purse.checks_for(0.05, 42) == 2250 // 42  # alpha's 42 pieces: the same work in fewer checks
    purse.pay(1000, 3)
    assert purse.left == 1500 and purse.checks_for(1.0, 3) == 500  # the share, cut to what is left
    purse.pay(480, 3)
    assert purse.left == 60 and purse.checks_for(1.0, 42) == 1  # less than two of alpha's checks: one
    purse.pay(1, 42)
    with pytest.raises(OutOfChecksError):
        purse.checks_for(1.0, 42)  # 18 left: not one check of 42 pieces
    assert purse.checks_for(1e-9, 3) == 1  # a share below one check is still one
    assert Purse(42).checks_for(1.0, 42) == 1  # exactly one check of 42 pieces left: that check


def test_a_users_search_is_bounded_by_checks_alone_and_pays_the_purse_what_its_world_counted(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """`_search` gives the planner its share of the purse in checks, no clock, and pays what the world counted.

    A stand-in planner records what it is given and makes 40 checks of its own.
    """
    import planner.virtual_user as vu_mod

    given: list[dict[str, Any]] = []

    def planner(world: World, **kwargs: Any) -> Any:
        from types import SimpleNamespace

        given.append(kwargs)
        for i in range(40):
            world.is_valid((-30.0 + 0.1 * i, *world.scene.start[1:]))
        return SimpleNamespace(success=False, path=[])

    monkeypatch.setattr(vu_mod, "plan_baseline", planner)
    scene = load_scene("lhole3d", {"radius": 5.0})
    long_arm, short_arm = scene.part.shapes
    assert isinstance(long_arm, BoxShape) and isinstance(short_arm, BoxShape)
    cut = replace(
        scene, name="cut-L", part=PartSpec("L", (*cut_box(long_arm, 7, 0), *cut_box(short_arm, 7, 1)), scene.part.color)
    )
    # the L of two boxes costs REFERENCE_PIECES (3) piece checks a check, the L cut into 14 boxes 14
    for sc, cost in ((load_scene("lhole", {"radius": 8.0}), 3), (cut, 14)):
        purse = Purse.of(1.0)  # 15,000 checks of a small part: 45,000 piece checks
        with World(sc) as world:
            assert world.is_valid(sc.start) and world.is_valid(sc.goal)  # as the user asks before a search
            checks0 = world.collision_checks
            report = vu_mod._search(world, 0.1, 7, purse)
            assert world.collision_checks - checks0 == 40 and not report.success
        # 0.1 s is 1,500 checks of a small part (4,500 piece checks), the simplifier's 0.5 s 7,500 checks
        kwargs = given.pop()
        assert all(type(v) is int for k, v in kwargs.items() if k.endswith("checks"))  # whole checks
        assert kwargs == {
            "timeout": math.inf,
            "max_checks": 4500 // cost,
            "seed": 7,
            "simplify_time": math.inf,
            "simplify_checks": 22500 // cost,
        }
        assert purse.left == 45000 - 40 * cost


def test_no_way_within_the_time_is_a_no_rough_path_error() -> None:
    scene = load_scene("lhole", {"radius": 2.2})  # loosened once to 3.2: too tight to find in a millisecond
    params = VirtualUserParams(plan_timeout=1e-3, probe_timeout=1e-3, escalations=0)
    with pytest.raises(NoRoughPathError) as err:
        capture(scene, seed=1, params=params)
    assert str(err.value) == "the virtual user found no way through lhole even loosened within 0.001 s"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"part_margins": ()}, "the virtual user needs part_margins ascending in (0, 1), got ()"),
        ({"part_margins": (0.0, 0.5)}, "the virtual user needs part_margins ascending in (0, 1), got (0.0, 0.5)"),
        ({"part_margins": (0.5, 1.0)}, "the virtual user needs part_margins ascending in (0, 1), got (0.5, 1.0)"),
        ({"hole_margin": 0.5}, "the virtual user needs hole_margin >= 1 (a loosened scene), got 0.5"),
        ({"plan_timeout": 0.0}, _TIMES),
        ({"probe_timeout": 0.0}, _TIMES),
        ({"plan_timeout": 2.0, "probe_timeout": 3.0}, _TIMES),
        ({"escalations": -1}, _TIMES),
        ({"speed": 0.0}, _RATES),
        ({"free_rate": 0.0, "contact_rate": 0.0}, _RATES),
        ({"contact_rate": 5.0}, _RATES),
    ],
)
def test_bad_virtual_user_parameters_are_parameter_errors(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ParameterError) as err:
        VirtualUserParams(**kwargs)
    assert str(err.value) == message


def test_the_smallest_virtual_user_parameters_are_accepted() -> None:
    VirtualUserParams(part_margins=(0.999,), hole_margin=1.0, plan_timeout=1.0, probe_timeout=1.0, escalations=0)
    VirtualUserParams(free_rate=5.0, contact_rate=5.0)
    VirtualUserParams(speed=0.5, free_rate=0.5, contact_rate=0.5)  # slow, sparse: any positive number


def _box(shape: object) -> BoxShape:
    assert isinstance(shape, BoxShape)
    return shape


def test_a_box_part_is_eroded_in_the_plane_for_se2_and_in_every_axis_for_se3() -> None:
    flat = shrink_part(load_scene("lhole", {"radius": 5.0}), 1.0)
    assert flat.name == "lhole-loosened" and flat.extra["loosening"] == {"part_erosion": 1.0}
    long_arm, short_arm = (_box(a) for a in flat.part.shapes)
    assert long_arm.half_extents == pytest.approx((12.5, 1.25, 40.0))  # the prisms stay tall
    assert short_arm.half_extents == pytest.approx((1.25, 5.5, 40.0))
    solid = shrink_part(load_scene("lhole3d", {"radius": 5.0}), 1.0)
    assert _box(solid.part.shapes[0]).half_extents == pytest.approx((12.5, 1.25, 1.25))
    # a margin past the thinnest half extent keeps 0.2 of it: the arms 2.25 thick keep 0.45
    thin = shrink_part(load_scene("lhole3d", {"radius": 5.0}), 5.0)
    assert _box(thin.part.shapes[0]).half_extents == pytest.approx((13.5 - 1.8, 0.45, 0.45))
    assert _box(shrink_part(load_scene("lhole3d", {"radius": 5.0}), 5.0, keep=0.5).part.shapes[0]).half_extents == (
        pytest.approx((13.5 - 1.125, 1.125, 1.125))
    )
    # the pieces stay where they were in the part
    assert [s.position for s in solid.part.shapes] == [s.position for s in load_scene("lhole3d", {}).part.shapes]


def test_the_user_tries_the_flat_slice_first_then_quarter_turns_each_holding_the_part_at_the_start() -> None:
    from planner.virtual_user import QUARTER_TURNS, _slices

    scene = load_scene("lhole3d", {"radius": 5.0})
    cuts = _slices(scene)
    assert cuts[0].scene.name == "lhole3d-planar" and len(cuts) == 6
    assert all(c.scene.space == "se2" for c in cuts)
    holds = [tuple(np.round(c.lift(c.scene.start)[3:], 6)) for c in cuts]
    turns = [tuple(np.round(t, 6)) for t in QUARTER_TURNS]
    assert holds == turns + turns  # the start's orientation turned by none, x, y; in two planes
    for c in cuts:
        assert np.allclose(c.lift(c.scene.start)[:3], scene.start[:3])
    assert _slices(load_scene("lhole", {"radius": 5.0})) == []  # a planar scene is its own slice


def test_the_hands_drift_is_slow_and_within_the_amplitude() -> None:
    from planner.virtual_user import _jitter_signal

    freqs, phases, amps = _jitter_signal(np.random.default_rng(0), 4, 0.3)
    assert freqs.shape == phases.shape == amps.shape == (3, 4)
    assert freqs.min() >= 0.15 and freqs.max() <= 0.8
    assert phases.min() >= 0.0 and phases.max() <= 2 * math.pi
    assert amps.min() >= 0.3 * 0.3 / 3 and amps.max() <= 0.3 / 3
    # spread over the ranges, not stuck at one end
    assert freqs.max() - freqs.min() > 0.3 and amps.max() - amps.min() > 0.03
    assert phases.max() - phases.min() > math.pi


def test_the_hands_drift_off_a_straight_way_is_capped_by_the_scenes_budget_and_tapered_at_the_ends() -> None:
    # at radius 20 (21 loosened) the wall is a sliver at |y| > 21 and the way is the straight line y = 0,
    # yaw 0, so every sample's y is the hand's drift; a jitter of 10 is capped at 0.15 of the penetration budget
    scene = load_scene("lhole", {"radius": 20.0})
    params = VirtualUserParams(jitter=10.0)
    t0 = time.perf_counter()
    vu = capture(scene, seed=2, params=params)
    elapsed = time.perf_counter() - t0
    assert 0.0 < vu.user_s <= elapsed
    assert vu.samples[0].t == 0.0 and vu.samples[0].q == scene.start and vu.samples[-1].q == scene.goal
    cap = 0.15 * penetration_budget(scene)
    radius = math.hypot(13.5, 10.75)
    ys = [s.q[1] for s in vu.samples]
    assert 0.3 * cap < max(abs(y) for y in ys) <= cap
    for s in vu.samples:
        x, y, yaw = s.q
        along = x + 25.0  # travel from the start, give or take the drift along x
        taper = min(1.0, (along + cap) / 3.0, (50.0 - along + cap) / 3.0)
        assert abs(y) <= cap * max(taper, 0.0) + 1e-9
        assert abs(yaw) <= cap / radius + 1e-9
    for a, b in zip(vu.samples[:-1], vu.samples[1:]):
        dt = b.t - a.t
        # slow: at most 0.8 Hz at the capped amplitude, plus the taper's growth over the step
        assert abs(b.q[1] - a.q[1]) <= 2 * math.pi * 0.8 * cap * dt + cap * 1.4 * params.speed * dt / 3.0 + 1e-9


def _along_x(scene: Any, budget: float, seed: int | None, purse: Purse) -> list[np.ndarray]:
    """A way found at once: the straight line from the start to the goal (the hole scenes' y = 0 at r20)."""
    return [np.asarray(scene.start, dtype=np.float64), np.asarray(scene.goal, dtype=np.float64)]


@pytest.mark.parametrize("name", ["lhole", "lhole3d"])
def test_a_slow_hand_along_a_known_way_drifts_slowly_capped_and_tapered_and_the_same_for_its_seed(
    monkeypatch: pytest.MonkeyPatch, name: str
) -> None:
    """The way is given (no planner): every sample's offset from the line y = z = 0, yaw 0 is the hand's drift.

    At speed 2 a step moves about 0.2, so the tapers over the first and the
    last 3 units of travel hold about 15 samples each; the drift's own x
    offset leaves the travel known to within the cap.
    """
    import planner.virtual_user as vu_mod

    monkeypatch.setattr(vu_mod, "_find_way", _along_x)
    scene = load_scene(name, {"radius": 20.0})
    params = VirtualUserParams(jitter=10.0, speed=2.0)
    vu = capture(scene, seed=4, params=params)
    again = capture(scene, seed=4, params=params)
    assert again.samples == vu.samples  # the hand is the seed's
    assert vu.header.device == "virtual_user"
    assert capture(scene, seed=5, params=params).samples != vu.samples
    assert vu.samples[0].q == scene.start and vu.samples[-1].q == scene.goal
    cap = 0.15 * penetration_budget(scene)
    with World(scene) as world:
        radius = world.part_radius
    k = 2 if name == "lhole" else 3
    offs, turns = [], []
    for s in vu.samples:
        along = s.q[0] + 25.0  # the travel, give or take the drift along x (at most the cap)
        taper = max(0.0, min(1.0, (along + cap) / 3.0, (50.0 - along + cap) / 3.0))
        off = np.abs(np.asarray(s.q[1:k]))
        if name == "lhole":
            turn = abs(s.q[2])
        else:
            q = np.asarray(s.q[3:])
            assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-9)
            turn = 2.0 * math.atan2(float(np.linalg.norm(q[:3])), abs(float(q[3])))
        # each dimension's drift is at most the cap, tapered; a turn is the drift over the part's radius
        assert off.max() <= cap * taper + 1e-9, (s, taper)
        assert turn <= math.sqrt(1 if name == "lhole" else 3) * cap * taper / radius + 1e-9, (s, taper)
        offs.append(off.max())
        turns.append(turn)
    # present: away from the ends the drift reaches a good part of the cap, in position and in turn
    assert max(offs) > 0.3 * cap and max(turns) > 0.3 * cap / radius
    for a, b in zip(vu.samples[:-1], vu.samples[1:]):
        dt = b.t - a.t
        # slow: at most 0.8 Hz at the capped amplitude, plus the taper's growth over the step
        grow = 2 * math.pi * 0.8 * cap * dt + cap * 1.4 * params.speed * dt / 3.0 + 1e-9
        assert np.abs(np.asarray(b.q[1:k]) - np.asarray(a.q[1:k])).max() <= grow


def test_a_user_stuck_in_a_widened_hole_widens_it_again_and_plans_with_its_seed(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import planner.virtual_user as vu_mod

    tried: list[tuple[float, float, int | None]] = []
    purses: list[Purse] = []

    def stuck_twice(scene: Any, budget: float, seed: int | None, purse: Purse) -> list[np.ndarray] | None:
        tried.append((scene.params["radius"], budget, seed))
        purses.append(purse)
        return _along_x(scene, budget, seed, purse) if len(tried) == 3 else None

    monkeypatch.setattr(vu_mod, "_find_way", stuck_twice)
    scene = load_scene("lhole", {"radius": 8.0})
    vu = capture(scene, seed=7, params=VirtualUserParams(plan_timeout=8.0, escalations=3))
    # widened by 1, 1.5, 2 (half a margin more each time); half the time first, the rest shared
    assert tried == [(9.0, 4.0, 7), (9.5, 4.0 / 3, 7), (10.0, 4.0 / 3, 7)]
    # every attempt spends from the one purse of the capture: 8 s of checks, none spent by these stand-ins
    assert all(p is purses[0] for p in purses) and purses[0] == Purse.of(8.0)
    assert vu.loosened.params["radius"] == 10.0 and vu.loosened.extra["loosening"] == {"hole_margin": 2.0}
    assert vu.samples[0].q == scene.start and vu.samples[-1].q == scene.goal


class _Searches:
    """A stand-in for the user's searches: records each one and succeeds (start to goal) only at call ``win``."""

    def __init__(self, win: int = 0) -> None:
        self.win = win
        self.calls: list[tuple[str, str, tuple[float, ...], tuple[float, ...], float, int | None]] = []

    def __call__(self, world: World, seconds: float, seed: int | None, purse: Purse) -> Any:
        from types import SimpleNamespace

        s = world.scene
        self.calls.append((s.name, s.space, tuple(s.bounds_low), tuple(s.bounds_high), seconds, seed))
        won = len(self.calls) == self.win
        return SimpleNamespace(success=won, path=[np.asarray(s.start), np.asarray(s.goal)] if won else [])


def test_an_se3_user_tries_the_flat_slice_then_each_quarter_turn_briefly_then_six_dimensions(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import planner.virtual_user as vu_mod
    from planner.virtual_user import _find_way

    scene = load_scene("lhole3d", {"radius": 5.0})
    searches = _Searches()
    monkeypatch.setattr(vu_mod, "_search", searches)
    assert _find_way(scene, 10.0, 3, Purse.of(30.0)) is None
    # a built-in scene gets no corridor: the flat slice with 0.8 of the budget, five other slices 0.75 s
    # each, then the whole SE(3) scene with the rest
    assert [(c[0], c[1], c[4], c[5]) for c in searches.calls] == [
        ("lhole3d-planar", "se2", 8.0, 3),
        *[("lhole3d-plane", "se2", 0.75, 3)] * 5,
        ("lhole3d", "se3", pytest.approx(2.0), 3),
    ]
    # found in the third slice (a quarter turn about y): the route starts and ends at the scene's own start
    # and goal and holds the part turned in between, at the slice's height
    monkeypatch.setattr(vu_mod, "_search", _Searches(win=3))
    route = _find_way(scene, 10.0, 3, Purse.of(30.0))
    assert route is not None and len(route) == 4
    assert np.allclose(route[0], scene.start) and np.allclose(route[-1], scene.goal)
    turned = (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))
    for q, end in zip(route[1:3], (scene.start, scene.goal)):
        assert np.allclose(q[:3], end[:3]) and np.allclose(np.abs(q[3:]), np.abs(turned))
    # a planar scene is searched as it is, with the whole budget
    flat = _Searches(win=1)
    monkeypatch.setattr(vu_mod, "_search", flat)
    plane = load_scene("lhole", {"radius": 5.0})
    way = _find_way(plane, 10.0, 2, Purse.of(30.0))
    assert [(c[0], c[1], c[4], c[5]) for c in flat.calls] == [("lhole", "se2", 10.0, 2)]
    assert way is not None and [tuple(q) for q in way] == [plane.start, plane.goal]


def test_an_se3_scene_files_user_heads_straight_for_the_goal_after_the_flat_slice(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import planner.virtual_user as vu_mod
    from planner.virtual_user import _find_way

    scene = load_scene(str(SCENES / "lhole3d_mesh.toml"), {})
    searches = _Searches(win=2)
    monkeypatch.setattr(vu_mod, "_search", searches)
    route = _find_way(scene, 10.0, 5, Purse.of(30.0))
    assert route is not None and [tuple(q) for q in route] == [scene.start, scene.goal]
    (_, space0, *_), (name, space, low, high, seconds, seed) = searches.calls
    assert space0 == "se2" and space == "se3" and seconds == 10.0 and seed == 5
    # the corridor: the start-goal box half the part's radius wider, within the scene's bounds
    pad = 0.5 * scene.part.radius("se3")
    box = np.array([scene.start[:3], scene.goal[:3]])
    assert low == pytest.approx(tuple(np.maximum(scene.bounds_low, box.min(axis=0) - pad)))
    assert high == pytest.approx(tuple(np.minimum(scene.bounds_high, box.max(axis=0) + pad)))
    assert np.all(np.asarray(high) - np.asarray(low) < np.asarray(scene.bounds_high) - np.asarray(scene.bounds_low))
    # nothing found: no way, after the corridor, the other slices and the whole scene
    lost = _Searches()
    monkeypatch.setattr(vu_mod, "_search", lost)
    assert _find_way(scene, 10.0, 5, Purse.of(30.0)) is None
    assert [c[1] for c in lost.calls[:2]] == ["se2", "se3"] and lost.calls[-1][1:2] == ("se3",)
    assert lost.calls[-1][4] == pytest.approx(2.0) and len(lost.calls) > 3


def test_a_capture_does_not_depend_on_what_ran_before_it_in_the_process() -> None:
    # OMPL seeds each RNG it makes from one process-wide generator, which every search moves on (here
    # another capture's, and RNGs made by hand): a sweep's take of seed N used to depend on how far the
    # plans before it drew, and so, where a plan's time cap cut it, on the machine's load
    import ompl.util as ou

    scene = load_scene("lhole", {"radius": 7.0})
    first = capture(scene, seed=3)
    other = capture(scene, seed=4)
    [ou.RNG().uniform01() for _ in range(3)]
    again = capture(scene, seed=3)
    assert [s.q for s in again.samples] == [s.q for s in first.samples]
    assert [s.q for s in other.samples] != [s.q for s in first.samples]  # the seed does choose the way
    # and the take is a take: from the start to the goal, its depths those of the model of the scene
    assert first.samples[0].q == pytest.approx(scene.start) and first.samples[-1].q == pytest.approx(scene.goal)
    depths = [max(0.0, model_penetration(s.q, 7.0)) for s in first.samples]
    assert [s.penetration for s in first.samples] == pytest.approx(depths, abs=1e-3)

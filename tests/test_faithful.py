"""The plan keeps the user's way of moving, and a blocked plan says where and by how much.

Checked by means the pipeline does not use: the origin deviation by plain
point-to-segment distances, the path's validity and the nearest pair's place
by the separating-axis model of `tests.geometry_model`, and the clearance
deficit against the L part's analytic passage condition.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from planner.failure import DeficitParams
from planner.pipeline import InteractivePlanner, PipelineParams
from planner.rough_variants import sloppy_hand, wrong_side
from sim import World
from sim.recording import Sample, load_recording
from tests import geometry_model as gm

REPO = Path(__file__).resolve().parents[1]
R5 = REPO / "recordings" / "lhole_r5.jsonl"
R22 = REPO / "recordings" / "lhole_r2.2.jsonl"


def origin_deviation(path: np.ndarray, rough: np.ndarray, step: float = 0.25) -> tuple[float, float]:
    """Mean and max distance of the path's origin (every ``step`` along x, y) to the rough polyline."""
    pts = [path[0, :2]]
    for a, b in zip(path[:-1, :2], path[1:, :2]):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
        pts.extend(a + (b - a) * (i / n) for i in range(1, n + 1))
    p = np.asarray(pts)
    a, b = rough[:-1, :2], rough[1:, :2]
    ab = b - a
    t = np.clip(((p[:, None] - a[None]) * ab[None]).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    d = np.linalg.norm(p[:, None] - (a[None] + t[..., None] * ab[None]), axis=-1).min(axis=1)
    return float(d.mean()), float(d.max())


def _plan(world: World, samples: list[Sample], seed: int, params: PipelineParams | None = None):  # type: ignore[no-untyped-def]
    pen = max(s.penetration for s in samples)
    return InteractivePlanner(world, params, seed=seed).plan(samples, max_penetration=pen).report


@pytest.mark.parametrize("kind", ["sloppy", "wrong side"])
def test_the_path_stays_near_a_careless_users_path(lhole5: World, kind: str) -> None:
    take = list(load_recording(R5).samples)
    samples = sloppy_hand(lhole5, take, 3) if kind == "sloppy" else wrong_side(lhole5, take, shift=2.5)
    rough = np.array([s.q for s in samples])
    assert max(gm.penetration(q, 5.0) for q in rough) > 1.0  # the hand really went into the wall
    rep = _plan(lhole5, samples, seed=7)
    assert rep.success
    path = np.array(rep.path)
    assert gm.path_penetration(path.tolist(), 5.0, step=0.05) < 0.05  # valid by the other model
    mean, worst = origin_deviation(path, rough)
    # the targets, for the wrong side too, where the user squeezed 2.5 into wall_top all along the
    # crossing and the part must leave it that far there (a loop the connection left there, which no jump
    # within the deviation limit could cut, had held it at 1.11)
    assert mean <= 1.0 and worst <= 5.0, (mean, worst)
    # the report's origin measure agrees with this one (both over the origin's travel; here every 0.25 of it)
    assert rep.user_deviation["origin_max"] == pytest.approx(worst, abs=0.6)
    assert rep.user_deviation["origin_mean"] == pytest.approx(mean, abs=0.1)


def _hole_distance(q: tuple[float, ...]) -> float:
    """Distance from the part at ``q`` to the nearest corner of the r2.2 hole's mouths (separating-axis model)."""
    corners = [np.array([sx * 3.5, sy * 2.2]) for sx in (-1, 1) for sy in (-1, 1)]
    best = math.inf
    for arm in gm.l_part(*q[:3]):
        for c in corners:
            for i in range(4):
                a, b = arm[i], arm[(i + 1) % 4]
                t = float(np.clip(np.dot(c - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0))
                best = min(best, float(np.linalg.norm(c - (a + t * (b - a)))))
    return best


#: The L part (arms 4.5 thick) through the r2.2 hole (4.4 wide, 7 long). When the L's outer corner is
#: in the middle of the hole, one arm leaves each end: at an angle a to the wall's normal they need
#: 3.5 tan a + t / cos a and 3.5 cot a + t / sin a of the width, least at 45 degrees: 3.5 + t sqrt 2.
#: Eroded by d per side (t = 4.5 - 2 d), the L passes only if 3.5 + (4.5 - 2 d) sqrt 2 <= 4.4.
ANALYTIC_DEFICIT = (4.5 - (4.4 - 3.5) / math.sqrt(2.0)) / 2.0  # ~1.932
#: The whole L at 45 degrees needs 3.5 + 4.5 sqrt 2 of width: the hole must grow by that less 4.4.
ANALYTIC_OPENING = 3.5 + 4.5 * math.sqrt(2.0) - 4.4  # ~5.46


#: How close the deficits come to the geometry's: the search's bracket (0.025 per side, or in the hole's
#: half-width), the probes' last success up to one more bracket above it, and below, what can slip between two
#: checks of a motion (tolerance + resolution / 2 per side).
DEFICIT_ABOVE = 0.05
DEFICIT_BELOW = 0.03


def _best_fit_at_the_hole(erosion: float) -> float:
    """The least overlap (<= 0: free) of the eroded L with the r2.2 walls, its outer corner in the hole at 45 degrees."""
    best = math.inf
    for yaw in (-math.pi / 4, 3 * math.pi / 4):  # the two arms leave the hole on opposite sides
        c, s = math.cos(yaw), math.sin(yaw)
        corner = (13.5 - erosion, -2.25 + erosion)  # the L's outer corner in the part's frame
        wx, wy = c * corner[0] - s * corner[1], s * corner[0] + c * corner[1]
        for cx in np.arange(-0.5, 0.51, 0.25):
            for cy in np.arange(-4.0, 4.001, 0.05):
                part = gm.eroded_l_part(cx - wx, cy - wy, yaw, erosion)
                best = min(best, gm.polygons_penetration(part, 2.2))
    return best


def test_the_analytic_passage_condition_agrees_with_the_separating_axis_model() -> None:
    # the reference value of the deficit tests below, checked by the independent model: just above it the
    # eroded L fits the hole at 45 degrees, just below it does not
    assert _best_fit_at_the_hole(ANALYTIC_DEFICIT + 0.01) <= 0.0
    assert _best_fit_at_the_hole(ANALYTIC_DEFICIT - DEFICIT_BELOW) > 0.0


def test_the_deficit_search_is_not_stopped_by_a_failure_far_below_a_success() -> None:
    from planner.failure import _smallest

    # a model of the probes: a way exists from the threshold up, but a probe guided by a success farther than
    # `reach` above it misses a way that is less than 0.3 wide (as the pipeline's probes near a closing passage)
    for threshold, cap in ((1.932, 2.1375), (2.732, 7.62), (0.3, 7.62)):
        last: list[float] = []

        def connects(x: float, threshold: float = threshold, last: list[float] = last, reach: float = 0.5) -> bool:
            ok = x >= threshold and not (last and last[-1] - x > reach and x < threshold + 0.3)
            if ok:
                last.append(x)
            return ok

        found = _smallest(connects, cap, 0.025, math.inf, max_probes=20)
        assert found is not None and threshold <= found <= threshold + 0.025, (threshold, found)


def test_the_deficit_search_stops_when_its_checks_are_spent_whatever_the_clock() -> None:
    from planner.failure import _continued, _smallest

    # a model of the probes: each spends its budget when it fails and a tenth of it when it connects; a way
    # exists from 1.13 up. With its checks spent the search stops at its last success, never starting a probe
    # that has less than its own budget left
    params = DeficitParams(first_checks=3000, probe_checks=1000, search_checks=3000)
    tried: list[tuple[float, int]] = []

    def probe(x: float, guide: Sequence[Sample], checks: int) -> tuple[list[Sample] | None, int]:
        tried.append((x, checks))
        return (list(guide) if x >= 1.13 else None), (checks // 10 if x >= 1.13 else checks)

    connects, more = _continued(probe, [Sample(0.0, (0.0, 0.0, 0.0), 0.0)], params)
    found = _smallest(connects, 8.0, 0.025, math.inf, max_probes=50, more=more)
    spent = sum(c // 10 if x >= 1.13 else c for x, c in tried)
    assert found is not None and found >= 1.13 and any(x == found for x, _ in tried)
    assert spent <= params.search_checks + params.probe_checks  # the last probe started with its budget left
    assert len(tried) < 50 and found - 1.13 > 0.025  # stopped by the count, before the bracket closed
    # the same search again: the same probes (nothing here depends on the clock)
    again: list[tuple[float, int]] = []
    tried, first = again, tried
    connects, more = _continued(probe, [Sample(0.0, (0.0, 0.0, 0.0), 0.0)], params)
    assert _smallest(connects, 8.0, 0.025, math.inf, max_probes=50, more=more) == found and again == first


def test_a_failing_deficit_probe_spends_its_own_budget_not_its_plans_retraction() -> None:
    from planner.failure import PROBE_KEEP, _probe
    from planner.virtual_user import shrink_part

    # eroded by 1.5 per side the L still does not pass the r2.2 hole (it needs 1.932): the probe fails, and
    # with its whole plan within its budget it spends that, where its retraction alone took some 36,000
    rec = load_recording(R22)
    samples = list(rec.samples)
    assert _best_fit_at_the_hole(1.5) > 0.0
    slow = DeficitParams(probe_budget=600.0)  # the count, not the clock, ends it
    found, spent = _probe(shrink_part(rec.scene_spec(), 1.5, PROBE_KEEP), samples, 1, slow, math.inf, 5000)
    assert found is None
    # the budget, the descent under way (a trial and its landing), and the failure's depth at every sample
    assert 5000 <= spent <= 5000 + 32 + len(samples) + 2, spent


@pytest.mark.parametrize("seed", [1, 2])
def test_a_blocked_take_is_reported_where_the_user_was_stopped(lhole22: World, seed: int) -> None:
    # with seed 2 the crossing's seeds are made again at the user's progress (`_held_seeds`); they used to
    # walk down wall_top's face to y = -19 and the failure's pair was reported there, 23 from the user
    rec = load_recording(R22)
    # wall-clock caps far beyond what the counts need, so a loaded machine does not cut the search
    # and a count far beyond the default's, so the searches run to their bracket
    params = PipelineParams(
        time_budget=120.0, deficit=DeficitParams(probe_budget=30.0, budget=60.0, search_checks=1_000_000)
    )
    rep = _plan(lhole22, list(rec.samples), seed=seed, params=params)
    assert not rep.success
    f = rep.failure
    assert f is not None
    # the trees' nearest pair at the hole, not at the wall's far ends (|y| 22-30, where the trees wandered)
    for q in f.nearest_pair:
        assert abs(q[1]) < 10.0 and _hole_distance(q) < 10.0, q
    # where the user pushed through: both walls, positive depths, the contact points at the hole
    user = [i for i in f.interference if i.side == "user"]
    assert {i.obstacle for i in user} == {"wall_top", "wall_bottom"}
    assert all(i.depth > 0 for i in user)
    assert all(abs(i.point[0]) <= 3.5 + 1e-3 and abs(i.point[1]) < 6.0 for i in user)
    # the deficits: what the geometry says, within the search's tolerance (the opening in width: twice it)
    assert f.clearance_deficit is not None
    assert -DEFICIT_BELOW <= f.clearance_deficit - ANALYTIC_DEFICIT <= DEFICIT_ABOVE, f.clearance_deficit
    assert f.opening_deficit is not None
    assert -2 * DEFICIT_BELOW <= f.opening_deficit - ANALYTIC_OPENING <= 2 * DEFICIT_ABOVE, f.opening_deficit
    assert "wall_top" in f.suggestion and "wall_bottom" in f.suggestion
    assert f"{2 * f.clearance_deficit:.2g} thinner" in f.suggestion


def test_smoothing_cuts_a_detour_and_keeps_the_users_turn(lhole8: World) -> None:
    from planner.smoothing import RoughPath, smooth_within

    # the user's U in free space (heading fixed), and a connected path along it with one detour 8 up
    u = [(-35.0, -10.0), (-35.0, 0.0), (-25.0, 0.0), (-25.0, -10.0)]
    rough = [(x, y, 0.0) for (x, y) in np.vstack([np.linspace(a, b, 11) for a, b in zip(u[:-1], u[1:])])]
    path = [*rough[:13], (-30.0, 8.0, 0.0), *rough[17:]]
    assert lhole8.check_path(path).valid
    out = smooth_within(lhole8, path, RoughPath(lhole8, rough), limit=1.0, window=50)
    assert len(out) < len(path)
    _, worst = origin_deviation(np.array(out), np.array(rough))
    assert worst <= 1.0 + 1e-6  # the detour is cut, the U is not (cutting it would be 10 off)
    assert lhole8.check_path(out).valid


def test_smoothing_under_a_deep_takes_limit_keeps_to_where_the_user_moved_freely(lhole8: World) -> None:
    from planner.smoothing import RoughPath, smooth_within

    # a take whose deepest push (elsewhere) sets a limit of 6, and a free U connected along the user's own
    # samples: shortcuts may straighten it only as far as the slack lets them stray from the user
    u = [(-35.0, -10.0), (-35.0, 0.0), (-25.0, 0.0), (-25.0, -10.0)]
    rough = [(x, y, 0.0) for (x, y) in np.vstack([np.linspace(a, b, 11) for a, b in zip(u[:-1], u[1:])])]
    assert lhole8.check_path(rough).valid
    rp = RoughPath(lhole8, rough)
    loose = smooth_within(lhole8, rough, rp, limit=6.0, window=50)
    kept = smooth_within(lhole8, rough, rp, limit=6.0, window=50, slack=0.5)
    assert origin_deviation(np.array(loose), np.array(rough))[1] > 2.0  # the limit alone cuts the U's corners
    assert origin_deviation(np.array(kept), np.array(rough))[1] <= 0.5 + 1e-6
    assert len(kept) < len(rough) and lhole8.check_path(kept).valid


def test_a_detour_found_in_a_wide_tube_is_pulled_back_where_the_way_allows(lhole5: World) -> None:
    from planner.connect import pull_towards, tube_centres

    # the user went straight along y = 8 left of the wall; a tree path rose to y = 20 on the way: in free
    # space the detour comes all the way back to the tube's rim
    guide = np.array([(-40.0 + 2.0 * i, 8.0, 0.0) for i in range(11)])
    path = [tuple(guide[0]), (-30.0, 20.0, 0.3), tuple(guide[-1])]
    assert lhole5.check_path(path).valid
    out = pull_towards(lhole5, path, tube_centres("se2", guide, 1.5), 3.0)
    assert out[0] == path[0] and out[-1] == path[-1] and len(out) == 3
    assert origin_deviation(np.array(path), guide)[1] > 10.0
    assert origin_deviation(np.array(out), guide)[1] <= 3.0 + 1e-6
    assert gm.path_penetration([list(q) for q in out], 5.0, step=0.05) < 0.05  # valid by the other model
    # the user pushed 3 deep into the wall (x = -14: the arm's end at x = -0.5); the path keeps clear of it
    # 1 to 1.5 off its face. Into a tube of 2 the part would be 1 deep: it moves only as far as it stays out
    inside = np.array([(-14.0, 8.0 + i, 0.0) for i in range(11)])
    assert gm.penetration(tuple(inside[5]), 5.0) > 2.9
    clear = [(-18.0, 8.0, 0.0), (-19.0, 13.0, 0.0), (-18.0, 18.0, 0.0)]
    assert lhole5.check_path(clear).valid
    moved = pull_towards(lhole5, clear, tube_centres("se2", inside, 1.0), 2.0)
    assert gm.path_penetration([list(q) for q in moved], 5.0, step=0.05) < 0.05
    assert -19.0 < moved[1][0] <= -17.0 and moved[1][1:] == clear[1][1:]  # part of the way, straight at the guide


@pytest.mark.parametrize("limit", [4.0, 8.0])
def test_a_vertex_retracted_off_the_users_path_is_turned_back_onto_it(lhole5: World, limit: float) -> None:
    from planner.smoothing import DRAW_TURNS, RoughPath, towards_user

    # the user pushed the L (turned half round: its short arm trails, pointing down) along y = 5.5 into the
    # hole's upper edge (wall_top from y = 5), the long arm's end 1.8 past the wall's face; the connected
    # path's vertex there was retracted 3.5 straight down, where a move back up alone hits wall_top again:
    # a turn about the origin frees the arm's end instead
    user = (-15.2, 5.5, math.pi)
    rough = [(-30.0, 5.5, math.pi), user, (-30.0, -2.0, math.pi)]
    assert gm.penetration(user, 5.0) > 0.5
    retracted = (-15.2, 2.0, math.pi)
    path = [rough[0], retracted, rough[2]]
    assert gm.path_penetration([list(q) for q in path], 5.0, step=0.05) < 0.05
    rp = RoughPath(lhole5, rough)
    out = towards_user(lhole5, path, rp, limit=limit, checks=5000)
    assert np.allclose(out[0], path[0]) and np.allclose(out[2], path[2])
    before, _ = origin_deviation(np.array(path), np.array(rough))
    after, worst = origin_deviation(np.array(out), np.array(rough))
    assert worst < 3.5 - 1.0 and after < before, (before, after)  # drawn at least 1 back towards the user
    # by a turn: the move alone would put the arm back into the wall
    assert abs(math.remainder(out[1][2] - math.pi, 2 * math.pi)) > 0.05
    assert gm.path_penetration([list(q) for q in out], 5.0, step=0.05) < 0.05  # valid by the other model
    # no corner of the part strays farther than the limit from the closest placement along the user's path
    users = [np.vstack(gm.l_part(-30.0 + 14.8 * t, 5.5, math.pi)) for t in np.linspace(0.0, 1.0, 297)]

    def gap(q: Sequence[float]) -> float:
        moved = np.vstack(gm.l_part(float(q[0]), float(q[1]), float(q[2])))
        return min(float(np.linalg.norm(moved - u, axis=1).max()) for u in users)

    assert gap(out[1]) <= limit + 1e-6
    # and turned by the least the wall allows there: no other turn of the draw's (of the retracted vertex's
    # yaw) to the same origin that the model finds clear (by 0.05, its vertex and motions) keeps the part
    # closer to the user's placements, whatever larger turn the limit would allow
    x, y = float(out[1][0]), float(out[1][1])
    clear = [
        (x, y, retracted[2] + a)
        for a in DRAW_TURNS
        if gm.path_penetration([list(path[0]), [x, y, retracted[2] + a], list(path[2])], 5.0, step=0.05) < -0.05
    ]
    assert clear and gap(out[1]) <= min(gap(q) for q in clear) + 1e-6, (out[1], [(q[2], gap(q)) for q in clear])


def test_a_vertex_the_wall_holds_off_at_the_users_heading_is_turned_to_the_users_position(lhole5: World) -> None:
    from planner.smoothing import RoughPath, towards_user

    # the user pushed the L through the hole at yaw -0.3, 1.5 above where the wall lets it be at that yaw
    # (the arm's tilted section through the wall is taller than the arm): the retracted path runs along that
    # edge. Turned to yaw 0 the arm is free up to y = 2.75 in the hole, so a turn brings the origin nearer the
    # user's, at corners farther from the user's placements than the take's depth, by about the turn's swing
    rough = [(-2.0, 3.7, -0.3), (0.0, 3.1, -0.3), (2.0, 2.5, -0.3)]
    path = [(-2.0, 2.13, -0.3), (0.0, 1.51, -0.3), (2.0, 0.89, -0.3)]
    assert gm.path_penetration([list(q) for q in path], 5.0, step=0.05) < -0.04  # clear by the other model
    depth = max(gm.penetration(q, 5.0) for q in rough)
    assert 1.4 < depth < 1.6  # within the teleop proxy's limit on r5 (2.025): a take a person can record
    out = towards_user(lhole5, path, RoughPath(lhole5, rough), limit=depth, checks=5000)
    assert np.allclose(out[0], path[0]) and np.allclose(out[2], path[2])
    assert gm.path_penetration([list(q) for q in out], 5.0, step=0.05) < 0.05
    polyline = np.array(rough)

    def origin_gap(q: Sequence[float]) -> float:
        return origin_deviation(np.array([q, q]), polyline)[1]

    assert origin_gap(path[1]) > 1.5 and origin_gap(out[1]) < origin_gap(path[1]) - 0.5, (path[1], out[1])
    turn = abs(math.remainder(out[1][2] + 0.3, 2 * math.pi))
    assert turn > 0.05  # by a turn: at the user's heading the wall holds the part where it was
    users = [
        np.vstack(gm.l_part(*(np.array(a) + (np.array(b) - np.array(a)) * t)))
        for a, b in zip(rough[:-1], rough[1:])
        for t in np.linspace(0.0, 1.0, 201)
    ]
    moved = np.vstack(gm.l_part(float(out[1][0]), float(out[1][1]), float(out[1][2])))
    gap = min(float(np.linalg.norm(moved - u, axis=1).max()) for u in users)
    rim = float(np.linalg.norm(np.vstack(gm.l_part(0.0, 0.0, 0.0)), axis=1).max())  # the farthest corner, 17.26
    # beyond the depth by the corners, never by more than the turn swings the part's farthest corner
    assert depth < gap <= depth + 2.0 * rim * math.sin(turn / 2.0) + 1e-6, (gap, depth, turn)


def test_a_shortcut_may_not_stay_as_far_as_one_far_vertex_all_along(lhole8: World) -> None:
    from planner.smoothing import RoughPath, smooth_within

    # the user went straight along y = 0 in free space; the connected path starts and ends 2 off it and
    # follows it closely but for one vertex 3 off. The straight jump from end to end stays 2 off all along:
    # less than that vertex plus the slack, but far more than the path it replaces almost everywhere
    rough = [(x, 0.0, 0.0) for x in np.linspace(-40.0, -22.0, 19)]
    path = [(-40.0, 2.0, 0.0), *[(x, 3.0 if x == -31.0 else 0.0, 0.0) for x in range(-38, -23)], (-22.0, 2.0, 0.0)]
    assert lhole8.check_path(path).valid
    out = smooth_within(lhole8, path, RoughPath(lhole8, rough), limit=6.0, window=50, slack=0.5)
    mean, worst = origin_deviation(np.array(out), np.array(rough))
    assert len(out) < len(path) and lhole8.check_path(out).valid
    assert mean <= 0.5 and worst <= 2.0 + 1e-6, (mean, worst)  # the spike cut, the path kept on the user's line


def test_a_part_cut_exactly_into_slivers_is_eroded_in_its_coarse_pieces() -> None:
    """The L of r2.2 cut across its thickness into 12 slabs 0.75 thick, with its two arms as coarse pieces.

    Eroded slab by slab, the largest erosion (0.95 of a slab's half
    thickness, 0.36) is far below the 1.93 the L needs: no deficit could be
    found. Eroded in its arms, the deficit is the L's own, as the analytic
    passage condition gives it.
    """
    from dataclasses import replace

    from planner.failure import clearance_deficit, max_erosion
    from sim import BoxShape, PartSpec
    from tests.test_virtual_user import cut_box

    rec = load_recording(R22)
    scene = rec.scene_spec()
    long_arm, short_arm = scene.part.shapes
    assert isinstance(long_arm, BoxShape) and isinstance(short_arm, BoxShape)
    slabs = (*cut_box(long_arm, 6, 1), *cut_box(short_arm, 6, 0))
    cut = replace(scene, part=PartSpec("L", slabs, scene.part.color, feel=(long_arm, short_arm)))
    assert (
        max_erosion(replace(cut, part=replace(cut.part, feel=())))
        < 0.4
        < ANALYTIC_DEFICIT
        < max_erosion(cut.for_feel())
    )
    params = DeficitParams(probe_budget=30.0, budget=60.0, search_checks=1_000_000)
    found = clearance_deficit(cut, list(rec.samples), 1, params)
    assert found is not None
    assert -DEFICIT_BELOW <= found - ANALYTIC_DEFICIT <= DEFICIT_ABOVE, found

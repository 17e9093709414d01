"""A plan counts only from the scene's start to its goal: takes that stop short are connected or fail."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from planner.connect import ConnectParams
from planner.endpoints import anchor_take, endpoint_gaps
from planner.pipeline import InteractivePlanner, PipelineParams
from sim import World
from sim.recording import Sample, load_recording
from tests.geometry_model import path_penetration

REPO = Path(__file__).resolve().parents[1]
R22 = REPO / "recordings" / "lhole_r2.2.jsonl"
R8 = REPO / "recordings" / "lhole_r8.jsonl"


def _distance(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    return sum((x - y) ** 2 for x, y in zip(a, b)) ** 0.5


def test_anchoring_an_anchored_take_changes_nothing(lhole5: World) -> None:
    s = lhole5.scene
    take = [Sample(0.0, (-24.8, 0.1, 0.0)), Sample(1.0, (-10.0, 3.0, 0.2))]
    once = anchor_take(take, s.start, s.goal, space="se2", radius=lhole5.part_radius)
    twice = anchor_take(once, s.start, s.goal, space="se2", radius=lhole5.part_radius)
    assert once == twice
    assert once[0].q == tuple(s.start) and once[-1].q == tuple(s.goal) and len(once) == 3


def test_a_take_is_snapped_within_the_tolerance_inclusive_and_keeps_its_own_first_sample(lhole5: World) -> None:
    s = lhole5.scene
    # the first sample exactly the tolerance of travel from the start (the same yaw: the travel is the offset)
    take = [Sample(0.0, (-24.5, 0.0, 0.0), 0.3, (1.0, 0.0, 0.0)), Sample(2.0, (24.5, 0.0, 0.0), 0.0)]
    snapped = anchor_take(take, s.start, s.goal, space="se2", radius=lhole5.part_radius, tolerance=0.5)
    assert [x.q for x in snapped] == [tuple(s.start), tuple(s.goal)]
    assert (snapped[0].t, snapped[0].penetration, snapped[0].force) == (0.0, 0.3, (1.0, 0.0, 0.0))
    assert snapped[1].t == 2.0
    # a hair beyond it: the start and the goal are added instead
    added = anchor_take(take, s.start, s.goal, space="se2", radius=lhole5.part_radius, tolerance=0.5 - 1e-9)
    assert [x.q for x in added] == [tuple(s.start), take[0].q, take[1].q, tuple(s.goal)]


def test_anchoring_an_empty_take_is_an_error_that_says_so() -> None:
    with pytest.raises(ValueError, match="^a take needs at least one sample$"):
        anchor_take([], (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), space="se2", radius=1.0)


def test_endpoint_gaps_measure_how_far_a_path_stops_short(lhole5: World) -> None:
    s = lhole5.scene
    short = [s.start, (-10.86, 6.45, -0.98)]
    gaps = endpoint_gaps(short, s.start, s.goal, space="se2", radius=lhole5.part_radius)
    assert gaps.start == 0.0 and not gaps.ok
    assert gaps.goal >= _distance((-10.86, 6.45), (25.0, 0.0))  # at least the origin's own travel
    empty = endpoint_gaps([], s.start, s.goal, space="se2", radius=1.0)
    assert empty.ok is False and math.isinf(empty.start) and math.isinf(empty.goal)
    assert endpoint_gaps([s.start, s.goal], s.start, s.goal, space="se2", radius=1.0).ok


def test_a_take_that_stops_past_the_wall_is_connected_to_the_goal(lhole8: World) -> None:
    """The user lets go at x = 10: the pipeline bridges the free space left to the goal."""
    rec = load_recording(R8)
    take = [s for s in rec.samples if s.q[0] < 10.0]
    assert _distance(take[-1].q[:2], lhole8.scene.goal[:2]) > 10.0
    report = InteractivePlanner(lhole8, seed=1).plan(take, max_penetration=1.0).report
    assert report.success
    assert report.path[0] == tuple(lhole8.scene.start) and report.path[-1] == tuple(lhole8.scene.goal)
    assert (
        path_penetration([list(q) for q in report.path], radius=8.0) <= lhole8.scene.verified_depth
    )  # the analytic model agrees


def test_a_take_that_stops_at_the_wall_is_no_success_and_says_how_far_it_ended(lhole22: World) -> None:
    """Stuck left of the r2.2 hole (no way through exists): never a success, and the report says why."""
    rec = load_recording(R22)
    take = [s for s in rec.samples if s.q[0] < -12.0]
    # a budget no loaded machine runs out of (else the failure blames the clock, rightly, and not the
    # take's end): the segments before the wall join at once, and the last one is given up in 0.2 s
    tight = PipelineParams(
        time_budget=120.0, deficit=None, connect=ConnectParams(time_limit=0.2, retries=0, escalations=1)
    )
    report = InteractivePlanner(lhole22, tight, seed=1).plan(take, max_penetration=1.0).report
    assert not report.success and report.path == ()
    assert report.failure is not None
    gap = lhole22.distance_bound(take[-1].q, lhole22.scene.goal)  # the take's own end, before anchoring
    assert f"the take ended {gap:.1f} from the goal" in report.failure.suggestion

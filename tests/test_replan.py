"""Re-planning (the paper's Fig. 2): anchoring a take, the prefix after a failure, the splice, the progress."""

from __future__ import annotations

from pathlib import Path

from passage.replan import (
    PlanJob,
    Prefix,
    Progress,
    ProgressLogger,
    extend_prefix,
    overlay_of,
    plan_take,
    splice,
    spliced_report,
)
from planner.connect import ConnectParams
from planner.endpoints import anchor_take
from planner.pipeline import InteractivePlanner, PipelineParams
from planner.smoothing import RoughPath
from planner.stage_log import NullLogger
from sim import World
from sim.recording import Recording, Sample, load_recording, write_recording
from tests.geometry_model import path_penetration

REPO = Path(__file__).resolve().parents[1]
R5 = REPO / "recordings" / "lhole_r5.jsonl"
R8 = REPO / "recordings" / "lhole_r8.jsonl"
#: Connection so short that RRTConnect cannot find the L's way through the radius-5 hole on its own.
#: (the budget bounds the whole plan, retraction included: r2.2 needs ~1-2 s before its first connection)
TIGHT = PipelineParams(time_budget=8.0, connect=ConnectParams(time_limit=0.1, retries=0))


def failing_take(rec: Recording) -> list[Sample]:
    """The r5 rough path's first stretch in free space, then straight to the goal: the user never found the hole."""
    before = [s for s in rec.samples if s.q[0] < -20.0]
    return [*before, rec.samples[-1]]


def retake_from(rec: Recording, seed: tuple[float, ...]) -> list[Sample]:
    """A re-recorded take: from the seed, back to the r5 rough path clear of the wall, then along it to the goal."""
    k = max(i for i, s in enumerate(rec.samples) if s.q[0] < -15.0)
    t0 = rec.samples[k].t - 1.0
    rest = [Sample(s.t - t0, s.q, s.penetration, s.force) for s in rec.samples[k:]]
    return [Sample(0.0, seed, 0.0, (0.0, 0.0, 0.0)), *rest]


def _plan(world: World, samples: list[Sample], params: PipelineParams | None = None, start=None):  # noqa: ANN202, ANN001
    return InteractivePlanner(world, params, seed=1).plan(samples, max_penetration=1.0, start=start)


def test_anchor_snaps_near_ends_and_adds_far_ones(lhole5: World) -> None:
    s = lhole5.scene
    near = [Sample(0.0, (-24.9, 0.05, 0.0), 0.0, (0, 0, 0)), Sample(1.0, (24.95, 0.0, 0.01), 0.0, (0, 0, 0))]
    snapped = anchor_take(near, s.start, s.goal, space=s.space, radius=lhole5.part_radius)
    assert [x.q for x in snapped] == [tuple(s.start), tuple(s.goal)]
    far = [Sample(0.0, (-10.0, 10.0, 0.0), 0.0, (0, 0, 0)), Sample(1.0, (0.0, 20.0, 0.0), 0.0, (0, 0, 0))]
    added = anchor_take(far, s.start, s.goal, space=s.space, radius=lhole5.part_radius)
    assert [x.q for x in added] == [tuple(s.start), far[0].q, far[1].q, tuple(s.goal)]
    assert all(b.t >= a.t for a, b in zip(added, added[1:]))


def test_a_failed_take_leaves_the_connected_prefix_ending_at_the_failed_segments_seed(lhole5: World) -> None:
    rec = load_recording(R5)
    take = anchor_take(failing_take(rec), lhole5.scene.start, lhole5.scene.goal, space="se2", radius=lhole5.part_radius)
    result = _plan(lhole5, take, TIGHT)
    assert not result.report.success and result.report.failure is not None
    prefix = extend_prefix(Prefix.at(lhole5.scene.start), result, take)
    failed = result.connections[-1]
    assert not failed.success
    assert prefix.path[0] == tuple(lhole5.scene.start)
    assert prefix.seed == failed.q_a  # the last good seed: where the failed segment starts
    assert prefix.segments == result.report.failure.segment == len(result.connections) - 1
    assert lhole5.check_path(prefix.path).valid
    assert prefix.takes == 1 and prefix.rough[0].q == tuple(lhole5.scene.start)
    overlay = overlay_of(result.report.failure, prefix)
    assert overlay.seed == prefix.seed and overlay.nearest_pair == result.report.failure.nearest_pair


def test_splice_of_the_prefix_and_a_new_take_runs_start_to_goal_and_is_verified(lhole5: World) -> None:
    rec = load_recording(R5)
    scene = lhole5.scene
    take1 = anchor_take(failing_take(rec), scene.start, scene.goal, space="se2", radius=lhole5.part_radius)
    first = _plan(lhole5, take1, TIGHT)
    prefix = extend_prefix(Prefix.at(scene.start), first, take1)
    take2 = anchor_take(retake_from(rec, prefix.seed), prefix.seed, scene.goal, space="se2", radius=lhole5.part_radius)
    second = _plan(lhole5, take2, start=prefix.seed)
    assert second.report.success and second.report.path[0] == prefix.seed  # only the failed part was planned
    report = spliced_report(lhole5, prefix, second, take2)
    assert report.success and report.path_verified and report.failure is None
    assert report.path[0] == tuple(scene.start) and report.path[-1] == tuple(scene.goal)
    assert report.path[: len(prefix.path)] == prefix.path  # the connected prefix is kept as it was
    # re-checked by the independent model: the joint between prefix and replan included
    assert path_penetration([list(q) for q in report.path], radius=5.0) <= 1e-3 + 0.05 / 2 + 1e-6
    assert -(1e-3 + 0.05 / 2) <= report.path_min_distance <= 2 * lhole5.scene.resolution + 1e-3  # it touches
    assert report.num_seeds == prefix.seeds + second.report.num_seeds
    assert report.times_s.total >= first.report.times_s.total + second.report.times_s.total
    assert report.num_nodes == first.report.num_nodes + second.report.num_nodes
    # the splice adds no deviation of its own: against the union of both takes' samples,
    # each part is at least as close as against its own take (the tree paths themselves
    # wander by a run-dependent amount, so no absolute bound is asserted here)
    prefix_dev = RoughPath(lhole5, [s.q for s in prefix.rough]).deviation(prefix.path)["max"] if prefix.rough else 0.0
    assert report.user_deviation["max"] <= max(prefix_dev, second.report.user_deviation["max"]) + 1e-6


def test_splice_keeps_the_seed_once() -> None:
    prefix = Prefix(path=((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)))
    assert splice(prefix, [(1.0, 0.0, 0.0), (2.0, 0.0, 0.0)]) == ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (2.0, 0.0, 0.0))
    assert splice(prefix, []) == ()


def test_a_failure_in_a_retake_is_numbered_along_the_whole_plan(lhole5: World) -> None:
    rec = load_recording(R5)
    scene = lhole5.scene
    take1 = anchor_take(failing_take(rec), scene.start, scene.goal, space="se2", radius=lhole5.part_radius)
    prefix = extend_prefix(Prefix.at(scene.start), _plan(lhole5, take1, TIGHT), take1)
    again = [Sample(0.0, prefix.seed, 0.0, (0, 0, 0)), Sample(1.0, scene.goal, 0.0, (0, 0, 0))]
    result = _plan(lhole5, again, TIGHT, start=prefix.seed)
    report = spliced_report(lhole5, prefix, result, again)
    assert not report.success and report.failure is not None
    assert report.failure.segment == prefix.segments + result.report.failure.segment


def test_progress_names_every_stage_in_order(lhole8: World) -> None:
    rec = load_recording(R8)
    got: list[Progress] = []
    log = ProgressLogger(NullLogger(), got.append)
    result = InteractivePlanner(lhole8, logger=log, seed=1).plan(rec.samples, max_penetration=1.0)
    assert result.report.success
    stages = [p.stage for p in got]
    first = {s: stages.index(s) for s in ("start", "retraction", "connection", "smoothing", "done")}
    assert list(first.values()) == sorted(first.values())
    n = len(result.seeds) - 1
    assert f"connection {n}/{n}" in " ".join(p.text for p in got)


def test_plan_take_writes_the_report_of_the_whole_plan(tmp_path: Path) -> None:
    rec = load_recording(R8)
    take = tmp_path / "take.jsonl"
    write_recording(take, rec.header, rec.samples)
    scene = rec.scene_spec()
    out = plan_take(PlanJob(str(take), str(tmp_path / "take.report.json"), None, Prefix.at(scene.start), seed=1))
    assert out.status == "ok" and out.report is not None and out.prefix is None
    assert (tmp_path / "take.report.json").exists()
    assert out.report.path[0] == tuple(scene.start) and out.report.path[-1] == tuple(scene.goal)

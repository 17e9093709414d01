"""The interactive pipeline on shipped and fresh rough paths, checked by an independent model."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import ompl.util as ou
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from planner import pipeline
from planner.connect import Connection, ConnectParams
from planner.pipeline import InteractivePlanner, PipelineParams, PipelineResult, plan_recording
from planner.retraction import Retraction, RetractionParams, retract
from planner.seeds import FAR_FACTOR, FAR_SLACK, Seed, SeedParams, make_seeds
from planner.stage_log import NullLogger
from planner.virtual_user import capture
from sim import ParameterError, SceneSpec, World, load_scene
from sim.recording import Recording, Sample, load_recording
from sim.scenes import LONG_ARM, WALL_THICKNESS
from tests.geometry_model import path_penetration, penetration
from tests.test_baseline import pieces_miss_the_wall, run_passage

RECORDINGS = Path(__file__).resolve().parent.parent / "recordings"
# what can hide between two checks: tolerance + resolution / 2, plus the model's own sampling
SLIP = 1e-3 + 0.05 / 2 + 1e-6


@pytest.fixture(scope="module")
def r5_plan() -> Iterator[tuple[World, Recording, PipelineResult]]:
    """The shipped radius-5 recording planned once (seed 1), for the tests that read the outcome."""
    rec = load_recording(RECORDINGS / "lhole_r5.jsonl")
    with World(load_scene("lhole", {"radius": 5.0})) as world:
        yield (
            world,
            rec,
            InteractivePlanner(world, seed=1).plan(rec.samples, max_penetration=rec.header.max_penetration),
        )


def test_radius_5_recording_gives_a_verified_path_the_model_accepts(
    r5_plan: tuple[World, Recording, PipelineResult],
) -> None:
    world, rec, result = r5_plan
    rep = result.report
    assert rep.success and rep.path_verified
    assert rep.num_retractions > 0  # the rough path really was in collision
    assert max(penetration(s.q, 5.0) for s in rec.samples) > 0.3  # by the model too
    assert np.allclose(rep.path[0], world.scene.start) and np.allclose(rep.path[-1], world.scene.goal)
    assert path_penetration([list(q) for q in rep.path], radius=5.0) <= SLIP
    assert rep.path_min_distance >= -SLIP
    assert 0.0 <= rep.user_deviation["mean"] <= rep.user_deviation["max"]


def _travel(qs: list[np.ndarray]) -> np.ndarray:
    """Part travel along the rough path up to each sample: translation + 17.3 (the L's reach) x turn."""
    steps = [0.0] + [
        float(np.hypot(*(b[:2] - a[:2]))) + 17.3 * abs((b[2] - a[2] + math.pi) % (2 * math.pi) - math.pi)
        for a, b in zip(qs[:-1], qs[1:])
    ]
    return np.cumsum(steps)


def test_seeds_stay_dense_where_the_rough_path_is_inside_the_wall(
    r5_plan: tuple[World, Recording, PipelineResult],
) -> None:
    # where the model says the rough path is inside the wall, the connected seeds come from samples at
    # most the contact spacing of travel apart (plus the step onto the next sample): the paper's dense
    # seeding in contact. A pipeline that connects only every other seed doubles these gaps.
    _, rec, result = r5_plan
    qs = [np.asarray(s.q, dtype=float) for s in rec.samples]
    travel = _travel(qs)
    inside = [penetration(q, 5.0) > 0 for q in qs]
    spacing = SeedParams().contact_spacing
    used = sorted({s.sample_index for s in result.seeds})
    assert used[0] == 0 and used[-1] == len(qs) - 1
    checked = 0
    for a, b in zip(used[:-1], used[1:]):
        if any(inside[a : b + 1]):
            checked += 1
            last_step = travel[b] - travel[b - 1]
            assert travel[b] - travel[a] <= spacing + last_step + 1e-9, (a, b)
    assert checked >= 20  # the rough path spends a long stretch in the wall


@pytest.mark.parametrize("seed", [21, 22])
def test_fresh_virtual_user_paths_at_radius_5_succeed(lhole5: World, seed: int) -> None:
    vu = capture(lhole5.scene, seed=seed)
    rep = InteractivePlanner(lhole5, seed=seed).plan(vu.samples, max_penetration=vu.header.max_penetration).report
    assert rep.success
    assert path_penetration([list(q) for q in rep.path], radius=5.0) <= SLIP


def test_seeds_are_denser_in_contact_and_keep_start_and_goal(lhole5: World) -> None:
    rec = load_recording(RECORDINGS / "lhole_r5.jsonl")
    configs = [s.q for s in rec.samples]
    seeds, retractions = make_seeds(lhole5, configs, SeedParams(), RetractionParams(), np.random.default_rng(0))
    assert seeds[0].sample_index == 0 and seeds[-1].sample_index == len(configs) - 1
    # every seed is valid, except contact seeds whose retraction failed or went far (the pipeline drops those)
    assert all(s.valid or (s.kind == "contact" and s.retraction is not None) for s in seeds)
    assert sum(s.valid for s in seeds) >= 0.9 * len(seeds)
    for s in seeds:
        if s.valid:
            assert lhole5.is_valid(s.q)
    assert len(retractions) == sum(s.kind == "contact" for s in seeds)
    gaps = [lhole5.distance_bound(a.q, b.q) for a, b in zip(seeds, seeds[1:])]
    near = [lhole5.signed_distance(a.q) < SeedParams().contact_margin for a in seeds]
    contact_gaps = [g for g, n in zip(gaps, near) if n]
    free_gaps = [g for g, n in zip(gaps, near) if not n]
    assert contact_gaps and free_gaps
    assert np.median(contact_gaps) < np.median(free_gaps)
    for a, b in zip(seeds, seeds[1:]):
        assert lhole5.distance_bound(a.q, b.q) > 1e-3  # duplicates dropped


@pytest.fixture(scope="module")
def blocked_play(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, dict[str, Any]]:
    """The radius-2.2 recording (no way through) played once as a user types it: status, stderr, report."""
    report = tmp_path_factory.mktemp("blocked") / "report.json"
    proc = run_passage("play", str(RECORDINGS / "lhole_r2.2.jsonl"), "--report", str(report), "--seed", "1")
    return proc.returncode, proc.stderr, json.loads(report.read_text()) if report.exists() else {}


def test_radius_2_2_fails_with_a_collision_free_nearest_pair_and_named_obstacles(
    lhole22: World, blocked_play: tuple[int, str, dict[str, Any]]
) -> None:
    # the report of the play below: its nearest pair re-checked by the world and by the analytic model
    rep = blocked_play[2]
    assert rep["success"] is False and rep["failure"] is not None
    q_a, q_b = rep["failure"]["nearest_pair"]
    for q in (q_a, q_b):
        assert lhole22.is_valid(q)
        assert penetration(q, 2.2) <= 1e-3 + 1e-6
    assert rep["failure"]["interference"]
    assert {i["obstacle"] for i in rep["failure"]["interference"]} <= {"wall_top", "wall_bottom"}
    assert rep["failure"]["gap"]["workspace"] > 0
    assert "wall_" in rep["failure"]["suggestion"]


def test_play_exits_1_with_a_failure_report_on_the_blocked_case(blocked_play: tuple[int, str, dict[str, Any]]) -> None:
    code, stderr, data = blocked_play
    assert code == 1, stderr
    assert data["success"] is False and data["failure"]["interference"]
    assert "leaked" not in stderr


def test_play_exits_0_and_writes_the_report(tmp_path: Path) -> None:
    report = tmp_path / "out" / "report.json"
    proc = run_passage("play", str(RECORDINGS / "lhole_r8.jsonl"), "--report", str(report), "--seed", "2")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(report.read_text())
    assert data["success"] and data["path_verified"]
    assert set(data["times_s"]) == {"total", "retraction", "connection", "smoothing"}
    assert math.isfinite(data["path_min_distance"])


# --- fast plans (under a second each): the pipeline's branches, checked by the model ----------------

R9 = RECORDINGS / "lhole_r9.jsonl"


class _Log(NullLogger):
    """A logger that keeps the texts, connections and retractions it is given."""

    def __init__(self) -> None:
        self.texts: list[tuple[str, str]] = []
        self.connections: list[Connection] = []
        self.retractions: list[tuple[int, Retraction]] = []
        self.live: list[Seed] = []  # the pipeline's own list of seeds, which it changes as it goes
        self.seeds_at: list[tuple[str, list[Seed]]] = []  # (text, the seeds when it was logged)
        self.scenes: list[SceneSpec] = []
        self.rough: list[Sequence[Sample]] = []

    def log_scene(self, scene: SceneSpec) -> None:
        self.scenes.append(scene)

    def log_rough_path(self, samples: Sequence[Sample]) -> None:
        self.rough.append(samples)

    def log_seeds(self, seeds: Sequence[Seed]) -> None:
        self.live = seeds  # type: ignore[assignment]

    def log_text(self, text: str, level: str = "INFO") -> None:
        self.texts.append((level, text))
        self.seeds_at.append((text, list(self.live)))

    def log_connection(self, connection: Connection) -> None:
        self.connections.append(connection)

    def log_retraction(self, index: int, retraction: Retraction) -> None:
        self.retractions.append((index, retraction))


def _plan_r9(
    params: PipelineParams | None = None, samples: list[Sample] | None = None, **kw: Any
) -> tuple[World, PipelineResult, _Log]:
    rec = load_recording(R9)
    log = _Log()
    world = World(load_scene("lhole", {"radius": 9.0}))
    result = InteractivePlanner(world, params, logger=log, seed=1).plan(
        rec.samples if samples is None else samples, max_penetration=rec.header.max_penetration, **kw
    )
    return world, result, log


def _length(path: Sequence[Sequence[float]]) -> float:
    return sum(math.dist(a[:2], b[:2]) for a, b in zip(path[:-1], path[1:]))


def test_a_plan_runs_from_the_start_to_the_goal_through_seeds_joined_in_order() -> None:
    world, result, log = _plan_r9()
    with world:
        c0 = world.collision_checks
        rep = result.report
        scene = world.scene
        assert rep.success and rep.path_verified and rep.certificate is not None
        assert rep.path[0] == scene.start and rep.path[-1] == scene.goal
        assert path_penetration([list(q) for q in rep.path], radius=9.0) <= SLIP  # the model agrees
        assert rep.path_min_distance >= -SLIP and rep.failure is None
        # the rough path was in the wall (by the model), so seeds were retracted, and each is valid
        assert rep.num_retractions == len(log.retractions) > 0
        assert all(r is not None and 0 <= i < len(log.rough[0]) for i, r in log.retractions)
        # the viewer is shown the scene and the anchored take
        assert log.scenes == [scene] and log.rough[0][0].q == scene.start and log.rough[0][-1].q == scene.goal
        seeds = result.seeds
        assert rep.num_seeds == len(seeds) and seeds[0].q == scene.start and seeds[-1].q == scene.goal
        assert all(penetration(s.q, 9.0) <= scene.tolerance + 1e-6 for s in seeds)
        # one connection per neighbouring pair, numbered in order, each from its seed to the next
        conns = result.connections
        assert [c.segment for c in conns] == list(range(len(seeds) - 1))
        assert all(c.success and c.q_a == a.q and c.q_b == b.q for c, a, b in zip(conns, seeds, seeds[1:]))
        assert rep.num_nodes >= sum(c.num_nodes for c in conns)
        # smoothing only shortens the joined connections
        joined = [q for k, c in enumerate(conns) for q in (c.path if k == 0 else c.path[1:])]
        assert _length(rep.path) <= _length(joined) + 1e-9 and len(rep.path) <= len(joined)
        t = rep.times_s
        assert min(t.retraction, t.connection, t.smoothing) >= 0.0
        assert t.retraction + t.connection + t.smoothing <= t.total
        assert rep.collision_checks > 0 and world.collision_checks == c0  # counted before the report
        assert rep.method == "interactive" and rep.seed == 1
        assert 0.0 <= rep.user_deviation["mean"] <= rep.user_deviation["max"]


def test_a_plan_counts_every_check_it_made() -> None:
    rec = load_recording(R9)
    with World(load_scene("lhole", {"radius": 9.0})) as world:
        world.signed_distance([0.0, 0.0, 0.0])  # a check before the plan is not the plan's
        c0 = world.collision_checks
        rep = InteractivePlanner(world, seed=1).plan(rec.samples, max_penetration=rec.header.max_penetration).report
        assert rep.collision_checks == world.collision_checks - c0 > 100


def test_a_plan_runs_its_products_on_one_blas_thread_and_gives_the_process_its_threads_back(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # the smoothing's corner measure is numpy products that OpenBLAS would split over busy cores
    # (planner.pipeline.plan); the process's own setting (two threads here, whatever the machine) returns
    def blas_threads() -> set[int]:
        return {int(lib["num_threads"]) for lib in threadpool_info() if lib["user_api"] == "blas"}

    seen: list[set[int]] = []
    real = pipeline.smooth_within

    def spy(*args: Any, **kw: Any) -> Any:
        seen.append(blas_threads())
        return real(*args, **kw)

    monkeypatch.setattr(pipeline, "smooth_within", spy)
    with threadpool_limits(limits=2, user_api="blas"):
        assert blas_threads() == {2}
        world, result, _ = _plan_r9()
        world.close()
        assert blas_threads() == {2}
    assert result.report.success and seen == [{1}]


def test_a_plan_from_a_given_start_begins_there() -> None:
    start = (-20.0, 1.0, 0.0)  # free, by the model, left of the wall
    assert penetration(start, 9.0) < 0
    world, result, _ = _plan_r9(start=start)
    with world:
        rep = result.report
        assert rep.success and rep.path[0] == start and rep.path[-1] == world.scene.goal
        assert path_penetration([list(q) for q in rep.path], radius=9.0) <= SLIP


def test_a_recording_is_planned_in_a_world_of_its_own_scene() -> None:
    rec = load_recording(R9)
    rep = plan_recording(rec, seed=1)
    scene = rec.scene_spec()
    assert rep.success and rep.scene == scene.describe() and rep.seed == 1
    assert rep.path[0] == scene.start and rep.path[-1] == scene.goal
    assert path_penetration([list(q) for q in rep.path], radius=9.0) <= SLIP


def test_a_plan_out_of_time_fails_at_its_first_segment_with_no_path() -> None:
    world, result, log = _plan_r9(PipelineParams(time_budget=1e-9))
    with world:
        rep = result.report
        assert not rep.success and rep.path == () and not rep.path_verified and math.isnan(rep.path_min_distance)
        assert rep.certificate is None and rep.num_nodes == 0
        (conn,) = result.connections
        assert (conn.segment, conn.success, conn.path, conn.straight, conn.num_nodes, conn.attempts, conn.time_s) == (
            0, False, (), False, 0, 0, 0.0
        )  # fmt: skip
        assert conn.q_a == result.seeds[0].q and conn.q_b == result.seeds[1].q
        assert log.connections == [conn]
        assert rep.failure is not None and rep.failure.segment == 0
        assert ("WARN", rep.failure.suggestion) in log.texts
        # the failure names its cause, the budget, where the geometry alone would say "re-record"
        assert rep.failure.suggestion.startswith(
            "the plan's time budget (1e-09 s) ran out before segment 0 was joined: give the plan more time"
        )


def test_a_plan_out_of_its_check_budget_names_a_budget_that_does() -> None:
    # 720 piece checks (240 checks of the L at 3 a check) take r9's plan 3 segments of 17 (it needs 800 checks)
    world, result, _ = _plan_r9(PipelineParams(plan_purse=720, deficit=None))
    with world:
        rep = result.report
        assert not rep.success and rep.failure is not None
        hint = re.search(
            r"\(--check-budget, about ([\d,]+): it ran out at segment (\d+) of (\d+)\)", rep.failure.suggestion
        )
        assert hint is not None, rep.failure.suggestion
        budget, segment, segments = (int(g.replace(",", "")) for g in hint.groups())
        assert (segment, segments) == (rep.failure.segment, len(result.seeds) - 1) and segment >= 1
        # twice the pace so far: the budget spent on the segments before, over all of them
        assert budget == pytest.approx(2.0 * 720 * segments / segment, rel=0.05)
    world, result, _ = _plan_r9(PipelineParams(plan_purse=budget, deficit=None))
    with world:
        rep = result.report
        assert rep.success and rep.path[0] == world.scene.start and rep.path[-1] == world.scene.goal
    assert pipeline._budget_hint(600_000, 0, 17) == ""  # nothing joined yet: no pace to go by


def test_a_take_of_one_sample_is_planned_from_the_start_to_the_goal() -> None:
    scene = load_scene("lhole", {"radius": 9.0})
    one = [Sample(0.0, scene.start, 0.0, (0.0, 0.0, 0.0))]
    world, result, _ = _plan_r9(samples=one)
    with world:
        rep = result.report
        assert rep.success and rep.path[0] == scene.start and rep.path[-1] == scene.goal
        assert path_penetration([list(q) for q in rep.path], radius=9.0) <= SLIP


def test_a_plan_without_a_check_budget_or_the_certificate_is_never_a_success() -> None:
    world, result, _ = _plan_r9(PipelineParams(certify=False, segment_checks=None))
    with world:
        rep = result.report
        assert rep.path_verified and rep.path[-1] == world.scene.goal
        assert rep.certificate is None and not rep.success


def test_seeds_that_could_not_be_retracted_are_dropped_and_named() -> None:
    # one descent step and no restart: most retractions fail, the plan goes on with the valid seeds
    world, result, log = _plan_r9(PipelineParams(retraction=RetractionParams(max_iterations=1, max_restarts=0)))
    with world:
        dropped = [t for level, t in log.texts if level == "WARN" and "could not retract" in t]
        assert dropped and all(t.endswith("deep); dropped") for t in dropped)
        used = {s.sample_index for s in result.seeds}
        for t in dropped:
            assert int(t.split()[1].rstrip(":")) not in used
        assert all(s.valid and penetration(s.q, 9.0) <= world.scene.tolerance + 1e-6 for s in result.seeds)
        rep = result.report
        assert rep.success and path_penetration([list(q) for q in rep.path], radius=9.0) <= SLIP


def test_a_pair_not_joined_at_once_is_reseeded_from_the_samples_between() -> None:
    # the quick attempt gets one check: any pair that is not joined by a straight motion is re-seeded
    rec = load_recording(R9)
    spacing = SeedParams().reseed_spacing
    world, result, log = _plan_r9(PipelineParams(connect=ConnectParams(quick_check_limit=1)))
    with world:
        reseeded = [t for _, t in log.texts if "re-seeded from" in t]
        assert reseeded
        rep = result.report
        assert rep.success and path_penetration([list(q) for q in rep.path], radius=9.0) <= SLIP
        indices = [s.sample_index for s in result.seeds]
        assert indices == sorted(indices)  # the new seeds sit between the old ones, in order
        assert all(s.valid and penetration(s.q, 9.0) <= world.scene.tolerance + 1e-6 for s in result.seeds)
        # the plan's first seeds are make_seeds' with the plan's seed; the others came from re-seeding,
        # each at least the re-seeding spacing of travel past the sample before it
        configs = [s.q for s in rec.samples]
        first, _ = make_seeds(world, configs, SeedParams(), RetractionParams(), np.random.default_rng(1))
        old = {s.sample_index for s in first}
        new = [j for j in indices if j not in old]
        assert new and len(indices) == len(old) + len(new)
        assert rep.num_retractions == len(log.retractions)  # the re-seeding's retractions counted too
        for j in new:
            before = max(i for i in indices if i < j)
            assert world.distance_bound(configs[before], configs[j]) >= spacing


def test_a_hard_pair_is_searched_again_with_doubled_budgets_until_its_own_budget_is_spent() -> None:
    # start and goal alone at radius 2.2 (no way through), 30 checks an attempt: two doublings, then the
    # same, until the segment's 600 are spent
    scene = load_scene("lhole", {"radius": 2.2})
    two = [Sample(0.0, scene.start, 0.0, (0.0, 0.0, 0.0)), Sample(1.0, scene.goal, 0.0, (0.0, 0.0, 0.0))]
    params = PipelineParams(
        segment_checks=600, deficit=None, connect=ConnectParams(check_limit=30, tube=(), retries=0, escalations=2)
    )
    log = _Log()
    with World(scene) as world:
        result = InteractivePlanner(world, params, logger=log, seed=1).plan(two)
    budgets = [int(t.split()[4]) for _, t in log.texts if "searching again" in t]
    assert budgets[:2] == [60, 120] and len(budgets) > 3 and set(budgets[2:]) == {120}
    rep = result.report
    assert not rep.success and rep.failure is not None and rep.failure.segment == 0
    assert 600 <= rep.collision_checks < 600 + 120  # the segment's budget, not one attempt more
    assert rep.num_nodes > result.connections[-1].num_nodes  # the earlier attempts' trees count too


def test_a_plans_searches_do_not_depend_on_what_ran_before_it_in_the_process() -> None:
    # start and goal alone at radius 2.2 (no way through): the failure's trees are OMPL's random ones. OMPL
    # seeds each RNG it makes from one process-wide generator, which every search moves on (here another
    # plan's, and RNGs made by hand), so this plan's trees used to depend on which tests ran before it
    scene = load_scene("lhole", {"radius": 2.2})
    two = [Sample(0.0, scene.start, 0.0, (0.0, 0.0, 0.0)), Sample(1.0, scene.goal, 0.0, (0.0, 0.0, 0.0))]
    params = PipelineParams(segment_checks=600, deficit=None, connect=ConnectParams(check_limit=200, tube=()))

    def failure(seed: int) -> tuple[Any, ...]:
        with World(scene) as world:
            rep = InteractivePlanner(world, params, seed=seed).plan(two).report
        assert not rep.success and rep.failure is not None
        return rep.failure.nearest_pair, rep.num_nodes, rep.collision_checks

    first = failure(1)
    other = failure(2)
    [ou.RNG().uniform01() for _ in range(3)]
    again = failure(1)
    assert again == first and other != first


def test_a_plans_check_budget_ends_its_searches_before_its_segments_budget() -> None:
    # start and goal alone at radius 2.2 (no way through): the segment's 600 checks would go on after
    # the plan's 300, which end every attempt
    scene = load_scene("lhole", {"radius": 2.2})
    two = [Sample(0.0, scene.start, 0.0, (0.0, 0.0, 0.0)), Sample(1.0, scene.goal, 0.0, (0.0, 0.0, 0.0))]
    params = PipelineParams(
        segment_checks=600, plan_checks=300, deficit=None, connect=ConnectParams(check_limit=30, tube=(), retries=0)
    )
    with World(scene) as world:
        rep = InteractivePlanner(world, params, seed=1).plan(two).report
    assert not rep.success and rep.failure is not None and rep.failure.segment == 0
    assert 300 <= rep.collision_checks < 300 + 120


def test_a_plans_check_budget_ends_its_retractions() -> None:
    # the blocked take's samples deep in both walls: their retraction alone costs about 36,000 checks
    rec = load_recording(RECORDINGS / "lhole_r2.2.jsonl")
    params = PipelineParams(plan_checks=2000, deficit=None)
    with World(rec.scene_spec()) as world:
        result = InteractivePlanner(world, params, seed=1).plan(rec.samples)
    rep = result.report
    assert not rep.success and rep.failure is not None and rep.path == ()
    assert not result.connections[-1].success and result.connections[-1].num_nodes == 0  # no search started
    # the budget, the descent under way (a trial and its landing), and the failure's depth at every sample
    assert 2000 <= rep.collision_checks <= 2000 + 32 + len(rec.samples) + 2


@pytest.mark.parametrize("pieces", [2, 14])
def test_a_plans_purse_is_counted_in_piece_checks_and_its_failure_says_it_ran_out(pieces: int) -> None:
    """The same take with the L as two boxes (3 piece checks a check) and cut into 14 (14 a check)."""
    from dataclasses import replace

    from sim import BoxShape, PartSpec
    from tests.test_virtual_user import cut_box

    rec = load_recording(RECORDINGS / "lhole_r2.2.jsonl")  # its retraction alone costs about 36,000 checks
    scene = rec.scene_spec()
    if pieces == 14:
        long_arm, short_arm = scene.part.shapes
        assert isinstance(long_arm, BoxShape) and isinstance(short_arm, BoxShape)
        cut = (*cut_box(long_arm, 7, 0), *cut_box(short_arm, 7, 1))
        scene = replace(scene, part=PartSpec("L", cut, scene.part.color))
    cost = max(3, pieces)
    checks = 42_000 // cost
    with World(scene) as world:
        rep = (
            InteractivePlanner(world, PipelineParams(plan_purse=42_000, deficit=None), seed=1).plan(rec.samples).report
        )
    assert not rep.success and rep.failure is not None and rep.path == ()
    assert checks <= rep.collision_checks <= checks + 32 + len(rec.samples) + 2  # as for plan_checks, above
    assert rep.failure.suggestion.startswith(
        f"the plan's check budget (42,000 piece checks, {checks:,} checks at {cost} a check) ran out before segment "
    )


class _CountAtSeeds(_Log):
    """A logger that also notes the world's check count, and the retractions so far, when it is shown seeds."""

    def __init__(self, world: World) -> None:
        super().__init__()
        self.world = world
        self.at_seeds: list[tuple[int, int]] = []

    def log_seeds(self, seeds: Sequence[Seed]) -> None:
        super().log_seeds(seeds)
        self.at_seeds.append((self.world.collision_checks, len(self.retractions)))


def test_a_takes_first_seeding_ends_at_its_check_budget_and_the_plan_goes_on() -> None:
    # the blocked take's samples deep in both walls: their first seeding costs about 36,000 checks with
    # seed 1, against a seeding budget of 3,000 here
    rec = load_recording(RECORDINGS / "lhole_r2.2.jsonl")
    params = PipelineParams(seed_checks=3000, segment_checks=3000, deficit=None)
    with World(rec.scene_spec()) as world:
        log = _CountAtSeeds(world)
        c0 = world.collision_checks
        result = InteractivePlanner(world, params, logger=log, seed=1).plan(rec.samples)
        scene = world.scene
    # the budget, and the descent under way at most (a trial and its landing)
    checks, retracted = log.at_seeds[0]
    assert 3000 <= checks - c0 <= 3000 + 32
    (warned,) = [t for level, t in log.texts if level == "WARN" and "seeding's budget was spent" in t]
    last = int(warned.split()[7].rstrip(":"))
    assert retracted > 0 and last == log.retractions[retracted - 1][0]
    # past it only free samples are seeds, the goal among them, and the plan searched on from there
    seeds = result.seeds
    assert seeds[0].q == scene.start and seeds[-1].q == scene.goal
    after = [s for s in seeds if s.sample_index > last]
    assert after and all(s.valid for s in after)
    assert all(s.kind == "free" for s in after if not any(i == s.sample_index for i, _ in log.retractions))
    rep = result.report
    assert rep.num_nodes > 0 and len(result.connections) > 1
    assert not rep.success and rep.failure is not None  # still blocked at the hole


def test_a_reseeding_ends_at_its_segments_check_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    # the blocked take's crossing is re-seeded from samples that cannot be retracted (the part is thicker
    # than the hole): 36,000-61,000 checks with seeds 1 and 2, against a segment budget of 3,000 here
    rec = load_recording(RECORDINGS / "lhole_r2.2.jsonl")
    spent: list[tuple[int, int]] = []
    real = InteractivePlanner._reseed

    def reseed(self: InteractivePlanner, a: Seed, b: Seed, configs: Any, tried: Any, stop: Any = None) -> Any:
        c0 = self.world.collision_checks
        out = real(self, a, b, configs, tried, stop)
        spent.append((self.world.collision_checks - c0, stop.checks - c0))
        return out

    monkeypatch.setattr(InteractivePlanner, "_reseed", reseed)
    params = PipelineParams(segment_checks=3000, deficit=None)
    with World(rec.scene_spec()) as world:
        rep = InteractivePlanner(world, params, seed=1).plan(rec.samples).report
    assert not rep.success and rep.failure is not None
    assert spent and max(s for s, _ in spent) > 1000  # a re-seeding that ran into the budget
    assert all(s <= left + 32 for s, left in spent), spent  # and ended there, the descent under way at most


def test_a_seed_pushed_out_on_the_far_side_is_retracted_again_on_its_neighbours_side() -> None:
    # one check an attempt: every pair not joined by a straight motion fails, whatever OMPL's random state
    one = ConnectParams(check_limit=1, quick_check_limit=1, tube=(), retries=0, escalations=0)
    world, result, log = _plan_r9(PipelineParams(segment_checks=50, deficit=None, connect=one))
    with world:
        moved = [(t, seeds) for t, seeds in log.seeds_at if "retracted again on the side of seed" in t]
        assert moved
        for text, before in moved:
            k = int(text.split()[1].rstrip(":"))
            a, b = before[k], before[k + 1]
            (now,) = [s for s in result.seeds if s.sample_index == b.sample_index]
            assert now.q != b.q and now.valid and penetration(now.q, 9.0) <= world.scene.tolerance + 1e-6
            assert world.distance_bound(a.q, now.q) < world.distance_bound(a.q, b.q)  # nearer its neighbour
            # the new retraction is the seed's own, logged under its sample, and counted
            assert now.retraction is not None and now.retraction.success and now.retraction.q == now.q
            assert (b.sample_index, now.retraction) in log.retractions
        assert result.report.num_retractions == len(log.retractions)


def test_a_seeds_retraction_on_its_neighbours_side_ends_at_the_segments_check_budget(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # one check an attempt, as above, and a re-retraction that never ends by itself (its threshold below any
    # penetration, thousands of iterations): only the segment's budget, passed as its stop, ends it
    one = ConnectParams(check_limit=1, quick_check_limit=1, tube=(), retries=0, escalations=0)
    endless = RetractionParams(threshold=-1.0, max_iterations=5000, max_restarts=1000)
    spent: list[tuple[int, float]] = []  # (checks, the budget left when it began)
    real = pipeline.retract

    def retract_again(w: World, q: Any, params: RetractionParams, rng: Any, **kw: Any) -> Retraction:
        stop = kw.get("stop")
        c0 = w.collision_checks
        r = real(w, q, endless, rng, hint=kw.get("hint"), stop=stop)
        left = math.inf if stop is None or stop.checks is None else stop.checks - c0
        spent.append((w.collision_checks - c0, left))
        return r

    monkeypatch.setattr(pipeline, "retract", retract_again)  # the pipeline's own: only the re-retraction uses it
    world, result, _ = _plan_r9(PipelineParams(segment_checks=200, deficit=None, connect=one))
    world.close()
    assert not result.report.success and spent
    # each one ran into what was left of its segment's 200 checks and ended there, the descent under way at most
    assert all(0 < left <= 200 and left <= s <= left + 32 for s, left in spent), spent


def test_a_path_the_second_engine_rejects_is_no_success_and_says_why() -> None:
    rec = load_recording(R9)
    with World(pieces_miss_the_wall(load_scene("lhole", {"radius": 9.0}))) as world:
        rep = InteractivePlanner(world, seed=1).plan(rec.samples, max_penetration=rec.header.max_penetration).report
    assert rep.path_verified and rep.path[-1] == world.scene.goal  # PyBullet's check of the pieces passes
    assert rep.certificate is not None and not rep.certificate.valid and not rep.success
    assert rep.failure is not None and rep.failure.interference[0].obstacle == "wall_top"


def _spy_smoothing(monkeypatch: pytest.MonkeyPatch, replace_with: Any = None) -> list[dict[str, Any]]:
    """Record the smoothing's limits (and optionally replace the smoothed path)."""
    calls: list[dict[str, Any]] = []
    real = pipeline.smooth_within

    def spy(world: World, path: Any, rough: Any, **kw: Any) -> Any:
        calls.append(kw)
        out = real(world, path, rough, **kw)
        return out if replace_with is None else replace_with(world, path, out)

    monkeypatch.setattr(pipeline, "smooth_within", spy)
    return calls


@pytest.mark.parametrize(
    ("params", "max_penetration", "limit", "slack", "draw"),
    [
        (PipelineParams(), None, 0.5, 0.1, 15_000),  # none given: 0.5; the draw's 45,000 piece checks at 3 a check
        (PipelineParams(), 0.2, 0.5, 0.1, 15_000),  # the recording's max penetration, at least 0.5
        (PipelineParams(), 1.3, 1.3, 0.1, 15_000),
        # the draw's least budget above its purse's
        (
            PipelineParams(deviation_limit=0.7, smoothing_slack=None, smoothing_window=5, draw_checks=20_000),
            1.3,
            0.7,
            math.inf,
            20_000,
        ),  # fmt: skip
        (PipelineParams(draw_checks=0), 1.3, 1.3, 0.1, 0),  # not drawn, whatever its purse
    ],
)
def test_the_smoothing_is_limited_by_the_takes_depth_or_the_given_limit(
    monkeypatch: pytest.MonkeyPatch,
    params: PipelineParams,
    max_penetration: float | None,
    limit: float,
    slack: float,
    draw: int,
) -> None:
    calls = _spy_smoothing(monkeypatch)
    rec = load_recording(R9)
    with World(load_scene("lhole", {"radius": 9.0})) as world:
        planner = InteractivePlanner(world, params, seed=1)
        given = {} if max_penetration is None else {"max_penetration": max_penetration}
        rep = planner.plan(rec.samples, **given).report
    assert rep.success
    assert calls == [{"limit": limit, "window": params.smoothing_window, "slack": slack, "draw_checks": draw}]


def test_a_smoothed_path_that_fails_the_dense_check_is_not_used(monkeypatch: pytest.MonkeyPatch) -> None:
    # the smoothing made to cut straight through the wall: the plan keeps the connected path
    _spy_smoothing(monkeypatch, lambda world, path, out: [world.scene.start, world.scene.goal])
    world, result, log = _plan_r9()
    with world:
        rep = result.report
        assert ("WARN", "smoothed path failed the dense check; keeping the connected path") in log.texts
        assert rep.success and len(rep.path) > 2
        assert path_penetration([list(q) for q in rep.path], radius=9.0) <= SLIP


def test_a_path_that_stops_short_of_the_goal_is_no_success(monkeypatch: pytest.MonkeyPatch) -> None:
    # the smoothing made to drop the last motion: a valid path, not at the goal, is never a success
    _spy_smoothing(monkeypatch, lambda world, path, out: list(out)[:-1])
    world, result, log = _plan_r9()
    with world:
        rep = result.report
        assert rep.path_verified and rep.path[-1] != world.scene.goal and not rep.success
        assert any(level == "WARN" and t.startswith("the path ends ") for level, t in log.texts)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"time_budget": 0.0}, "time budget must be > 0 s, got 0.0"),
        ({"segment_checks": 0}, "segment check budget must be >= 1, got 0"),
        ({"seed_checks": 0}, "seed check budget must be >= 1, got 0"),
        ({"plan_checks": 0}, "plan check budget must be >= 1, got 0"),
        ({"plan_purse": 0}, "plan's piece-check budget must be >= 1, got 0"),
        ({"smoothing_slack": -0.1}, "smoothing slack must be >= 0, got -0.1"),
        ({"smoothing_slack": math.nan}, "smoothing slack must be >= 0, got nan"),
        ({"smoothing_window": 1}, "smoothing window must be >= 2 vertices"),
    ],
)
def test_bad_pipeline_parameters_are_parameter_errors(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ParameterError) as err:
        PipelineParams(**kwargs)
    assert str(err.value) == message


def test_the_smallest_pipeline_parameters_are_accepted_and_an_empty_take_is_not() -> None:
    PipelineParams(
        time_budget=1e-9, segment_checks=1, seed_checks=1, plan_checks=1, plan_purse=1, smoothing_slack=0.0,
        smoothing_window=2,
    )  # fmt: skip
    PipelineParams(segment_checks=None, seed_checks=None, plan_purse=None, smoothing_slack=None)
    with (
        World(load_scene("lhole", {"radius": 9.0})) as world,
        pytest.raises(ParameterError, match="a rough path needs at least one sample"),
    ):
        InteractivePlanner(world, seed=1).plan([])


def test_a_seed_is_not_retracted_again_on_its_neighbours_side_when_that_throws_it_far_from_its_sample() -> None:
    # b's sample has the L's long arm in the radius-5 hole, 0.75 into wall_bottom: its own retraction
    # lifts it out; its neighbour a was thrown back 24 (out of the wall), so a's correction would drag b
    # back along the hole until the whole part is in front of the wall, 17 from its sample (the far
    # bound there is 3 x 0.75 + 2 = 4.25): a chain of such seeds left lhole3d_mesh's pairs straddling
    # the hole's entry
    with World(load_scene("lhole", {"radius": 5.0})) as world:
        sample_a, sample_b = (-1.0, -3.5, 0.0), (0.0, -3.5, 0.0)
        pen_b = penetration(sample_b, 5.0)
        assert pen_b == pytest.approx(0.75, abs=1e-3)  # by the model
        planner = InteractivePlanner(world, seed=1)
        own = retract(world, sample_b, RetractionParams(), np.random.default_rng(1))
        bound = FAR_FACTOR * pen_b + FAR_SLACK
        assert own.success and world.distance_bound(sample_b, own.q) <= bound
        b = Seed(own.q, 2, "contact", True, pen_b, own)
        a = Seed((-25.0, -3.5, 0.0), 1, "contact", True, penetration(sample_a, 5.0))
        assert penetration(a.q, 5.0) < 0.0  # free, in front of the wall
        configs = [world.scene.start, sample_a, sample_b, world.scene.goal]
        assert planner._same_side(a, b, configs) is None


def test_a_seed_pushed_out_in_front_of_the_wall_is_moved_into_the_hole_and_joined_again() -> None:
    # the take's first sample has the L's tip 0.2 into the wall's face, 0.75 low: pushed back, out in front
    # of the wall; the next ones, its long arm 1.2 and 2.2 into the hole, are lifted within it. One check
    # an attempt: only straight motions join, and none joins a seed in front of the wall to one in the hole
    # at that height. The seed in front is retracted again on its neighbour's side, in the hole, and
    # joined again to the start
    one = ConnectParams(check_limit=1, quick_check_limit=1, tube=(), retries=0, escalations=0)
    scene = load_scene("lhole", {"radius": 9.0})
    qs = [scene.start, (-16.8, -7.5, 0.0), (-15.8, -7.5, 0.0), (-14.8, -7.5, 0.0), scene.goal]
    samples = [Sample(float(k), q, max(0.0, penetration(q, 9.0))) for k, q in enumerate(qs)]
    log = _Log()
    with World(scene) as world:
        result = InteractivePlanner(
            world, PipelineParams(segment_checks=500, deficit=None, connect=one), logger=log, seed=1
        ).plan(samples)
        rep = result.report
        assert rep.success and rep.certificate is not None and rep.certificate.valid
        assert any("moved to the side of seed" in t for _, t in log.texts)
        assert rep.path[0] == scene.start and rep.path[-1] == scene.goal
        assert path_penetration([list(q) for q in rep.path], radius=9.0) <= SLIP
        # the first contact seed where the user was, its tip past the wall's face, not backed out
        (first,) = [s for s in result.seeds if s.sample_index == 1]
        assert first.q[0] + LONG_ARM / 2.0 > -WALL_THICKNESS / 2.0
        assert penetration(first.q, 9.0) <= world.scene.tolerance + 1e-6


def test_seeds_held_at_the_users_progress_do_not_walk_down_a_wall_the_user_could_not_pass() -> None:
    # the r2.2 take's crossing with seed 2, made again: the L turned -0.87 to -0.73, its long arm's end
    # 2.9-3.8 deep in wall_top above the hole (too small for the part), moving on along a way that falls
    # 0.19 a unit. Held at the user's progress, the part can only turn its arm upright against the wall's
    # face and slide along it: each descent starts from the last seed's offset and slides on, and without a
    # bound the seeds walked down the face to y = -10.6 (with OMPL's seed 3 to -18.6), 13-24 from the user
    # across the way, and the failure was reported there
    scene = load_scene("lhole", {"radius": 2.2})
    way = np.array([0.982, -0.19]) / math.hypot(0.982, -0.19)
    xs = np.linspace(-10.1, -6.4, 13)
    qs = [(float(x), float(6.2 - 0.43 * (x + 10.1)), float(-0.87 + 0.14 * (x + 10.1) / 3.7)) for x in xs]
    assert all(2.8 < penetration(q, 2.2) < 3.9 for q in qs)  # by the model: deep in the wall all along
    configs = [scene.start, *qs, scene.goal]
    with World(scene) as world:
        held = InteractivePlanner(world, PipelineParams(deficit=None), seed=1)._held_seeds(0, 14, way, configs)
        assert held  # the turn fits near where the user was
        for s in held:
            assert s.kind == "contact" and penetration(s.q, 2.2) <= world.scene.tolerance + 1e-6
            q = np.asarray(configs[s.sample_index][:2])
            d = np.asarray(s.q[:2]) - q
            assert abs(float(d @ way)) < 1e-6  # the user's progress, held
            # across the way no farther from the user than any seed from its sample (3 x depth + 2)
            assert abs(float(d @ (way[1], -way[0]))) <= FAR_FACTOR * s.original_penetration + FAR_SLACK
            assert pipeline.across(q, s.q, way) == pytest.approx(abs(float(d @ (way[1], -way[0]))))


def test_a_stages_stop_is_its_own_count_never_past_the_plans() -> None:
    """The seeding's and each segment's stop: their budget from where they start, clipped to the plan's count."""
    from planner.budget import Stop

    plan = Stop(12.5).within(1000, 500)
    assert plan == Stop(12.5, 1500)
    assert plan.within(1100, 200) == Stop(12.5, 1300)  # its own budget ends first
    assert plan.within(1400, 200) == Stop(12.5, 1500)  # the plan's ends first
    assert plan.within(1400, None) == plan  # no budget of its own
    assert Stop(None).within(0, 40_000) == Stop(None, 40_000)

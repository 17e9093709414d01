"""The interactive pipeline on shipped and fresh rough paths, checked by an independent model."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from planner.pipeline import InteractivePlanner, PipelineResult
from planner.retraction import RetractionParams
from planner.seeds import SeedParams, make_seeds
from planner.virtual_user import capture
from sim import World, load_scene
from sim.recording import Recording, load_recording
from tests.geometry_model import path_penetration, penetration
from tests.test_baseline import run_passage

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


def test_radius_2_2_fails_with_a_collision_free_nearest_pair_and_named_obstacles(lhole22: World) -> None:
    rec = load_recording(RECORDINGS / "lhole_r2.2.jsonl")
    result = InteractivePlanner(lhole22, seed=1).plan(rec.samples, max_penetration=rec.header.max_penetration)
    rep = result.report
    assert not rep.success and rep.failure is not None
    q_a, q_b = rep.failure.nearest_pair
    for q in (q_a, q_b):
        assert lhole22.is_valid(q)
        assert penetration(q, 2.2) <= 1e-3 + 1e-6
    assert rep.failure.interference
    assert {i.obstacle for i in rep.failure.interference} <= {"wall_top", "wall_bottom"}
    assert rep.failure.gap["workspace"] > 0
    assert "wall_" in rep.failure.suggestion


def test_play_exits_1_with_a_failure_report_on_the_blocked_case(tmp_path: Path) -> None:
    report = tmp_path / "report.json"
    proc = run_passage("play", str(RECORDINGS / "lhole_r2.2.jsonl"), "--report", str(report), "--seed", "2")
    assert proc.returncode == 1, proc.stderr
    data = json.loads(report.read_text())
    assert data["success"] is False and data["failure"]["interference"]
    assert "leaked" not in proc.stderr


def test_play_exits_0_and_writes_the_report(tmp_path: Path) -> None:
    report = tmp_path / "out" / "report.json"
    proc = run_passage("play", str(RECORDINGS / "lhole_r8.jsonl"), "--report", str(report), "--seed", "2")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(report.read_text())
    assert data["success"] and data["path_verified"]
    assert set(data["times_s"]) == {"total", "retraction", "connection", "smoothing"}
    assert math.isfinite(data["path_min_distance"])

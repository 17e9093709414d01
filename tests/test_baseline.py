"""The baseline `passage plan`: a found path re-checked by an independent model, and the no-path case."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from planner import baseline, plan_baseline
from sim import BoxShape, MotionCheck, ParameterError, SceneSpec, World, load_scene
from tests.cli_in_process import passage_main
from tests.geometry_model import path_penetration

PASSAGE = [sys.executable, "-m", "passage"]
ENV = {**os.environ, "RERUN_ANALYTICS": "off"}


def run_passage(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*PASSAGE, *args], capture_output=True, text=True, env=ENV, timeout=timeout)


def test_plan_radius_8_finds_a_path_the_independent_model_accepts(tmp_path: Path) -> None:
    report_file = tmp_path / "report.json"
    proc = run_passage("plan", "--scene", "lhole", "--param", "radius=8", "--seed", "3", "--report", str(report_file))
    assert proc.returncode == 0, proc.stderr
    report = json.loads(report_file.read_text())
    assert report["success"] and report["path_verified"]
    path = report["path"]
    assert path[0] == [-25.0, 0.0, 0.0] and path[-1] == [25.0, 0.0, 0.0]
    # tolerance + resolution / 2 is the most that can hide between two checks
    assert path_penetration(path, radius=8.0) <= 1e-3 + 0.05 / 2 + 1e-6
    assert report["collision_checks"] > 0 and report["num_nodes"] >= 2
    assert "leaked" not in proc.stderr


def test_plan_radius_2_2_exits_1_with_an_empty_path(tmp_path: Path) -> None:
    report_file = tmp_path / "report.json"
    proc = run_passage("plan", "--param", "radius=2.2", "--timeout", "2", "--report", str(report_file))
    assert proc.returncode == 1, proc.stderr
    report = json.loads(report_file.read_text())
    assert report["success"] is False and report["path"] == []
    assert report["collision_checks"] > 0 and report["path_verified"] is False


def test_bad_radius_is_one_line_exit_2_and_keeps_the_old_report(tmp_path: Path) -> None:
    report_file = tmp_path / "report.json"
    report_file.write_text("earlier")
    proc = run_passage("plan", "--param", "radius=40", "--report", str(report_file))
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "radius" in proc.stderr
    assert report_file.read_text() == "earlier"


def test_unknown_planner_lists_the_valid_ones() -> None:
    proc = passage_main("plan", "--planner", "astar")  # in process: the same `main` the command runs
    assert proc.returncode == 2
    assert "rrtconnect" in proc.stderr and "Traceback" not in proc.stderr


def test_baseline_in_process_counts_checks_and_nodes(lhole8: World) -> None:
    report = plan_baseline(lhole8, timeout=20.0, seed=5)
    assert report.success and report.num_nodes >= 2 and report.collision_checks > 0
    assert tuple(report.path[0]) == lhole8.scene.start and tuple(report.path[-1]) == lhole8.scene.goal
    assert path_penetration([list(q) for q in report.path], radius=8.0) <= 1e-3 + 0.05 / 2 + 1e-6


def test_usage_errors_are_one_line_and_exit_2() -> None:
    for args in (("plan", "--timeout", "abc"), ("frobnicate",), ("play",)):
        proc = passage_main(*args)  # in process (the process's own status: test_bad_radius_is_one_line_exit_2...)
        assert proc.returncode == 2, args
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert "Traceback" not in proc.stderr


# --- in process (fast): what the report says, against the scene and the model ---------------------


def test_baseline_report_is_the_scenes_plan_certified_and_timed_in_parts(lhole8: World) -> None:
    lhole8.signed_distance(lhole8.scene.start)  # a check before the plan is not the plan's
    c0 = lhole8.collision_checks
    t0 = time.perf_counter()
    report = plan_baseline(lhole8, timeout=20.0, seed=5)
    elapsed = time.perf_counter() - t0
    assert report.success and report.path_verified is True
    assert report.certificate is not None and report.certificate.valid
    assert report.failure is None and report.method == "basic_birrt" and report.seed == 5
    assert report.scene == lhole8.scene.describe()
    assert report.collision_checks == lhole8.collision_checks - c0 > 0
    assert report.num_seeds == 2 and report.num_retractions == 0
    assert tuple(report.path[0]) == lhole8.scene.start and tuple(report.path[-1]) == lhole8.scene.goal
    # tolerance + resolution / 2 is the most that can hide between two checks, by the dense check and the model
    assert report.path_min_distance >= -(1e-3 + 0.05 / 2 + 1e-6)
    assert path_penetration([list(q) for q in report.path], radius=8.0) <= 1e-3 + 0.05 / 2 + 1e-6
    # the parts of the time add up within the call's own duration (the certificate is timed apart)
    t = report.times_s
    assert t.retraction == 0.0 and t.connection > 0.0 and t.smoothing > 0.0
    assert t.connection + t.smoothing <= t.total <= elapsed


def pieces_miss_the_wall(scene: SceneSpec) -> SceneSpec:
    """``scene`` whose wall_top, as given, is the whole wall (no hole): its pieces miss the part across the hole.

    PyBullet plans with the pieces; the certificate checks the original geometry, as for a decomposed mesh.
    """
    top, *rest = scene.obstacles
    whole = BoxShape((3.5, 30.0, 50.0))
    return replace(scene, obstacles=(replace(top, original=(whole,)), *rest))


def test_baseline_path_the_second_engine_rejects_is_no_success_and_names_the_wall() -> None:
    with World(pieces_miss_the_wall(load_scene("lhole", {"radius": 8.0}))) as world:
        report = plan_baseline(world, timeout=20.0, seed=5)
    assert report.path_verified is True and report.path  # PyBullet's check of the pieces passes
    assert report.certificate is not None and not report.certificate.valid
    assert not report.success
    assert report.failure is not None and report.failure.interference[0].obstacle == "wall_top"
    assert "the pieces miss part of the original geometry" in report.failure.suggestion


def test_baseline_path_that_fails_the_dense_check_is_no_success(lhole8: World, monkeypatch: pytest.MonkeyPatch) -> None:
    # the dense re-check made to reject the path: an exact solution alone is not a success
    monkeypatch.setattr(baseline, "verify_path", lambda world, path: MotionCheck(False, -1.0, 1, 0.0))
    report = plan_baseline(lhole8, timeout=20.0, seed=5)
    assert report.path and report.path_verified is False and report.path_min_distance == -1.0
    assert report.certificate is not None and report.certificate.valid  # coal accepts it, still no success
    assert not report.success and report.failure is None


def test_baseline_without_a_way_through_fails_with_an_empty_unverified_path(lhole22: World) -> None:
    report = plan_baseline(lhole22, timeout=0.3, seed=5)
    assert not report.success and report.path == () and report.path_verified is False
    assert math.isnan(report.path_min_distance) and report.certificate is None and report.failure is None
    assert report.times_s.smoothing == 0.0 and report.collision_checks > 0 and report.num_nodes >= 2


def test_baseline_names_its_method_after_the_planner(lhole22: World) -> None:
    report = plan_baseline(lhole22, planner="PRM", timeout=0.2, seed=5)
    assert report.method == "PRM" and not report.success


@pytest.mark.parametrize("timeout", [0.0, -1.0, math.nan])
def test_baseline_throws_error_if_timeout_is_not_positive(lhole22: World, timeout: float) -> None:
    with pytest.raises(ParameterError) as err:
        plan_baseline(lhole22, timeout=timeout)
    assert str(err.value) == f"timeout must be > 0 seconds, got {timeout}"
    with pytest.raises(ParameterError, match="unknown planner 'astar'; valid: rrtconnect"):
        plan_baseline(lhole22, planner="astar", timeout=-1.0)  # the planner is checked first

"""Every user-visible command, run as a user types it, judged by what the user relies on.

Each test starts ``python -m passage ...`` in a process of its own and reads
back what it wrote: the report's ends against the scene's start and goal, the
second engine's certificate, an analytic model of the lhole scenes, the
`.rrd`'s logged values (through Rerun's own reader) and the picture's pixels.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner import PLANNERS
from sim import load_scene
from tests.geometry_model import path_penetration
from tests.rrd_values import rrd_columns, scalars

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "RERUN_ANALYTICS": "off", "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
R5 = REPO / "recordings" / "lhole_r5.jsonl"
R8 = REPO / "recordings" / "lhole_r8.jsonl"
R5_TWO_SIDED = REPO / "recordings" / "lhole_r5_two_sided.jsonl"
ZSLOT = REPO / "scenes" / "zslot" / "zslot.cfg"
MESH_SCENE = REPO / "scenes" / "lhole3d_mesh.toml"


def passage(*args: str, timeout: float = 600.0) -> subprocess.CompletedProcess[str]:
    """``passage ARGS`` in a fresh process, from the repository root."""
    return subprocess.run(
        [sys.executable, "-m", "passage", *args], capture_output=True, text=True, env=ENV, cwd=REPO, timeout=timeout
    )


def _report(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text())


def assert_start_to_goal_certified(report: dict[str, Any], scene_arg: str, params: dict[str, float]) -> None:
    """The report's path runs from the scene's start to its goal and both engines accept it."""
    scene = load_scene(scene_arg, params)
    path = report["path"]
    assert report["success"] is True and report["path_verified"] is True
    assert np.allclose(path[0], scene.start, atol=1e-9), (path[0], scene.start)
    assert np.allclose(path[-1], scene.goal, atol=1e-9), (path[-1], scene.goal)
    cert = report["certificate"]
    assert cert["engine"] == "coal" and cert["valid"] is True and cert["samples"] >= len(path)
    if scene.space == "se2" and scene.name == "lhole":  # a third opinion: the analytic model of the L and the wall
        assert path_penetration(path, radius=params.get("radius", 5.0)) <= scene.verified_depth


def assert_picture(png: Path) -> None:
    """A real picture: a PNG of some size with more than a background in it."""
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[0] >= 300 and img.shape[1] >= 300
    colours = np.unique(img.reshape(-1, 3), axis=0)
    assert len(colours) > 20  # scene, rough path, seeds and final path all drawn


@pytest.mark.parametrize(
    ("scene_args", "scene", "params"),
    [
        ((), "lhole", {"radius": 5.0}),
        (("--scene", "lhole3d"), "lhole3d", {"radius": 5.0}),
        (("--scene", str(MESH_SCENE)), str(MESH_SCENE), {}),
        (("--scene", str(ZSLOT)), str(ZSLOT), {}),
    ],
    ids=["lhole", "lhole3d", "mesh-scene-file", "ompl-app-problem"],
)
def test_demo_plans_from_the_start_to_the_goal_and_both_engines_accept_it(
    tmp_path: Path, scene_args: tuple[str, ...], scene: str, params: dict[str, float]
) -> None:
    out = tmp_path / "demo"
    proc = passage("demo", *scene_args, "--out", str(out), "--seed", "1")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "path found, verified" in proc.stdout and "leaked" not in proc.stderr
    report = _report(out / "report.json")
    assert_start_to_goal_certified(report, scene, params)
    # the capture went through the teleop loop: its recording reaches the goal region too
    rough = [json.loads(line) for line in (out / "rough.jsonl").read_text().splitlines()[1:]]
    assert len(rough) > 20
    header = json.loads((out / "rough.jsonl").read_text().splitlines()[0])
    assert report["rough_path_device"] == header["device"] == "virtual_user"  # the knowledge-free user's take
    assert max(s["penetration"] for s in rough) <= header["max_penetration"] + 1e-6
    columns = rrd_columns(out / "run.rrd")
    pen = scalars(columns, "/user/penetration")
    assert len(pen) == len(rough) and max(pen) == pytest.approx(max(s["penetration"] for s in rough))
    strips = columns["/result/path"]["LineStrips3D:strips"]
    assert strips and len(strips[-1][0]) == len(report["path"])
    assert_picture(out / "path.png")


def test_a_robot_in_more_exact_pieces_than_the_proxy_takes_is_felt_coarse_and_planned_exact(tmp_path: Path) -> None:
    """``--param feel_pieces=1``: zslot's Z, cut exactly, also gets sliced pieces; the take moves those.

    The take's proxy holds the part to the coarse pieces' penetration limit,
    and the plan, of the exact pieces, goes from the start to the goal,
    accepted by both engines.
    """
    from sim.spec import penetration_limit

    params = {"feel_pieces": 1.0}
    scene = load_scene(str(ZSLOT), params)
    assert scene.part.feel and scene.part.feel != scene.part.shapes
    out = tmp_path / "demo"
    proc = passage("demo", "--scene", str(ZSLOT), "--param", "feel_pieces=1", "--out", str(out), "--seed", "1")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "for the teleop proxy" in proc.stderr and "path found, verified" in proc.stdout
    report = _report(out / "report.json")
    assert report["scene"]["params"] == params
    assert_start_to_goal_certified(report, str(ZSLOT), params)
    # the proxy held the part to the coarse pieces' limit (half the thinnest slice), not the exact ones'
    header = json.loads((out / "rough.jsonl").read_text().splitlines()[0])
    exact_only = replace(scene, part=replace(scene.part, feel=()))
    assert header["max_penetration"] == pytest.approx(penetration_limit(scene.for_feel()))
    assert penetration_limit(scene.for_feel()) < 0.9 * penetration_limit(exact_only)


def test_play_writes_a_report_an_rrd_and_a_picture_that_read_back(tmp_path: Path) -> None:
    report_path, rrd, png = tmp_path / "r.json", tmp_path / "r.rrd", tmp_path / "r.png"
    # a fixed seed (play's own default draws one): with 121 coal's box pair once read a touch of wall_top as
    # 23.2 deep and the certificate rejected the path (`test_certificate.py`, the hair's breadth)
    proc = passage(
        "play", str(R5), "--seed", "121", "--report", str(report_path), "--rrd", str(rrd), "--picture", str(png)
    )
    assert proc.returncode == 0, proc.stderr
    report = _report(report_path)
    assert_start_to_goal_certified(report, "lhole", {"radius": 5.0})
    assert report["num_retractions"] > 0
    columns = rrd_columns(rrd)
    samples = len((R5).read_text().splitlines()) - 1
    assert len(scalars(columns, "/user/penetration")) == samples
    assert any(e.startswith("/retraction/") for e in columns) and any(e.startswith("/seeds") for e in columns)
    path_points = columns["/result/path"]["LineStrips3D:strips"][-1][0]
    assert np.allclose(path_points[0][:2], report["path"][0][:2]) and np.allclose(path_points[-1][:2], (25.0, 0.0))
    assert_picture(png)


def test_play_without_a_seed_names_the_one_it_drew_and_that_seed_plans_the_same_path(tmp_path: Path) -> None:
    drawn, again = tmp_path / "drawn.json", tmp_path / "again.json"
    proc = passage("play", str(R5), "--report", str(drawn))
    assert proc.returncode == 0, proc.stderr
    said = re.search(r"^seed (\d+) \(drawn; --seed \1 plans this again\)$", proc.stdout, re.M)
    assert said, proc.stdout
    first = _report(drawn)
    assert first["seed"] == int(said.group(1))
    proc = passage("play", str(R5), "--seed", said.group(1), "--report", str(again))
    assert proc.returncode == 0 and "drawn" not in proc.stdout, proc.stdout
    second = _report(again)
    assert second["seed"] == first["seed"] and second["path"] == first["path"]
    assert second["collision_checks"] == first["collision_checks"]


def test_a_plan_out_of_its_check_budget_fails_with_a_report_that_names_the_budget(tmp_path: Path) -> None:
    report_path = tmp_path / "r.json"
    # 30 piece checks: 10 checks of the L (two boxes cost 3 piece checks a check), fewer than r8's seeding makes
    proc = passage("play", str(R8), "--seed", "1", "--check-budget", "30", "--report", str(report_path))
    assert proc.returncode == 1, proc.stdout + proc.stderr
    report = _report(report_path)
    assert report["success"] is False and report["path"] == []
    budget = "the plan's check budget (30 piece checks, 10 checks at 3 a check) ran out before segment"
    assert report["failure"]["suggestion"].startswith(budget)
    assert budget in proc.stdout and "no path" in proc.stdout
    assert report["failure"]["segment"] == 0 and report["collision_checks"] >= 10


def test_a_plan_within_its_check_budget_is_the_same_plan_whatever_its_time_budget(tmp_path: Path) -> None:
    """Two time budgets, both ample: the checks end every search, so the seeded plan is the same one.

    (The take pushes into both walls: its quick attempts run out of checks and its searches go on, where a
    time-dependent limit shows: one that grew with the time budget gave another path here, where r5's take, whose
    quick attempts all succeed, gave the same one.)
    """
    reports = []
    for seconds in ("60", "600"):
        out = tmp_path / f"r{seconds}.json"
        proc = passage("play", str(R5_TWO_SIDED), "--seed", "3", "--time-budget", seconds, "--report", str(out))
        assert proc.returncode == 0, proc.stdout + proc.stderr
        reports.append(_report(out))
    a, b = reports
    assert a["path"] == b["path"] and len(a["path"]) > 2
    assert (a["collision_checks"], a["num_nodes"], a["num_retractions"]) == (
        b["collision_checks"],
        b["num_nodes"],
        b["num_retractions"],
    )


#: Asymptotically optimal planners improve their path until the time limit: a short one will do.
OPTIMIZING = {"rrtstar", "prmstar", "bitstar"}
#: BKPIECE1 with OMPL's default projection and range rarely solves even radius 10 within 30 s here
#: (0/4 seeds): its run is held to a consistent report, not to a path.
WEAK = {"bkpiece1"}


@pytest.mark.parametrize("planner", sorted(PLANNERS))
def test_plan_with_every_planner_writes_a_consistent_report_and_reaches_the_goal(tmp_path: Path, planner: str) -> None:
    out = tmp_path / "plan.json"
    timeout = "10" if planner in OPTIMIZING else "30"
    proc = passage("plan", "--param", "radius=10", "--planner", planner, "--timeout", timeout, "--seed", "3",
                   "--report", str(out))  # fmt: skip
    assert "leaked" not in proc.stderr
    report = _report(out)
    assert report["method"] == ("basic_birrt" if planner == "rrtconnect" else planner)
    if planner in WEAK and proc.returncode == 1:
        assert report["success"] is False and report["path"] == []
        return
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert_start_to_goal_certified(report, "lhole", {"radius": 10.0})


def test_teleop_with_a_scripted_user_captures_plans_and_writes_the_plan_beside_the_take(tmp_path: Path) -> None:
    take = tmp_path / "take.jsonl"
    proc = passage("teleop", "--device", f"script:{R8}", "--headless", "--out", str(take), "--seed", "1")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = take.read_text().splitlines()
    assert json.loads(lines[0])["format"] == "passage.recording" and len(lines) > 20
    report = _report(tmp_path / "take.report.json")
    assert_start_to_goal_certified(report, "lhole", {"radius": 8.0})
    assert (tmp_path / "take.rrd").stat().st_size > 0


def test_teleop_without_a_seed_names_the_one_it_drew_and_play_plans_the_take_again_with_it(tmp_path: Path) -> None:
    take = tmp_path / "take.jsonl"
    proc = passage("teleop", "--device", f"script:{R8}", "--headless", "--out", str(take))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    said = re.search(r"^seed (\d+) \(drawn; passage play (\S+) --seed \1 plans the take again\)$", proc.stdout, re.M)
    assert said and Path(said.group(2)) == take, proc.stdout
    report = _report(tmp_path / "take.report.json")
    assert report["seed"] == int(said.group(1))
    again = tmp_path / "again.json"
    proc = passage("play", str(take), "--seed", said.group(1), "--report", str(again))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert _report(again)["path"] == report["path"]


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open() as f:
        return list(csv.DictReader(f))


#: RRTConnect alone held to a count of checks, with a time cap far beyond it, and the interactive plan at its
#: own cap (--interactive-timeout, 60 s), so that neither method's outcome depends on the machine's load.
BENCH_CAPS = ("--baseline-timeout", "120", "--baseline-checks", "20000")


def test_bench_at_the_narrow_radius_gets_the_interactive_method_through(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    proc = passage("bench", "--radii", "5", "--runs", "1", *BENCH_CAPS, "--planners", "rrtconnect",
                   "--seed", "1", "--out", str(out))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rows = {r["method"]: r for r in _rows(out)}
    assert rows["interactive"]["success"] in ("1", "True", "true")
    assert float(rows["interactive"]["user_s"]) > 0.0  # the capture went through the teleop loop, and was timed
    basic = rows["basic_birrt"]
    assert int(basic["collision_checks"]) >= 20000 or basic["success"] in ("1", "True", "true")
    table = (out / "table.md").read_text()
    assert "| Hole radius | 5 |" in table and "planners alone capped at 20,000 checks" in table


def test_bench_on_an_ompl_app_problem_runs_both_methods(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    proc = passage("bench", "--scene", str(ZSLOT), "--runs", "1", *BENCH_CAPS, "--planners",
                   "rrtconnect", "--seed", "1", "--out", str(out))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rows = _rows(out)
    assert {r["method"] for r in rows} >= {"interactive", "basic_birrt"}
    inter = next(r for r in rows if r["method"] == "interactive")
    assert inter["success"] in ("1", "True", "true") and math.isfinite(float(inter["total_s"]))

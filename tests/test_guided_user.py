"""The guided virtual user: it follows a known route (a shipped ``X.path``) with a sloppy hand, and says so."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from planner.certificate import certify
from planner.guided_user import SEARCH_LABEL, GuidedUserParams, load_guide, resample, route_of, user_label
from sim import ParameterError, SceneError, World, load_scene
from sim.recording import load_recording
from tests.cli_in_process import passage_main

SCENES = Path(__file__).resolve().parent.parent / "scenes"
S = math.sqrt(0.5)
ROLLED = f"{S} 0 0 {S}"  # a quarter turn about x: the Z's flanges point along z
FLAT = "0 0 0 1"
#: The route's offset in y inside the slot: the stem (1 half-thick) 0.1 from the slot's +y wall (1.5).
HUG = 0.4


def zslot_with_route(folder: Path, *, route: bool = True) -> Path:
    """scenes/zslot (an OMPL.app-format problem) copied to ``folder`` with a known solution ``zslot.path``.

    The route (scenes/zslot/build.py's way through): roll a quarter turn, go low through the
    slot with the leading flange, rise while the stem is in it, go on high, roll back. It keeps
    0.1 from the slot's +y wall (`HUG`), as a person's known way does not run down the middle.
    """
    for f in (SCENES / "zslot").glob("zslot*"):
        shutil.copy(f, folder / f.name)
    if route:
        states = [
            f"-12 0 0 {FLAT}",
            f"-12 0 0 {ROLLED}",
            f"-12 {HUG} -3 {ROLLED}",
            f"0 {HUG} -3 {ROLLED}",
            f"0 {HUG} 3 {ROLLED}",
            f"12 {HUG} 3 {ROLLED}",
            f"12 0 0 {ROLLED}",
            f"12 0 0 {FLAT}",
        ]
        (folder / "zslot.path").write_text("\n".join(states) + "\n")
    return folder / "zslot.cfg"


def test_the_shipped_route_is_collision_free_and_runs_from_start_to_goal(tmp_path: Path) -> None:
    scene = load_scene(str(zslot_with_route(tmp_path)), {})
    guide = load_guide(scene)
    assert guide.shipped and guide.path == tmp_path / "zslot.path"
    assert guide.label == user_label(tmp_path / "zslot.path", shipped=True) != SEARCH_LABEL
    with World(scene) as world:
        route = route_of(world, guide)
        assert np.allclose(route[0], scene.start) and np.allclose(route[-1], scene.goal)
        assert world.check_path(route).valid
    # and by the second engine on the original triangles: the oracle the test's take is measured against
    assert certify(scene, [tuple(q) for q in route]).valid


def test_a_guided_demo_strays_off_the_route_into_the_walls_and_plans_a_certified_path(tmp_path: Path) -> None:
    cfg = zslot_with_route(tmp_path)
    out = tmp_path / "demo"
    proc = passage_main("demo", "--scene", str(cfg), "--user", "guided", "--seed", "1", "--out", str(out))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"guided by {tmp_path / 'zslot.path'}" in proc.stdout
    scene = load_scene(str(cfg), {})
    report = json.loads((out / "report.json").read_text())
    path = [tuple(q) for q in report["path"]]
    assert report["success"] and report["path_verified"] and report["certificate"]["valid"]
    assert report["rough_path_device"] == f"guided_user:{tmp_path / 'zslot.path'}"  # who made the take
    assert np.allclose(path[0], scene.start, atol=1e-6) and np.allclose(path[-1], scene.goal, atol=1e-6)
    # the path re-checked here: densely by PyBullet on the pieces, and by coal on the original triangles
    with World(scene) as world:
        assert world.check_path(path).valid
    assert certify(scene, path).valid
    take = load_recording(out / "rough.jsonl", scene=scene)
    assert take.header.device == f"guided_user:{tmp_path / 'zslot.path'}"
    with World(scene) as world:
        dense = resample(world, route_of(world, load_guide(scene)), 2000)
        off = [min(world.distance_bound(s.q, q) for q in dense) for s in take.samples]
        depth = [world.penetration(s.q) for s in take.samples]
    # not the route verbatim: the hand strays from it by more than the scene's resolution many times over ...
    assert max(off) > 4 * scene.resolution, max(off)
    # ... and where the route runs 0.1 from the wall, the take leans into it (measured afresh, not the take's own)
    assert max(depth) > scene.tolerance, max(depth)
    assert max(depth) <= take.header.max_penetration + scene.tolerance


def test_a_guided_bench_labels_its_user_in_every_output(tmp_path: Path) -> None:
    cfg = zslot_with_route(tmp_path)
    out = tmp_path / "bench"
    proc = passage_main(
        "bench", "--scene", str(cfg), "--planners", "rrtconnect", "--runs", "1", "--baseline-timeout", "30",
        "--baseline-checks", "300", "--seed", "0", "--user", "guided", "--out", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    label = user_label(tmp_path / "zslot.path", shipped=True)
    with open(out / "results.csv", newline="") as f:
        rows = {r["method"]: r for r in csv.DictReader(f)}
    assert rows["interactive"]["user"] == label and rows["interactive"]["success"] == "True"
    assert rows["basic_birrt"]["user"] == ""
    table = (out / "table.md").read_text()
    assert f"M-interactive's takes: {label}" in table and "knows the way" in table
    doc = json.loads((out / "results.json").read_text())
    assert doc["spec"]["guide"] == str(tmp_path / "zslot.path") and doc["spec"]["guide_shipped"]
    assert {r["method"]: r["user"] for r in doc["rows"]} == {"interactive": label, "basic_birrt": ""}


def test_a_route_file_guides_the_user_the_same_way_and_is_labelled_as_given(tmp_path: Path) -> None:
    cfg = zslot_with_route(tmp_path)
    mine = tmp_path / "mine.txt"
    shutil.move(tmp_path / "zslot.path", mine)
    scene = load_scene(str(cfg), {})
    guide = load_guide(scene, mine)
    assert not guide.shipped and guide.label == f"guided by {mine} (a route file)"
    assert len(guide.states) == 8


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("--user", "guided"), "ships no solution"),
        (("--guide", "{tmp}/nosuch.path"), "nosuch.path"),
        (("--user", "search", "--guide", "{tmp}/zslot.path"), "--guide"),
        (("--user", "oracle"), "oracle"),
    ],
)
@pytest.mark.parametrize("command", ["demo", "bench"])
def test_a_guided_user_without_a_route_is_bad_input_in_one_line(
    tmp_path: Path, command: str, args: tuple[str, ...], needle: str
) -> None:
    cfg = zslot_with_route(tmp_path, route=False)
    out = tmp_path / "out"
    argv = [a.replace("{tmp}", str(tmp_path)) for a in args]
    proc = passage_main(command, "--scene", str(cfg), "--out", str(out), *argv)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = [line for line in proc.stderr.strip().splitlines() if not line.startswith("passage: ")]  # load progress
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert not out.exists()


def test_a_scene_without_a_shipped_solution_needs_a_route_for_the_guided_user() -> None:
    scene = load_scene(str(SCENES / "zslot" / "zslot.cfg"), {})
    with pytest.raises(ParameterError, match="ships no solution"):
        load_guide(scene)


def test_a_route_file_with_a_bad_line_or_one_state_names_the_file_and_line(tmp_path: Path) -> None:
    scene = load_scene(str(SCENES / "zslot" / "zslot.cfg"), {})
    bad = tmp_path / "bad.path"
    bad.write_text(f"-12 0 0 {FLAT}\n0 0 zero 0 0 0 1\n")
    with pytest.raises(SceneError, match=r"bad\.path' line 2"):
        load_guide(scene, bad)
    bad.write_text(f"-12 0 0 {FLAT}\n")
    with pytest.raises(ParameterError, match="at least 2 states"):
        load_guide(scene, bad)


def test_guided_user_parameters_are_checked() -> None:
    with pytest.raises(ParameterError, match="wander"):
        GuidedUserParams(wander=-1.0)
    with pytest.raises(ParameterError, match="ramp"):
        GuidedUserParams(ramp=0.0)

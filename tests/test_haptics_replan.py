"""The re-planning loop through the real pygame event path (SDL dummy): failure overlay, re-record, splice, animation."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from haptics import NEAREST_COLOR, Choice, GamepadDevice, KeyboardDevice, ScriptedDevice, TopView, choose_after_failure
from haptics._pygame import pygame
from haptics.colors import INTERFERENCE_COLOR, PATH_COLOR
from haptics.devices.virtual_pad import VirtualPad
from passage.cli import main
from passage.replan import PlanJob, PlanOutcome, Prefix, Progress, overlay_of
from passage.teleop_loop import run_planning, teleop_loop
from sim import load_scene
from sim.recording import load_recording, write_recording
from tests.test_replan import TIGHT, failing_take, retake_from
from tests.test_rerun_log import read_rrd

REPO = Path(__file__).resolve().parents[1]
R22 = REPO / "recordings" / "lhole_r2.2.jsonl"
R5 = REPO / "recordings" / "lhole_r5.jsonl"
PART = (242, 140, 38)  # the scene's part colour (0.95, 0.55, 0.15)


def _pixels(surface: pygame.Surface, color: tuple[int, int, int]) -> int:
    rgb = pygame.surfarray.array3d(surface)
    return int(np.sum(np.all(rgb == np.asarray(color), axis=2)))


def _centroid_x(surface: pygame.Surface, color: tuple[int, int, int]) -> float:
    rgb = pygame.surfarray.array3d(surface)
    xs, _ = np.nonzero(np.all(rgb == np.asarray(color), axis=2))
    return float(xs.mean())


def _key(key: int) -> pygame.event.Event:
    return pygame.event.Event(pygame.KEYDOWN, key=key, mod=0, unicode="", scancode=0)


@pytest.fixture(scope="module")
def blocked(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[PlanOutcome, list[Progress], Path]]:
    """The Fig. 7 recording (radius 2.2: no path can exist) planned in its own process."""
    tmp = tmp_path_factory.mktemp("blocked")
    rec = load_recording(R22)
    # a budget that outlasts the deep r2.2 retractions (7-8 s on a quiet machine) with room to spare, so the
    # failure lands at the hole and not at segment 0 when the machine is slow; the hole itself is never passed
    params = replace(TIGHT, time_budget=40.0)
    job = PlanJob(
        str(R22), str(tmp / "r22.report.json"), None, Prefix.at(rec.scene_spec().start), seed=1, params=params
    )
    got: list[Progress] = []
    outcome = run_planning(job, view=None, on_progress=got.append)
    yield outcome, got, tmp


def test_a_blocked_plan_reports_its_progress_from_the_planning_process(blocked) -> None:  # noqa: ANN001
    outcome, got, tmp = blocked
    assert outcome.status == "no_path" and outcome.report is not None and outcome.report.failure is not None
    stages = {p.stage for p in got}
    assert {"start", "retraction", "connection", "failure analysis", "done"} <= stages
    assert any(p.text.startswith("connection ") and "/" in p.text for p in got)
    written = json.loads((tmp / "r22.report.json").read_text())
    assert written["success"] is False and written["failure"]["interference"]


@pytest.mark.parametrize(
    ("device", "event", "choice"),
    [
        ("keyboard", _key(pygame.K_SPACE), Choice.REPLAN),
        ("keyboard", _key(pygame.K_ESCAPE), Choice.QUIT),
        ("gamepad", "a", Choice.REPLAN),  # a button of a virtual pad
        ("script", _key(pygame.K_RETURN), Choice.REPLAN),
    ],
)
def test_failure_screen_draws_the_nearest_pair_and_takes_the_users_choice(
    blocked,  # noqa: ANN001
    tmp_path: Path,
    device: str,
    event: pygame.event.Event | str,
    choice: Choice,
    attach_pad: Callable[..., VirtualPad],
) -> None:
    outcome, _, _ = blocked
    scene = load_scene("lhole", {"radius": 2.2})
    pad = attach_pad() if isinstance(event, str) else None
    dev = {
        "keyboard": lambda: KeyboardDevice("se2"),
        "gamepad": lambda: GamepadDevice("se2"),
        "script": lambda: ScriptedDevice("se2", [scene.start]),
    }[device]()
    overlay = overlay_of(outcome.report.failure, outcome.prefix)
    shot = tmp_path / "failure.png"

    def hook(frame: int, view: TopView) -> None:
        if frame == 2:
            view.save(shot)
            if pad is not None:
                pad.press(str(event))
            else:
                pygame.event.post(event)

    view = TopView(scene, headless=True)
    try:
        got = choose_after_failure(view, dev, overlay, max_frames=30, on_frame=hook)
    finally:
        view.close()
        dev.close()
    assert got is choice
    img = pygame.image.load(str(shot))
    assert _pixels(img, NEAREST_COLOR) > 200  # two red part outlines: the nearest pair
    assert _pixels(img, INTERFERENCE_COLOR) > 30  # contact points, normals and their labels
    assert _pixels(img, PATH_COLOR) > 50  # the connected prefix up to the last good seed


def test_failure_screen_times_out_without_a_choice(blocked) -> None:  # noqa: ANN001
    outcome, _, _ = blocked
    scene = load_scene("lhole", {"radius": 2.2})
    view = TopView(scene, headless=True)
    try:
        got = choose_after_failure(
            view, ScriptedDevice("se2", [scene.start]), overlay_of(outcome.report.failure, outcome.prefix), max_frames=5
        )
    finally:
        view.close()
    assert got is Choice.TIMEOUT


def test_replan_loop_re_records_from_the_seed_and_splices_a_verified_path(tmp_path: Path) -> None:
    """A take that never finds the hole fails; Return re-records from the last good seed; the splice succeeds."""
    rec = load_recording(R5)
    scene = rec.scene_spec()
    first = ScriptedDevice("se2", [s.q for s in failing_take(rec)], stall_s=0.5)
    seeds: list[tuple[float, ...]] = []

    def retake(prefix: Prefix) -> ScriptedDevice:
        seeds.append(prefix.seed)
        return ScriptedDevice("se2", [s.q for s in retake_from(rec, prefix.seed)])

    screens: list[list[Path]] = []
    during: list[Path] = []
    progress: list[Progress] = []

    def on_screen(frame: int, view: TopView) -> None:
        if frame == 0:
            screens.append([])
        shot = tmp_path / f"screen{len(screens)}-{frame}.png"
        view.save(shot)
        screens[-1].append(shot)
        if len(screens) == 1 and frame == 2:
            pygame.event.post(_key(pygame.K_RETURN))  # "re-record from the seed"

    def on_frame(frame: object, view: TopView) -> None:
        if seeds and not during:
            during.append(tmp_path / "rerecord.png")
            view.save(during[0])

    view = TopView(scene, headless=True)
    try:
        out = teleop_loop(
            scene,
            first,
            view,
            out=tmp_path / "take.jsonl",
            max_penetration=1.0,
            seed=1,
            params=TIGHT,
            next_device=retake,
            choice_frames=60,
            animation_passes=1,
            on_frame=on_frame,
            on_screen=on_screen,
            on_progress=progress.append,
            say=lambda line: None,
        )
    finally:
        view.close()
    assert out.status == "ok", out.message
    assert len(out.sessions) == 2 and len(out.takes) == 2
    # the re-recorded take starts exactly at the last good seed
    take2 = load_recording(out.takes[1])
    assert take2.samples[0].q == pytest.approx(seeds[0], abs=1e-9)
    # the report of the whole plan: start to goal, verified
    report = json.loads(Path(out.report).read_text())
    assert report["success"] and report["path_verified"] and report["failure"] is None
    assert report["path"][0] == list(scene.start) and report["path"][-1] == list(scene.goal)
    assert seeds[0] in [tuple(q) for q in report["path"]]  # the prefix runs through the seed
    # the pipeline's progress arrived from the planning process, stage by stage
    assert {"retraction", "connection", "smoothing", "verification", "done"} <= {p.stage for p in progress}
    # what the window showed: the failure, the failure again while re-recording, then the animation
    failure_shot = pygame.image.load(str(screens[0][1]))
    assert _pixels(failure_shot, NEAREST_COLOR) > 200
    assert _pixels(pygame.image.load(str(during[0])), NEAREST_COLOR) > 200
    anim = screens[1]
    assert len(anim) > 30
    start_x = _centroid_x(pygame.image.load(str(anim[0])), PART)
    end_x = _centroid_x(pygame.image.load(str(anim[-1])), PART)
    assert end_x - start_x > 300  # the part travelled from the start (x -25) to the goal (x 25)
    assert _pixels(pygame.image.load(str(anim[-1])), NEAREST_COLOR) == 0


def test_teleop_rrd_streams_the_capture_live(tmp_path: Path) -> None:
    script = tmp_path / "script.jsonl"
    rec = load_recording(R5)
    write_recording(script, rec.header, rec.samples[:40])
    live = tmp_path / "live.rrd"
    args = ["teleop", "--device", f"script:{script}", "--headless", "--no-plan", "--out", str(tmp_path / "c.jsonl")]
    assert main([*args, "--rrd", str(live)]) == 0
    captured = load_recording(tmp_path / "c.jsonl")
    rrd = read_rrd(live)
    assert rrd.rows["/user/penetration"] == len(captured.samples)
    assert "capture_time" in rrd.timelines["/user/part"]
    assert rrd.entities(r"/scene/obstacles/.*")
    bad = ["teleop", "--device", "keyboard", "--headless", "--out", str(tmp_path / "d.jsonl")]
    assert main([*bad, "--rrd", str(tmp_path / "d.rrd")]) == 2  # the plan's own recording
    assert main([*bad, "--rrd", str(tmp_path / "d.txt")]) == 2

"""The teleop loop end to end, headless: physics proxy, relaxed rules, force cues, capture, window."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from haptics import FORCE_COLOR, Frame, GamepadDevice, KeyboardDevice, ScriptedDevice, TopView, run_session
from haptics._pygame import pygame
from haptics.devices.virtual_pad import VirtualPad
from haptics.proxy import PhysicsProxy, penetration_limit
from passage.cli import main
from sim import ParameterError, World
from sim.recording import RecordingHeader, load_recording, samples_from_configs, write_recording

REPO = Path(__file__).resolve().parents[1]
#: The conftest fixture: attaches a virtual SDL pad.
AttachPad = Callable[..., VirtualPad]

# The L's long arm ends 13.5 ahead of its origin: at y = 15 its tip meets wall_top's face
# (x = -3.5) when the origin is at x = -17. Driving the origin to -12 pushes 5 deep.
PUSH = [(-25.0, 15.0, 0.0), (-12.0, 15.0, 0.0)]


def _pixels(surface: pygame.Surface, color: tuple[int, int, int]) -> int:
    rgb = pygame.surfarray.array3d(surface)
    return int(np.sum(np.all(rgb == np.asarray(color), axis=2)))


def _push_session(world: World, tmp_path: Path, max_pen: float, hook=None, seconds: float = 3.0):  # noqa: ANN001, ANN202
    vu = ScriptedDevice("se2", PUSH, stall_s=10.0)
    return run_session(
        world, vu, max_penetration=max_pen, out=tmp_path / "push.jsonl", max_seconds=seconds, on_frame=hook
    )


def test_scripted_push_into_the_wall_stays_under_the_max(lhole5: World, tmp_path: Path) -> None:
    result = _push_session(lhole5, tmp_path, max_pen=0.5)
    rec = load_recording(result.recording)
    pens = np.array([s.penetration for s in rec.samples])
    assert result.max_penetration_seen <= 0.5
    assert pens.max() <= 0.5 and pens.max() > 0.3  # it did push in, and was held at the limit
    # independent re-check of every sample against the world's own penetration query
    assert max(lhole5.penetration(s.q) for s in rec.samples) <= 0.5 + 1e-9
    assert rec.samples[-1].q[0] < -12.0 + 5.0  # the part never passed through


def test_force_is_zero_in_free_space_and_grows_with_depth(lhole5: World, tmp_path: Path) -> None:
    rec = load_recording(_push_session(lhole5, tmp_path, max_pen=1.0).recording)
    free = [s for s in rec.samples if s.penetration == 0.0]
    contact = sorted((s for s in rec.samples if s.penetration > 0.0), key=lambda s: s.penetration)
    assert free and len(contact) >= 5
    assert all(s.force == (0.0, 0.0, 0.0) for s in free)
    mags = [float(np.linalg.norm(s.force)) for s in contact]
    assert all(m > 0 for m in mags)  # a force cue in every contact sample
    assert all(b >= a - 1e-9 for a, b in zip(mags, mags[1:]))  # monotone in depth
    assert all(s.force[0] < 0 for s in contact)  # the wall pushes back along -x


def test_capture_is_denser_in_contact_than_in_free_space(lhole5: World, tmp_path: Path) -> None:
    rec = load_recording(_push_session(lhole5, tmp_path, max_pen=1.0).recording)
    s = rec.samples
    gaps_free = [b.t - a.t for a, b in zip(s, s[1:]) if a.penetration == 0 and b.penetration == 0 and b.q[0] < -18]
    gaps_contact = [b.t - a.t for a, b in zip(s[:-1], s[1:-1]) if a.penetration > 0 and b.penetration > 0]
    assert np.median(gaps_free) == pytest.approx(0.1, abs=0.01)
    assert np.median(gaps_contact) == pytest.approx(1 / 60, abs=0.005)


def test_the_recording_is_flushed_line_by_line(lhole5: World, tmp_path: Path) -> None:
    seen: list[tuple[int, int]] = []
    out = tmp_path / "push.jsonl"

    def hook(frame: Frame, view: TopView) -> None:
        lines = out.read_text().splitlines()  # read by another handle while the writer is open
        for line in lines:
            json.loads(line)
        seen.append((len(lines), frame.samples))

    _push_session(lhole5, tmp_path, max_pen=1.0, hook=hook, seconds=1.0)
    assert len(seen) == 60
    assert all(n == 1 + k for n, k in seen)  # header + every sample taken so far
    assert seen[-1][1] > 10


def test_screenshot_shows_the_part_and_the_force_arrow_only_in_contact(lhole5: World, tmp_path: Path) -> None:
    shots: dict[str, Path] = {}

    def hook(frame: Frame, view: TopView) -> None:
        key = "contact" if frame.state.force_norm > 0 else "free"
        if key not in shots:
            shots[key] = tmp_path / f"{key}.png"
            view.save(shots[key])

    _push_session(lhole5, tmp_path, max_pen=1.0, hook=hook, seconds=2.5)
    assert set(shots) == {"free", "contact"}
    part = (242, 140, 38)  # the scene's part colour (0.95, 0.55, 0.15)
    free, contact = (pygame.image.load(str(shots[k])) for k in ("free", "contact"))
    assert _pixels(free, part) > 2000 and _pixels(contact, part) > 2000
    assert _pixels(free, FORCE_COLOR) == 0
    assert _pixels(contact, FORCE_COLOR) > 30


def test_the_part_never_touches_two_obstacles_at_once(lhole5: World, tmp_path: Path) -> None:
    # Turned 90 degrees, the long arm (27) spans the hole (10): it would meet both walls together.
    # The halves of lhole's wall are one obstacle to the rules; made two obstacles, they hold the part.
    scene = replace(lhole5.scene, obstacles=tuple(replace(o, group=None) for o in lhole5.scene.obstacles))
    vu = ScriptedDevice("se2", [(-20.0, 0.0, np.pi / 2), (0.0, 0.0, np.pi / 2)], stall_s=10.0)
    with World(scene) as apart:
        result = run_session(apart, vu, max_penetration=1.0, out=tmp_path / "two.jsonl", max_seconds=2.5)
        rec = load_recording(result.recording)
        tol = scene.tolerance
        assert result.blocked_steps > 0
        # held at both walls' faces (x = -3.5, the arm 2.25 half thick) instead of sinking into two at once
        assert -5.75 - 0.5 < rec.samples[-1].q[0] < -5.75 + 0.05
        for s in rec.samples:
            touched = {c.obstacle for c in apart.contacts(s.q) if c.depth > tol}
            assert len(touched) <= 1


def test_the_part_sinks_into_both_halves_of_one_wall_no_deeper_than_the_max(lhole5: World, tmp_path: Path) -> None:
    vu = ScriptedDevice("se2", [(-20.0, 0.0, np.pi / 2), (0.0, 0.0, np.pi / 2)], stall_s=10.0)
    result = run_session(lhole5, vu, max_penetration=1.0, out=tmp_path / "one.jsonl", max_seconds=2.5)
    rec = load_recording(result.recording)
    tol = lhole5.scene.tolerance
    both = [s for s in rec.samples if len({c.obstacle for c in lhole5.contacts(s.q) if c.depth > tol}) == 2]
    assert both  # the wall's two halves at once
    assert max(lhole5.penetration(s.q) for s in rec.samples) <= 1.0 + tol
    # sunk into the wall's face (x = -3.5 - 2.25), but not through: the arm is 4.5 thick, the wall 7
    assert -5.75 < rec.samples[-1].q[0] < -5.75 + 1.0 + tol


def test_gamepad_session_through_the_event_path(lhole5: World, tmp_path: Path, attach_pad: AttachPad) -> None:
    """Record on A, push the left stick right, unplug: the keyboard carries on and Esc quits."""
    pad = attach_pad()
    device = GamepadDevice("se2")
    script: dict[int, Callable[[], object]] = {
        1: lambda: pad.press("a"),
        2: lambda: pad.move("leftx", 1.0),
        40: pad.detach,
        50: lambda: pygame.event.post(
            pygame.event.Event(pygame.KEYDOWN, key=pygame.K_w, mod=0, unicode="w", scancode=0)
        ),
        70: lambda: pygame.event.post(
            pygame.event.Event(pygame.KEYDOWN, key=pygame.K_ESCAPE, mod=0, unicode="", scancode=0)
        ),
    }
    statuses: list[str | None] = []
    xs: list[float] = []

    def hook(frame: Frame, view: TopView) -> None:
        n = len(statuses)
        statuses.append(frame.status)
        xs.append(float(frame.state.q[0]))
        if n in script:
            script[n]()
        if n == 45:
            view.save(tmp_path / "unplugged.png")

    result = run_session(lhole5, device, max_penetration=1.0, out=tmp_path / "pad.jsonl", on_frame=hook, max_seconds=5)
    assert result.ended_by == "quit" and result.frames == 71
    rec = load_recording(result.recording)
    assert rec.header.device == "gamepad"
    assert xs[40] - xs[3] > 3.0  # ~37 frames of full stick at 12 units/s
    assert abs(xs[60] - xs[42]) < 0.05  # unplugged: the stick no longer drives
    assert rec.samples[-1].q[1] > 1.0  # ... but W on the keyboard does
    assert statuses[41].startswith("gamepad unplugged")
    assert _pixels(pygame.image.load(str(tmp_path / "unplugged.png")), (170, 60, 20)) > 20  # the status text


def test_a_replugged_pad_resumes_and_the_recording_runs_on(
    lhole5: World, tmp_path: Path, attach_pad: AttachPad
) -> None:
    first = attach_pad()
    device = GamepadDevice("se2")
    pads = [first]

    def replug() -> None:
        pads.append(attach_pad())  # SDL gives a replugged pad a new instance id

    script: dict[int, Callable[[], object]] = {
        1: lambda: first.press("a"),
        2: lambda: first.move("leftx", 1.0),
        20: first.detach,
        30: replug,
        32: lambda: pads[-1].move("lefty", 1.0),
        60: lambda: pygame.event.post(
            pygame.event.Event(pygame.KEYDOWN, key=pygame.K_ESCAPE, mod=0, unicode="", scancode=0)
        ),
    }
    statuses: list[str | None] = []
    ys: list[float] = []

    def hook(frame: Frame, view: TopView) -> None:
        n = len(statuses)
        statuses.append(frame.status)
        ys.append(float(frame.state.q[1]))
        if n in script:
            script[n]()

    result = run_session(lhole5, device, max_penetration=1.0, out=tmp_path / "pad.jsonl", on_frame=hook, max_seconds=5)
    assert result.ended_by == "quit" and len(result.recordings) == 1
    assert statuses[25].startswith("gamepad unplugged")
    assert statuses[35] == "gamepad connected: Virtual Controller"
    assert device.connected and device.instance_ids == (pads[-1].instance_id,) != (first.instance_id,)
    assert abs(ys[31] - ys[22]) < 0.05  # unplugged: nothing drives
    assert abs(ys[58] - ys[34]) > 1.0  # the replugged pad's stick drives again
    rec = load_recording(result.recording)
    gaps = np.diff([s.t for s in rec.samples])
    assert gaps.max() <= 0.1 + 1e-6  # one take, sampled throughout: unplugging did not interrupt it


def test_max_penetration_is_adjustable_live(lhole5: World, tmp_path: Path) -> None:
    kb = KeyboardDevice("se2")

    def hook(frame: Frame, view: TopView) -> None:
        if frame.t < 0.02:
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_EQUALS, mod=0, unicode="=", scancode=0))

    result = run_session(lhole5, kb, max_penetration=0.8, out=tmp_path / "k.jsonl", on_frame=hook, max_seconds=0.2)
    assert result.max_penetration == pytest.approx(1.0)
    assert result.recording is None  # the keyboard records only on Space


def test_max_penetration_beyond_half_the_thinnest_child_is_rejected(lhole5: World) -> None:
    limit = penetration_limit(lhole5.scene)
    assert limit == pytest.approx(0.9 * 2.25)  # the L's arms are 4.5 thick
    with pytest.raises(ParameterError, match=r"max penetration must be in \(0, 2.02\]"):
        PhysicsProxy(lhole5, max_penetration=3.0)


def test_virtual_user_replays_a_shipped_recording_within_the_rules(lhole5: World, tmp_path: Path) -> None:
    src = REPO / "recordings" / "lhole_r5.jsonl"
    if not src.exists():
        pytest.skip("recordings/lhole_r5.jsonl is not shipped")
    vu = ScriptedDevice.from_file(src, lhole5.scene)
    result = run_session(lhole5, vu, max_penetration=1.0, out=tmp_path / "replay.jsonl", max_seconds=30)
    rec = load_recording(result.recording, scene=lhole5.scene)
    assert result.ended_by == "quit" and vu.skipped == 0
    assert np.allclose(rec.samples[-1].q, lhole5.scene.goal, atol=0.1)
    assert max(s.penetration for s in rec.samples) <= 1.0
    assert all(np.linalg.norm(s.force) > 0 for s in rec.samples if s.penetration > 0)
    # 240 Hz physics under 60 fps drawing: four steps a frame, each 1/240 s of session time
    assert result.steps == 4 * result.frames and result.sim_seconds == pytest.approx(result.steps / 240.0)


def test_drawing_one_frame_in_four_leaves_the_take_as_it_was(lhole5: World, tmp_path: Path) -> None:
    """The headless virtual take draws a quarter of the frames: the same samples, a quarter of the drawing.

    The window is still drawn, and every captured sample is what drawing
    every frame captured, bit for bit: drawing must not feed back into the take.
    """
    src = REPO / "recordings" / "lhole_r5.jsonl"
    takes, results = [], []
    drawn: list[Frame] = []
    for every in (1, 4):
        vu = ScriptedDevice.from_file(src, lhole5.scene)
        drawn.clear()
        result = run_session(
            lhole5, vu, max_penetration=1.0, out=tmp_path / f"every{every}.jsonl", max_seconds=30, draw_every=every,
            on_frame=lambda frame, view: drawn.append(frame),
        )  # fmt: skip
        takes.append(load_recording(result.recording, scene=lhole5.scene).samples)
        results.append(result)
        assert len(drawn) == result.frames
    assert [(s.t, s.q, s.penetration) for s in takes[0]] == [(s.t, s.q, s.penetration) for s in takes[1]]
    assert results[0].steps == results[1].steps == 4 * results[0].frames
    assert results[1].frames == -(-results[0].frames // 4)  # the first frame, then one in four
    assert np.allclose(takes[1][-1].q, lhole5.scene.goal, atol=0.1)
    with pytest.raises(ParameterError, match="draw_every must be >= 1, got 0"):
        run_session(lhole5, vu, max_penetration=1.0, out=tmp_path / "never.jsonl", draw_every=0)
    assert not (tmp_path / "never.jsonl").exists()


def test_virtual_user_follows_a_recording_past_the_wall_without_stalling(lhole8: World, tmp_path: Path) -> None:
    # The defect: the contact's torque on the short arm beat the pull's (capped at max_force,
    # like the force), the part stayed ~0.3 rad off the command near the wall, and the user
    # stalled on every target (124 s of session time, 81 of 109 targets skipped).
    src = REPO / "recordings" / "lhole_r8.jsonl"
    vu = ScriptedDevice.from_file(src, lhole8.scene)
    yaw_lag: list[float] = []

    def hook(frame: Frame, view: TopView) -> None:
        if frame.state.in_contact:
            d = frame.state.q[2] - frame.state.commanded[2]
            yaw_lag.append(abs((d + np.pi) % (2 * np.pi) - np.pi))

    result = run_session(lhole8, vu, max_penetration=1.0, out=tmp_path / "r8.jsonl", max_seconds=60, on_frame=hook)
    rec = load_recording(result.recording, scene=lhole8.scene)
    assert result.ended_by == "quit" and vu.skipped <= 3
    assert result.sim_seconds < 10.0  # the recording itself takes 4.9 s
    assert np.allclose(rec.samples[-1].q, lhole8.scene.goal, atol=0.1)
    assert yaw_lag and max(yaw_lag) < 0.1
    assert max(s.penetration for s in rec.samples) <= 1.0


def test_virtual_user_gives_up_what_the_rules_forbid_in_bounded_time(lhole22: World, tmp_path: Path) -> None:
    # The Fig. 7 recording sinks 3.9 deep: at a max of 1.0 those targets are unreachable; each stall costs stall_s, not 1.5 s apiece (was 424 s).
    src = REPO / "recordings" / "lhole_r2.2.jsonl"
    vu = ScriptedDevice.from_file(src, lhole22.scene)
    result = run_session(lhole22, vu, max_penetration=1.0, out=tmp_path / "r22.jsonl", max_seconds=120)
    rec = load_recording(result.recording, scene=lhole22.scene)
    assert result.ended_by == "quit" and result.sim_seconds < 40.0
    assert max(s.penetration for s in rec.samples) <= 1.0 + 1e-9
    # re-checked by the world's own query; the wall's two halves count as one obstacle
    assert max(lhole22.penetration(s.q) for s in rec.samples) <= 1.0 + lhole22.scene.tolerance


def test_teleop_command_records_a_script_headless(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    script = tmp_path / "script.jsonl"
    header = RecordingHeader(
        scene={"name": "lhole", "params": {"radius": 5.0}}, space="se2", device="test", max_penetration=1.0
    )
    write_recording(script, header, samples_from_configs([(-25.0, 0.0, 0.0), (-20.0, 5.0, 0.3)], [0.0, 1.0]))
    out = tmp_path / "cap.jsonl"
    args = ["teleop", "--device", f"script:{script}", "--headless", "--no-plan", "--out", str(out)]
    assert main(args) == 0
    rec = load_recording(out)
    assert rec.header.device == f"script:{script}"
    assert np.allclose(rec.samples[-1].q, (-20.0, 5.0, 0.3), atol=0.05)
    assert "physics" in capsys.readouterr().out
    assert main(args) == 2  # the capture exists: not overwritten
    assert "exists" in capsys.readouterr().err
    assert (
        main(
            [
                "teleop",
                "--device",
                "keyboard",
                "--headless",
                "--max-penetration",
                "9",
                "--out",
                str(tmp_path / "x.jsonl"),
            ]
        )
        == 2
    )


def test_realtime_paces_the_loop_to_the_wall_clock(lhole5: World, tmp_path: Path) -> None:
    kb = KeyboardDevice("se2")
    result = run_session(lhole5, kb, max_penetration=1.0, out=tmp_path / "rt.jsonl", realtime=True, max_seconds=0.5)
    # paced: the loop never runs ahead of the wall clock (a loaded machine only makes it later)
    assert result.ended_by == "max_seconds" and result.sim_seconds == pytest.approx(0.5, abs=1 / 60)
    assert result.wall_seconds >= result.sim_seconds - 1e-3
    assert result.steps == 4 * result.frames


def test_se3_scene_runs_the_same_loop(tmp_path: Path) -> None:
    from sim import load_scene

    with World(load_scene("lhole3d", {"radius": 6})) as world:
        kb = KeyboardDevice("se3")

        def hook(frame: Frame, view: TopView) -> None:
            if frame.t < 0.02:
                for key in (pygame.K_r, pygame.K_SPACE):
                    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, mod=0, unicode="", scancode=0))

        result = run_session(world, kb, max_penetration=1.0, out=tmp_path / "3d.jsonl", on_frame=hook, max_seconds=0.5)
        rec = load_recording(result.recording)
    assert rec.header.space == "se3" and len(rec.samples[-1].q) == 7
    assert rec.samples[-1].q[2] > 3.0  # R held: up along z at 12 units/s


def test_every_captured_sample_reaches_the_sample_hook_with_the_ghost(lhole5: World, tmp_path: Path) -> None:
    got: list[tuple[float, tuple[float, ...], np.ndarray]] = []
    vu = ScriptedDevice("se2", PUSH, stall_s=10.0)
    result = run_session(
        lhole5,
        vu,
        max_penetration=1.0,
        out=tmp_path / "hook.jsonl",
        max_seconds=0.6,
        on_sample=lambda s, ghost: got.append((s.t, s.q, ghost)),
    )
    rec = load_recording(result.recording)
    assert [(t, q) for t, q, _ in got] == [(s.t, s.q) for s in rec.samples]
    assert all(g.shape == (3,) for _, _, g in got)


@pytest.mark.parametrize(
    ("bad", "needle"),
    [
        (["--max-penetration", "-1"], "--max-penetration must be in"),
        (["--max-penetration", "nan"], "--max-penetration must be a finite number"),
        (["--max-penetration", "abc"], "--max-penetration must be a number"),
        (["--max-penetration", "5"], "(0, 2.02]"),
        (["--max-seconds", "0"], "--max-seconds must be > 0"),
        (["--param", "radius=abc"], "'radius' must be a number"),
        (["--param", "radius=-3"], "radius must be in"),
        (["--param", "bogus=1"], "no parameter 'bogus'"),
        (["--device", "script:missing.jsonl"], "no such file"),
        (["--device", "bogus"], "unknown device"),
        (["--rrd", "live.txt"], "--rrd must be an .rrd file"),
        (["--pad-map", "leftz:a0"], "unknown axis name(s) leftz"),
        (["--pad-map", "a:b1,b:b1"], "raw button 1 is bound twice"),
    ],
)
def test_bad_teleop_input_is_one_line_exit_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], bad: list[str], needle: str
) -> None:
    args = ["teleop", "--device", f"script:{REPO / 'recordings' / 'lhole_r5.jsonl'}", "--headless", "--no-plan"]
    out = tmp_path / "sub" / "o.jsonl"
    assert main([*args, *bad, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # not even --out's folder

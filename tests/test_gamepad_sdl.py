"""The gamepad through SDL itself: a virtual pad attached in pygame's own SDL drives the real event path.

The expected twists are written out here from the documented control scheme
(the device's docstring), not read from the device's tables.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from haptics import FORCE_COLOR, Frame, TopView, run_session
from haptics._pygame import pygame
from haptics.devices import Button, DeviceView, GamepadDevice, KeyboardDevice, Speeds, open_device
from haptics.devices.gamepad import MIN_RUMBLE, UNPLUGGED
from haptics.devices.pad_map import STANDARD, XINPUT, PadMap
from haptics.devices.virtual_pad import VirtualPad
from sim import DeviceError, World, load_scene

SPEEDS = Speeds(linear=10.0, angular=1.0)
SE2 = ("vx", "vy", "wz")
SE3 = ("vx", "vy", "vz", "wx", "wy", "wz")
AXIS_NAMES = ("leftx", "lefty", "rightx", "righty", "lefttrigger", "righttrigger")
NO_RUMBLE_NOTE = "no rumble: watch the force arrow"

AttachPad = Callable[..., VirtualPad]


@pytest.fixture
def attach(display: None, attach_pad: AttachPad) -> AttachPad:
    """Attaches virtual pads with a window open; every one is unplugged afterwards."""
    return attach_pad


def _pump(device: GamepadDevice | KeyboardDevice) -> None:
    """Events to the device exactly as the session hands them over."""
    for event in pygame.event.get():
        device.handle_event(event)


def _twist(device: GamepadDevice) -> dict[str, float]:
    _pump(device)
    q = np.zeros(3 if device.space == "se2" else 7)
    names = SE2 if device.space == "se2" else SE3
    return dict(zip(names, device.poll(DeviceView(t=0.0, dt=1 / 60, commanded=q, actual=q)).twist, strict=True))


def _buttons(device: GamepadDevice) -> frozenset[Button]:
    _pump(device)
    q = np.zeros(3 if device.space == "se2" else 7)
    return device.poll(DeviceView(t=0.0, dt=1 / 60, commanded=q, actual=q)).buttons


def _only(space: str, **nonzero: float) -> dict[str, float]:
    names = SE2 if space == "se2" else SE3
    return {n: nonzero.get(n, 0.0) for n in names}


# -- (a) at rest ---------------------------------------------------------------------------


@pytest.mark.parametrize("space", ["se2", "se3"])
def test_a_pad_at_rest_commands_exactly_zero(attach: AttachPad, space: str) -> None:
    pad = attach()
    device = GamepadDevice(space, speeds=SPEEDS)
    # The trap: SDL reports the resting triggers raw as -1 (axes 4 and 5 of this pad).
    raw = pygame.joystick.Joystick(0)
    assert raw.get_instance_id() == pad.instance_id
    assert raw.get_axis(4) == pytest.approx(-1.0, abs=1e-4) and raw.get_axis(5) == pytest.approx(-1.0, abs=1e-4)
    assert all(v == 0.0 for v in _twist(device).values())
    # each axis at rest, not two triggers cancelling out
    assert device.pads[pad.instance_id].axes == dict.fromkeys(AXIS_NAMES, 0.0)
    pad.move("rightx", 1.0)
    pad.move("righttrigger", 1.0)
    assert any(v != 0.0 for v in _twist(device).values())
    pad.move("rightx", 0.0)
    pad.move("righttrigger", 0.0)
    assert all(v == 0.0 for v in _twist(device).values())  # back at rest, back to zero
    device.close()


# -- (b) every stick and trigger -----------------------------------------------------------

#: (space, mode switches pressed first, axis, value, the documented twist).
AXES: list[tuple[str, tuple[str, ...], str, float, dict[str, float]]] = [
    ("se2", (), "leftx", 1.0, {"vx": 10.0}),
    ("se2", (), "lefty", -1.0, {"vy": 10.0}),  # stick up
    ("se2", (), "rightx", 1.0, {"wz": -1.0}),  # right = clockwise
    ("se2", (), "righty", -1.0, {}),
    ("se2", (), "lefttrigger", 1.0, {}),
    ("se2", (), "righttrigger", 1.0, {}),
    ("se3", (), "leftx", -1.0, {"vx": -10.0}),
    ("se3", (), "lefty", -1.0, {"vy": 10.0}),
    ("se3", (), "rightx", 1.0, {"wz": -1.0}),
    ("se3", (), "righty", -1.0, {"wy": 1.0}),  # up = +pitch
    ("se3", (), "lefttrigger", 1.0, {"vz": -10.0}),
    ("se3", (), "righttrigger", 1.0, {"vz": 10.0}),
    ("se3", ("leftshoulder",), "lefty", -1.0, {"vz": 10.0}),  # x-z: up is +z
    ("se3", ("leftshoulder",), "leftx", 1.0, {"vx": 10.0}),
    ("se3", ("rightshoulder",), "rightx", 1.0, {"wx": 1.0}),  # roll-pitch
    ("se3", ("rightshoulder",), "righty", 1.0, {"wy": -1.0}),
    ("se3", ("leftshoulder", "leftshoulder"), "lefty", -1.0, {"vy": 10.0}),  # and back to x-y
]


@pytest.mark.parametrize(("space", "switches", "axis", "value", "expected"), AXES)
def test_each_stick_and_trigger_drives_its_documented_component(
    attach: AttachPad, space: str, switches: tuple[str, ...], axis: str, value: float, expected: dict[str, float]
) -> None:
    pad = attach()
    device = GamepadDevice(space, speeds=SPEEDS)
    for button in switches:
        pad.press(button)
        _pump(device)
        pad.release(button)
        _pump(device)
    pad.move(axis, value)
    assert _twist(device) == pytest.approx(_only(space, **expected), abs=1e-12)
    device.close()


def test_part_deflection_is_rescaled_past_the_dead_zone(attach: AttachPad) -> None:
    pad = attach()
    device = GamepadDevice("se3", speeds=SPEEDS, dead_zone=0.15)
    pad.move("leftx", 0.1)  # inside the dead zone
    pad.move("righttrigger", 0.575)  # (0.575 - 0.15) / 0.85 = half
    twist = _twist(device)
    assert twist["vx"] == 0.0
    assert twist["vz"] == pytest.approx(5.0, abs=2e-3)  # SDL's int16 quantisation


# -- (c) buttons ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("button", "expected"),
    [
        ("a", {Button.RECORD}),
        ("b", {Button.RESET}),
        ("x", {Button.LOWER_MAX}),
        ("y", {Button.RAISE_MAX}),
        ("back", {Button.QUIT}),
        ("start", {Button.QUIT}),
        ("leftstick", set()),  # pushing a stick hard must not quit
        ("rightstick", set()),
        ("guide", set()),
        ("leftshoulder", set()),
        ("rightshoulder", set()),
        ("dpup", set()),
    ],
)
@pytest.mark.parametrize("space", ["se2", "se3"])
def test_each_button_gives_its_documented_command_once(
    attach: AttachPad, space: str, button: str, expected: set[Button]
) -> None:
    pad = attach()
    device = GamepadDevice(space, speeds=SPEEDS)
    pad.press(button)
    assert _buttons(device) == expected
    assert _buttons(device) == frozenset()  # held, not pressed again
    pad.release(button)
    assert _buttons(device) == frozenset()
    device.close()


def test_only_se3_shoulders_switch_the_stick_axes(attach: AttachPad) -> None:
    pad = attach()
    se2, se3 = GamepadDevice("se2", speeds=SPEEDS), GamepadDevice("se3", speeds=SPEEDS)
    pad.press("leftshoulder")
    pad.press("rightshoulder")
    for e in pygame.event.get():
        se2.handle_event(e)
        se3.handle_event(e)
    assert (se3.translate_mode, se3.rotate_mode) == ("x-z", "roll-pitch")
    assert (se2.translate_mode, se2.rotate_mode) == ("x-y", "yaw-pitch") and se2.mode is None
    assert se3.mode is not None and "x-z" in se3.mode and "roll-pitch" in se3.mode


# -- (d) hot-plug --------------------------------------------------------------------------


def test_auto_without_a_pad_takes_one_plugged_in_later_and_survives_its_unplugging(attach: AttachPad) -> None:
    device = open_device("auto", load_scene("lhole", {"radius": 5}))
    assert isinstance(device, GamepadDevice) and not device.connected
    assert "WASD" in device.help  # the keys drive meanwhile
    first = attach()
    first.move("leftx", 1.0)
    assert _twist(device)["vx"] == pytest.approx(12.0)
    assert device.instance_ids == (first.instance_id,)
    assert device.status == "gamepad connected: Virtual Controller"
    assert "left stick" in device.help
    first.detach()  # unplugged with the stick held right
    assert _twist(device) == _only("se2")
    assert not device.connected and device.status == UNPLUGGED and "WASD" in device.help
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_w, mod=0, unicode="w", scancode=0))
    assert _twist(device)["vy"] == pytest.approx(12.0)  # the keyboard carries on
    pygame.event.post(pygame.event.Event(pygame.KEYUP, key=pygame.K_w, mod=0, unicode="w", scancode=0))
    second = attach()  # replugged: SDL gives it a new instance id
    second.move("rightx", -1.0)
    assert _twist(device) == pytest.approx(_only("se2", wz=1.0))
    assert device.instance_ids == (second.instance_id,) != (first.instance_id,)
    device.close()


def test_gamepad_kind_needs_a_pad_now(display: None) -> None:
    with pytest.raises(DeviceError, match="no gamepad connected"):
        open_device("gamepad", load_scene("lhole", {"radius": 5}))


def test_a_pad_present_at_start_is_opened_once(attach: AttachPad) -> None:
    pad = attach()
    device = GamepadDevice("se2", speeds=SPEEDS)  # opens it now; SDL's JOYDEVICEADDED follows
    pad.move("leftx", 1.0)
    assert _twist(device)["vx"] == pytest.approx(10.0)  # not twice 10
    assert device.instance_ids == (pad.instance_id,)
    device.close()


def test_two_pads_add_up_and_each_unplugs_alone(attach: AttachPad) -> None:
    one, two = attach(), attach()
    device = GamepadDevice("se2", speeds=Speeds(linear=100.0, angular=1.0))
    one.move("leftx", 1.0)
    two.move("lefty", -1.0)
    assert _twist(device) == pytest.approx(_only("se2", vx=100.0 / np.sqrt(2), vy=100.0 / np.sqrt(2)))
    one.detach()
    assert _twist(device) == pytest.approx(_only("se2", vy=100.0))
    assert device.connected and device.status != UNPLUGGED
    device.close()


# -- (e) the raw fallback ------------------------------------------------------------------

#: A made-up pad SDL cannot know: every control on another raw number, one axis inverted.
SHUFFLED = (
    "leftx:a3,lefty:a0~,rightx:a1,righty:a2,lefttrigger:a5,righttrigger:a4,"
    "a:b3,b:b2,x:b1,y:b0,back:b5,start:b4,leftshoulder:b7,rightshoulder:b6,leftstick:b8"
)


def test_a_pad_sdl_does_not_know_is_read_raw_through_a_custom_map(attach: AttachPad) -> None:
    pad_map = PadMap.parse(SHUFFLED)
    pad = attach(controller=False, layout=pad_map)
    device = GamepadDevice("se3", speeds=SPEEDS, pad_map=pad_map)
    assert [p.kind for p in device.pads.values()] == ["raw"]
    assert "raw map" in (device.status or "")
    # a plain joystick reports no rest position: push every axis to it, as a real pad does on plugging in
    for axis in AXIS_NAMES:
        pad.move(axis, 0.0)
    assert all(v == 0.0 for v in _twist(device).values())
    assert device.pads[pad.instance_id].axes == dict.fromkeys(AXIS_NAMES, 0.0)
    pad.move("lefty", -1.0)  # raw axis 0 pushed to +1: inverted, so stick up
    pad.move("righttrigger", 1.0)
    assert _twist(device) == pytest.approx(_only("se3", vy=10.0 / np.sqrt(2), vz=10.0 / np.sqrt(2)))
    pad.move("lefty", 0.0)
    pad.move("righttrigger", 0.0)
    pad.move("rightx", 1.0)
    assert _twist(device) == pytest.approx(_only("se3", wz=-1.0))
    pad.press("back")
    pad.press("leftstick")
    assert _buttons(device) == {Button.QUIT}
    pad.press("leftshoulder")
    _pump(device)
    assert device.translate_mode == "x-z"
    device.close()


def test_the_default_raw_map_is_the_xinput_order(attach: AttachPad) -> None:
    pad = attach(controller=False, layout=XINPUT)
    device = GamepadDevice("se3", speeds=SPEEDS)
    for axis in AXIS_NAMES:
        pad.move(axis, 0.0)
    _pump(device)
    assert device.pads[pad.instance_id].axes == dict.fromkeys(AXIS_NAMES, 0.0)  # raw triggers at -1 read 0
    pad.move("righty", -1.0)  # raw axis 4
    assert _twist(device) == pytest.approx(_only("se3", wy=1.0))
    pad.press("start")  # raw button 7
    assert _buttons(device) == {Button.QUIT}
    device.close()


def test_open_device_hands_the_pad_map_to_the_raw_fallback(attach: AttachPad) -> None:
    scene = load_scene("lhole", {"radius": 5})
    pad = attach(controller=False, layout=STANDARD)  # SDL's order, on a pad SDL does not know
    for axis in AXIS_NAMES:
        pad.move(axis, 0.0)
    pad.move("rightx", 1.0)  # raw axis 2
    given = open_device("gamepad", scene, pad_map=PadMap.parse("standard"))
    default = open_device("gamepad", scene)  # xinput: raw axis 2 is the left trigger, unused in se2
    assert isinstance(given, GamepadDevice) and isinstance(default, GamepadDevice)
    for e in pygame.event.get():
        given.handle_event(e)
        default.handle_event(e)
    assert _twist(given) == pytest.approx(_only("se2", wz=-1.0))
    assert _twist(default) == _only("se2")
    given.close()
    default.close()


def test_pad_map_text_round_trips_and_names_what_is_wrong() -> None:
    assert PadMap.parse(SHUFFLED).text() == SHUFFLED
    assert PadMap.parse("standard") == STANDARD and PadMap.parse(XINPUT.text()) == XINPUT
    with pytest.raises(DeviceError, match=r"unknown axis name\(s\) leftz; valid: leftx"):
        PadMap.parse("leftz:a0")
    with pytest.raises(DeviceError, match="raw button 1 is bound twice"):
        PadMap.parse("a:b1,b:b1")
    with pytest.raises(DeviceError, match="expected NAME:aN"):
        PadMap.parse("leftx:0")
    with pytest.raises(DeviceError, match="expected NAME:aN"):
        PadMap.parse("a:b1~")


# -- (f) a real teleop session -------------------------------------------------------------


def _drive(
    world: World,
    tmp_path: Path,
    device: GamepadDevice,
    script: dict[int, Callable[[], None]],
    *,
    seconds: float,
    start: tuple[float, ...] | None = None,
) -> tuple[list[Frame], list[int]]:
    frames: list[Frame] = []
    arrow: list[int] = []

    def hook(frame: Frame, view: TopView) -> None:
        frames.append(frame)
        rgb = pygame.surfarray.array3d(view.surface)
        arrow.append(int(np.sum(np.all(rgb == np.asarray(FORCE_COLOR), axis=2))))
        action = script.get(len(frames))
        if action is not None:
            action()

    run_session(
        world,
        device,
        max_penetration=1.0,
        out=tmp_path / "pad.jsonl",
        max_seconds=seconds,
        on_frame=hook,
        start=start,
    )
    return frames, arrow


def test_session_left_stick_right_moves_the_part_right_in_se2(lhole5: World, tmp_path: Path, attach: AttachPad) -> None:
    pad = attach()
    device = GamepadDevice("se2")
    frames, _ = _drive(lhole5, tmp_path, device, {2: lambda: pad.move("leftx", 1.0)}, seconds=0.6)
    q0, q1 = np.asarray(frames[0].state.q), np.asarray(frames[-1].state.q)
    assert frames[-1].state.force_norm == 0.0  # still in free space
    # the ghost ran at full speed (12 units/s) from the frame after the push; the part followed it
    commanded = np.asarray(frames[-1].state.commanded)
    start = lhole5.scene.start[0]
    assert commanded[0] - start == pytest.approx(12.0 * (frames[-1].t - frames[1].t), rel=1e-6)
    assert q1[0] - q0[0] > 5.0
    assert abs(q1[1] - q0[1]) < 0.05 and abs(q1[2] - q0[2]) < 0.01


def test_session_right_trigger_lifts_and_right_stick_yaws_in_se3(
    lhole3d: World, tmp_path: Path, attach: AttachPad
) -> None:
    pad = attach()
    device = GamepadDevice("se3")
    script = {
        2: lambda: pad.move("righttrigger", 1.0),
        20: lambda: (pad.move("righttrigger", 0.0), pad.move("rightx", -1.0)),  # left: counter-clockwise
    }
    frames, _ = _drive(lhole3d, tmp_path, device, script, seconds=0.8)
    q0, q1 = np.asarray(frames[0].state.q), np.asarray(frames[-1].state.q)
    assert q1[2] - q0[2] > 1.5  # up
    assert abs(q1[0] - q0[0]) < 0.05 and abs(q1[1] - q0[1]) < 0.05  # and nowhere else
    x, y, z, w = q1[3:]
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    roll_pitch = np.hypot(np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)), np.arcsin(2 * (w * y - z * x)))
    assert yaw > 0.3 and roll_pitch < 0.02


def test_a_pad_without_rumble_still_gets_the_force_on_screen(lhole5: World, tmp_path: Path, attach: AttachPad) -> None:
    # At y = 15 the L's long arm meets wall_top's face when the origin reaches x = -17.
    pad = attach()
    device = GamepadDevice("se2")
    frames, arrow = _drive(
        lhole5, tmp_path, device, {2: lambda: pad.move("leftx", 1.0)}, seconds=1.5, start=(-25.0, 15.0, 0.0)
    )
    contact = [i for i, f in enumerate(frames) if f.state.force_norm > 0.0]
    assert contact, "the part never reached the wall"
    assert device.rumble_supported is False  # the session asked the pad to rumble; it could not
    felt = [i for i in contact if frames[i].state.force_norm / frames[i].max_force >= MIN_RUMBLE]
    assert felt and all(frames[i].status == f"gamepad connected: Virtual Controller; {NO_RUMBLE_NOTE}" for i in felt)
    assert min(arrow[i] for i in contact) > 30  # the force arrow drawn in every contact frame
    assert max(arrow[i] for i in range(len(frames)) if frames[i].state.force_norm == 0.0) == 0


def test_session_survives_unplugging_and_takes_a_pad_plugged_in_later(
    lhole5: World, tmp_path: Path, attach: AttachPad
) -> None:
    device = open_device("auto", lhole5.scene)
    assert isinstance(device, GamepadDevice)
    pads: list[VirtualPad] = []

    def plug() -> None:
        pads.append(attach())
        pads[-1].move("lefty", -1.0)  # stick up

    script = {
        10: plug,
        40: lambda: pads[0].detach(),
        60: lambda: pygame.event.post(
            pygame.event.Event(pygame.KEYDOWN, key=pygame.K_d, mod=0, unicode="d", scancode=0)
        ),
    }
    frames, _ = _drive(lhole5, tmp_path, device, script, seconds=1.5)
    y = [float(f.state.commanded[1]) for f in frames]
    x = [float(f.state.commanded[0]) for f in frames]
    assert y[9] == pytest.approx(y[0], abs=1e-9)  # no pad yet: nothing drives
    assert y[39] - y[11] > 5.0  # the pad plugged in at frame 10 drives +y
    assert frames[45].status == UNPLUGGED
    assert y[-1] == pytest.approx(y[41], abs=1e-9)  # unplugged: the stick no longer drives
    assert x[-1] - x[61] > 3.0  # the keyboard does

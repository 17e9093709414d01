"""Input devices through pygame's real event queue (SDL dummy driver, synthetic events)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from haptics._pygame import pygame
from haptics.devices import (
    Button,
    DeviceView,
    GamepadDevice,
    KeyboardDevice,
    ScriptedDevice,
    Speeds,
    apply_dead_zone,
    open_device,
)
from haptics.devices.gamepad import UNPLUGGED
from sim import DeviceError, load_scene


@pytest.fixture
def display() -> Iterator[None]:
    """pygame's event queue needs the video system: a dummy 64 x 64 window."""
    pygame.display.init()
    pygame.display.set_mode((64, 64))
    pygame.event.clear()
    yield
    pygame.display.quit()


def _view(q: tuple[float, ...] = (0.0, 0.0, 0.0), t: float = 0.0) -> DeviceView:
    a = np.asarray(q, dtype=np.float64)
    return DeviceView(t=t, dt=1 / 60, commanded=a, actual=a)


def _deliver(device: GamepadDevice | KeyboardDevice, *events: pygame.event.Event) -> None:
    for e in events:
        pygame.event.post(e)
    for e in pygame.event.get():  # the same path the session takes
        device.handle_event(e)


def _axis(iid: int, axis: int, value: float) -> pygame.event.Event:
    return pygame.event.Event(pygame.JOYAXISMOTION, instance_id=iid, joy=iid, axis=axis, value=value)


def test_dead_zone_reads_small_deflection_as_zero_and_rescales_the_rest() -> None:
    assert apply_dead_zone(0.1, 0.15) == 0.0
    assert apply_dead_zone(-0.15, 0.15) == 0.0
    assert apply_dead_zone(1.0, 0.15) == pytest.approx(1.0)
    assert apply_dead_zone(-0.575, 0.15) == pytest.approx(-0.5)


def test_left_stick_translates_and_right_stick_rotates(display: None) -> None:
    pad = GamepadDevice("se2", speeds=Speeds(linear=10.0, angular=1.0))
    _deliver(pad, _axis(7, 0, 1.0), _axis(7, 1, -0.05))  # full right, a drift inside the dead zone
    vx, vy, wz = pad.poll(_view()).twist
    assert vx == pytest.approx(10.0) and vy == 0.0 and wz == 0.0
    _deliver(pad, _axis(7, 0, 0.0), _axis(7, 1, -1.0), _axis(7, 3, -1.0))  # stick up, right stick left
    vx, vy, wz = pad.poll(_view()).twist
    assert vx == 0.0 and vy == pytest.approx(10.0) and wz == pytest.approx(1.0)
    assert pad.instance_ids == (7,)


def test_pad_buttons_map_to_session_actions_once_per_press(display: None) -> None:
    pad = GamepadDevice("se2")
    down = [pygame.event.Event(pygame.JOYBUTTONDOWN, instance_id=3, joy=3, button=b) for b in (0, 3, 6)]
    _deliver(pad, *down)
    assert pad.poll(_view()).buttons == {Button.RECORD, Button.RAISE_MAX, Button.QUIT}
    assert pad.poll(_view()).buttons == frozenset()


def test_unplugged_pad_stops_commanding_and_the_keyboard_carries_on(display: None) -> None:
    pad = GamepadDevice("se2", speeds=Speeds(linear=10.0, angular=1.0))
    _deliver(pad, _axis(2, 0, 1.0))
    assert pad.connected and pad.poll(_view()).twist[0] > 0
    _deliver(pad, pygame.event.Event(pygame.JOYDEVICEREMOVED, instance_id=2))
    assert not pad.connected
    assert pad.status == UNPLUGGED
    assert pad.poll(_view()).twist == (0.0, 0.0, 0.0)
    assert "WASD" in pad.help  # the window's help line switches to the keys
    _deliver(pad, pygame.event.Event(pygame.KEYDOWN, key=pygame.K_a, mod=0, unicode="a", scancode=0))
    assert pad.poll(_view()).twist[0] == pytest.approx(-10.0)


def test_keyboard_held_keys_and_presses(display: None) -> None:
    kb = KeyboardDevice("se2", speeds=Speeds(linear=4.0, angular=0.5))
    key = pygame.KEYDOWN
    _deliver(
        kb,
        pygame.event.Event(key, key=pygame.K_d, mod=0, unicode="d", scancode=0),
        pygame.event.Event(key, key=pygame.K_q, mod=0, unicode="q", scancode=0),
        pygame.event.Event(key, key=pygame.K_SPACE, mod=0, unicode=" ", scancode=0),
    )
    cmd = kb.poll(_view())
    assert cmd.twist == pytest.approx((4.0, 0.0, 0.5))
    assert cmd.buttons == {Button.RECORD}
    _deliver(kb, pygame.event.Event(pygame.KEYUP, key=pygame.K_d, mod=0, unicode="d", scancode=0))
    assert kb.poll(_view()).twist == pytest.approx((0.0, 0.0, 0.5))


def test_diagonal_keys_do_not_exceed_the_speed_limit(display: None) -> None:
    kb = KeyboardDevice("se2", speeds=Speeds(linear=4.0, angular=0.5))
    _deliver(
        kb,
        pygame.event.Event(pygame.KEYDOWN, key=pygame.K_w, mod=0, unicode="w", scancode=0),
        pygame.event.Event(pygame.KEYDOWN, key=pygame.K_d, mod=0, unicode="d", scancode=0),
    )
    vx, vy, _ = kb.poll(_view()).twist
    assert np.hypot(vx, vy) == pytest.approx(4.0)


def test_open_device_names_the_valid_kinds() -> None:
    scene = load_scene("lhole", {"radius": 5})
    with pytest.raises(DeviceError, match="valid: auto, gamepad, keyboard, script:FILE.jsonl"):
        open_device("joystick", scene)
    with pytest.raises(DeviceError, match="no gamepad connected"):
        open_device("gamepad", scene)  # these machines have none
    assert isinstance(open_device("keyboard", scene), KeyboardDevice)


def test_virtual_user_commands_toward_the_next_configuration_at_bounded_speed() -> None:
    vu = ScriptedDevice("se2", [(0.0, 0.0, 0.0), (10.0, 0.0, 0.0)], speeds=Speeds(linear=5.0, angular=0.5))
    vx, vy, wz = vu.poll(_view()).twist
    assert (vx, vy, wz) == pytest.approx((5.0, 0.0, 0.0))
    near = vu.poll(_view((9.99, 0.0, 0.0), t=0.1))  # within reach of the last target: finished
    assert vu.finished and near.twist[0] == pytest.approx(0.6, abs=1e-6)  # 0.01 / (1/60)
    assert Button.QUIT in vu.poll(_view((10.0, 0.0, 0.0), t=1.0)).buttons

"""Keyboard and virtual user through pygame's real event queue (SDL dummy driver); the pad: test_gamepad_sdl."""

from __future__ import annotations

import numpy as np
import pytest

from haptics._pygame import pygame
from haptics.devices import (
    Button,
    DeviceView,
    KeyboardDevice,
    ScriptedDevice,
    Speeds,
    apply_dead_zone,
    open_device,
)
from sim import DeviceError, load_scene


def _view(q: tuple[float, ...] = (0.0, 0.0, 0.0), t: float = 0.0) -> DeviceView:
    a = np.asarray(q, dtype=np.float64)
    return DeviceView(t=t, dt=1 / 60, commanded=a, actual=a)


def _deliver(device: KeyboardDevice, *events: pygame.event.Event) -> None:
    for e in events:
        pygame.event.post(e)
    for e in pygame.event.get():  # the same path the session takes
        device.handle_event(e)


def test_dead_zone_reads_small_deflection_as_zero_and_rescales_the_rest() -> None:
    assert apply_dead_zone(0.1, 0.15) == 0.0
    assert apply_dead_zone(-0.15, 0.15) == 0.0
    assert apply_dead_zone(1.0, 0.15) == pytest.approx(1.0)
    assert apply_dead_zone(-0.575, 0.15) == pytest.approx(-0.5)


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

"""The se3 teleop window (top, front and side views) and the gamepad's 6-DOF axis modes, headless."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from haptics import Frame, GamepadDevice, KeyboardDevice, TopView, run_session
from haptics._pygame import pygame
from haptics.colors import rgb
from haptics.devices import Command, DeviceView, Speeds
from haptics.devices.virtual_pad import VirtualPad
from haptics.panes import Pane
from sim import World

#: The conftest fixture: attaches a virtual SDL pad.
AttachPad = Callable[..., VirtualPad]


def _pane_pixels(surface: pygame.Surface, pane: Pane, color: tuple[int, int, int]) -> int:
    assert pane.clip is not None
    x, y, w, h = pane.clip
    rgb_ = pygame.surfarray.array3d(surface)[x : x + w, y : y + h]
    return int(np.sum(np.all(rgb_ == np.asarray(color), axis=2)))


def _poll(device: GamepadDevice) -> Command:
    """The device's command after the pending events, handed over as the session does."""
    for e in pygame.event.get():
        device.handle_event(e)
    return device.poll(_view())


def _click(pad: VirtualPad, device: GamepadDevice, *buttons: str) -> None:
    """Press and release ``buttons`` on ``pad``, each seen by ``device``."""
    for b in buttons:
        pad.press(b)
    _poll(device)
    for b in buttons:
        pad.release(b)
    _poll(device)


def _view() -> DeviceView:
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    return DeviceView(t=0.0, dt=1 / 60, commanded=q, actual=q)


def test_se3_window_shows_the_part_in_top_front_and_side_views(lhole3d: World, tmp_path: Path) -> None:
    view = TopView(lhole3d.scene, headless=True)
    shots: list[pygame.Surface] = []

    def hook(frame: Frame, window: TopView) -> None:
        shots.append(window.surface.copy())

    try:
        run_session(
            lhole3d,
            KeyboardDevice("se3"),
            max_penetration=0.5,
            out=tmp_path / "k.jsonl",
            max_seconds=0.05,
            on_frame=hook,
            view=view,
        )
        assert [p.label for p in view.panes] == ["top (x-y)", "front (x-z)", "side (y-z)"]
        part = rgb(lhole3d.scene.part.color)
        counts = [_pane_pixels(shots[-1], pane, part) for pane in view.panes]
        assert all(c > 100 for c in counts), counts
        # the views do not overlap: each one's pixels are its own
        rects = [pygame.Rect(p.clip) for p in view.panes if p.clip is not None]
        assert not any(a.colliderect(b) for i, a in enumerate(rects) for b in rects[i + 1 :])
    finally:
        view.close()


def test_se2_window_keeps_a_single_unclipped_top_view(lhole5: World) -> None:
    view = TopView(lhole5.scene, headless=True)
    try:
        assert len(view.panes) == 1 and view.panes[0].axes == (0, 1) and view.panes[0].clip is None
        assert view.mode_origin is None
    finally:
        view.close()


def test_l1_switches_the_left_stick_to_x_z_and_moves_the_commanded_z(
    lhole3d: World, tmp_path: Path, attach_pad: AttachPad
) -> None:
    pad = attach_pad()
    device = GamepadDevice("se3")
    seen: list[Frame] = []

    def hook(frame: Frame, window: TopView) -> None:
        if not seen:
            pad.press("leftshoulder")
            pad.move("lefty", -1.0)  # left stick pushed up
        seen.append(frame)

    run_session(
        lhole3d, device, max_penetration=0.5, out=tmp_path / "p.jsonl", max_seconds=0.3, on_frame=hook, headless=True
    )
    start = np.asarray(lhole3d.scene.start)
    last = np.asarray(seen[-1].state.commanded)
    assert device.translate_mode == "x-z"
    assert last[2] - start[2] > 1.0  # up on the stick is +z now
    assert last[1] == pytest.approx(start[1], abs=1e-9)  # and no longer +y
    assert seen[-1].mode is not None and "x-z" in seen[-1].mode  # shown on screen


def test_shoulders_cycle_the_stick_axes_and_back(display: None, attach_pad: AttachPad) -> None:
    pad = attach_pad()
    device = GamepadDevice("se3", speeds=Speeds(linear=10.0, angular=1.0))
    pad.move("lefty", -1.0)
    pad.move("rightx", 1.0)
    vx, vy, vz, wx, wy, wz = _poll(device).twist
    assert vy == pytest.approx(10.0) and vz == 0.0 and wz == pytest.approx(-1.0) and wx == 0.0
    _click(pad, device, "leftshoulder", "rightshoulder")
    vx, vy, vz, wx, wy, wz = _poll(device).twist
    assert vy == 0.0 and vz == pytest.approx(10.0)
    assert wz == 0.0 and wx == pytest.approx(1.0)  # the right stick's x now rolls
    assert _poll(device).buttons == frozenset()  # switching is not a session action
    _click(pad, device, "leftshoulder", "rightshoulder")
    assert (device.translate_mode, device.rotate_mode) == ("x-y", "yaw-pitch")
    assert "L1/R1" in device.help


def test_se2_shoulders_change_nothing(display: None, attach_pad: AttachPad) -> None:
    pad = attach_pad()
    device = GamepadDevice("se2", speeds=Speeds(linear=10.0, angular=1.0))
    pad.move("lefty", -1.0)
    _click(pad, device, "leftshoulder", "rightshoulder")
    assert _poll(device).twist == pytest.approx((0.0, 10.0, 0.0))
    assert device.mode is None

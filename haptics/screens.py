"""The screens between takes: a failed plan waiting for the user's choice, and a found path animated.

Both read the real pygame event path. With an interactive device (keyboard,
gamepad) its own buttons decide: RECORD (Space / the pad's A) re-records,
QUIT (Esc / Back / Start) ends; Return re-records too. A virtual user never
presses anything here, so for one the keys are read directly (Return or
Space re-records, Esc ends) and ``max_frames`` bounds the wait.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable, Sequence

import numpy as np

from haptics._pygame import pygame
from haptics.devices.base import Button, DeviceView, InputDevice
from haptics.overlay import PlanOverlay
from haptics.window import TopView
from sim.space import displacement_bound, interpolate

#: Part-point displacement [scene units] between two frames of the path animation.
ANIMATION_STEP = 0.4
#: Frames the animation holds at the goal before looping.
GOAL_HOLD_FRAMES = 30


class Choice(enum.Enum):
    """What the user chose on a screen between takes."""

    REPLAN = "replan"  # re-record from the last good seed
    QUIT = "quit"  # end the session (a key, the pad, or the window closed)
    TIMEOUT = "timeout"  # nobody chose within max_frames


#: Called after each drawn screen frame with its number and the window (tests post events, take screenshots).
ScreenHook = Callable[[int, TopView], None]

#: Keys read directly on these screens, whatever the device.
DIRECT_KEYS: dict[int, Choice] = {pygame.K_RETURN: Choice.REPLAN, pygame.K_KP_ENTER: Choice.REPLAN}
#: Keys read directly only when the device is a virtual user (an interactive device maps them itself).
SCRIPT_KEYS: dict[int, Choice] = {pygame.K_SPACE: Choice.REPLAN, pygame.K_ESCAPE: Choice.QUIT}
#: An interactive device's buttons -> choices.
BUTTON_CHOICES: dict[Button, Choice] = {Button.RECORD: Choice.REPLAN, Button.QUIT: Choice.QUIT}


class _ChoiceReader:
    """Reads one choice per frame from pygame events and the device's buttons."""

    def __init__(self, device: InputDevice, q: tuple[float, ...], *, accept_replan: bool) -> None:
        self.device = device
        self.interactive = not device.records_everything
        self.q = np.asarray(q, dtype=np.float64)
        self.accept_replan = accept_replan

    def _accept(self, choice: Choice | None) -> Choice | None:
        if choice is Choice.REPLAN and not self.accept_replan:
            return Choice.QUIT  # nothing to re-plan: any choice ends
        return choice

    def read(self, frame: int, dt: float) -> Choice | None:
        """The choice made since the last frame, if any."""
        choice: Choice | None = None
        for event in pygame.event.get():
            if event.type == pygame.QUIT:
                choice = Choice.QUIT
            elif event.type == pygame.KEYDOWN:
                keyed = DIRECT_KEYS.get(event.key) or (None if self.interactive else SCRIPT_KEYS.get(event.key))
                choice = choice or keyed
            if self.interactive:
                self.device.handle_event(event)
        if self.interactive:
            command = self.device.poll(DeviceView(t=frame * dt, dt=dt, commanded=self.q, actual=self.q))
            for button in sorted(command.buttons, key=lambda b: b.value):
                choice = choice or BUTTON_CHOICES.get(button)
        return self._accept(choice)


def _pace(t0: float, frame: int, fps: float, realtime: bool) -> None:
    if realtime:
        lag = t0 + frame / fps - time.perf_counter()
        if lag > 0:
            time.sleep(lag)


def choose_after_failure(
    view: TopView,
    device: InputDevice,
    overlay: PlanOverlay,
    *,
    can_replan: bool = True,
    max_frames: int | None = None,
    fps: float = 30.0,
    realtime: bool = False,
    on_frame: ScreenHook | None = None,
) -> Choice:
    """Show a failed plan until the user re-records or quits.

    Args:
        view: The window.
        device: The session's device (its buttons choose, when interactive).
        overlay: The failed plan: nearest pair, interference, suggestion, seed.
        can_replan: Whether a re-recorded take could be planned (else any choice ends).
        max_frames: Stop waiting after this many frames (None: wait for a choice).
        fps: Frame rate of the screen [Hz].
        realtime: Pace to the wall clock (else draw as fast as possible).
        on_frame: Called after each frame with its number and the window.

    Returns:
        REPLAN, QUIT, or TIMEOUT after ``max_frames``.
    """
    reader = _ChoiceReader(device, overlay.seed, accept_replan=can_replan)
    keys = "Space / A / Return: re-record from the green seed   Esc: quit" if can_replan else "Esc: quit"
    lines = [keys]
    t0 = time.perf_counter()
    frame = 0
    while max_frames is None or frame < max_frames:
        choice = reader.read(frame, 1.0 / fps)
        if choice is not None:
            return choice
        view.draw_failure(overlay, lines)
        if on_frame is not None:
            on_frame(frame, view)
        frame += 1
        _pace(t0, frame, fps, realtime)
    return Choice.TIMEOUT


def animation_configs(space: str, path: Sequence[Sequence[float]], radius: float) -> list[tuple[float, ...]]:
    """Configurations along ``path`` no more than `ANIMATION_STEP` of part travel apart (ends included)."""
    if not path:
        return []
    out: list[tuple[float, ...]] = [tuple(float(v) for v in path[0])]
    for a, b in zip(path, path[1:]):
        n = max(1, int(np.ceil(displacement_bound(space, a, b, radius) / ANIMATION_STEP)))
        for k in range(1, n + 1):
            out.append(tuple(float(v) for v in interpolate(space, a, b, k / n)))
    return out


def animate_path(
    view: TopView,
    device: InputDevice,
    path: Sequence[Sequence[float]],
    *,
    radius: float,
    title: str,
    passes: int | None = None,
    fps: float = 60.0,
    realtime: bool = False,
    on_frame: ScreenHook | None = None,
) -> Choice:
    """Animate the part along a found path, start to goal, looping until the user quits.

    Args:
        view: The window.
        device: The session's device (its QUIT ends the animation).
        path: The final path's configurations.
        radius: The part's radius [scene units], for the animation step.
        title: The first text line (what was found).
        passes: Stop after this many passes (None: until a choice).
        fps: Frame rate [Hz].
        realtime: Pace to the wall clock.
        on_frame: Called after each frame with its number and the window.

    Returns:
        QUIT when the user ended it, TIMEOUT after ``passes``.
    """
    configs = animation_configs(view.scene.space, path, radius)
    if not configs:
        return Choice.TIMEOUT
    reader = _ChoiceReader(device, configs[0], accept_replan=False)
    frames = configs + [configs[-1]] * GOAL_HOLD_FRAMES
    path_t = [tuple(float(v) for v in q) for q in path]
    t0 = time.perf_counter()
    frame = 0
    done = 0
    while passes is None or done < passes:
        for q in frames:
            if reader.read(frame, 1.0 / fps) is not None:
                return Choice.QUIT
            lines = [title, f"the part along the final path ({len(path_t)} configurations)   Esc: quit"]
            view.draw_path(path_t, q, lines)
            if on_frame is not None:
                on_frame(frame, view)
            frame += 1
            _pace(t0, frame, fps, realtime)
        done += 1
    return Choice.TIMEOUT

"""The one place haptics imports pygame (and SDL's GameController API): quiet banner, subsystems on demand."""

from __future__ import annotations

import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
# Without window focus SDL drops joystick events; a teleop window (or a headless run) often has none.
os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")

import pygame  # noqa: E402
from pygame._sdl2 import controller as sdl_controller  # noqa: E402 - SDL's GameController API

__all__ = ["pygame", "sdl_controller", "use_dummy_video"]


def use_dummy_video() -> None:
    """Select SDL's dummy video driver (headless); must run before the display starts."""
    os.environ["SDL_VIDEODRIVER"] = "dummy"
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

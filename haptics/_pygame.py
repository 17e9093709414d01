"""The one place haptics imports pygame: quiet banner, subsystems started on demand."""

from __future__ import annotations

import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
# Without window focus SDL drops joystick events, and a teleop window often has none (headless, another screen).
os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")

import pygame  # noqa: E402

__all__ = ["pygame", "use_dummy_video"]


def use_dummy_video() -> None:
    """Select SDL's dummy video driver (headless); must run before the display starts."""
    os.environ["SDL_VIDEODRIVER"] = "dummy"
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

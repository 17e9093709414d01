"""The root exception of Passage and its typed children.

Every error a user can cause (a bad file, an unknown scene, a parameter out of
range) is one of these. The CLI turns them into one line on stderr and exit
status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import math


class PassageError(Exception):
    """Root of every error Passage raises on purpose."""


class SceneError(PassageError):
    """An unknown scene, a bad scene file, or a scene parameter out of range."""


class ParameterError(PassageError):
    """A bad command-line or API parameter (timeouts, planner names, seeds)."""


class RecordingError(PassageError):
    """An unreadable or invalid rough-path recording (`.jsonl`)."""


class DeviceError(PassageError):
    """An input device that cannot be opened or read."""


def finite_number(raw: str, name: str, error: type[PassageError]) -> float:
    """``raw`` as a finite float, else ``error`` naming ``name`` and quoting ``raw``."""
    try:
        v = float(raw)
    except ValueError:
        raise error(f"{name} must be a number, got {raw!r}") from None
    if not math.isfinite(v):
        raise error(f"{name} must be a finite number, got {raw!r}")
    return v

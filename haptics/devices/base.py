"""The input-device protocol: a commanded twist and edge-triggered buttons, per frame."""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim.errors import DeviceError
from sim.space import POSITION_DIM, Vec

#: Number of twist components per space: planar (vx, vy, wz) or spatial (vx, vy, vz, wx, wy, wz).
TWIST_DIM: dict[str, int] = {"se2": 3, "se3": 6}


class Button(enum.Enum):
    """Session actions a device can trigger (edge-triggered, once per press)."""

    RECORD = "record"  # start / stop recording
    RESET = "reset"  # part and ghost back to the scene's start
    QUIT = "quit"
    RAISE_MAX = "raise_max"  # raise the max penetration
    LOWER_MAX = "lower_max"


@dataclass(frozen=True)
class Command:
    """What a device asks for during one frame.

    Attributes:
        twist: Commanded velocity of the part's origin in the world frame:
            ``(vx, vy, wz)`` for se2 [scene units/s, rad/s], or
            ``(vx, vy, vz, wx, wy, wz)`` for se3.
        buttons: Actions pressed since the last frame.
    """

    twist: tuple[float, ...]
    buttons: frozenset[Button] = frozenset()


@dataclass(frozen=True)
class DeviceView:
    """What a device may see of the session when it is polled.

    Attributes:
        t: Session time [s] (simulated).
        dt: Length of the frame the command will be applied over [s].
        commanded: Commanded (ghost) configuration.
        actual: The part's configuration.
        in_contact: Whether the part touches an obstacle.
    """

    t: float
    dt: float
    commanded: Vec
    actual: Vec
    in_contact: bool = False


@dataclass(frozen=True)
class Speeds:
    """Full-deflection speeds of a hand-held device.

    Attributes:
        linear: Translation speed at full stick or a held key [scene units/s].
        angular: Rotation speed at full stick or a held key [rad/s].
    """

    linear: float = 12.0
    angular: float = 1.0

    def __post_init__(self) -> None:
        if not (self.linear > 0 and self.angular > 0):
            raise DeviceError(f"speeds must be > 0, got linear={self.linear}, angular={self.angular}")


@dataclass
class ButtonQueue:
    """Presses collected from events between two polls."""

    pending: set[Button] = field(default_factory=set)

    def press(self, button: Button) -> None:
        """Queue one press."""
        self.pending.add(button)

    def take(self) -> frozenset[Button]:
        """The presses since the last take, cleared."""
        out = frozenset(self.pending)
        self.pending.clear()
        return out


class InputDevice(ABC):
    """An input device driving the teleop loop.

    The session hands every pygame event to `handle_event`, then calls `poll`
    once per frame. Devices keep their state from events (a pad's axes are
    read once more when it is opened), so events exercise the real path.

    Attributes:
        name: What the recording header calls this device.
        space: "se2" or "se3".
    """

    name: str = "device"

    def __init__(self, space: str) -> None:
        if space not in TWIST_DIM:
            raise DeviceError(f"unknown space {space!r}; valid: {', '.join(TWIST_DIM)}")
        self.space = space

    def zero_twist(self) -> tuple[float, ...]:
        """A twist of zeros of this device's space."""
        return (0.0,) * TWIST_DIM[self.space]

    def handle_event(self, event: Any) -> None:  # noqa: B027 - optional hook
        """Take one pygame event (default: ignore it)."""

    @abstractmethod
    def poll(self, view: DeviceView) -> Command:
        """The command for the coming frame."""

    @property
    def status(self) -> str | None:
        """A line for the window (e.g. "gamepad unplugged: keyboard active"), or None."""
        return None

    def rumble(self, strength: float) -> bool:
        """Vibrate with ``strength`` in [0, 1]; False when the device cannot (the default)."""
        return False

    @property
    def help(self) -> str:
        """The controls, for the window's help line."""
        return ""

    @property
    def mode(self) -> str | None:
        """Which axes the controls drive now, for the window (None: fixed, not shown)."""
        return None

    def set_part_radius(self, radius: float) -> None:  # noqa: B027 - optional hook
        """Learn the part's radius [scene units] (default: ignore it)."""

    def start_config(self) -> Vec | None:
        """Where the part should start (None: the scene's start)."""
        return None

    @property
    def records_everything(self) -> bool:
        """Whether the session records from the first frame to the last (virtual users)."""
        return False

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release what the device holds (default: nothing)."""


def clamp_twist(twist: Vec, space: str, speeds: Speeds) -> Vec:
    """``twist`` scaled down uniformly so neither speed limit is exceeded."""
    k = POSITION_DIM[space]
    lin = float(np.linalg.norm(twist[:k]))
    ang = float(np.linalg.norm(twist[k:]))
    scale = 1.0
    if lin > speeds.linear:
        scale = min(scale, speeds.linear / lin)
    if ang > speeds.angular:
        scale = min(scale, speeds.angular / ang)
    return twist * scale

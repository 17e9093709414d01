"""The virtual user: follows a recording's configurations at bounded speed, through the same loop as a pad."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import numpy as np

from haptics.devices.base import Button, Command, DeviceView, InputDevice, Speeds, clamp_twist
from sim.errors import DeviceError
from sim.recording import Recording, load_recording
from sim.space import ConfigLike, Vec, displacement_bound, normalize_config, quat_multiply, wrap_angle
from sim.spec import SceneSpec


def config_error(space: str, q_from: ConfigLike, q_to: ConfigLike) -> Vec:
    """The world-frame twist-times-time taking ``q_from`` to ``q_to``.

    ``(dx, dy, dyaw)`` for se2; ``(dx, dy, dz, rx, ry, rz)`` for se3, the
    rotation vector of ``q_to * q_from^-1`` [scene units, rad].
    """
    a = np.asarray(q_from, dtype=np.float64)
    b = np.asarray(q_to, dtype=np.float64)
    if space == "se2":
        return np.array([b[0] - a[0], b[1] - a[1], wrap_angle(float(b[2] - a[2]))])
    conj = np.array([-a[3], -a[4], -a[5], a[6]])
    r = quat_multiply(b[3:7], conj)
    if r[3] < 0:
        r = -r
    s = float(np.linalg.norm(r[:3]))
    angle = 2.0 * math.atan2(s, float(r[3]))
    rv = np.zeros(3) if s < 1e-12 else r[:3] / s * angle
    return np.concatenate([b[:3] - a[:3], rv])


class ScriptedDevice(InputDevice):
    """A virtual user who drives toward each configuration of a script in turn.

    Each frame it commands the twist that takes the ghost to the next
    configuration, limited to ``speeds``; it moves on when the ghost is within
    ``reach`` of it, or after ``stall_s`` without getting there (a person
    pushes on when blocked). When the last configuration is reached and the
    part has had ``settle_s`` to follow, it presses QUIT. The session records
    the whole script.

    Args:
        space: "se2" or "se3".
        configs: The configurations to follow, in order (at least one).
        speeds: Speed limits of the virtual user.
        reach: Distance bound [scene units] at which a configuration counts as reached.
        stall_s: Time [s] after which an unreachable configuration is skipped.
        settle_s: Time [s] to wait at the end before quitting.
        name: What the recording header calls this device.
    """

    def __init__(
        self,
        space: str,
        configs: Sequence[ConfigLike],
        *,
        speeds: Speeds | None = None,
        reach: float = 0.05,
        stall_s: float = 1.5,
        settle_s: float = 0.25,
        name: str = "virtual_user",
    ) -> None:
        super().__init__(space)
        if len(configs) == 0:
            raise DeviceError("a scripted device needs at least one configuration")
        if not (reach > 0 and stall_s > 0 and settle_s >= 0):
            raise DeviceError(f"reach and stall_s must be > 0 and settle_s >= 0, got {reach}, {stall_s}, {settle_s}")
        self.configs = [normalize_config(space, q) for q in configs]
        self.speeds = speeds or Speeds(linear=10.0, angular=0.8)
        self.reach = reach
        self.stall_s = stall_s
        self.settle_s = settle_s
        self.name = name
        self.index = 1 if len(self.configs) > 1 else 0
        self.skipped = 0
        self._since: float | None = None  # time the current target became current
        self._done_at: float | None = None
        self._radius = 1.0

    @classmethod
    def from_file(
        cls, path: str | os.PathLike[str], scene: SceneSpec, *, speeds: Speeds | None = None
    ) -> ScriptedDevice:
        """The virtual user following the recording at ``path`` (checked against ``scene``)."""
        rec: Recording = load_recording(path, scene=scene)
        return cls(scene.space, rec.configs, speeds=speeds, name=f"script:{os.fspath(path)}")

    def set_part_radius(self, radius: float) -> None:
        """Use the part's radius [scene units] for the reach test's rotation term."""
        self._radius = float(radius)

    def start_config(self) -> Vec:
        """The script's first configuration: the part starts there."""
        return self.configs[0].copy()

    @property
    def records_everything(self) -> bool:
        """A script is recorded from its first frame to its last."""
        return True

    @property
    def finished(self) -> bool:
        """Whether every configuration has been reached or skipped."""
        return self.index >= len(self.configs)

    @property
    def help(self) -> str:
        """What the window shows instead of controls."""
        return f"virtual user: target {min(self.index + 1, len(self.configs))}/{len(self.configs)}  Esc quit"

    def poll(self, view: DeviceView) -> Command:
        """The bounded twist toward the current target; QUIT once the script is done."""
        if self._since is None:
            self._since = view.t
        while not self.finished:
            target = self.configs[self.index]
            if displacement_bound(self.space, view.commanded, target, self._radius) <= self.reach:
                self.index += 1
                self._since = view.t
            elif view.t - self._since > self.stall_s:
                self.index += 1
                self.skipped += 1
                self._since = view.t
            else:
                break
        if self.finished:
            if self._done_at is None:
                self._done_at = view.t
            last = self.configs[-1]
            twist = config_error(self.space, view.commanded, last) / max(view.dt, 1e-9)
            twist = clamp_twist(twist, self.space, self.speeds)
            buttons = frozenset({Button.QUIT}) if view.t - self._done_at >= self.settle_s else frozenset()
            return Command(twist=tuple(float(v) for v in twist), buttons=buttons)
        err = config_error(self.space, view.commanded, self.configs[self.index])
        twist = clamp_twist(err / max(view.dt, 1e-9), self.space, self.speeds)
        return Command(twist=tuple(float(v) for v in twist))

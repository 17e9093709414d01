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

#: Getting nearer to a target counts as progress by at least this fraction of ``reach``...
PROGRESS = 0.2
#: ... and this fraction of the distance left (a ghost pinned by the rules creeps sideways).
PROGRESS_FRACTION = 0.05
#: A target is given up after this many ``stall_s`` even while the ghost still creeps nearer.
STALL_CAP = 5.0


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
    ``reach`` of it, or when ``stall_s`` pass without the ghost getting any
    nearer to it (a person pushes on when blocked: a target the relaxed rules
    forbid, deeper than the max or touching two obstacles, costs ``stall_s``,
    not the whole time a slow approach takes). A target that keeps creeping
    nearer is given up after ``STALL_CAP`` x ``stall_s`` all the same. When the last configuration is reached and the
    part has had ``settle_s`` to follow, it presses QUIT. The session records
    the whole script.

    Args:
        space: "se2" or "se3".
        configs: The configurations to follow, in order (at least one).
        speeds: Speed limits of the virtual user.
        reach: Distance bound [scene units] at which a configuration counts as reached.
        stall_s: Time [s] without progress toward a configuration after which it is skipped.
        settle_s: Time [s] to wait at the end before quitting.
        skip_ahead: Distance bound [scene units] along the script within which the
            configurations after a skipped one are skipped with it (the last is never).
        name: What the recording header calls this device.
    """

    def __init__(
        self,
        space: str,
        configs: Sequence[ConfigLike],
        *,
        speeds: Speeds | None = None,
        reach: float = 0.05,
        stall_s: float = 0.3,
        settle_s: float = 0.25,
        skip_ahead: float = 1.0,
        name: str = "virtual_user",
    ) -> None:
        super().__init__(space)
        if len(configs) == 0:
            raise DeviceError("a scripted device needs at least one configuration")
        if not (reach > 0 and stall_s > 0 and settle_s >= 0 and skip_ahead >= 0):
            raise DeviceError(
                f"reach and stall_s must be > 0, settle_s and skip_ahead >= 0, got {reach}, {stall_s}, {settle_s}, "
                f"{skip_ahead}"
            )
        self.configs = [normalize_config(space, q) for q in configs]
        self.speeds = speeds or Speeds(linear=10.0, angular=0.8)
        self.reach = reach
        self.stall_s = stall_s
        self.settle_s = settle_s
        self.skip_ahead = skip_ahead
        self.name = name
        self.index = 1 if len(self.configs) > 1 else 0
        self.skipped = 0
        self._since: float | None = None  # time the current target became current
        self._progress_at = 0.0  # last time the ghost got nearer to the current target
        self._best = math.inf  # nearest the ghost has been to the current target [scene units]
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

    def _next(self, t: float) -> None:
        """Make the next configuration current at session time ``t`` [s] (the first on the first poll)."""
        if self._since is not None:
            self.index += 1
        self._since = self._progress_at = t
        self._best = math.inf

    def _skip_from(self, target: Vec, t: float) -> None:
        """Give up ``target`` and the ones after it within ``skip_ahead`` of it (blocked the same way)."""
        self.skipped += 1
        self._next(t)
        while (
            not self.finished
            and self.index < len(self.configs) - 1
            and displacement_bound(self.space, target, self.configs[self.index], self._radius) < self.skip_ahead
        ):
            self.skipped += 1
            self.index += 1

    def poll(self, view: DeviceView) -> Command:
        """The bounded twist toward the current target; QUIT once the script is done."""
        if self._since is None:
            self._next(view.t)
        while not self.finished:
            target = self.configs[self.index]
            d = displacement_bound(self.space, view.commanded, target, self._radius)
            if d <= self.reach:
                self._next(view.t)
                continue
            if math.isinf(self._best) or d < self._best - max(PROGRESS * self.reach, PROGRESS_FRACTION * self._best):
                self._best = d
                self._progress_at = view.t
            assert self._since is not None
            if view.t - self._progress_at > self.stall_s or view.t - self._since > STALL_CAP * self.stall_s:
                self._skip_from(target, view.t)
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

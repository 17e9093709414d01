"""The gamepad: left stick translates, right stick rotates, shoulders switch the axes in 3D; hot-plug; keys work too."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from haptics._pygame import pygame
from haptics.devices.base import Button, ButtonQueue, Command, DeviceView, InputDevice, Speeds, clamp_twist
from haptics.devices.keyboard import TWIST_INDEX, KeyboardDevice
from sim.errors import DeviceError


@dataclass(frozen=True)
class AxisBinding:
    """How one joystick axis drives one twist component.

    Attributes:
        component: Twist component name ("vx", "vy", "vz", "wx", "wy", "wz").
        sign: +1 or -1 (stick "up" reads negative on SDL joysticks).
        trigger: The axis is a trigger resting at -1 (mapped to [0, 1]).
    """

    component: str
    sign: float
    trigger: bool = False


#: Axis number -> binding, per space, for SDL's usual layout (0/1 left stick,
#: 2 left trigger, 3/4 right stick, 5 right trigger). In se3 the sticks' bindings
#: come from the current `TRANSLATE_MODES` / `ROTATE_MODES` entry on top of these.
AXIS_BINDINGS: dict[str, dict[int, AxisBinding]] = {
    "se2": {
        0: AxisBinding("vx", 1.0),
        1: AxisBinding("vy", -1.0),
        3: AxisBinding("wz", -1.0),
    },
    "se3": {
        2: AxisBinding("vz", -1.0, trigger=True),
        5: AxisBinding("vz", 1.0, trigger=True),
    },
}

#: se3 translation modes: the plane the left stick moves in -> its bindings (stick up is +y or +z).
TRANSLATE_MODES: dict[str, dict[int, AxisBinding]] = {
    "x-y": {0: AxisBinding("vx", 1.0), 1: AxisBinding("vy", -1.0)},
    "x-z": {0: AxisBinding("vx", 1.0), 1: AxisBinding("vz", -1.0)},
}

#: se3 rotation modes: the axes the right stick turns about -> its bindings.
ROTATE_MODES: dict[str, dict[int, AxisBinding]] = {
    "yaw-pitch": {3: AxisBinding("wz", -1.0), 4: AxisBinding("wy", -1.0)},
    "roll-pitch": {3: AxisBinding("wx", 1.0), 4: AxisBinding("wy", -1.0)},
}

#: Button number -> action (A record, B reset, X lower max, Y raise max, Back/Start quit).
BUTTON_ACTIONS: dict[int, Button] = {
    0: Button.RECORD,
    1: Button.RESET,
    2: Button.LOWER_MAX,
    3: Button.RAISE_MAX,
    6: Button.QUIT,
    7: Button.QUIT,
}

#: Held buttons -> (component, sign), per space (none at present: in se3 the shoulders switch modes).
BUTTON_AXES: dict[str, dict[int, tuple[str, float]]] = {"se2": {}, "se3": {}}

GAMEPAD_HELP: dict[str, str] = {
    "se2": "left stick move  right stick rotate  A record  B reset  X/Y max depth -/+  Back quit  (keys work too)",
    "se3": "L stick move  R stick rotate  L1/R1 switch axes  triggers z  A rec  B reset  X/Y depth -/+  Back quit",
}
UNPLUGGED = "gamepad unplugged: carrying on with the keyboard"


def apply_dead_zone(value: float, dead_zone: float) -> float:
    """``value`` in [-1, 1] with |value| <= dead_zone read as 0 and the rest rescaled to [-1, 1]."""
    mag = abs(value)
    if mag <= dead_zone:
        return 0.0
    return float(np.sign(value)) * min(1.0, (mag - dead_zone) / (1.0 - dead_zone))


class GamepadDevice(InputDevice):
    """A pygame joystick, keyed by instance id, with the keyboard as a fallback.

    State comes from JOYAXISMOTION / JOYBUTTONDOWN / JOYBUTTONUP events, so a
    pad is "connected" once it is opened or sends an event, and gone on
    JOYDEVICEREMOVED; then the keyboard carries on and `status` says so.

    Args:
        space: "se2" or "se3".
        speeds: Full-deflection speeds.
        dead_zone: Stick travel read as zero, in [0, 1).
        require: Raise `DeviceError` when no pad is connected now.
    """

    name = "gamepad"

    def __init__(
        self, space: str, *, speeds: Speeds | None = None, dead_zone: float = 0.15, require: bool = False
    ) -> None:
        super().__init__(space)
        if not 0.0 <= dead_zone < 1.0:
            raise DeviceError(f"dead_zone must be in [0, 1), got {dead_zone}")
        self.speeds = speeds or Speeds()
        self.dead_zone = dead_zone
        self.keyboard = KeyboardDevice(space, speeds=self.speeds)
        self._joysticks: dict[int, Any] = {}  # instance id -> opened pygame Joystick
        self._axes: dict[int, dict[int, float]] = {}  # instance id -> axis -> value
        self._held: dict[int, set[int]] = {}  # instance id -> held buttons
        self._buttons = ButtonQueue()
        self._status: str | None = None
        #: The se3 sticks' current modes (keys of `TRANSLATE_MODES`, `ROTATE_MODES`).
        self.translate_mode = next(iter(TRANSLATE_MODES))
        self.rotate_mode = next(iter(ROTATE_MODES))
        self.rumble_supported: bool | None = None
        pygame.joystick.init()
        for index in range(pygame.joystick.get_count()):
            self._open(index)
        if require and not self._axes:
            raise DeviceError("no gamepad connected (pygame sees 0 joysticks); use --device keyboard or script:FILE")

    # -- hot-plug -------------------------------------------------------------------
    def _open(self, device_index: int) -> None:
        try:
            js = pygame.joystick.Joystick(device_index)
        except pygame.error as e:
            self._status = f"gamepad {device_index} could not be opened ({e}): keyboard active"
            return
        iid = int(js.get_instance_id())
        self._joysticks[iid] = js
        self._axes.setdefault(iid, {})
        self._held.setdefault(iid, set())
        self._status = f"gamepad connected: {js.get_name()}"

    def _track(self, iid: int) -> None:
        if iid not in self._axes:
            self._axes[iid] = {}
            self._held[iid] = set()
            self._status = None

    def _on_added(self, event: Any) -> None:
        self._open(int(event.device_index))

    def _on_removed(self, event: Any) -> None:
        iid = int(event.instance_id)
        self._joysticks.pop(iid, None)
        self._axes.pop(iid, None)
        self._held.pop(iid, None)
        if not self._axes:
            self._status = UNPLUGGED

    def _on_axis(self, event: Any) -> None:
        iid = int(event.instance_id)
        self._track(iid)
        self._axes[iid][int(event.axis)] = float(event.value)

    def _on_button_down(self, event: Any) -> None:
        iid = int(event.instance_id)
        self._track(iid)
        self._held[iid].add(int(event.button))
        action = BUTTON_ACTIONS.get(int(event.button))
        if action is not None:
            self._buttons.press(action)
        switch = MODE_BUTTONS[self.space].get(int(event.button))
        if switch is not None:
            switch(self)

    def next_translate_mode(self) -> None:
        """The left stick moves in the next plane of `TRANSLATE_MODES` (x-y -> x-z -> x-y)."""
        self.translate_mode = _next_key(TRANSLATE_MODES, self.translate_mode)

    def next_rotate_mode(self) -> None:
        """The right stick turns about the next axes of `ROTATE_MODES` (yaw-pitch -> roll-pitch -> ...)."""
        self.rotate_mode = _next_key(ROTATE_MODES, self.rotate_mode)

    def bindings(self) -> dict[int, AxisBinding]:
        """Axis number -> binding as the sticks drive now (se3: the current modes on top of the triggers)."""
        out = dict(AXIS_BINDINGS[self.space])
        if self.space == "se3":
            out.update(TRANSLATE_MODES[self.translate_mode])
            out.update(ROTATE_MODES[self.rotate_mode])
        return out

    @property
    def mode(self) -> str | None:
        """The se3 sticks' axes for the window (None in se2, where they never change, or with no pad)."""
        if self.space != "se3" or not self.connected:
            return None
        return f"L1: left stick moves in {self.translate_mode}; R1: right stick turns {self.rotate_mode}"

    def _on_button_up(self, event: Any) -> None:
        self._held.get(int(event.instance_id), set()).discard(int(event.button))

    def handle_event(self, event: Any) -> None:
        """Hot-plug, axes and buttons from joystick events; keys go to the keyboard fallback."""
        handler = _JOY_EVENTS.get(event.type)
        if handler is not None:
            handler(self, event)
        else:
            self.keyboard.handle_event(event)

    # -- reading ----------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        """Whether at least one pad is connected."""
        return bool(self._axes)

    @property
    def instance_ids(self) -> tuple[int, ...]:
        """Instance ids of the connected pads."""
        return tuple(self._axes)

    def pad_twist(self) -> np.ndarray:
        """The twist from every connected pad's sticks (dead zones applied, unclamped)."""
        index = TWIST_INDEX[self.space]
        bindings = self.bindings()
        held_axes = BUTTON_AXES[self.space]
        out = np.zeros(len(index))
        for iid, axes in self._axes.items():
            for axis, value in axes.items():
                b = bindings.get(axis)
                if b is None or b.component not in index:
                    continue
                v = 0.5 * (value + 1.0) if b.trigger else value
                v = apply_dead_zone(v, self.dead_zone)
                speed = self.speeds.angular if b.component.startswith("w") else self.speeds.linear
                out[index[b.component]] += b.sign * v * speed
            for button in self._held.get(iid, ()):
                held = held_axes.get(button)
                if held is not None and held[0] in index:
                    out[index[held[0]]] += held[1] * self.speeds.angular
        return out

    def poll(self, view: DeviceView) -> Command:
        """Pad and keyboard twists summed (then clamped), and both devices' presses."""
        twist = clamp_twist(self.pad_twist() + self.keyboard.twist(), self.space, self.speeds)
        buttons = self._buttons.take() | self.keyboard.take_buttons()
        return Command(twist=tuple(float(v) for v in twist), buttons=buttons)

    @property
    def status(self) -> str | None:
        """Connection news for the window, and a note when the pad cannot rumble."""
        if self._status is None and self.rumble_supported is False and self.connected:
            return "this pad has no rumble: watch the force arrow"
        return self._status

    @property
    def help(self) -> str:
        """The controls, for the window's help line."""
        return GAMEPAD_HELP[self.space] if self.connected else self.keyboard.help

    def rumble(self, strength: float) -> bool:
        """Rumble every opened pad with ``strength`` in [0, 1]; True if at least one did."""
        s = float(min(1.0, max(0.0, strength)))
        done = False
        for js in self._joysticks.values():
            if s <= 0.0:
                js.stop_rumble()
                continue
            ok = bool(js.rumble(s, s, 150))
            self.rumble_supported = ok if self.rumble_supported is not True else True
            done = done or ok
        return done

    def close(self) -> None:
        """Stop rumbling and release the opened pads."""
        for js in self._joysticks.values():
            js.stop_rumble()
        self._joysticks.clear()


def _next_key(table: dict[str, dict[int, AxisBinding]], key: str) -> str:
    """The key after ``key`` in ``table``'s order, wrapping around."""
    keys = list(table)
    return keys[(keys.index(key) + 1) % len(keys)]


#: Shoulder buttons (L1 4, R1 5) -> mode switch, per space.
MODE_BUTTONS: dict[str, dict[int, Callable[[GamepadDevice], None]]] = {
    "se2": {},
    "se3": {4: GamepadDevice.next_translate_mode, 5: GamepadDevice.next_rotate_mode},
}

_JOY_EVENTS = {
    pygame.JOYDEVICEADDED: GamepadDevice._on_added,
    pygame.JOYDEVICEREMOVED: GamepadDevice._on_removed,
    pygame.JOYAXISMOTION: GamepadDevice._on_axis,
    pygame.JOYBUTTONDOWN: GamepadDevice._on_button_down,
    pygame.JOYBUTTONUP: GamepadDevice._on_button_up,
}

"""The gamepad through SDL's GameController API, one control scheme for every pad; hot-plug; keys work too.

The scheme is written in SDL's standard names (`pad_map`), so an Xbox pad,
a DualShock 4, a DualSense, a Switch Pro or SDL's virtual pad all drive the
same way. Sticks read [-1, 1] with up negative (as SDL reports them), so
"stick up" is a minus sign below; triggers read [0, 1], 0 at rest.

- left stick: se2 x (right +) and y (up +); se3 the same in mode x-y, or
  x and z (up +) in mode x-z.
- right stick x: yaw (right = clockwise, -wz); se3 mode roll-pitch: roll
  (right = +wx).
- right stick y: se3 pitch (up = +wy); nothing in se2.
- left / right trigger: se3 z down / z up; nothing in se2.
- L1 / R1 (leftshoulder / rightshoulder): se3 next left-stick plane (x-y,
  x-z) / next right-stick axes (yaw-pitch, roll-pitch); nothing in se2.
- A record start/stop, B reset, X max penetration / 1.25, Y max
  penetration x 1.25, Back or Start quit.
- Stick clicks, Guide and the d-pad do nothing (a click on a stick one
  pushes hard must not quit).

Pads SDL knows (its mapping database, or ``SDL_GAMECONTROLLERCONFIG``) are
opened as game controllers and read from ``CONTROLLER*`` events; any other
joystick is read raw from ``JOY*`` events through a `PadMap` (default
``xinput``; ``--pad-map``). Pads are keyed by SDL's instance id. A pad
plugged in during the session (``JOYDEVICEADDED``) drives at once; an
unplugged one (``JOYDEVICEREMOVED``) stops driving at once and the keyboard,
always live, carries on with a notice on screen. Rumble goes to the pads
that have it; the session draws the force arrow either way.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from haptics._pygame import pygame, sdl_controller
from haptics.devices.base import Button, ButtonQueue, Command, DeviceView, InputDevice, Speeds, clamp_twist
from haptics.devices.keyboard import TWIST_INDEX, KeyboardDevice
from haptics.devices.pad_map import AXIS_MAX, CONTROLLER_AXES, CONTROLLER_BUTTONS, TRIGGERS, XINPUT, PadMap
from sim.errors import DeviceError


@dataclass(frozen=True)
class AxisBinding:
    """How one standard axis drives one twist component.

    Attributes:
        component: Twist component name ("vx", "vy", "vz", "wx", "wy", "wz").
        sign: +1 or -1 (stick "up" reads negative).
    """

    component: str
    sign: float


#: Standard axis -> binding, per space. In se3 the sticks' bindings come from
#: the current `TRANSLATE_MODES` / `ROTATE_MODES` entry on top of these.
AXIS_BINDINGS: dict[str, dict[str, AxisBinding]] = {
    "se2": {
        "leftx": AxisBinding("vx", 1.0),
        "lefty": AxisBinding("vy", -1.0),
        "rightx": AxisBinding("wz", -1.0),
    },
    "se3": {
        "lefttrigger": AxisBinding("vz", -1.0),
        "righttrigger": AxisBinding("vz", 1.0),
    },
}

#: se3 translation modes: the plane the left stick moves in -> its bindings (stick up is +y or +z).
TRANSLATE_MODES: dict[str, dict[str, AxisBinding]] = {
    "x-y": {"leftx": AxisBinding("vx", 1.0), "lefty": AxisBinding("vy", -1.0)},
    "x-z": {"leftx": AxisBinding("vx", 1.0), "lefty": AxisBinding("vz", -1.0)},
}

#: se3 rotation modes: the axes the right stick turns about -> its bindings.
ROTATE_MODES: dict[str, dict[str, AxisBinding]] = {
    "yaw-pitch": {"rightx": AxisBinding("wz", -1.0), "righty": AxisBinding("wy", -1.0)},
    "roll-pitch": {"rightx": AxisBinding("wx", 1.0), "righty": AxisBinding("wy", -1.0)},
}

#: Standard button -> session action (stick clicks, Guide and the d-pad do nothing).
BUTTON_ACTIONS: dict[str, Button] = {
    "a": Button.RECORD,
    "b": Button.RESET,
    "x": Button.LOWER_MAX,
    "y": Button.RAISE_MAX,
    "back": Button.QUIT,
    "start": Button.QUIT,
}

GAMEPAD_HELP: dict[str, str] = {
    "se2": "left stick move  right stick rotate  A record  B reset  X/Y max depth -/+  Back quit  (keys work too)",
    "se3": "L stick move  R stick rotate  L1/R1 switch axes  triggers z  A rec  B reset  X/Y depth -/+  Back quit",
}
UNPLUGGED = "gamepad unplugged: carrying on with the keyboard"
NO_RUMBLE = "this pad has no rumble: watch the force arrow"
#: Weaker rumble is not felt, and SDL reports a request that rounds to zero as done even on a pad without motors.
MIN_RUMBLE = 0.02


def apply_dead_zone(value: float, dead_zone: float) -> float:
    """``value`` in [-1, 1] with |value| <= dead_zone read as 0 and the rest rescaled to [-1, 1]."""
    mag = abs(value)
    if mag <= dead_zone:
        return 0.0
    return float(np.sign(value)) * min(1.0, (mag - dead_zone) / (1.0 - dead_zone))


def controller_value(name: str, value: int) -> float:
    """A game controller's axis ``value`` (SDL int16; triggers 0..32767) in standard form."""
    lo = 0.0 if name in TRIGGERS else -1.0
    return min(1.0, max(lo, value / AXIS_MAX))


def raw_value(name: str, value: float, inverted: bool) -> float:
    """A raw joystick's axis ``value`` (pygame's [-1, 1]) in standard form; a trigger rests at -1."""
    v = min(1.0, max(-1.0, -value if inverted else value))
    return 0.5 * (v + 1.0) if name in TRIGGERS else v


class Pad(ABC):
    """One opened pad: its state in standard names, whichever way it is read.

    Attributes:
        instance_id: SDL's instance id (every event of the pad carries it).
        name: The pad's name as SDL gives it.
        axes: Standard axis -> value in standard form (missing: at rest).
        held: Standard buttons held now.
    """

    #: How this kind of pad is read ("controller" or "raw").
    kind = "pad"
    #: The event types this kind reads: axis motion, button down, button up.
    events: tuple[int, int, int]

    def __init__(self, joystick: Any) -> None:
        self.joystick = joystick
        self.instance_id = int(joystick.get_instance_id())
        self.name = str(joystick.get_name())
        self.axes: dict[str, float] = {}
        self.held: set[str] = set()

    @abstractmethod
    def axis(self, number: int, value: float) -> tuple[str, float] | None:
        """Axis ``number`` at ``value`` (as its events carry it) as (standard name, standard value)."""

    @abstractmethod
    def button(self, number: int) -> str | None:
        """The standard name of button ``number``, if it has one."""

    @abstractmethod
    def current(self) -> dict[int, float]:
        """Axis number -> value now, of the axes this pad reads."""

    def sync(self) -> None:
        """Read the axes as they are now (once, on opening: a stick held while plugging in sends no event)."""
        for number, value in self.current().items():
            self._set(self.axis(number, value))

    def _set(self, got: tuple[str, float] | None) -> None:
        if got is not None:
            self.axes[got[0]] = got[1]

    def read(self, event: Any) -> str | None:
        """Take one event of this pad (other kinds' ignored); the standard button it pressed, if any."""
        motion, down, up = self.events
        if event.type == motion:
            self._set(self.axis(int(event.axis), event.value))
        elif event.type in (down, up):
            name = self.button(int(event.button))
            if name is None:
                return None
            if event.type == down:
                self.held.add(name)
                return name
            self.held.discard(name)
        return None

    def rumble(self, strength: float, duration_ms: int) -> bool:
        """Rumble both motors at ``strength`` in (0, 1]; False where the pad cannot."""
        return bool(self.joystick.rumble(strength, strength, duration_ms))

    def stop_rumble(self) -> None:
        """Stop rumbling."""
        self.joystick.stop_rumble()

    def close(self) -> None:
        """Release SDL's handle of the pad."""
        self.joystick.quit()


class ControllerPad(Pad):
    """A pad SDL knows, read through its GameController mapping (``CONTROLLER*`` events)."""

    kind = "controller"
    events = (pygame.CONTROLLERAXISMOTION, pygame.CONTROLLERBUTTONDOWN, pygame.CONTROLLERBUTTONUP)

    def __init__(self, joystick: Any, device_index: int) -> None:
        super().__init__(joystick)
        self.controller = sdl_controller.Controller(device_index)
        self.name = str(self.controller.name)
        self.sync()

    def axis(self, number: int, value: float) -> tuple[str, float] | None:
        """SDL's standard axis ``number`` (int16 ``value``; triggers 0..32767)."""
        name = CONTROLLER_AXES.get(number)
        return None if name is None else (name, controller_value(name, int(value)))

    def button(self, number: int) -> str | None:
        """SDL's standard button ``number``."""
        return CONTROLLER_BUTTONS.get(number)

    def current(self) -> dict[int, float]:
        """Every standard axis from SDL's mapping."""
        return {n: float(self.controller.get_axis(n)) for n in CONTROLLER_AXES}

    def rumble(self, strength: float, duration_ms: int) -> bool:
        """Rumble through SDL's GameController layer."""
        return bool(self.controller.rumble(strength, strength, duration_ms))

    def stop_rumble(self) -> None:
        """Stop rumbling."""
        self.controller.stop_rumble()

    def close(self) -> None:
        """Release the controller and its joystick."""
        self.controller.quit()
        super().close()


class RawPad(Pad):
    """A joystick SDL has no mapping for, read from ``JOY*`` events through a `PadMap`."""

    kind = "raw"
    events = (pygame.JOYAXISMOTION, pygame.JOYBUTTONDOWN, pygame.JOYBUTTONUP)

    def __init__(self, joystick: Any, pad_map: PadMap) -> None:
        super().__init__(joystick)
        self.pad_map = pad_map
        self._axes = pad_map.axis_names()
        self._buttons = pad_map.button_names()
        self.sync()

    def axis(self, number: int, value: float) -> tuple[str, float] | None:
        """Raw axis ``number`` (pygame's [-1, 1] ``value``) renamed by the map."""
        bound = self._axes.get(number)
        return None if bound is None else (bound[0], raw_value(bound[0], float(value), bound[1]))

    def button(self, number: int) -> str | None:
        """Raw button ``number`` renamed by the map."""
        return self._buttons.get(number)

    def current(self) -> dict[int, float]:
        """Every mapped raw axis the joystick has."""
        n = int(self.joystick.get_numaxes())
        return {i: float(self.joystick.get_axis(i)) for i in self._axes if i < n}


class GamepadDevice(InputDevice):
    """Every connected pad, keyed by instance id, with the keyboard always live as well.

    Args:
        space: "se2" or "se3".
        speeds: Full-deflection speeds.
        dead_zone: Stick and trigger travel read as zero, in [0, 1).
        pad_map: How pads SDL has no mapping for are read (default `pad_map.XINPUT`).
        require: Raise `DeviceError` when no pad is connected now.

    Attributes:
        translate_mode: The se3 left stick's plane (a key of `TRANSLATE_MODES`).
        rotate_mode: The se3 right stick's axes (a key of `ROTATE_MODES`).
        rumble_supported: Whether a rumble call worked (None: not tried yet).
    """

    name = "gamepad"

    def __init__(
        self,
        space: str,
        *,
        speeds: Speeds | None = None,
        dead_zone: float = 0.15,
        pad_map: PadMap | None = None,
        require: bool = False,
    ) -> None:
        super().__init__(space)
        if not 0.0 <= dead_zone < 1.0:
            raise DeviceError(f"dead_zone must be in [0, 1), got {dead_zone}")
        self.speeds = speeds or Speeds()
        self.dead_zone = dead_zone
        self.pad_map = pad_map or XINPUT
        self.keyboard = KeyboardDevice(space, speeds=self.speeds)
        self.pads: dict[int, Pad] = {}
        self._buttons = ButtonQueue()
        self._status: str | None = None
        self.translate_mode = next(iter(TRANSLATE_MODES))
        self.rotate_mode = next(iter(ROTATE_MODES))
        self.rumble_supported: bool | None = None
        pygame.joystick.init()
        sdl_controller.init()
        for index in range(pygame.joystick.get_count()):
            self._open(index)
        if require and not self.pads:
            raise DeviceError("no gamepad connected (SDL sees 0 joysticks); use --device keyboard or script:FILE")

    # -- hot-plug -------------------------------------------------------------------
    def _open(self, device_index: int) -> None:
        """Open the pad at ``device_index`` (once: SDL also announces pads present at start)."""
        try:
            js = pygame.joystick.Joystick(device_index)
            iid = int(js.get_instance_id())
            if iid in self.pads:
                return
            known = sdl_controller.is_controller(device_index)
            pad = ControllerPad(js, device_index) if known else RawPad(js, self.pad_map)
        except pygame.error as e:
            self._status = f"gamepad {device_index} could not be opened ({e}): keyboard active"
            return
        self.pads[iid] = pad
        self._status = f"gamepad connected: {pad.name}" + ("" if pad.kind == "controller" else " (raw map)")

    def _on_added(self, event: Any) -> None:
        self._open(int(event.device_index))

    def _on_removed(self, event: Any) -> None:
        pad = self.pads.pop(int(event.instance_id), None)
        if pad is None:
            return
        pad.close()
        if not self.pads:
            self._status = UNPLUGGED

    def _on_input(self, event: Any) -> None:
        pad = self.pads.get(int(event.instance_id))
        pressed = pad.read(event) if pad is not None else None
        if pressed is None:
            return
        action = BUTTON_ACTIONS.get(pressed)
        if action is not None:
            self._buttons.press(action)
        switch = MODE_BUTTONS[self.space].get(pressed)
        if switch is not None:
            switch(self)

    def handle_event(self, event: Any) -> None:
        """Hot-plug, axes and buttons from pad events; keys go to the keyboard."""
        handler = _PAD_EVENTS.get(event.type)
        if handler is not None:
            handler(self, event)
        else:
            self.keyboard.handle_event(event)

    # -- modes ------------------------------------------------------------------------
    def next_translate_mode(self) -> None:
        """The left stick moves in the next plane of `TRANSLATE_MODES` (x-y -> x-z -> x-y)."""
        self.translate_mode = _next_key(TRANSLATE_MODES, self.translate_mode)

    def next_rotate_mode(self) -> None:
        """The right stick turns about the next axes of `ROTATE_MODES` (yaw-pitch -> roll-pitch -> ...)."""
        self.rotate_mode = _next_key(ROTATE_MODES, self.rotate_mode)

    def bindings(self) -> dict[str, AxisBinding]:
        """Standard axis -> binding as the sticks drive now (se3: the current modes on top of the triggers)."""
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

    # -- reading ----------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        """Whether at least one pad is connected."""
        return bool(self.pads)

    @property
    def instance_ids(self) -> tuple[int, ...]:
        """Instance ids of the connected pads."""
        return tuple(self.pads)

    def pad_twist(self) -> np.ndarray:
        """The twist from every connected pad's sticks and triggers (dead zones applied, unclamped)."""
        index = TWIST_INDEX[self.space]
        bindings = self.bindings()
        out = np.zeros(len(index))
        for pad in self.pads.values():
            for axis, value in pad.axes.items():
                b = bindings.get(axis)
                if b is None or b.component not in index:
                    continue
                speed = self.speeds.angular if b.component.startswith("w") else self.speeds.linear
                out[index[b.component]] += b.sign * apply_dead_zone(value, self.dead_zone) * speed
        return out

    def poll(self, view: DeviceView) -> Command:
        """Pad and keyboard twists summed (then clamped), and both devices' presses."""
        twist = clamp_twist(self.pad_twist() + self.keyboard.twist(), self.space, self.speeds)
        buttons = self._buttons.take() | self.keyboard.take_buttons()
        return Command(twist=tuple(float(v) for v in twist), buttons=buttons)

    @property
    def status(self) -> str | None:
        """Connection news for the window, and a note when the pad cannot rumble."""
        if self.rumble_supported is False and self.connected:
            return f"{self._status}; no rumble: watch the force arrow" if self._status else NO_RUMBLE
        return self._status

    @property
    def help(self) -> str:
        """The controls, for the window's help line."""
        return GAMEPAD_HELP[self.space] if self.connected else self.keyboard.help

    def rumble(self, strength: float) -> bool:
        """Rumble every connected pad with ``strength`` in [0, 1] (below `MIN_RUMBLE`: stop); True if one did."""
        s = float(min(1.0, max(0.0, strength)))
        done = False
        for pad in self.pads.values():
            if s < MIN_RUMBLE:
                pad.stop_rumble()
                continue
            ok = pad.rumble(s, 150)
            self.rumble_supported = ok or bool(self.rumble_supported)
            done = done or ok
        return done

    def close(self) -> None:
        """Stop rumbling and release the opened pads."""
        for pad in self.pads.values():
            pad.stop_rumble()
            pad.close()
        self.pads.clear()


def _next_key(table: dict[str, dict[str, AxisBinding]], key: str) -> str:
    """The key after ``key`` in ``table``'s order, wrapping around."""
    keys = list(table)
    return keys[(keys.index(key) + 1) % len(keys)]


#: Standard buttons -> mode switch, per space (L1 the left stick's plane, R1 the right stick's axes).
MODE_BUTTONS: dict[str, dict[str, Callable[[GamepadDevice], None]]] = {
    "se2": {},
    "se3": {"leftshoulder": GamepadDevice.next_translate_mode, "rightshoulder": GamepadDevice.next_rotate_mode},
}

#: Pad event types -> handlers. A controller pad also sends ``JOY*`` events and a
#: raw one never sends ``CONTROLLER*`` events: each `Pad` reads only its own kind.
_PAD_EVENTS: dict[int, Callable[[GamepadDevice, Any], None]] = {
    pygame.JOYDEVICEADDED: GamepadDevice._on_added,
    pygame.JOYDEVICEREMOVED: GamepadDevice._on_removed,
    pygame.CONTROLLERDEVICEREMOVED: GamepadDevice._on_removed,
    pygame.JOYAXISMOTION: GamepadDevice._on_input,
    pygame.JOYBUTTONDOWN: GamepadDevice._on_input,
    pygame.JOYBUTTONUP: GamepadDevice._on_input,
    pygame.CONTROLLERAXISMOTION: GamepadDevice._on_input,
    pygame.CONTROLLERBUTTONDOWN: GamepadDevice._on_input,
    pygame.CONTROLLERBUTTONUP: GamepadDevice._on_input,
}

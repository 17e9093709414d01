"""The keyboard: WASD or arrows translate, Q/E rotate, R/F and I/K/J/L for 3D."""

from __future__ import annotations

from typing import Any

import numpy as np

from haptics._pygame import pygame
from haptics.devices.base import Button, ButtonQueue, Command, DeviceView, InputDevice, Speeds, clamp_twist

#: Twist component names -> index, per space.
TWIST_INDEX: dict[str, dict[str, int]] = {
    "se2": {"vx": 0, "vy": 1, "wz": 2},
    "se3": {"vx": 0, "vy": 1, "vz": 2, "wx": 3, "wy": 4, "wz": 5},
}

#: Held keys -> (twist component, sign). Components a space lacks are ignored.
KEY_AXES: dict[int, tuple[str, float]] = {
    pygame.K_w: ("vy", 1.0),
    pygame.K_s: ("vy", -1.0),
    pygame.K_a: ("vx", -1.0),
    pygame.K_d: ("vx", 1.0),
    pygame.K_UP: ("vy", 1.0),
    pygame.K_DOWN: ("vy", -1.0),
    pygame.K_LEFT: ("vx", -1.0),
    pygame.K_RIGHT: ("vx", 1.0),
    pygame.K_q: ("wz", 1.0),
    pygame.K_e: ("wz", -1.0),
    pygame.K_r: ("vz", 1.0),
    pygame.K_f: ("vz", -1.0),
    pygame.K_i: ("wy", 1.0),
    pygame.K_k: ("wy", -1.0),
    pygame.K_j: ("wx", -1.0),
    pygame.K_l: ("wx", 1.0),
}

#: Pressed keys -> session actions.
KEY_BUTTONS: dict[int, Button] = {
    pygame.K_SPACE: Button.RECORD,
    pygame.K_BACKSPACE: Button.RESET,
    pygame.K_ESCAPE: Button.QUIT,
    pygame.K_EQUALS: Button.RAISE_MAX,
    pygame.K_PLUS: Button.RAISE_MAX,
    pygame.K_KP_PLUS: Button.RAISE_MAX,
    pygame.K_MINUS: Button.LOWER_MAX,
    pygame.K_KP_MINUS: Button.LOWER_MAX,
}

#: The help line the window shows for the keyboard.
KEYBOARD_HELP = {
    "se2": "WASD/arrows move  Q/E rotate  Space record  Backspace reset  +/- max depth  Esc quit",
    "se3": "WASD move  R/F up/down  Q/E yaw  I/K pitch  J/L roll  Space record  Backspace reset  +/- depth  Esc quit",
}


class KeyboardDevice(InputDevice):
    """Keys held down command a constant speed; see `KEY_AXES` and `KEY_BUTTONS`.

    Args:
        space: "se2" or "se3".
        speeds: Speeds while a key is held.
    """

    name = "keyboard"

    def __init__(self, space: str, *, speeds: Speeds | None = None) -> None:
        super().__init__(space)
        self.speeds = speeds or Speeds()
        self._held: set[int] = set()
        self._buttons = ButtonQueue()

    def handle_event(self, event: Any) -> None:
        """Track held keys and queue button presses from KEYDOWN / KEYUP."""
        handler = _KEY_EVENTS.get(event.type)
        if handler is not None:
            handler(self, event)

    def _key_down(self, event: Any) -> None:
        self._held.add(event.key)
        button = KEY_BUTTONS.get(event.key)
        if button is not None:
            self._buttons.press(button)

    def _key_up(self, event: Any) -> None:
        self._held.discard(event.key)

    def twist(self) -> np.ndarray:
        """The twist commanded by the keys held now (unclamped)."""
        index = TWIST_INDEX[self.space]
        out = np.zeros(len(index))
        for key in self._held:
            axis = KEY_AXES.get(key)
            if axis is None or axis[0] not in index:
                continue
            name, sign = axis
            speed = self.speeds.angular if name.startswith("w") else self.speeds.linear
            out[index[name]] += sign * speed
        return clamp_twist(out, self.space, self.speeds)

    def take_buttons(self) -> frozenset[Button]:
        """The presses since the last call."""
        return self._buttons.take()

    def poll(self, view: DeviceView) -> Command:
        """The keys' twist and the presses since the last frame."""
        return Command(twist=tuple(float(v) for v in self.twist()), buttons=self.take_buttons())

    @property
    def help(self) -> str:
        """The controls, for the window's help line."""
        return KEYBOARD_HELP[self.space]


_KEY_EVENTS = {
    pygame.KEYDOWN: KeyboardDevice._key_down,
    pygame.KEYUP: KeyboardDevice._key_up,
}

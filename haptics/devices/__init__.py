"""Input devices of the teleop loop: gamepad, keyboard and the scripted virtual user."""

from __future__ import annotations

from collections.abc import Callable

from haptics._pygame import pygame
from haptics.devices.base import TWIST_DIM, Button, Command, DeviceView, InputDevice, Speeds, clamp_twist
from haptics.devices.gamepad import GamepadDevice, apply_dead_zone
from haptics.devices.keyboard import KeyboardDevice
from haptics.devices.scripted import ScriptedDevice, config_error
from sim.errors import DeviceError
from sim.spec import SceneSpec


def _auto(scene: SceneSpec, arg: str) -> InputDevice:
    pygame.joystick.init()
    if pygame.joystick.get_count() > 0:
        return GamepadDevice(scene.space)
    return KeyboardDevice(scene.space)


def _gamepad(scene: SceneSpec, arg: str) -> InputDevice:
    return GamepadDevice(scene.space, require=True)


def _keyboard(scene: SceneSpec, arg: str) -> InputDevice:
    return KeyboardDevice(scene.space)


def _script(scene: SceneSpec, arg: str) -> InputDevice:
    if not arg:
        raise DeviceError("script: needs a recording, e.g. --device script:recordings/lhole5.jsonl")
    return ScriptedDevice.from_file(arg, scene)


#: ``--device`` kinds -> factories taking (scene, text after the colon).
DEVICE_KINDS: dict[str, Callable[[SceneSpec, str], InputDevice]] = {
    "auto": _auto,
    "gamepad": _gamepad,
    "keyboard": _keyboard,
    "script": _script,
}


def open_device(spec: str, scene: SceneSpec) -> InputDevice:
    """The device named by a ``--device`` value: auto, gamepad, keyboard or script:FILE.jsonl.

    Raises:
        DeviceError: an unknown kind, no gamepad for ``gamepad``, or an unreadable script.
    """
    kind, _, arg = spec.partition(":")
    factory = DEVICE_KINDS.get(kind)
    if factory is None or (arg and kind != "script"):
        raise DeviceError(f"unknown device {spec!r}; valid: auto, gamepad, keyboard, script:FILE.jsonl")
    return factory(scene, arg)


__all__ = [
    "DEVICE_KINDS",
    "TWIST_DIM",
    "Button",
    "Command",
    "DeviceView",
    "GamepadDevice",
    "InputDevice",
    "KeyboardDevice",
    "ScriptedDevice",
    "Speeds",
    "apply_dead_zone",
    "clamp_twist",
    "config_error",
    "open_device",
]

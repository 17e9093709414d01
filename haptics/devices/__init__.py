"""Input devices of the teleop loop: gamepad, keyboard and the scripted virtual user."""

from __future__ import annotations

from collections.abc import Callable

from haptics.devices.base import TWIST_DIM, Button, Command, DeviceView, InputDevice, Speeds, clamp_twist
from haptics.devices.gamepad import GamepadDevice, apply_dead_zone
from haptics.devices.keyboard import KeyboardDevice
from haptics.devices.pad_map import PAD_MAPS, PadMap
from haptics.devices.scripted import ScriptedDevice, config_error
from sim.errors import DeviceError
from sim.spec import SceneSpec


def _auto(scene: SceneSpec, arg: str, pad_map: PadMap | None) -> InputDevice:
    # The keys drive until a pad is plugged in, at any time of the session.
    return GamepadDevice(scene.space, pad_map=pad_map)


def _gamepad(scene: SceneSpec, arg: str, pad_map: PadMap | None) -> InputDevice:
    return GamepadDevice(scene.space, pad_map=pad_map, require=True)


def _keyboard(scene: SceneSpec, arg: str, pad_map: PadMap | None) -> InputDevice:
    return KeyboardDevice(scene.space)


def _script(scene: SceneSpec, arg: str, pad_map: PadMap | None) -> InputDevice:
    if not arg:
        raise DeviceError("script: needs a recording, e.g. --device script:recordings/lhole5.jsonl")
    return ScriptedDevice.from_file(arg, scene)


#: ``--device`` kinds -> factories taking (scene, text after the colon, raw pad map).
DEVICE_KINDS: dict[str, Callable[[SceneSpec, str, PadMap | None], InputDevice]] = {
    "auto": _auto,
    "gamepad": _gamepad,
    "keyboard": _keyboard,
    "script": _script,
}


def open_device(spec: str, scene: SceneSpec, *, pad_map: PadMap | None = None) -> InputDevice:
    """The device named by a ``--device`` value: auto, gamepad, keyboard or script:FILE.jsonl.

    ``auto`` is the gamepad device without a pad required: the keyboard drives
    until a pad is plugged in, whenever that is. ``gamepad`` needs a pad now.

    Args:
        spec: The ``--device`` value.
        scene: The scene the device drives in.
        pad_map: How pads SDL has no mapping for are read (default `PAD_MAPS` "xinput").

    Raises:
        DeviceError: an unknown kind, no gamepad for ``gamepad``, or an unreadable script.
    """
    kind, _, arg = spec.partition(":")
    factory = DEVICE_KINDS.get(kind)
    if factory is None or (arg and kind != "script"):
        raise DeviceError(f"unknown device {spec!r}; valid: auto, gamepad, keyboard, script:FILE.jsonl")
    return factory(scene, arg, pad_map)


__all__ = [
    "DEVICE_KINDS",
    "TWIST_DIM",
    "Button",
    "Command",
    "DeviceView",
    "GamepadDevice",
    "InputDevice",
    "KeyboardDevice",
    "PAD_MAPS",
    "PadMap",
    "ScriptedDevice",
    "Speeds",
    "apply_dead_zone",
    "clamp_twist",
    "config_error",
    "open_device",
]

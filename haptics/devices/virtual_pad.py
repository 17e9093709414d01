"""A virtual pad in pygame's own SDL: a gamepad without hardware, for tests and demos.

SDL (2.0.14 and later) can attach virtual joysticks
(``SDL_JoystickAttachVirtual``). Loaded through ctypes from the very library
pygame links against, this is the SDL instance pygame reads, so a virtual
pad is a real pad to pygame and to SDL's GameController layer: it appears
with ``JOYDEVICEADDED`` / ``CONTROLLERDEVICEADDED``, its sticks and buttons
come through the event queue on the next pump, and detaching it sends
``JOYDEVICEREMOVED``. Nothing in the device under test is replaced.

A virtual *game controller* (the default) reports its raw numbers in SDL's
standard order (`pad_map.STANDARD`) and SDL maps it as a controller, like the
HIDAPI drivers' DualShock 4, DualSense and Switch Pro pads. A plain virtual
*joystick* (``controller=False``) is a pad SDL has no mapping for, read
through the gamepad's raw fallback; its ``layout`` says which raw numbers
stand for which control.

Example::

    with VirtualPad() as pad:        # after pygame.display.set_mode (events need video)
        pad.move("leftx", 1.0)       # full right, seen at the next event pump
        pad.press("a")
"""

from __future__ import annotations

import ctypes
import glob
import os
from pathlib import Path
from typing import Any

from haptics._pygame import pygame
from haptics.devices.pad_map import AXIS_MAX, STANDARD, TRIGGERS, PadMap
from sim.errors import DeviceError

#: SDL_JoystickType values accepted by SDL_JoystickAttachVirtual.
JOYSTICK_TYPE_UNKNOWN = 0
JOYSTICK_TYPE_GAMECONTROLLER = 1

#: Where pygame's wheels keep their SDL, relative to the ``pygame`` package (Linux, macOS, Windows).
_BUNDLED = ("../pygame.libs/libSDL2-2*.so*", ".dylibs/libSDL2-2*.dylib", "SDL2.dll")


def _loaded_sdl() -> str | None:
    """The SDL2 library this process has mapped (Linux), if any."""
    maps = Path("/proc/self/maps")
    if not maps.exists():
        return None
    for line in maps.read_text().splitlines():
        path = line.split(maxsplit=5)[-1]
        if os.path.basename(path).startswith("libSDL2-2") and ".so" in path:
            return path
    return None


def sdl_library() -> ctypes.CDLL:
    """pygame's SDL2 through ctypes (the same instance pygame uses, since it is already loaded).

    Raises:
        DeviceError: SDL2 cannot be found.
    """
    root = Path(pygame.__file__).parent
    path = _loaded_sdl() or next((p for pat in _BUNDLED for p in sorted(glob.glob(str(root / pat)))), None)
    if path is None:
        raise DeviceError(f"pygame's SDL2 library not found (looked in this process and beside {root})")
    lib = ctypes.CDLL(path)
    lib.SDL_GetError.restype = ctypes.c_char_p
    lib.SDL_JoystickAttachVirtual.argtypes = [ctypes.c_int] * 4
    lib.SDL_JoystickAttachVirtual.restype = ctypes.c_int
    lib.SDL_JoystickDetachVirtual.argtypes = [ctypes.c_int]
    lib.SDL_JoystickOpen.argtypes = [ctypes.c_int]
    lib.SDL_JoystickOpen.restype = ctypes.c_void_p
    lib.SDL_JoystickClose.argtypes = [ctypes.c_void_p]
    lib.SDL_JoystickInstanceID.argtypes = [ctypes.c_void_p]
    lib.SDL_JoystickInstanceID.restype = ctypes.c_int32
    lib.SDL_JoystickGetDeviceInstanceID.argtypes = [ctypes.c_int]
    lib.SDL_JoystickGetDeviceInstanceID.restype = ctypes.c_int32
    lib.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
    lib.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
    return lib


def raw_axis_value(name: str, value: float) -> int:
    """A standard-form ``value`` of axis ``name`` as SDL's raw int16 (a trigger's 0 is -32768)."""
    v = min(1.0, max(-1.0, float(value)))
    if name in TRIGGERS:
        return int(round(-AXIS_MAX - 1 + max(0.0, v) * (2 * AXIS_MAX + 1)))
    return int(round(v * AXIS_MAX))


class VirtualPad:
    """One virtual pad attached to pygame's SDL until `detach` (or the end of a ``with`` block).

    Args:
        controller: Attach a game controller (SDL maps it, standard order);
            False: a plain joystick SDL has no mapping for.
        layout: Raw numbers of the controls `move` and `press` drive
            (a controller's is always `pad_map.STANDARD`).
        axes: Raw axes (default: enough for ``layout``).
        buttons: Raw buttons (default: enough for ``layout``).

    Attributes:
        instance_id: SDL's instance id of the pad (its events carry it).

    Raises:
        DeviceError: SDL refused to attach, or a controller with another layout.
    """

    def __init__(
        self,
        *,
        controller: bool = True,
        layout: PadMap = STANDARD,
        axes: int | None = None,
        buttons: int | None = None,
    ) -> None:
        if controller and layout != STANDARD:
            raise DeviceError(
                "a virtual game controller reports SDL's standard order; pass layout only with controller=False"
            )
        self.layout = layout
        naxes = axes if axes is not None else 1 + max((a.index for a in layout.axes.values()), default=-1)
        nbuttons = buttons if buttons is not None else 1 + max(layout.buttons.values(), default=-1)
        pygame.joystick.init()  # SDL's joystick subsystem must run before a virtual pad can attach
        self._sdl = sdl_library()
        kind = JOYSTICK_TYPE_GAMECONTROLLER if controller else JOYSTICK_TYPE_UNKNOWN
        index = self._sdl.SDL_JoystickAttachVirtual(kind, naxes, nbuttons, 0)
        if index < 0:
            raise DeviceError(f"SDL_JoystickAttachVirtual failed: {self._error()}")
        self._handle: Any = self._sdl.SDL_JoystickOpen(index)
        if not self._handle:
            self._sdl.SDL_JoystickDetachVirtual(index)
            raise DeviceError(f"SDL_JoystickOpen of the virtual pad failed: {self._error()}")
        self.instance_id = int(self._sdl.SDL_JoystickInstanceID(self._handle))

    def _error(self) -> str:
        err: bytes | None = self._sdl.SDL_GetError()
        return (err or b"").decode(errors="replace")

    @property
    def attached(self) -> bool:
        """Whether the pad is still attached."""
        return self._handle is not None

    def _live(self) -> Any:
        if self._handle is None:
            raise DeviceError("the virtual pad was detached")
        return self._handle

    def set_axis(self, index: int, raw: int) -> None:
        """Set raw axis ``index`` to ``raw`` in [-32768, 32767] (seen at the next event pump)."""
        if self._sdl.SDL_JoystickSetVirtualAxis(self._live(), index, raw) != 0:
            raise DeviceError(f"axis {index}: {self._error()}")

    def set_button(self, index: int, pressed: bool) -> None:
        """Press or release raw button ``index`` (seen at the next event pump)."""
        if self._sdl.SDL_JoystickSetVirtualButton(self._live(), index, int(pressed)) != 0:
            raise DeviceError(f"button {index}: {self._error()}")

    def move(self, name: str, value: float) -> None:
        """Move standard axis ``name``: a stick in [-1, 1] (up and left negative), a trigger in [0, 1]."""
        axis = self.layout.axes.get(name)
        if axis is None:
            raise DeviceError(f"this virtual pad has no axis {name!r}; it has {', '.join(self.layout.axes)}")
        raw = raw_axis_value(name, value)
        if axis.inverted:
            raw = -1 - raw if name in TRIGGERS else -raw
        self.set_axis(axis.index, raw)

    def press(self, name: str, pressed: bool = True) -> None:
        """Press (or release) standard button ``name``."""
        button = self.layout.buttons.get(name)
        if button is None:
            raise DeviceError(f"this virtual pad has no button {name!r}; it has {', '.join(self.layout.buttons)}")
        self.set_button(button, pressed)

    def release(self, name: str) -> None:
        """Release standard button ``name``."""
        self.press(name, False)

    def detach(self) -> None:
        """Unplug the pad (``JOYDEVICEREMOVED`` at the next pump); a second call does nothing."""
        if self._handle is None:
            return
        for index in range(pygame.joystick.get_count()):
            if self._sdl.SDL_JoystickGetDeviceInstanceID(index) == self.instance_id:
                self._sdl.SDL_JoystickDetachVirtual(index)
                break
        self._sdl.SDL_JoystickClose(self._handle)
        self._handle = None

    def __enter__(self) -> VirtualPad:
        return self

    def __exit__(self, *exc: object) -> None:
        self.detach()

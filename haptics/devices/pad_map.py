"""SDL's standard controller names, and the raw-joystick map for pads SDL has no mapping for.

SDL's GameController API names every control of a pad it knows (its mapping
database covers XInput pads, DualShock 4, DualSense, Switch Pro, ...):
``leftx``, ``lefty``, ``rightx``, ``righty``, ``lefttrigger``,
``righttrigger`` and buttons ``a``, ``b``, ``x``, ``y``, ``back``, ``guide``,
``start``, ``leftstick``, ``rightstick``, ``leftshoulder``,
``rightshoulder``, ``dpup``, ``dpdown``, ``dpleft``, ``dpright``. The
gamepad's control scheme is written in these names, so every pad drives the
same way whatever raw numbers its driver reports.

A pad SDL does not know is read as a raw joystick through a `PadMap`: raw
axis and button numbers -> standard names. Its text form follows the fields
of an SDL mapping string (``SDL_GAMECONTROLLERCONFIG``): comma-separated
``name:aN`` for an axis (``aN~`` inverted), ``name:bN`` for a button, e.g.
``leftx:a0,lefty:a1,rightx:a3,righty:a4,lefttrigger:a2,righttrigger:a5,a:b0,b:b1``,
or a preset name: ``xinput`` (the default, the Linux xpad / XInput order:
right stick on axes 3/4, triggers on 2/5, Back/Start on buttons 6/7) or
``standard`` (SDL's own order, as the HIDAPI drivers report: axes LX LY RX
RY LT RT, buttons A B X Y Back Guide Start LStick RStick L1 R1 ...).

Values in standard form: sticks in [-1, 1] (up and left negative, as SDL
reports them), triggers in [0, 1] (0 at rest). A raw trigger axis rests at
-1 and reads (v + 1) / 2.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from haptics._pygame import pygame
from sim.errors import DeviceError

#: SDL_GameControllerAxis numbers (pygame.CONTROLLER_AXIS_*) -> standard axis names.
CONTROLLER_AXES: dict[int, str] = {
    pygame.CONTROLLER_AXIS_LEFTX: "leftx",
    pygame.CONTROLLER_AXIS_LEFTY: "lefty",
    pygame.CONTROLLER_AXIS_RIGHTX: "rightx",
    pygame.CONTROLLER_AXIS_RIGHTY: "righty",
    pygame.CONTROLLER_AXIS_TRIGGERLEFT: "lefttrigger",
    pygame.CONTROLLER_AXIS_TRIGGERRIGHT: "righttrigger",
}

#: SDL_GameControllerButton numbers (pygame.CONTROLLER_BUTTON_*) -> standard button names.
CONTROLLER_BUTTONS: dict[int, str] = {
    pygame.CONTROLLER_BUTTON_A: "a",
    pygame.CONTROLLER_BUTTON_B: "b",
    pygame.CONTROLLER_BUTTON_X: "x",
    pygame.CONTROLLER_BUTTON_Y: "y",
    pygame.CONTROLLER_BUTTON_BACK: "back",
    pygame.CONTROLLER_BUTTON_GUIDE: "guide",
    pygame.CONTROLLER_BUTTON_START: "start",
    pygame.CONTROLLER_BUTTON_LEFTSTICK: "leftstick",
    pygame.CONTROLLER_BUTTON_RIGHTSTICK: "rightstick",
    pygame.CONTROLLER_BUTTON_LEFTSHOULDER: "leftshoulder",
    pygame.CONTROLLER_BUTTON_RIGHTSHOULDER: "rightshoulder",
    pygame.CONTROLLER_BUTTON_DPAD_UP: "dpup",
    pygame.CONTROLLER_BUTTON_DPAD_DOWN: "dpdown",
    pygame.CONTROLLER_BUTTON_DPAD_LEFT: "dpleft",
    pygame.CONTROLLER_BUTTON_DPAD_RIGHT: "dpright",
}

#: The axes that rest at one end (read in [0, 1]); the others are centred sticks.
TRIGGERS = frozenset({"lefttrigger", "righttrigger"})

#: Full deflection of an SDL axis as an integer (SDL_JOYSTICK_AXIS_MAX).
AXIS_MAX = 32767


@dataclass(frozen=True)
class RawAxis:
    """One raw joystick axis behind a standard axis.

    Attributes:
        index: The raw axis number (pygame's ``JOYAXISMOTION.axis``).
        inverted: Read the axis negated (``aN~`` in the text form).
    """

    index: int
    inverted: bool = False


@dataclass(frozen=True)
class PadMap:
    """Raw joystick numbers of a pad SDL has no mapping for, by standard name.

    Attributes:
        axes: Standard axis name -> raw axis; names left out are not read.
        buttons: Standard button name -> raw button number; names left out are not read.
    """

    axes: Mapping[str, RawAxis] = field(default_factory=dict)
    buttons: Mapping[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _check_names("axis", self.axes, CONTROLLER_AXES.values())
        _check_names("button", self.buttons, CONTROLLER_BUTTONS.values())
        _check_unique("axis", {name: a.index for name, a in self.axes.items()})
        _check_unique("button", dict(self.buttons))

    @classmethod
    def parse(cls, text: str) -> PadMap:
        """A map from a preset name (`PAD_MAPS`) or SDL mapping-string fields (``leftx:a0,a:b0,...``).

        Raises:
            DeviceError: an unknown preset or name, a malformed field, or a raw number bound twice.
        """
        text = text.strip()
        if text in PAD_MAPS:
            return PAD_MAPS[text]
        axes: dict[str, RawAxis] = {}
        buttons: dict[str, int] = {}
        for item in (part.strip() for part in text.split(",")):
            if not item:
                continue
            name, sep, raw = item.partition(":")
            inverted = raw.endswith("~")
            number = raw[1:-1] if inverted else raw[1:]
            if not sep or raw[:1] not in ("a", "b") or not number.isdigit() or (inverted and raw[0] != "a"):
                raise DeviceError(
                    f"pad map field {item!r}: expected NAME:aN (axis, aN~ inverted) or NAME:bN (button); "
                    f"or a preset: {', '.join(PAD_MAPS)}"
                )
            if raw[0] == "a":
                axes[name] = RawAxis(int(number), inverted)
            else:
                buttons[name] = int(number)
        return cls(axes=axes, buttons=buttons)

    def text(self) -> str:
        """This map in the form `parse` reads."""
        axes = [f"{n}:a{a.index}{'~' if a.inverted else ''}" for n, a in self.axes.items()]
        return ",".join(axes + [f"{n}:b{b}" for n, b in self.buttons.items()])

    def axis_names(self) -> dict[int, tuple[str, bool]]:
        """Raw axis number -> (standard name, inverted)."""
        return {a.index: (name, a.inverted) for name, a in self.axes.items()}

    def button_names(self) -> dict[int, str]:
        """Raw button number -> standard name."""
        return {b: name for name, b in self.buttons.items()}


def _check_names(kind: str, given: Mapping[str, object], valid: Iterable[str]) -> None:
    names = list(valid)
    bad = sorted(set(given) - set(names))
    if bad:
        raise DeviceError(f"pad map: unknown {kind} name(s) {', '.join(bad)}; valid: {', '.join(names)}")


def _check_unique(kind: str, numbers: dict[str, int]) -> None:
    seen: dict[int, str] = {}
    for name, n in numbers.items():
        if n < 0:
            raise DeviceError(f"pad map: {kind} {name} has raw number {n}; must be >= 0")
        if n in seen:
            raise DeviceError(f"pad map: raw {kind} {n} is bound twice ({seen[n]}, {name})")
        seen[n] = name


def _ordered(names: tuple[str, ...]) -> dict[str, int]:
    """Names -> their positions."""
    return {name: i for i, name in enumerate(names)}


#: XInput's order, as Linux's xpad driver reports an Xbox pad.
XINPUT = PadMap(
    axes={
        name: RawAxis(i)
        for name, i in _ordered(("leftx", "lefty", "lefttrigger", "rightx", "righty", "righttrigger")).items()
    },
    buttons=_ordered(
        ("a", "b", "x", "y", "leftshoulder", "rightshoulder", "back", "start", "guide", "leftstick", "rightstick")
    ),
)

#: SDL's own order (the virtual pad's and the HIDAPI drivers' raw numbers).
STANDARD = PadMap(
    axes={name: RawAxis(i) for i, name in sorted(CONTROLLER_AXES.items())},
    buttons={name: i for i, name in sorted(CONTROLLER_BUTTONS.items())},
)

#: Preset names for `PadMap.parse` (and ``--pad-map``).
PAD_MAPS: dict[str, PadMap] = {"xinput": XINPUT, "standard": STANDARD}

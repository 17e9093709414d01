"""Live haptic teleop: input devices, the physics proxy, force cues, capture and the pygame window.

Uses `sim` only (never `planner`); `run_session` is the one entry point.
"""

from haptics.capture import Capture, CaptureRates
from haptics.devices import (
    Button,
    Command,
    DeviceView,
    GamepadDevice,
    InputDevice,
    KeyboardDevice,
    ScriptedDevice,
    Speeds,
    open_device,
)
from haptics.proxy import PhysicsProxy, ProxyParams, ProxyState, penetration_limit
from haptics.session import SessionResult, run_session
from haptics.window import FORCE_COLOR, Frame, TopView

__all__ = [
    "FORCE_COLOR",
    "Button",
    "Capture",
    "CaptureRates",
    "Command",
    "DeviceView",
    "Frame",
    "GamepadDevice",
    "InputDevice",
    "KeyboardDevice",
    "PhysicsProxy",
    "ProxyParams",
    "ProxyState",
    "ScriptedDevice",
    "SessionResult",
    "Speeds",
    "TopView",
    "open_device",
    "penetration_limit",
    "run_session",
]

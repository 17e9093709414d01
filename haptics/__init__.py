"""Live haptic teleop: input devices, the physics proxy, force cues, capture and the pygame window.

Uses `sim` only (never `planner`); `run_session` is the one entry point.
"""

from haptics.capture import Capture, CaptureRates
from haptics.colors import FORCE_COLOR, NEAREST_COLOR
from haptics.devices import (
    Button,
    Command,
    DeviceView,
    GamepadDevice,
    InputDevice,
    KeyboardDevice,
    PadMap,
    ScriptedDevice,
    Speeds,
    open_device,
)
from haptics.hud import Frame
from haptics.overlay import OverlayContact, PlanOverlay
from haptics.proxy import PhysicsProxy, ProxyParams, ProxyState, penetration_limit
from haptics.screens import Choice, animate_path, choose_after_failure
from haptics.session import SessionResult, StopSignals, run_session
from haptics.window import TopView

__all__ = [
    "FORCE_COLOR",
    "NEAREST_COLOR",
    "Button",
    "Capture",
    "CaptureRates",
    "Choice",
    "Command",
    "DeviceView",
    "Frame",
    "GamepadDevice",
    "InputDevice",
    "KeyboardDevice",
    "OverlayContact",
    "PadMap",
    "PhysicsProxy",
    "PlanOverlay",
    "ProxyParams",
    "ProxyState",
    "ScriptedDevice",
    "SessionResult",
    "Speeds",
    "StopSignals",
    "TopView",
    "animate_path",
    "choose_after_failure",
    "open_device",
    "penetration_limit",
    "run_session",
]

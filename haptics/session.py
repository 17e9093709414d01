"""The teleop loop: device -> ghost -> physics proxy -> capture -> window, one frame at a time.

Each frame: pygame events go to the device, the device is polled for a
twist and buttons, the buttons are dispatched, the proxy takes
``physics_hz / fps`` physics steps, the capture is offered every step's
state, the pad rumbles with the force, and the window is drawn. Headless
(SDL's dummy driver) the loop runs as fast as it can; ``realtime`` paces it
to the wall clock. A scripted device drives this very loop.
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from haptics._pygame import pygame
from haptics.capture import Capture, CaptureRates
from haptics.devices.base import Button, DeviceView, InputDevice
from haptics.hud import Frame
from haptics.proxy import PhysicsProxy, ProxyParams, ProxyState
from haptics.window import TopView
from sim.errors import ParameterError, RecordingError
from sim.recording import Sample
from sim.space import ConfigLike
from sim.world import World

#: Factor applied to the max penetration by one RAISE_MAX / LOWER_MAX press.
MAX_STEP = 1.25


@dataclass(frozen=True)
class SessionResult:
    """What a teleop session did.

    Attributes:
        recording: Path of the last take written, or None if nothing was recorded.
        recordings: Every take written, in order.
        samples: Samples written over all takes.
        physics_hz: Physics steps per wall-clock second achieved.
        fps: Frames drawn per wall-clock second achieved.
        max_penetration_seen: Deepest penetration of the part during the session [scene units].
        max_penetration: The user's limit when the session ended [scene units].
        steps: Physics steps taken.
        frames: Frames drawn (with ``draw_every`` > 1, fewer than the loop's frames).
        sim_seconds: Simulated session time [s].
        wall_seconds: Wall-clock time of the loop [s].
        blocked_steps: Steps the relaxed rules undid (too deep, or two obstacles).
        ended_by: Why the loop stopped: "quit", "window closed", "max_seconds", or
            "SIGINT" / "SIGTERM" (a `StopSignals` caught one).
    """

    recording: str | None
    recordings: tuple[str, ...]
    samples: int
    physics_hz: float
    fps: float
    max_penetration_seen: float
    max_penetration: float
    steps: int
    frames: int
    sim_seconds: float
    wall_seconds: float
    blocked_steps: int
    ended_by: str


class StopSignals:
    """SIGINT and SIGTERM turned into a stop flag the teleop loop checks every frame.

    As a context manager it installs its handlers on entry (in the main thread
    only; elsewhere it stays inert) and puts the previous ones back on exit.
    A caught signal ends the session at the end of the frame: the recording
    is closed with the latest state as its last sample, then the caller
    exits (``passage teleop``: 128 + the signal number, 130 or 143). A second
    signal raises KeyboardInterrupt, for a screen that does not check the
    flag (the ``finally`` blocks still close what is open).

    Attributes:
        signum: The signal caught, or None.
    """

    #: The signals caught.
    SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[signal.Signals, object] = {}

    def _handle(self, signum: int, frame: object) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt(signal.Signals(signum).name)
        self.signum = signum

    @property
    def name(self) -> str | None:
        """The caught signal's name ("SIGINT", "SIGTERM"), or None."""
        return None if self.signum is None else signal.Signals(self.signum).name

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, h in self._previous.items():
            signal.signal(s, h)  # type: ignore[arg-type]
        self._previous.clear()


#: Called after each drawn frame with the frame and the window (tests post events and take screenshots).
FrameHook = Callable[[Frame, TopView], None]
#: Called with each captured sample and the commanded (ghost) configuration at that moment.
SampleHook = Callable[[Sample, np.ndarray], None]


class _Loop:
    """The state of one running session (see `run_session`)."""

    def __init__(
        self,
        world: World,
        device: InputDevice,
        proxy: PhysicsProxy,
        capture: Capture,
        view: TopView,
        start: np.ndarray,
    ) -> None:
        self.world = world
        self.device = device
        self.proxy = proxy
        self.capture = capture
        self.view = view
        self.start = start
        self.t = 0.0
        self.ended_by: str | None = None
        self.message: str | None = None

    def _record(self) -> None:
        if self.device.records_everything:
            return  # a script is recorded whole
        if self.capture.recording:
            self.capture.stop(self.t)
            self.message = f"saved {self.capture.paths[-1]}"
        else:
            path = self.capture.start(self.t, self.proxy.state, self.proxy.max_penetration)
            self.message = f"recording to {path}"

    def _reset(self) -> None:
        self.proxy.reset(self.start)

    def _quit(self) -> None:
        self.ended_by = "quit"

    def _raise(self) -> None:
        self.proxy.adjust_max_penetration(MAX_STEP)

    def _lower(self) -> None:
        self.proxy.adjust_max_penetration(1.0 / MAX_STEP)

    def press(self, button: Button) -> None:
        """Run the action of one button."""
        BUTTON_HANDLERS[button](self)

    def pump(self) -> None:
        """Hand every pending pygame event to the device; a closed window quits."""
        for event in pygame.event.get():
            if event.type == pygame.QUIT:
                self.ended_by = "window closed"
            self.device.handle_event(event)


#: Buttons -> session actions.
BUTTON_HANDLERS: dict[Button, Callable[[_Loop], None]] = {
    Button.RECORD: _Loop._record,
    Button.RESET: _Loop._reset,
    Button.QUIT: _Loop._quit,
    Button.RAISE_MAX: _Loop._raise,
    Button.LOWER_MAX: _Loop._lower,
}


def run_session(
    world: World,
    device: InputDevice,
    *,
    max_penetration: float,
    out: str | os.PathLike[str],
    headless: bool = True,
    realtime: bool = False,
    max_seconds: float | None = None,
    fps: float = 60.0,
    draw_every: int = 1,
    proxy_params: ProxyParams | None = None,
    rates: CaptureRates | None = None,
    view: TopView | None = None,
    on_frame: FrameHook | None = None,
    on_sample: SampleHook | None = None,
    start: ConfigLike | None = None,
    auto_record: bool = False,
    stop: StopSignals | None = None,
) -> SessionResult:
    """Run one teleop session until the device quits, the window closes, or ``max_seconds``.

    Args:
        world: The world to teleoperate in; its part becomes the physics proxy.
        device: What drives the ghost (gamepad, keyboard, scripted virtual user).
        max_penetration: The user's initial max penetration [scene units].
        out: Path of the first recording take (must not exist).
        headless: Use SDL's dummy video driver (ignored when ``view`` is given).
        realtime: Pace the loop to the wall clock (else as fast as possible).
        max_seconds: Stop after this much simulated time [s] (None: no limit).
        fps: Frame rate [Hz]; the physics takes ``physics_hz / fps`` steps per frame.
        draw_every: Draw one frame in this many; the device is still polled
            and the physics stepped every frame, so the take is the same. A
            headless virtual take, which nobody watches, draws fewer.
        proxy_params: Physics settings of the proxy.
        rates: Capture rates in free space and in contact.
        view: A window to draw in (kept open); default a new one, closed at the end.
        on_frame: Called after each frame drawn with the frame and the window.
        on_sample: Called with each captured sample and the ghost's configuration
            (e.g. ``RerunLogger.log_capture_sample`` for a live timeline).
        start: Where part and ghost start, and where a reset puts them (None: the
            device's start, else the scene's). A re-recorded take starts at the
            last good seed of a failed plan.
        auto_record: Open the first take on the first frame (a re-recorded take
            must start exactly at ``start``); the device may still stop it.
        stop: Ends the session cleanly (take closed) once it has caught SIGINT or SIGTERM.

    Returns:
        The takes written and the rates achieved.

    Raises:
        ParameterError: bad fps, draw_every, max_seconds or max penetration.
        RecordingError: ``out`` exists.
        DeviceError: no window could be opened.
    """
    if not (math.isfinite(fps) and fps > 0):
        raise ParameterError(f"fps must be > 0, got {fps}")
    if draw_every < 1:
        raise ParameterError(f"draw_every must be >= 1, got {draw_every}")
    if max_seconds is not None and not max_seconds > 0:
        raise ParameterError(f"max_seconds must be > 0, got {max_seconds}")
    params = proxy_params or ProxyParams()
    if Path(out).exists():
        raise RecordingError(f"{out}: exists; choose another --out or remove it")
    if start is None:
        start = device.start_config()
    start_q = world.normalize(start if start is not None else world.scene.start)
    device.set_part_radius(world.part_radius)
    own_view = view is None
    window = view if view is not None else TopView(world.scene, headless=headless)
    proxy = PhysicsProxy(world, max_penetration=max_penetration, params=params, start=start_q)
    sample_hook = None if on_sample is None else (lambda s: on_sample(s, proxy.commanded.copy()))
    capture = Capture(world.scene, out, device=device.name, rates=rates, on_sample=sample_hook)
    loop = _Loop(world, device, proxy, capture, window, start_q)
    substeps = max(1, int(round(params.physics_hz / fps)))
    h = proxy.h
    steps = frames = blocked = ticks = 0
    max_seen = 0.0
    last_rumble = 0.0
    state: ProxyState = proxy.state
    wall0 = time.perf_counter()
    try:
        if device.records_everything or auto_record:
            capture.start(0.0, state, proxy.max_penetration)
        while loop.ended_by is None:
            if stop is not None and stop.name is not None:
                loop.ended_by = stop.name
                break
            loop.pump()
            command = device.poll(
                DeviceView(
                    t=loop.t, dt=substeps * h, commanded=proxy.commanded, actual=state.q, in_contact=state.in_contact
                )
            )
            for button in sorted(command.buttons, key=lambda b: b.value):
                loop.press(button)
            if loop.ended_by is not None:
                break
            twist = np.asarray(command.twist, dtype=np.float64)
            for _ in range(substeps):
                state = proxy.step(twist)
                loop.t += h
                steps += 1
                blocked += state.blocked
                max_seen = max(max_seen, state.penetration)
                capture.offer(loop.t, state)
            strength = min(1.0, state.force_norm / params.max_force)
            if strength > 0.0 or last_rumble > 0.0:
                device.rumble(strength)
            last_rumble = strength
            ticks += 1
            if (ticks - 1) % draw_every == 0:  # the device and the physics ran; draw this one
                wall = time.perf_counter() - wall0
                frame = Frame(
                    state=state,
                    max_penetration=proxy.max_penetration,
                    max_force=params.max_force,
                    recording=capture.recording,
                    samples=capture.take_samples,
                    takes=len(capture.paths),
                    help=device.help,
                    status=device.status,
                    t=loop.t,
                    physics_hz=steps / wall if wall > 0 else 0.0,
                    fps=frames / wall if wall > 0 else 0.0,
                    message=loop.message,
                    mode=device.mode,
                )
                window.draw(frame)
                frames += 1
                if on_frame is not None:
                    on_frame(frame, window)
            if max_seconds is not None and loop.t >= max_seconds - 1e-9:
                loop.ended_by = "max_seconds"
            if realtime:
                lag = wall0 + loop.t - time.perf_counter()
                if lag > 0:
                    time.sleep(lag)
    finally:
        capture.close(loop.t)
        if last_rumble > 0.0:
            device.rumble(0.0)
        proxy.close()
        if own_view:
            window.close()
    wall = max(time.perf_counter() - wall0, 1e-9)
    paths = tuple(str(p) for p in capture.paths)
    return SessionResult(
        recording=paths[-1] if paths else None,
        recordings=paths,
        samples=capture.samples,
        physics_hz=steps / wall,
        fps=frames / wall,
        max_penetration_seen=max_seen,
        max_penetration=proxy.max_penetration,
        steps=steps,
        frames=frames,
        sim_seconds=loop.t,
        wall_seconds=wall,
        blocked_steps=blocked,
        ended_by=loop.ended_by or "quit",
    )

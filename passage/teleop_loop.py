"""The teleop loop: the live session in a pygame window, the pipeline on the capture, and re-planning.

The pipeline runs in a separate process (spawned, with its own World): OMPL
holds the GIL while solving, and the window must stay live meanwhile; it
streams its progress back on a queue. After a failure the window shows the
nearest pair and the interference, and the user re-records from the last
good seed; only that take is planned and spliced after the connected prefix
(`passage.replan`, the paper's Fig. 2). ``passage teleop`` (`passage.teleop`)
checks the command line and runs `teleop_loop`.
"""

from __future__ import annotations

import importlib.util
import multiprocessing as mp
import os
import queue as _queue
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from sim import SceneSpec, World
from sim.recording import Sample

if TYPE_CHECKING:
    from haptics import InputDevice, SessionResult, StopSignals, TopView
    from haptics.screens import ScreenHook
    from haptics.session import FrameHook
    from passage.replan import PlanJob, PlanOutcome, Prefix, Progress
    from planner.pipeline import PipelineParams


#: Progress events the planning screen lists.
PROGRESS_LINES = 12


def plan_outputs(recording: str | os.PathLike[str]) -> tuple[Path, Path]:
    """The report and ``.rrd`` written beside a recording: ``STEM.report.json``, ``STEM.rrd``."""
    r = Path(recording)
    return r.with_name(f"{r.stem}.report.json"), r.with_name(f"{r.stem}.rrd")


class CaptureLogger(Protocol):
    """What the live teleop logging needs (`review.logger.RerunLogger` is one)."""

    def log_capture_sample(self, sample: Sample, *, commanded: Sequence[float] | None = None) -> None:
        """One captured sample on the ``capture_time`` timeline."""

    def log_text(self, text: str, level: str = "INFO") -> None:
        """A line for the text log."""


class LiveCapture:
    """The session's ``on_sample`` hook streaming samples to a logger; takes follow each other in time.

    Each take's samples restart at t = 0; later sessions are shifted by the
    session time before them, so re-recorded takes come after the first on
    one ``capture_time`` timeline.
    """

    def __init__(self, logger: CaptureLogger) -> None:
        self.logger = logger
        self.offset = 0.0
        self.samples = 0

    def __call__(self, sample: Sample, commanded: Any) -> None:
        """Log ``sample`` (shifted by `offset`) with the ghost's configuration."""
        shifted = sample if self.offset == 0.0 else replace(sample, t=round(sample.t + self.offset, 6))
        self.logger.log_capture_sample(shifted, commanded=[float(v) for v in commanded])
        self.samples += 1

    def session_ended(self, sim_seconds: float) -> None:
        """Shift the next session's samples after this one's ``sim_seconds`` [s]."""
        self.offset += sim_seconds


def progress_lines(job: PlanJob, latest: Progress | None, history: Sequence[Progress], elapsed: float) -> list[str]:
    """The planning screen: which take, what runs now and for how long, the time, and the last events."""
    take = job.prefix.takes + 1
    where = "from the start" if not job.prefix.takes else f"from seed {job.prefix.segments}"
    if latest is None:
        now = "now: starting the planning process"
    else:
        since = max(0.0, elapsed - latest.t)
        now = f"now: {latest.running or latest.stage}, for {since:.1f} s"
    lines = [
        f"planning take {take} ({where}): {job.recording}",
        now,
        f"{elapsed:.1f} s in all (the pipeline runs in its own process)   Esc cancels",
        "",
    ]
    lines += [f"{p.t:6.2f} s  {p.text}" for p in history[-PROGRESS_LINES:]]
    return lines


def run_planning(
    job: PlanJob,
    *,
    view: TopView | None,
    on_progress: Callable[[Progress], None] | None = None,
    timeout: float | None = None,
    stop: StopSignals | None = None,
) -> PlanOutcome:
    """Run `passage.replan.plan_worker` on ``job`` in a spawned process, showing its progress in ``view``.

    Args:
        job: The take to plan after its prefix.
        view: The window kept live meanwhile (None: no window).
        on_progress: Called with each progress event from the planning process.
        timeout: Give up after this long [s] (None: no limit).
        stop: Cancel (the planning process is terminated) once it has caught SIGINT or SIGTERM.

    Returns:
        The outcome: "ok", "no_path", "error", or "cancelled" (Esc or the
        window closed while planning).
    """
    from haptics._pygame import pygame
    from passage.replan import PlanOutcome, plan_worker

    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    proc = ctx.Process(target=plan_worker, args=(job, results), daemon=True)
    proc.start()
    t0 = time.perf_counter()
    outcome: PlanOutcome | None = None
    history: list[Progress] = []
    try:
        while outcome is None:
            try:
                kind, item = results.get(timeout=1.0 / 30.0)
                while True:
                    if kind == "done":
                        outcome = item
                        break
                    history.append(item)
                    if on_progress is not None:
                        on_progress(item)
                    kind, item = results.get_nowait()
            except _queue.Empty:
                pass
            if outcome is not None:
                break
            if not proc.is_alive() and results.empty():
                outcome = PlanOutcome(
                    "error", f"the planning process ended without a result (exit code {proc.exitcode})"
                )
                break
            elapsed = time.perf_counter() - t0
            if stop is not None and stop.name is not None:
                outcome = PlanOutcome("cancelled", f"planning stopped by {stop.name}")
                break
            if timeout is not None and elapsed > timeout:
                outcome = PlanOutcome("cancelled", f"planning gave up after {timeout:g} s")
                break
            if view is not None:
                for event in pygame.event.get():
                    quits = event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE)
                    if quits:
                        outcome = PlanOutcome("cancelled", "planning cancelled")
                view.show_message(progress_lines(job, history[-1] if history else None, history, elapsed))
    finally:
        if proc.is_alive() and outcome is not None and outcome.status == "cancelled":
            proc.terminate()
        proc.join(timeout=30.0)
        if proc.is_alive():
            proc.kill()
            proc.join()
    return outcome


@dataclass(frozen=True)
class TeleopOutcome:
    """What a teleop session with its re-planning loop did.

    Attributes:
        status: "ok" (a verified path), "no_path", "error", "cancelled",
            "interrupted" (SIGINT / SIGTERM during the session), or "recorded"
            (capture only, or nothing recorded).
        message: One line about the end.
        sessions: Each teleop session (the first take, then every re-recorded one).
        takes: The takes planned, in order.
        report: The last report written (it covers the whole spliced plan), or None.
        plan: The last planning outcome, or None.
    """

    status: str
    message: str
    sessions: tuple[SessionResult, ...]
    takes: tuple[str, ...] = ()
    report: str | None = None
    plan: PlanOutcome | None = None


def next_take_path(out: Path, taken: Sequence[str]) -> Path:
    """A free path for a re-recorded take beside ``out``: ``STEM-K.jsonl`` whose plan outputs are free too."""
    from haptics.capture import take_path

    k = 2
    while True:
        path = take_path(out, k)
        if str(path) not in taken and not path.exists() and not any(p.exists() for p in plan_outputs(path)):
            return path
        k += 1


def teleop_loop(
    scene: SceneSpec,
    device: InputDevice,
    view: TopView,
    *,
    out: Path,
    max_penetration: float,
    plan: bool = True,
    seed: int | None = None,
    params: PipelineParams | None = None,
    realtime: bool = False,
    pace_screens: bool = False,
    max_seconds: float | None = None,
    next_device: Callable[[Prefix], InputDevice] | None = None,
    choice_frames: int | None = None,
    animation_passes: int | None = None,
    live: LiveCapture | None = None,
    on_frame: FrameHook | None = None,
    on_screen: ScreenHook | None = None,
    on_progress: Callable[[Progress], None] | None = None,
    say: Callable[[str], None] = print,
    stop: StopSignals | None = None,
) -> TeleopOutcome:
    """The live session and the paper's Fig. 2 re-planning loop, until a path is found or the user stops.

    Capture a take; plan it in its own process, the window showing the
    progress; on success animate the part along the final path; on failure
    show the nearest pair, the interference and the suggestion, and on the
    user's word re-record from the last good seed (the part is put there and
    the take starts at once), plan only that take to the goal and splice it
    after the connected prefix.

    Args:
        scene: The scene.
        device: The input device of the first take (kept for the next ones unless ``next_device``).
        view: The window (kept open; the caller closes it).
        out: The first take's recording.
        max_penetration: The user's initial max penetration [scene units].
        plan: Plan the takes (else capture only).
        seed: The pipeline's seed.
        params: Pipeline parameters.
        realtime: Pace the session and the screens to the wall clock.
        pace_screens: Pace the failure and success screens to the wall clock even
            without ``realtime`` (a window someone reads: ``choice_frames`` then last
            their frames at 30 fps).
        max_seconds: Session time limit of each take [s].
        next_device: Makes the device of a re-recorded take from the prefix (virtual users in tests).
        choice_frames: Frames the failure screen waits for a choice (None: until one).
        animation_passes: Passes of the success animation (None: until the user quits).
        live: Streams captured samples to a live log.
        on_frame: Called after each teleop frame.
        on_screen: Called after each frame of the failure and success screens.
        on_progress: Called with each progress event of the planning.
        say: Receives the lines to print.
        stop: SIGINT / SIGTERM caught here end the session with its take closed,
            and nothing is planned (status "interrupted").
    """
    from haptics import Choice, animate_path, choose_after_failure, run_session
    from passage.replan import PlanJob, Prefix, overlay_of

    sessions: list[SessionResult] = []
    takes: list[str] = []
    prefix = Prefix.at(scene.start)
    take_out = out
    start: tuple[float, ...] | None = None
    outcome: PlanOutcome | None = None
    own: list[InputDevice] = []
    try:
        with World(scene.for_feel()) as world:  # the proxy moves the part's coarse pieces; plans use the scene's
            while True:
                result = run_session(
                    world,
                    device,
                    max_penetration=max_penetration,
                    out=take_out,
                    realtime=realtime,
                    max_seconds=max_seconds,
                    view=view,
                    on_frame=on_frame,
                    on_sample=live,
                    start=start,
                    auto_record=start is not None,
                    stop=stop,
                )
                sessions.append(result)
                if live is not None:
                    live.session_ended(result.sim_seconds)
                say(
                    f"teleop: {result.samples} samples in {len(result.recordings)} take(s), "
                    f"{result.sim_seconds:.2f} s session time; physics {result.physics_hz:.0f} Hz, {result.fps:.0f} fps; "
                    f"max penetration {result.max_penetration_seen:.3f} (limit {result.max_penetration:.3g})"
                )
                for take in result.recordings:
                    say(f"recording: {take}")
                if stop is not None and stop.name is not None:
                    msg = f"stopped by {stop.name}; the recording is closed, nothing planned"
                    return TeleopOutcome("interrupted", msg, tuple(sessions), tuple(takes), None, outcome)
                if result.recording is None:
                    msg = "nothing was recorded (press Space or the pad's A to record)"
                    return TeleopOutcome("recorded", msg, tuple(sessions), tuple(takes), None, outcome)
                if not plan:
                    return TeleopOutcome("recorded", "captured", tuple(sessions), tuple(takes), None, outcome)
                report, rrd = plan_outputs(result.recording)
                rrd_arg = str(rrd) if importlib.util.find_spec("review.logger") is not None else None
                job = PlanJob(result.recording, str(report), rrd_arg, prefix, seed=seed, params=params)
                takes.append(result.recording)
                outcome = run_planning(job, view=view, on_progress=on_progress, stop=stop)
                say(f"plan: {outcome.message}")
                if outcome.status == "ok" and outcome.report is not None:
                    view.overlay = None
                    animate_path(
                        view,
                        device,
                        outcome.report.path,
                        radius=world.part_radius,
                        title=outcome.message,
                        passes=animation_passes,
                        realtime=realtime or pace_screens,
                        on_frame=on_screen,
                    )
                    return TeleopOutcome("ok", outcome.message, tuple(sessions), tuple(takes), str(report), outcome)
                failure = outcome.report.failure if outcome.report is not None else None
                if outcome.status != "no_path" or failure is None or outcome.prefix is None:
                    rep = str(report) if outcome.report is not None else None
                    return TeleopOutcome(outcome.status, outcome.message, tuple(sessions), tuple(takes), rep, outcome)
                overlay = overlay_of(failure, outcome.prefix)
                choice = choose_after_failure(
                    view,
                    device,
                    overlay,
                    max_frames=choice_frames,
                    realtime=realtime or pace_screens,
                    on_frame=on_screen,
                )
                if choice is not Choice.REPLAN:
                    return TeleopOutcome(
                        "no_path", outcome.message, tuple(sessions), tuple(takes), str(report), outcome
                    )
                prefix = outcome.prefix
                start = prefix.seed
                view.overlay = overlay  # the failure stays in view while the user re-records
                if next_device is not None:
                    device = next_device(prefix)
                    own.append(device)
                take_out = next_take_path(out, takes)
                say(f"re-recording from seed {prefix.segments} ({len(prefix.path)} configurations kept) -> {take_out}")
                if live is not None:
                    live.logger.log_text(f"re-recording from seed {prefix.segments}")
    finally:
        view.overlay = None
        for d in own:
            d.close()

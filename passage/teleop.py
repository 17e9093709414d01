"""``passage teleop``: drive the part live in a window, then plan from what was recorded.

Every input is checked before anything is opened or written; the session
and its re-planning run in `passage.teleop_loop`.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import importlib.util
import sys
from pathlib import Path
from typing import Any

from passage.teleop_loop import LiveCapture, plan_outputs, teleop_loop
from sim import ParameterError, PassageError, SceneSpec, load_scene, parse_params
from sim.errors import RecordingError, finite_number
from sim.recording import load_recording

EXIT_OK, EXIT_NO_PATH, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
#: Modules the planning after a capture needs.
PIPELINE_MODULES = ("planner.pipeline", "passage.run", "passage.replan")
#: Frames a virtual user's failure screen stays up headless (nobody is there to choose).
SCRIPT_CHOICE_FRAMES = 45
#: Frames it stays up in a window, paced at 30 fps: 12 s, time to read the suggestion.
SCRIPT_READ_FRAMES = 360


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``teleop`` subcommand to ``subparsers`` (from ``add_subparsers``); returns its parser."""
    help_ = "drive the part yourself in a window (gamepad or keyboard), then plan from what you recorded"
    p: argparse.ArgumentParser = subparsers.add_parser(
        "teleop",
        help=help_,
        description=help_ + ". Space (pad A) records, Esc ends the session; the plan's report and .rrd "
        "go beside the recording.",
    )
    p.add_argument(
        "--scene", default=None, help="built-in scene (lhole, lhole3d) or a scene file (default lhole, or the script's)"
    )
    p.add_argument("--param", action="append", metavar="K=V", help="scene parameter, e.g. radius=5")
    p.add_argument(
        "--device",
        default="auto",
        help="auto (a pad if one is connected), gamepad, keyboard, or script:FILE.jsonl (a virtual user replaying a recording)",
    )
    p.add_argument(
        "--pad-map",
        default=None,
        metavar="MAP",
        help="raw numbers of a pad SDL has no mapping for: xinput (default), standard, "
        "or SDL mapping fields like leftx:a0,lefty:a1,rightx:a3,a:b0 (aN~ inverts)",
    )
    p.add_argument("--max-penetration", default=None, help="the user's max penetration [scene units] (default 1.0)")
    p.add_argument("--out", default=None, help="recording to write (default runs/teleop/teleop-TIME.jsonl)")
    p.add_argument(
        "--headless", action="store_true", help="no window (SDL's dummy video driver); runs as fast as it can"
    )
    p.add_argument("--realtime", action="store_true", help="pace the loop to the wall clock")
    p.add_argument("--no-plan", action="store_true", help="only record; do not plan")
    p.add_argument("--max-seconds", default=None, help="stop after this much session time [s]")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the pipeline, for a repeatable plan (default: one drawn and printed)",
    )
    p.add_argument(
        "--rrd",
        default=None,
        help="stream the capture live to this Rerun recording (the plan's own STEM.rrd is still written beside --out)",
    )
    return p


def _number(option: str, value: str | None) -> float | None:
    """``value`` of ``option`` as a finite float (None stays None).

    Parsed here rather than by argparse, whose usage block would make a bad
    number several lines; this is one line and exit 2 like every bad input.
    """
    return None if value is None else finite_number(value, option, ParameterError)


def _scene(args: argparse.Namespace) -> SceneSpec:
    if args.scene is None and not args.param and args.device.startswith("script:"):
        return load_recording(args.device.partition(":")[2]).scene_spec()
    return load_scene(args.scene or "lhole", parse_params(args.param or []))


def _out_path(args: argparse.Namespace) -> Path:
    if args.out is not None:
        out = Path(args.out)
    else:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path("runs") / "teleop" / f"teleop-{stamp}.jsonl"
    if out.suffix != ".jsonl":
        raise ParameterError(f"--out must be a .jsonl file, got {str(out)!r}")
    if out.is_dir():
        raise ParameterError(f"--out {str(out)!r} is a directory")
    if out.exists():
        raise RecordingError(f"{out}: exists; choose another --out or remove it")
    from passage.run import check_writable

    check_writable(out, "--out")
    return out


def pipeline_available() -> bool:
    """Whether the pipeline modules can be imported."""
    try:
        return all(importlib.util.find_spec(m) is not None for m in PIPELINE_MODULES)
    except ImportError:
        return False


def _check_rrd(value: str | None, out: Path) -> Path | None:
    if value is None:
        return None
    rrd = Path(value)
    if rrd.suffix != ".rrd":
        raise ParameterError(f"--rrd must be an .rrd file, got {value!r}")
    if rrd.resolve() in {p.resolve() for p in plan_outputs(out)}:
        raise ParameterError(f"--rrd {value!r} is the plan's own recording; choose another file")
    from passage.run import check_writable

    check_writable(rrd, "--rrd")
    if importlib.util.find_spec("review.logger") is None:
        raise PassageError("--rrd needs the Rerun logger (review.logger)")
    return rrd


def cmd_teleop(args: argparse.Namespace) -> int:
    """``passage teleop``: the live session, then (without ``--no-plan``) the pipeline and the re-planning loop."""
    if args.headless:
        from haptics._pygame import use_dummy_video

        use_dummy_video()  # before pygame starts any subsystem
    from haptics import PadMap, StopSignals, TopView, open_device, penetration_limit

    # Every input is checked before anything is opened or written.
    given_pen = _number("--max-penetration", args.max_penetration)
    max_seconds = _number("--max-seconds", args.max_seconds)
    if max_seconds is not None and not max_seconds > 0:
        raise ParameterError(f"--max-seconds must be > 0, got {max_seconds:g}")
    scene = _scene(args)
    limit = penetration_limit(scene)
    max_pen = given_pen if given_pen is not None else min(1.0, limit)
    if not 0.0 < max_pen <= limit:
        raise ParameterError(f"--max-penetration must be in (0, {limit:.3g}] for scene {scene.name}, got {max_pen:g}")
    out = _out_path(args)
    live_rrd = _check_rrd(args.rrd, out)
    if not args.no_plan:
        report, rrd = plan_outputs(out)
        if not pipeline_available():
            raise PassageError("the pipeline is not available (planner.pipeline / passage.run); run with --no-plan")
        for path in (report, rrd):
            if path.exists():
                raise ParameterError(f"{path} exists (the plan outputs go beside --out); choose another --out")
    seed = args.seed
    if not args.no_plan:  # the plan's seed, drawn now if not given: `passage play TAKE --seed N` plans the take again
        from passage.run import drawn_seed

        seed = drawn_seed(seed, f"passage play {out} --seed {{seed}} plans the take again")
    pad_map = None if args.pad_map is None else PadMap.parse(args.pad_map)
    device = open_device(args.device, scene, pad_map=pad_map)
    view = TopView(scene, headless=args.headless)
    scripted = device.records_everything
    with contextlib.ExitStack() as stack:
        live: LiveCapture | None = None
        if live_rrd is not None:
            from review.logger import RerunLogger

            logger = stack.enter_context(RerunLogger(live_rrd))
            logger.log_scene(scene)
            live = LiveCapture(logger)
        stack.callback(view.close)
        stack.callback(device.close)
        stop = stack.enter_context(StopSignals())
        outcome = teleop_loop(
            scene,
            device,
            view,
            out=out,
            max_penetration=max_pen,
            plan=not args.no_plan,
            seed=seed,
            realtime=args.realtime,
            max_seconds=max_seconds,
            # a virtual user chooses nothing: show the outcome briefly, then end
            # in a window the screens keep time: the failure stays up long enough to read
            pace_screens=not args.headless,
            choice_frames=(SCRIPT_CHOICE_FRAMES if args.headless else SCRIPT_READ_FRAMES) if scripted else None,
            animation_passes=1 if scripted else None,
            live=live,
            stop=stop,
        )
    if live is not None:
        print(f"live capture: {live.samples} samples -> {live_rrd}")
    if outcome.status == "interrupted":
        print(f"passage teleop: {outcome.message}", file=sys.stderr)
        return 128 + (stop.signum or 2)  # 130 for SIGINT, 143 for SIGTERM
    if outcome.status == "recorded":
        return EXIT_OK
    if outcome.report is not None:
        print(f"report: {outcome.report}")
        rrd_path = plan_outputs(outcome.takes[-1])[1]
        if rrd_path.exists():
            print(f"rerun: {rrd_path}")
    if outcome.status == "ok":
        return EXIT_OK
    if outcome.status == "no_path":
        return EXIT_NO_PATH
    if outcome.status == "cancelled":
        return EXIT_INTERRUPTED
    raise PassageError(outcome.message)

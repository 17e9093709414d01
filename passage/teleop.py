"""``passage teleop``: the live session in a pygame window, then the pipeline on the capture.

The pipeline runs in a separate process (spawned, with its own World): OMPL
holds the GIL while solving, and the window must stay live meanwhile.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib.util
import multiprocessing as mp
import os
import queue as _queue
import time
from pathlib import Path
from typing import Any

from sim import ParameterError, PassageError, SceneSpec, World, load_scene, parse_params
from sim.errors import RecordingError
from sim.recording import load_recording

EXIT_OK, EXIT_NO_PATH, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
#: Modules the planning after a capture needs.
PIPELINE_MODULES = ("planner.pipeline", "passage.run")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``teleop`` subcommand to ``subparsers`` (from ``add_subparsers``); returns its parser."""
    p: argparse.ArgumentParser = subparsers.add_parser(
        "teleop", help="the live session in a pygame window; on stop, the pipeline runs on the capture"
    )
    p.add_argument(
        "--scene", default=None, help="built-in scene (lhole, lhole3d) or a scene file (default lhole, or the script's)"
    )
    p.add_argument("--param", action="append", metavar="K=V", help="scene parameter, e.g. radius=5")
    p.add_argument("--device", default="auto", help="auto, gamepad, keyboard or script:FILE.jsonl (the virtual user)")
    p.add_argument(
        "--max-penetration", type=float, default=None, help="the user's max penetration [scene units] (default 1.0)"
    )
    p.add_argument("--out", default=None, help="recording to write (default runs/teleop/teleop-TIME.jsonl)")
    p.add_argument("--headless", action="store_true", help="SDL's dummy video driver; runs as fast as it can")
    p.add_argument("--realtime", action="store_true", help="pace the loop to the wall clock")
    p.add_argument("--no-plan", action="store_true", help="only capture; do not run the pipeline")
    p.add_argument("--max-seconds", type=float, default=None, help="stop after this much session time [s]")
    p.add_argument("--seed", type=int, default=None, help="seed of the pipeline")
    return p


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
    probe = out.parent.resolve()
    while not probe.exists():
        probe = probe.parent
    if not os.access(probe, os.W_OK):
        raise ParameterError(f"cannot write --out {str(out)!r}: {str(probe)!r} is not writable")
    return out


def pipeline_available() -> bool:
    """Whether the pipeline modules can be imported."""
    try:
        return all(importlib.util.find_spec(m) is not None for m in PIPELINE_MODULES)
    except ImportError:
        return False


def plan_outputs(recording: str | os.PathLike[str]) -> tuple[Path, Path]:
    """The report and ``.rrd`` written beside a recording: ``STEM.report.json``, ``STEM.rrd``."""
    r = Path(recording)
    return r.with_name(f"{r.stem}.report.json"), r.with_name(f"{r.stem}.rrd")


def plan_worker(recording: str, report: str, rrd: str, seed: int | None, results: Any) -> None:
    """Plan ``recording`` in this (spawned) process; put ``(status, message)`` on ``results``.

    Status is "ok" (path found), "no_path" (the report holds the failure) or "error".
    """
    try:
        try:
            from passage.run import Outputs, run_pipeline
        except ImportError as e:
            results.put(("error", f"the pipeline is not available ({e})"))
            return
        from planner import quiet_ompl

        quiet_ompl()  # a spawned process starts with OMPL's info lines on
        rec = load_recording(recording)
        # The .rrd needs the Rerun logger; without it the report is still written.
        rrd_path = Path(rrd) if importlib.util.find_spec("passage.rerun_log") is not None else None
        result = run_pipeline(rec, Outputs(report=Path(report), rrd=rrd_path), seed=seed)
        rep = result.report
        if rep.success:
            results.put(("ok", f"path found and verified: {len(rep.path)} configurations, {rep.times_s.total:.2f} s"))
        else:
            why = rep.failure.suggestion if rep.failure is not None else "no path"
            results.put(("no_path", f"no path: {why}"))
    except PassageError as e:
        results.put(("error", str(e)))
    except Exception as e:  # noqa: BLE001 - reported to the parent, which owns the exit status
        results.put(("error", f"the pipeline crashed: {type(e).__name__}: {e}"))


def run_planning(recording: str, *, seed: int | None, view: Any | None) -> tuple[str, str]:
    """Run `plan_worker` in a spawned process, keeping ``view`` (a `haptics.TopView`) live meanwhile.

    Returns:
        ``(status, message)``: "ok", "no_path", "error" or "cancelled" (Esc or
        the window closed while planning).
    """
    from haptics._pygame import pygame

    report, rrd = plan_outputs(recording)
    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    proc = ctx.Process(target=plan_worker, args=(recording, str(report), str(rrd), seed, results), daemon=True)
    proc.start()
    t0 = time.perf_counter()
    outcome: tuple[str, str] | None = None
    try:
        while outcome is None:
            try:
                outcome = results.get(timeout=1.0 / 30.0)
                break
            except _queue.Empty:
                pass
            if not proc.is_alive() and results.empty():
                outcome = ("error", f"the planning process ended without a result (exit code {proc.exitcode})")
                break
            if view is not None:
                for event in pygame.event.get():
                    quits = event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE)
                    if quits:
                        outcome = ("cancelled", "planning cancelled")
                view.show_message(
                    [
                        f"planning {recording} ...",
                        f"{time.perf_counter() - t0:.1f} s (the pipeline runs in its own process)",
                        "Esc cancels",
                    ]
                )
    finally:
        if proc.is_alive() and outcome is not None and outcome[0] == "cancelled":
            proc.terminate()
        proc.join(timeout=30.0)
        if proc.is_alive():
            proc.kill()
            proc.join()
    return outcome


def cmd_teleop(args: argparse.Namespace) -> int:
    """``passage teleop``: the live session, then (without ``--no-plan``) the pipeline on the capture."""
    if args.headless:
        from haptics._pygame import use_dummy_video

        use_dummy_video()  # before pygame starts any subsystem
    from haptics import TopView, open_device, penetration_limit, run_session

    scene = _scene(args)
    limit = penetration_limit(scene)
    max_pen = args.max_penetration if args.max_penetration is not None else min(1.0, limit)
    if not 0.0 < max_pen <= limit:
        raise ParameterError(f"--max-penetration must be in (0, {limit:.3g}] for scene {scene.name}, got {max_pen:g}")
    if args.max_seconds is not None and not args.max_seconds > 0:
        raise ParameterError(f"--max-seconds must be > 0, got {args.max_seconds:g}")
    out = _out_path(args)
    if not args.no_plan:
        report, rrd = plan_outputs(out)
        if not pipeline_available():
            raise PassageError("the pipeline is not available (planner.pipeline / passage.run); run with --no-plan")
        for path in (report, rrd):
            if path.exists():
                raise ParameterError(f"{path} exists (the plan outputs go beside --out); choose another --out")
    device = open_device(args.device, scene)
    view = TopView(scene, headless=args.headless)
    try:
        with World(scene) as world:
            result = run_session(
                world,
                device,
                max_penetration=max_pen,
                out=out,
                realtime=args.realtime,
                max_seconds=args.max_seconds,
                view=view,
            )
        print(
            f"teleop: {result.samples} samples in {len(result.recordings)} take(s), "
            f"{result.sim_seconds:.2f} s session time; physics {result.physics_hz:.0f} Hz, {result.fps:.0f} fps; "
            f"max penetration {result.max_penetration_seen:.3f} (limit {result.max_penetration:.3g})"
        )
        for take in result.recordings:
            print(f"recording: {take}")
        if result.recording is None:
            print("nothing was recorded (press Space or the pad's A to record)")
            return EXIT_OK
        if args.no_plan:
            return EXIT_OK
        status, message = run_planning(result.recording, seed=args.seed, view=view)
    finally:
        device.close()
        view.close()
    print(f"plan: {message}")
    if status == "ok":
        report_path, rrd_path = plan_outputs(result.recording)
        print(f"report: {report_path}")
        if rrd_path.exists():
            print(f"rerun: {rrd_path}")
        return EXIT_OK
    if status == "no_path":
        print(f"report: {plan_outputs(result.recording)[0]}")
        return EXIT_NO_PATH
    if status == "cancelled":
        return EXIT_INTERRUPTED
    raise PassageError(message)

"""The ``passage`` command: one function per subcommand, dispatched from a table.

Exit status: 0 success; 1 the planner ran and found no path (the report is
still written); 2 bad input (one line on stderr, nothing overwritten).
"""

from __future__ import annotations

import argparse
import gc
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from passage.quiet import import_pybullet_quietly

import_pybullet_quietly()

from passage import bench as bench_cmd  # noqa: E402
from passage import review as review_cmd  # noqa: E402
from passage import teleop  # noqa: E402
from passage.run import check_writable  # noqa: E402
from planner import PLANNERS, PlanReport, plan_baseline, quiet_ompl, write_report  # noqa: E402
from planner.pipeline import PLAN_PURSE, TIME_BUDGET, PipelineParams  # noqa: E402
from sim import ParameterError, PassageError, SceneSpec, World, load_scene, parse_params  # noqa: E402
from sim.recording import load_recording  # noqa: E402

EXIT_OK, EXIT_NO_PATH, EXIT_BAD_INPUT = 0, 1, 2

#: What ``passage --help`` says Passage is.
DESCRIPTION = """\
Passage: interactive assembly path planning. Drive a part through a narrow
passage with relaxed collisions (or let a virtual user do it); Passage
retracts the rough path onto the contact surface, connects it with OMPL's
RRTConnect, smooths and verifies it, and logs every stage to Rerun."""
#: The end of ``passage --help``: where to start, and the exit status.
EPILOG = """\
start with:
  passage demo                      the main job; outputs in runs/demo/
  passage teleop --param radius=5   drive the part yourself (gamepad or keyboard)
  passage review runs/demo/run.rrd  look at every stage in the Rerun viewer

exit status:
  0  a path from start to goal was found and verified
  1  the planner ran and found no path (the report says where it was blocked)
  2  bad input: one line on stderr, nothing overwritten
"""


def _scene_from_args(args: argparse.Namespace) -> SceneSpec:
    return load_scene(args.scene, parse_params(args.param or []))


def _positive(name: str, value: float) -> float:
    if not value > 0:
        raise ParameterError(f"{name} must be > 0, got {value:g}")
    return value


def format_table(report: PlanReport, label: str) -> str:
    """A one-row summary in the layout of the paper's Table 1."""
    t = report.times_s
    head = f"{'':16}{'T_all(s)':>10}{'T_C(s)':>10}{'T_R(s)':>10}{'T_S(s)':>10}{'Num_node':>10}{'Num_R':>8}{'checks':>10}  result"
    ret = "N/A" if report.method != "interactive" else f"{t.retraction:.3f}"
    num_r = "N/A" if report.method != "interactive" else str(report.num_retractions)
    result = "path found, verified" if report.success else "no path"
    row = (
        f"{label:16}{t.total:>10.3f}{t.connection:>10.3f}{ret:>10}{t.smoothing:>10.3f}"
        f"{report.num_nodes:>10}{num_r:>8}{report.collision_checks:>10}  {result}"
    )
    return head + "\n" + row


def _path(value: str | None) -> Path | None:
    return None if value is None else Path(value)


def _print_result(report: PlanReport, warnings: Sequence[str] = ()) -> None:
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(format_table(report, "M-interactive"))
    if report.failure is not None:
        f = report.failure
        print(f"failed at segment {f.segment}: gap {f.gap['workspace']:.3g}; {f.suggestion}")
    else:
        dev = report.user_deviation
        print(
            f"path: {len(report.path)} configurations, min distance {report.path_min_distance:.4f}, "
            f"deviation from the rough path mean {dev['mean']:.3g} max {dev['max']:.3g} "
            f"(origin mean {dev.get('origin_mean', 0.0):.3g} max {dev.get('origin_max', 0.0):.3g})"
        )


def cmd_play(args: argparse.Namespace) -> int:
    """``passage play``: plays a recording through the pipeline."""
    from passage.run import Outputs, drawn_seed, run_pipeline

    params = _pipeline_params(args)
    outputs = Outputs(report=_path(args.report), rrd=_path(args.rrd), picture=_path(args.picture))
    outputs.check_writable()
    recording = load_recording(args.recording)
    seed = drawn_seed(args.seed, "--seed {seed} plans this again")
    result = run_pipeline(recording, outputs, seed=seed, params=params)
    _print_result(result.report, recording.warnings)
    return EXIT_OK if result.report.success else EXIT_NO_PATH


def _pipeline_params(args: argparse.Namespace) -> PipelineParams:
    budget = _positive("--time-budget", args.time_budget)
    checks = int(_positive("--check-budget", args.check_budget))
    return PipelineParams(time_budget=budget, plan_purse=checks)


def cmd_demo(args: argparse.Namespace) -> int:
    """``passage demo``: the virtual user drives the teleop loop headless, the pipeline plans, outputs go to --out."""
    from passage.run import Outputs, run_pipeline
    from passage.virtual_take import virtual_take
    from planner.guided_user import check_user
    from planner.report import Failure, Times
    from planner.virtual_user import DEVICE as USER_DEVICE
    from planner.virtual_user import NoRoughPathError

    scene = _scene_from_args(args)
    params = _pipeline_params(args)
    guide = check_user(scene, args.user, args.guide)
    out = Path(args.out)
    outputs = Outputs(report=out / "report.json", rrd=out / "run.rrd", picture=out / "path.png")
    outputs.check_writable()
    if guide is None:
        print(f"virtual user: finding a rough path through {scene.name} {scene.params} (relaxed collisions) ...")
    else:
        print(f"virtual user {guide.label}: it knows the way, and follows it with a sloppy hand ...")
    try:
        take = virtual_take(scene, seed=args.seed, out_dir=out, guide=guide)
    except NoRoughPathError as e:  # a planning failure: a report, exit 1, as when the pipeline finds no path
        report = PlanReport(
            success=False,
            scene=scene.describe(),
            times_s=Times(),
            num_nodes=0,
            num_retractions=0,
            num_seeds=0,
            collision_checks=0,
            path=(),
            path_verified=False,
            path_min_distance=float("inf"),
            failure=Failure(-1, (scene.start, scene.goal), {}, (), str(e)),
            seed=args.seed,
            rough_path_device=USER_DEVICE if guide is None else guide.device,
        )
        write_report(out / "report.json", report)
        print(f"no path: {e}; wrote {out / 'report.json'}")
        return EXIT_NO_PATH
    session, recording = take.session, take.recording
    in_contact = sum(s.penetration > 0 for s in recording.samples)
    way = "found its way" if guide is None else "laid out the route it knows"
    print(
        f"virtual user ({take.user}) {way} in {take.plan_s:.2f} s and drove the teleop loop headless "
        f"in {take.loop_s:.2f} s "
        f"({take.skipped} of {len(take.script.samples)} targets given up)"
    )
    if take.script.header.max_penetration > take.max_penetration:
        print(
            f"the virtual user's path sank {take.script.header.max_penetration:.3g} deep; "
            f"the teleop proxy holds it to {take.max_penetration:.3g}"
        )
    print(
        f"captured {len(recording.samples)} samples ({in_contact} in contact, max penetration "
        f"{session.max_penetration_seen:.3g} of {take.max_penetration:.3g}) at {session.physics_hz:.0f} Hz physics "
        f"-> {take.path}"
    )
    result = run_pipeline(recording, outputs, seed=args.seed, params=params)
    _print_result(result.report)
    print(f"wrote {outputs.report}, {outputs.rrd}, {outputs.picture}")
    return EXIT_OK if result.report.success else EXIT_NO_PATH


def cmd_plan(args: argparse.Namespace) -> int:
    """``passage plan``: a plain OMPL planner from start to goal (the baseline)."""
    scene = _scene_from_args(args)
    _positive("--timeout", args.timeout)
    if args.planner not in PLANNERS:
        raise ParameterError(f"unknown planner {args.planner!r}; valid: {', '.join(PLANNERS)}")
    if args.report is not None:
        check_writable(args.report)
    with World(scene) as world:
        report = plan_baseline(world, planner=args.planner, timeout=args.timeout, seed=args.seed)
    if args.report:
        write_report(args.report, report)
    print(format_table(report, args.planner))
    return EXIT_OK if report.success else EXIT_NO_PATH


def _add_scene_args(p: argparse.ArgumentParser, default: str | None = "lhole") -> None:
    p.add_argument(
        "--scene",
        default=default,
        help="built-in scene (lhole, lhole3d), a scene file (.toml) or an OMPL.app problem (.cfg); default lhole",
    )
    p.add_argument("--param", action="append", metavar="K=V", help="scene parameter, e.g. radius=5 (repeatable)")


def _add_budget_args(p: argparse.ArgumentParser) -> None:
    """``--check-budget`` and ``--time-budget``: the plan's two limits (``passage demo`` and ``passage play``)."""
    p.add_argument(
        "--check-budget",
        type=int,
        default=PLAN_PURSE,
        metavar="N",
        help="the plan's budget of collision checks, in piece checks: a check of a part of n convex pieces costs "
        f"max(3, n); it ends a plan that is not found, whatever the machine's load (default {PLAN_PURSE:,})",
    )
    p.add_argument(
        "--time-budget",
        type=float,
        default=TIME_BUDGET,
        help=f"time limit of the whole plan [s], a guard for a slow machine (default {TIME_BUDGET:g})",
    )


class _Raw(argparse.RawDescriptionHelpFormatter):
    """Help that keeps the epilog's lines as written."""


class _OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (the contract for bad input), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _OneLineParser(prog="passage", description=DESCRIPTION, epilog=EPILOG, formatter_class=_Raw)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an input error")
    sub = parser.add_subparsers(
        dest="command", required=True, parser_class=_OneLineParser, title="commands", metavar="COMMAND"
    )

    help_ = "the main job: a virtual user drives the part through the passage, then Passage plans"
    p = sub.add_parser(
        "demo",
        help=help_,
        description=help_ + "; writes report.json, run.rrd, path.png and the capture rough.jsonl to --out.",
    )
    _add_scene_args(p)
    p.add_argument("--out", default="runs/demo", help="output directory (default runs/demo)")
    bench_cmd.add_user_args(p)
    p.add_argument("--seed", type=int, default=1, help="seed of the virtual user and the pipeline (default 1)")
    _add_budget_args(p)
    p.add_argument("-v", "--verbose", action="store_true", help="show OMPL's own messages")
    teleop.add_parser(sub)
    help_ = "plan from a recorded rough path (.jsonl) and write the report, the Rerun recording and a picture"
    p = sub.add_parser("play", help=help_, description=help_ + ", as you ask for them.")
    p.add_argument("recording", help="a rough-path recording (.jsonl), from teleop or recordings/")
    p.add_argument("--report", default=None, help="write the report (JSON) to this file")
    p.add_argument("--rrd", default=None, help="write the Rerun recording of every stage to this file")
    p.add_argument("--picture", default=None, help="write a PNG of the plan to this file")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the pipeline, for a repeatable run (default: one drawn, printed and in the report)",
    )
    _add_budget_args(p)
    p.add_argument("-v", "--verbose", action="store_true", help="show OMPL's own messages")

    review_cmd.add_parser(sub)
    help_ = "plan with a plain OMPL planner from start to goal, without a user (the baseline)"
    p = sub.add_parser("plan", help=help_, description=help_ + ". Prints the paper's Table 1 row.")
    _add_scene_args(p)
    p.add_argument("--planner", default="rrtconnect", help=f"one of {', '.join(PLANNERS)} (default rrtconnect)")
    p.add_argument("--timeout", type=float, default=60.0, help="time limit of the planner [s] (default 60)")
    p.add_argument("--seed", type=int, default=None, help="seed of the planner, for a repeatable run")
    p.add_argument("--report", default=None, help="write the report (JSON) to this file")
    p.add_argument("-v", "--verbose", action="store_true", help="show OMPL's own messages")

    bench_cmd.add_parser(sub)
    return parser


#: Subcommand names -> handlers.
COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "plan": cmd_plan,
    "bench": bench_cmd.cmd_bench,
    "play": cmd_play,
    "demo": cmd_demo,
    "teleop": teleop.cmd_teleop,
    "review": review_cmd.cmd_review,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``passage`` command; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse: usage errors are bad input
        return EXIT_BAD_INPUT if e.code not in (0, None) else EXIT_OK
    quiet_ompl(getattr(args, "verbose", False))
    try:
        return COMMANDS[args.command](args)
    except PassageError as e:
        if args.debug:
            raise
        print(f"passage {args.command}: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"passage {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        gc.collect()  # release OMPL objects before shutdown: no nanobind leak lines


def entry() -> None:
    """Console-script entry point."""
    code = main()
    gc.collect()
    sys.exit(code)

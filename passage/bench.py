"""``passage bench``: the paper's Table 1, Table 2 and Fig. 6 side by side, in one run.

Thin layer over the `bench` package: parse, check everything (exit 2, nothing
written), run the tasks on a backend with a progress bar on stderr, write
the outputs.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from datetime import datetime

from passage.quiet import import_pybullet_quietly

import_pybullet_quietly()

from bench.harness import BACKENDS, BenchRow, BenchSpec, make_spec, make_tasks  # noqa: E402
from bench.rates import measure_check_rate_in_process  # noqa: E402
from bench.results import write_outputs  # noqa: E402
from bench.tables import label  # noqa: E402
from planner.guided_user import USERS  # noqa: E402
from planner.ompl_setup import PLANNERS  # noqa: E402
from sim import ParameterError, parse_params  # noqa: E402

DEFAULT_PLANNERS = "rrtconnect,kpiece1,bitstar,prm"


def worker_init() -> None:
    """Start of every worker process: PyBullet imported without its banner, the worker's own output silenced.

    A task's exceptions still come back through its future; what is silenced
    is PyBullet's banner and nanobind's exit chatter, which would break the
    progress bar.
    """
    import_pybullet_quietly()
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    os.close(devnull)


class Progress:
    """A one-line progress bar on stderr (a line per task when stderr is not a terminal).

    Args:
        total: Number of tasks.
        width: Characters of the bar.
    """

    def __init__(self, total: int, width: int = 30) -> None:
        self.total = total
        self.done = 0
        self.width = width
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()

    def update(self, row: BenchRow) -> None:
        """Count one finished task and redraw."""
        self.done += 1
        n = int(self.width * self.done / max(self.total, 1))
        bar = "#" * n + "-" * (self.width - n)
        ok = "ok" if row.success else "FAIL"
        msg = (
            f"[{bar}] {self.done}/{self.total} {time.perf_counter() - self.t0:6.0f}s  "
            f"r={row.radius:g} {label(row.method)} run {row.run}: {row.total_s:.3f}s {ok}"
        )
        if self.tty:
            sys.stderr.write("\r" + msg.ljust(110)[:110])
        else:
            sys.stderr.write(msg + "\n")
        sys.stderr.flush()

    def close(self) -> None:
        """End the bar's line."""
        if self.tty:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _radius(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a radius is a number, got {text!r}") from None


def add_user_args(p: argparse.ArgumentParser) -> None:
    """``--user`` and ``--guide``: which virtual user makes the take (``passage bench`` and ``passage demo``)."""
    p.add_argument(
        "--user",
        choices=USERS,
        default=None,
        help="the virtual user who makes the take: search (knows nothing, searches a loosened scene; the "
        "default) or guided (knows the way: follows --guide, or the scene's shipped solution X.path, "
        "with a sloppy hand)",
    )
    p.add_argument(
        "--guide",
        metavar="FILE",
        default=None,
        help="the route the guided user follows (one state a line, as OMPL.app's X.path); implies --user guided",
    )


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    """Add ``bench`` to the ``passage`` subcommands."""
    help_ = "benchmark the pipeline against plain BiRRT and OMPL's planners over hole radii (the paper's tables)"
    p = subparsers.add_parser(
        "bench",
        help=help_,
        description=help_ + "; writes results.csv, table.md, plot.png, results.json and OMPL logs to --out.",
    )
    p.add_argument(
        "--scene",
        default="lhole",
        help="built-in scene (lhole, lhole3d), a scene file or an OMPL.app .cfg (one problem, no radius sweep)",
    )
    p.add_argument("--param", action="append", metavar="K=V", help="other scene parameters")
    p.add_argument(
        "--radii",
        type=_radius,
        nargs="+",
        default=[5, 6, 7, 8, 9, 10],
        help="hole radii to sweep (default 5 6 7 8 9 10)",
    )
    p.add_argument("--runs", type=int, default=5, help="runs per radius and method (default 5)")
    p.add_argument(
        "--baseline-timeout",
        type=float,
        default=60.0,
        help="time cap of every planner run alone [s] (default 60); the interactive plan has its own, "
        "--interactive-timeout",
    )
    p.add_argument(
        "--interactive-timeout",
        type=float,
        default=60.0,
        metavar="S",
        help="time cap of the interactive plan [s], the pipeline's budget as passage demo's --time-budget "
        "(default 60); the virtual user's capture is counted in checks, not capped by it",
    )
    p.add_argument(
        "--baseline-checks",
        type=int,
        metavar="N",
        help="also stop every OMPL planner run alone after N collision checks, so a loaded machine runs the "
        "same search, only slower (default: the time cap only)",
    )
    add_user_args(p)
    p.add_argument("--seed", type=int, default=0, help="base seed; run k uses seed + k")
    p.add_argument("--out", default="runs/bench", help="output directory (default runs/bench)")
    p.add_argument(
        "--planners", default=DEFAULT_PLANNERS, help=f"comma-separated OMPL planners ({', '.join(PLANNERS)})"
    )
    p.add_argument("--backend", default="local", help=f"task runner: {', '.join(BACKENDS)}")
    p.add_argument("--workers", type=int, default=1, help="tasks at once (1 keeps timings fair)")
    p.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="with --backend ray: a running cluster (HOST:6379, auto, ray://HOST:10001); default a local instance",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="show OMPL's own messages")
    return p


def spec_from_args(args: argparse.Namespace) -> BenchSpec:
    """The checked sweep of the command line (raises `PassageError` on bad input)."""
    planners = [s.strip() for s in str(args.planners).split(",") if s.strip()]
    if getattr(args, "ray_address", None) and args.backend != "ray":
        raise ParameterError(f"--ray-address needs --backend ray, got --backend {args.backend}")
    return make_spec(
        scene=args.scene,
        scene_params=parse_params(args.param or []),
        radii=args.radii,
        runs=args.runs,
        timeout=args.baseline_timeout,
        seed=args.seed,
        planners=planners,
        backend=args.backend,
        workers=args.workers,
        max_checks=getattr(args, "baseline_checks", None),
        user=getattr(args, "user", None),
        guide=getattr(args, "guide", None),
        interactive_timeout=getattr(args, "interactive_timeout", 60.0),
    )


def _check_out_dir(path: str) -> None:
    if os.path.exists(path) and not os.path.isdir(path):
        raise ParameterError(f"--out {path!r} exists and is not a directory")
    probe = os.path.abspath(path)
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.access(probe, os.W_OK):
        raise ParameterError(f"cannot write --out {path!r}: {probe!r} is not writable")


def cmd_bench(args: argparse.Namespace) -> int:
    """``passage bench``: run the sweep and write results.csv, table.md, plot.png, results.json and the OMPL logs."""
    spec = spec_from_args(args)
    _check_out_dir(args.out)
    command = "passage " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else "passage bench"
    tasks = make_tasks(spec)
    started = datetime.now()
    t0 = time.perf_counter()
    print(
        f"passage bench: {len(tasks)} tasks ({len(spec.radii)} radii x {len(spec.methods)} methods x {spec.runs} runs), "
        f"backend {spec.backend}, {spec.workers} worker(s)",
        file=sys.stderr,
    )
    progress = Progress(len(tasks))
    try:
        options = {"address": args.ray_address} if getattr(args, "ray_address", None) else {}
        rows = BACKENDS[spec.backend](tasks, spec.workers, progress.update, worker_init, **options)
    finally:
        progress.close()
    wall = time.perf_counter() - t0
    scene_params = (*spec.scene_params, ("radius", spec.radii[0])) if spec.sweeps_radius else spec.scene_params
    rate = measure_check_rate_in_process(spec.scene, scene_params, worker_init)
    written = write_outputs(args.out, spec, rows, command=command, wall_s=wall, started=started, check_rate=rate)
    with open(os.path.join(args.out, "table.md"), encoding="utf-8") as f:
        print(f.read())
    print(f"wrote {', '.join(p.name for p in written)} to {args.out} in {wall:.0f} s")
    return 0

"""The interactive pipeline on fresh virtual-user rough paths: success and T_all over seeds.

Usage: .venv/bin/python bench/pipeline_seeds.py [--radius 5] [--seeds 1 20] [--hole-margin 1]
       [--save DIR | --takes DIR] [--time-budget S]

Per seed: the virtual user captures a rough path (its time is not counted, as
the paper's T_all does not count the user's), then the pipeline plans in one
World. Prints one row per seed and the success count and median T_all.

A take depends on what ran before it in the process (the virtual user seeds
OMPL once per process, and every plan restarts OMPL's stream), so a sweep's
take of seed N is not the take a fresh process captures for N. ``--save DIR``
writes each take to ``DIR/take_N.jsonl``; ``--takes DIR`` plans those files
instead of capturing, so a failure can be planned again, with other code or
other budgets. ``--time-budget`` is the plan's wall-clock cap: at the default
30 s a loaded machine cuts hard plans before their check budgets are spent.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
from pathlib import Path

if not __package__:  # run as a file (`python bench/X.py`): the repository root, not bench/, heads the import path
    sys.path[0] = str(Path(__file__).resolve().parents[1])

from passage.quiet import import_pybullet_quietly  # noqa: E402

import_pybullet_quietly()

from planner import quiet_ompl  # noqa: E402
from planner.pipeline import InteractivePlanner, PipelineParams  # noqa: E402
from planner.report import PlanReport  # noqa: E402
from planner.virtual_user import VirtualUserParams, capture  # noqa: E402
from sim import BUILTIN_SCENES, World, load_scene  # noqa: E402
from sim.recording import load_recording, write_recording  # noqa: E402


def _why(rep: PlanReport, time_budget: float) -> str:
    """A failed run's reason in a few words: the segment left unconnected, or the check that refused the path.

    For a segment: whether the plan's time cap ended it (its retraction and
    connection took the whole ``time_budget``) or its check budget did, and
    the failure's clearance deficit (how much thinner per side the part must
    be for the segment to connect).
    """
    if rep.failure is not None:
        t = rep.times_s
        cap = "time cap" if t.retraction + t.connection >= 0.99 * time_budget else "check budget"
        deficit = rep.failure.clearance_deficit
        per_side = "" if deficit is None else f", deficit {deficit:.3f} per side"
        return f"segment {rep.failure.segment} not connected ({cap}{per_side})"
    if not rep.path_verified:
        return "the dense re-check refused the path"
    if rep.certificate is not None and not rep.certificate.valid:
        return "the second engine refused the path"
    return "the path does not join start and goal"


def main() -> int:
    """Run the sweep; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="lhole")
    ap.add_argument("--radius", type=float, default=5.0, help="for built-in scenes")
    ap.add_argument("--seeds", type=int, nargs=2, default=[1, 20], metavar=("FIRST", "LAST"))
    ap.add_argument("--hole-margin", type=float, default=1.0, help="the virtual user's loosening")
    ap.add_argument(
        "--segment-checks", type=int, default=PipelineParams.segment_checks, help="one segment's check budget (0: none)"
    )
    ap.add_argument(
        "--time-budget", type=float, default=PipelineParams.time_budget, help="the plan's wall-clock cap [s]"
    )
    takes = ap.add_mutually_exclusive_group()
    takes.add_argument("--save", type=Path, metavar="DIR", help="write each take to DIR/take_N.jsonl")
    takes.add_argument("--takes", type=Path, metavar="DIR", help="plan DIR/take_N.jsonl instead of capturing")
    args = ap.parse_args()
    quiet_ompl()
    scene = load_scene(args.scene, {"radius": args.radius} if args.scene in BUILTIN_SCENES else {})
    vparams = VirtualUserParams(hole_margin=args.hole_margin)
    times: list[float] = []
    ok = 0
    params = PipelineParams(segment_checks=args.segment_checks or None, time_budget=args.time_budget)
    if args.save is not None:
        args.save.mkdir(parents=True, exist_ok=True)
    with World(scene) as world:
        for seed in range(args.seeds[0], args.seeds[1] + 1):
            if args.takes is not None:
                take = load_recording(args.takes / f"take_{seed}.jsonl", scene=scene)
                header, samples = take.header, take.samples
            else:
                vu = capture(scene, seed=seed, params=vparams)
                header, samples = vu.header, vu.samples
                if args.save is not None:
                    write_recording(args.save / f"take_{seed}.jsonl", header, samples, overwrite=True)
            result = InteractivePlanner(world, params, seed=seed).plan(samples, max_penetration=header.max_penetration)
            rep = result.report
            t = rep.times_s
            times.append(t.total)
            ok += rep.success
            print(
                f"seed {seed:3d}  {'ok  ' if rep.success else 'FAIL'}  T_all {t.total:6.3f}  T_R {t.retraction:.3f}  "
                f"T_C {t.connection:.3f}  T_S {t.smoothing:.3f}  checks {rep.collision_checks}  seeds {rep.num_seeds}  Num_R {rep.num_retractions}  "
                f"user max depth {header.max_penetration:.2f}{'' if rep.success else '  ' + _why(rep, args.time_budget)}",
                flush=True,
            )
    print(f"{ok}/{len(times)} succeeded; median T_all {statistics.median(times):.3f} s")
    gc.collect()
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The interactive pipeline on fresh virtual-user rough paths: success and T_all over seeds.

Usage: .venv/bin/python bench/pipeline_seeds.py [--radius 5] [--seeds 1 20] [--hole-margin 1]

Per seed: the virtual user captures a rough path (its time is not counted, as
the paper's T_all does not count the user's), then the pipeline plans in one
World. Prints one row per seed and the success count and median T_all.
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


def _why(rep: PlanReport) -> str:
    """A failed run's reason in a few words: the segment left unconnected, or the check that refused the path."""
    if rep.failure is not None:
        return f"segment {rep.failure.segment} not connected"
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
    args = ap.parse_args()
    quiet_ompl()
    scene = load_scene(args.scene, {"radius": args.radius} if args.scene in BUILTIN_SCENES else {})
    vparams = VirtualUserParams(hole_margin=args.hole_margin)
    times: list[float] = []
    ok = 0
    params = PipelineParams(segment_checks=args.segment_checks or None)
    with World(scene) as world:
        for seed in range(args.seeds[0], args.seeds[1] + 1):
            vu = capture(scene, seed=seed, params=vparams)
            result = InteractivePlanner(world, params, seed=seed).plan(
                vu.samples, max_penetration=vu.header.max_penetration
            )
            rep = result.report
            t = rep.times_s
            times.append(t.total)
            ok += rep.success
            print(
                f"seed {seed:3d}  {'ok  ' if rep.success else 'FAIL'}  T_all {t.total:6.3f}  T_R {t.retraction:.3f}  "
                f"T_C {t.connection:.3f}  T_S {t.smoothing:.3f}  checks {rep.collision_checks}  seeds {rep.num_seeds}  Num_R {rep.num_retractions}  "
                f"user max depth {vu.header.max_penetration:.2f}{'' if rep.success else '  ' + _why(rep)}",
                flush=True,
            )
    print(f"{ok}/{len(times)} succeeded; median T_all {statistics.median(times):.3f} s")
    gc.collect()
    return 0


if __name__ == "__main__":
    sys.exit(main())

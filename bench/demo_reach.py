"""How often ``passage demo`` reaches the goal: the virtual take through the headless teleop loop, then the pipeline.

Usage: python bench/demo_reach.py [--radii 5 6 7 8 9 10] [--seeds 1-10] [--no-3d]
       [--workers 1] [--time-budget 30] [--out results.json]

For each scene (``lhole`` at each radius, and ``lhole3d`` at radius 5) and
seed, one fresh process runs what ``passage demo`` runs (without its
outputs): `passage.virtual_take.virtual_take`, then `passage.run.run_pipeline`
on the take. A run reaches the goal when the take's last sample is within
``REACH`` of the scene's goal, the plan's path ends at the goal, and the
report says success. Prints k/n per scene for each of the three and their
conjunction, and the median times [s, wall clock, noisy on a shared machine].
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))  # this checkout's code, not an installed copy

os.environ.setdefault("RERUN_ANALYTICS", "off")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

#: A take "reaches" the goal within this position distance [scene units] and rotation [rad].
REACH = (0.1, 0.02)


@dataclass(frozen=True)
class DemoRun:
    """One demo run's outcome.

    Attributes:
        scene: Scene name.
        radius: Hole radius [scene units].
        seed: Seed of the virtual user and the pipeline.
        take_reached: The take's last sample is within `REACH` of the goal.
        path_at_goal: The plan's path ends within `REACH` of the goal.
        success: The report's success.
        take_gap: Position distance from the take's last sample to the goal [scene units].
        skipped: Script targets the virtual user gave up.
        user_s: The virtual user's planning plus the loop's wall time [s].
        plan_s: The virtual user's planning [s].
        loop_s: The headless teleop loop [s].
        pipeline_s: The pipeline's total [s].
        error: Why the run broke, or "".
    """

    scene: str
    radius: float
    seed: int
    take_reached: bool
    path_at_goal: bool
    success: bool
    take_gap: float
    skipped: int
    user_s: float
    plan_s: float
    loop_s: float
    pipeline_s: float
    error: str = ""

    @property
    def reached(self) -> bool:
        """All three: the take reaches the goal, the path ends there, and the plan succeeded."""
        return self.take_reached and self.path_at_goal and self.success


def _gap(space: str, q: tuple[float, ...] | list[float], goal: tuple[float, ...]) -> tuple[float, float]:
    import numpy as np

    from sim.space import wrap_angle

    a, g = np.asarray(q, dtype=float), np.asarray(goal, dtype=float)
    k = 2 if space == "se2" else 3
    dist = float(np.linalg.norm(a[:k] - g[:k]))
    if space == "se2":
        return dist, abs(wrap_angle(float(a[2] - g[2])))
    dot = abs(float(np.dot(a[3:] / np.linalg.norm(a[3:]), g[3:] / np.linalg.norm(g[3:]))))
    return dist, 2.0 * math.acos(min(1.0, dot))


def _near(space: str, q: tuple[float, ...] | list[float], goal: tuple[float, ...]) -> bool:
    d, a = _gap(space, q, goal)
    return bool(d <= REACH[0] and a <= REACH[1])


def run_one(scene_name: str, radius: float, seed: int, time_budget: float) -> DemoRun:
    """One demo (virtual take + pipeline) in this process."""
    from passage.quiet import import_pybullet_quietly

    import_pybullet_quietly()
    from passage.run import Outputs, run_pipeline
    from passage.virtual_take import virtual_take
    from planner import quiet_ompl
    from planner.pipeline import PipelineParams
    from sim import PassageError, load_scene

    quiet_ompl()
    scene = load_scene(scene_name, {"radius": radius})
    try:
        take = virtual_take(scene, seed=seed)
    except PassageError as e:
        return DemoRun(scene_name, radius, seed, False, False, False, math.inf, 0, 0, 0, 0, 0, str(e))
    last = take.recording.samples[-1].q
    result = run_pipeline(take.recording, Outputs(), seed=seed, params=PipelineParams(time_budget=time_budget))
    rep = result.report
    return DemoRun(
        scene=scene_name,
        radius=radius,
        seed=seed,
        take_reached=bool(_near(scene.space, last, scene.goal)),
        path_at_goal=bool(rep.path) and bool(_near(scene.space, rep.path[-1], scene.goal)),
        success=rep.success,
        take_gap=_gap(scene.space, last, scene.goal)[0],
        skipped=take.skipped,
        user_s=take.user_s,
        plan_s=take.plan_s,
        loop_s=take.loop_s,
        pipeline_s=rep.times_s.total,
    )


def _seeds(text: str) -> list[int]:
    lo, sep, hi = text.partition("-")
    return list(range(int(lo), int(hi) + 1)) if sep else [int(s) for s in text.split(",")]


def _table(runs: list[DemoRun]) -> str:
    cells: dict[tuple[str, float], list[DemoRun]] = {}
    for r in runs:
        cells.setdefault((r.scene, r.radius), []).append(r)
    head = (
        f"{'scene':10}{'radius':>7}{'reached':>9}{'take':>7}{'path':>7}{'succ':>7}"
        f"{'user_s':>8}{'plan_s':>8}{'loop_s':>8}{'pipe_s':>8}"
    )
    lines = [head]
    for (scene, radius), rs in sorted(cells.items()):
        n = len(rs)

        def med(xs: list[float]) -> float:
            return statistics.median(xs) if xs else math.nan

        lines.append(
            f"{scene:10}{radius:>7g}{sum(r.reached for r in rs):>6}/{n:<2}{sum(r.take_reached for r in rs):>4}/{n:<2}"
            f"{sum(r.path_at_goal for r in rs):>4}/{n:<2}{sum(r.success for r in rs):>4}/{n:<2}"
            f"{med([r.user_s for r in rs]):>8.2f}{med([r.plan_s for r in rs]):>8.2f}"
            f"{med([r.loop_s for r in rs]):>8.2f}{med([r.pipeline_s for r in rs]):>8.2f}"
        )
    return "\n".join(lines)


def main() -> int:
    """Run the sweep and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radii", type=float, nargs="+", default=[5, 6, 7, 8, 9, 10])
    ap.add_argument("--seeds", default="1-10", help="a range lo-hi or a list a,b,c")
    ap.add_argument("--no-3d", action="store_true", help="skip lhole3d (radius 5)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--time-budget", type=float, default=30.0, help="the pipeline's limit [s]")
    ap.add_argument("--out", default=None, help="also write every run as JSON here")
    args = ap.parse_args()
    tasks = [("lhole", float(r), s) for r in args.radii for s in _seeds(args.seeds)]
    if not args.no_3d:
        tasks += [("lhole3d", 5.0, s) for s in _seeds(args.seeds)]
    runs: list[DemoRun] = []
    ctx = multiprocessing.get_context("spawn")
    # a fresh process per run, so OMPL's once-per-process seed takes
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=ctx, max_tasks_per_child=1) as pool:
        futures = [pool.submit(run_one, name, r, s, args.time_budget) for name, r, s in tasks]
        for f in futures:
            run = f.result()
            runs.append(run)
            print(
                f"{run.scene} r{run.radius:g} seed {run.seed}: reached={run.reached} take_gap={run.take_gap:.3g} "
                f"path_at_goal={run.path_at_goal} success={run.success} skipped={run.skipped} "
                f"user_s={run.user_s:.2f} pipeline_s={run.pipeline_s:.2f} {run.error}",
                flush=True,
            )
    print(_table(runs))
    if args.out:
        Path(args.out).write_text(json.dumps([asdict(r) for r in runs], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""How faithful the pipeline stays to its user on held-out rough paths, next to its speed.

Usage: .venv/bin/python bench/faithful.py [--seeds 11 15] [--radius 5] [--shift 2.5] [--plan-seed 0]
       [--birrt 3] [--birrt-timeout 120]

Rough paths: fresh virtual-user takes of lhole at ``--radius`` (seeds not
used by the shipped recordings), each also as a sloppy hand and as the wrong
side of the hole (`planner.rough_variants`, the crossing moved ``--shift``
sideways). Each path's deepest penetration is printed beside the teleop
proxy's limit (`sim.spec.penetration_limit`): a path deeper than the limit
is one no take through the proxy can record. Per path the pipeline plans
once, with the take's seed (plus ``--plan-seed``: the same takes, as a
capture restarts OMPL's seed generator at its own seed, planned with other
seeds); the origin deviation is measured here by plain point-to-segment
distances from the final path's origins (every 0.25 of travel) to the rough
path's polyline, not by the pipeline's own measure. With ``--birrt N`` the
basic BiRRT runs N seeds on the same scene in this process, for the ratio of
median T_all (noisy: both are wall-clock times on a shared machine).
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys

import numpy as np

from passage.quiet import import_pybullet_quietly

import_pybullet_quietly()

from planner import quiet_ompl  # noqa: E402
from planner.baseline import plan_baseline  # noqa: E402
from planner.pipeline import InteractivePlanner  # noqa: E402
from planner.rough_variants import sloppy_hand, wrong_side  # noqa: E402
from planner.virtual_user import capture  # noqa: E402
from sim import World, load_scene  # noqa: E402
from sim.space import POSITION_DIM, interpolate  # noqa: E402
from sim.spec import penetration_limit  # noqa: E402


def origin_distances(
    space: str, path: np.ndarray, rough: np.ndarray, step: float = 0.25
) -> tuple[np.ndarray, np.ndarray]:
    """The path's origin every ``step`` of travel: its distance [scene units] to the rough path's origin
    polyline, and the index of the closest segment of it."""
    k = POSITION_DIM[space]
    pts = [path[0][:k]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b[:k] - a[:k]) / step)))
        pts.extend(interpolate(space, a, b, i / n)[:k] for i in range(1, n + 1))
    return segment_distances(np.asarray(pts), rough[:-1, :k], rough[1:, :k])


def segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each point's distance [scene units] to the nearest of the segments from ``a[i]`` to ``b[i]``, and its index."""
    ab = b - a
    t = np.clip(((points[:, None, :] - a[None]) * ab[None]).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12)[None], 0, 1)
    d = np.linalg.norm(points[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=-1)
    return d.min(axis=1), d.argmin(axis=1)


def origin_deviation(space: str, path: np.ndarray, rough: np.ndarray, step: float = 0.25) -> tuple[float, float]:
    """Mean and max distance [scene units] of the path's origin to the rough path's origin polyline."""
    d, _ = origin_distances(space, path, rough, step)
    return float(d.mean()), float(d.max())


def main() -> int:
    """Run the sweep; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radius", type=float, default=5.0)
    ap.add_argument("--seeds", type=int, nargs=2, default=[11, 15], metavar=("FIRST", "LAST"))
    ap.add_argument("--birrt", type=int, default=0, help="basic BiRRT seeds for the speed ratio")
    ap.add_argument("--birrt-timeout", type=float, default=120.0)
    ap.add_argument("--shift", type=float, default=2.5, help="how far the wrong side moves the crossing")
    ap.add_argument(
        "--plan-seed", type=int, default=0, metavar="OFFSET", help="plan each take with seed N + OFFSET (default 0)"
    )
    args = ap.parse_args()
    quiet_ompl()
    scene = load_scene("lhole", {"radius": args.radius})
    rows: list[tuple[str, int, bool, float, float, float, float, float]] = []
    print(f"the teleop proxy's penetration limit: {penetration_limit(scene):.3f}")
    print("| path | seed | deepest | ok | T_all (s) | origin mean | origin max | corner mean | corner max |")
    print("|---|---|---|---|---|---|---|---|---|")
    with World(scene) as world:
        for seed in range(args.seeds[0], args.seeds[1] + 1):
            take = list(capture(scene, seed=seed).samples)
            for kind, samples in (
                ("take", take),
                ("sloppy", sloppy_hand(world, take, seed)),
                ("wrong side", wrong_side(world, take, shift=args.shift if seed % 2 else -args.shift)),
            ):
                pen = max(s.penetration for s in samples)
                rep = InteractivePlanner(world, seed=seed + args.plan_seed).plan(samples, max_penetration=pen).report
                rough = np.array([s.q for s in samples])
                om, ox = origin_deviation(scene.space, np.array(rep.path), rough) if rep.success else (np.nan,) * 2
                dev = rep.user_deviation
                rows.append((kind, seed, rep.success, rep.times_s.total, om, ox, dev["mean"], dev["max"]))
                print(
                    f"| {kind} | {seed} | {pen:.2f} | {'yes' if rep.success else 'NO'} | {rep.times_s.total:.3f} | {om:.2f} | "
                    f"{ox:.2f} | {dev['mean']:.2f} | {dev['max']:.2f} |",
                    flush=True,
                )
        ok = [r for r in rows if r[2]]
        print(f"\n{len(ok)}/{len(rows)} succeeded")
        if ok:
            print(
                f"origin deviation: mean of means {statistics.mean(r[4] for r in ok):.2f}, "
                f"worst mean {max(r[4] for r in ok):.2f}, worst max {max(r[5] for r in ok):.2f}"
            )
        t_int = statistics.median(r[3] for r in rows)
        print(f"interactive median T_all {t_int:.3f} s")
        if args.birrt:
            times = []
            for seed in range(1, args.birrt + 1):
                b = plan_baseline(world, timeout=args.birrt_timeout, seed=seed)
                times.append(b.times_s.total if b.success else args.birrt_timeout)
                print(f"basic BiRRT seed {seed}: {'ok' if b.success else 'timeout'} {times[-1]:.2f} s", flush=True)
            t_b = statistics.median(times)
            print(f"basic BiRRT median {t_b:.2f} s; ratio {t_b / t_int:.0f}x")
    gc.collect()
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The corner measure on a part of many hull corners: pruned by a bound from a few corners, against every pair in full.

Usage: .venv/bin/python bench/corner_measure.py SCENE RECORDING [--queries 4000] [--seed 1] [--repeat 3]

`planner.smoothing.RoughPath` measures how far a configuration lies from the
rough path: the largest displacement of any of the part's hull corners from
the closest rough placement. For a part of many corners (OMPL.app's alpha
robot has 409), the pairs a k-d tree leaves are first bounded from below by
`BOUND_CORNERS` of the corners, and only those the bound cannot rule out are
measured over every corner (`RoughPath._refine`). This script times that
against the same k-d tree pruning with every pair left measured in full (the
measure before the bound), on the same queries in the same run, checks that
the answers agree, and prints the ratio.

The queries are the recording's rough path densified as the smoothing
densifies it, each configuration moved by a random offset of up to 2 % of the
part's radius and turned by up to 0.05 rad: configurations as close to the
rough path as the smoothing's candidates.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

if not __package__:  # run as a file (`python bench/X.py`): the repository root, not bench/, heads the import path
    sys.path[0] = str(Path(__file__).resolve().parents[1])

from passage.quiet import import_pybullet_quietly  # noqa: E402

import_pybullet_quietly()

from planner import smoothing  # noqa: E402
from planner.smoothing import RoughPath, part_corners  # noqa: E402
from sim import World, load_scene  # noqa: E402
from sim.recording import load_recording  # noqa: E402
from sim.space import ConfigLike, normalize_config, poses  # noqa: E402


def every_pair_in_full(rp: RoughPath, configs: np.ndarray, first: int = 8) -> np.ndarray:
    """The corner measure with the k-d tree's pruning only: every pair it leaves measured over every corner."""
    n = len(configs)
    keys = smoothing.placements(rp.world, configs, rp._pts[rp._probe])[:, :, : rp._k].reshape(n, -1)
    rot, pos = poses(rp.world.space, configs)
    assert rp._tree is not None
    m = min(first, rp._n)
    _, near = rp._tree.query(keys, k=m, p=np.inf)
    near = np.asarray(near).reshape(n, m)
    best = np.maximum(
        rp._pair_sq(rot, pos, np.repeat(np.arange(n), m), near.reshape(-1)).reshape(n, m).min(axis=1), 0.0
    )
    i, j = rp._ball_pairs(keys, np.sqrt(best))
    if len(i):
        np.minimum.at(best, i, rp._pair_sq(rot, pos, i, j))
    return np.asarray(np.sqrt(np.maximum(best, 0.0)))


def queries(world: World, rough: Sequence[ConfigLike], count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` configurations near the densified rough path (see the module's docstring)."""
    dense = smoothing._densify(world, rough, smoothing.DEVIATION_STEP)
    pick = dense[rng.integers(0, len(dense), count)]
    k = 3 if world.space == "se3" else 2
    out = pick.copy()
    out[:, :k] += rng.uniform(-1.0, 1.0, (count, k)) * 0.02 * world.part_radius
    if world.space == "se3":
        out[:, 3:] += rng.uniform(-0.025, 0.025, (count, 4))
    else:
        out[:, 2] += rng.uniform(-0.05, 0.05, count)
    return np.array([normalize_config(world.space, q) for q in out])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", type=Path)
    ap.add_argument("recording", type=Path)
    ap.add_argument("--queries", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    rec = load_recording(args.recording)
    rough = [s.q for s in rec.samples]
    with World(load_scene(args.scene)) as world:
        rp = RoughPath(world, rough)
        q = queries(world, rough, args.queries, np.random.default_rng(args.seed))
        print(
            f"{args.scene.name}: {len(part_corners(world))} hull corners, {rp._n} rough placements, "
            f"{len(q)} queries, BOUND_CORNERS {smoothing.BOUND_CORNERS}"
        )
        times: dict[str, list[float]] = {"bound": [], "full": []}
        for _ in range(args.repeat):  # alternate, so that the machine's load falls on both alike
            t = time.perf_counter()
            got = rp.corner_distances(q)
            times["bound"].append(time.perf_counter() - t)
            t = time.perf_counter()
            ref = every_pair_in_full(rp, q)
            times["full"].append(time.perf_counter() - t)
            if not np.allclose(got, ref, rtol=0.0, atol=1e-9):
                print(f"the answers differ: largest {np.abs(got - ref).max():.3g}")
                return 1
        bound, full = min(times["bound"]), min(times["full"])
        print(
            f"bound then full: {bound:.3f} s; every pair in full: {full:.3f} s; ratio {full / bound:.1f}x (best of {args.repeat})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

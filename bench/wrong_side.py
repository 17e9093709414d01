"""Where a wrong side's origin deviation lies, and how close to the user's path the part can be there.

Usage: .venv/bin/python bench/wrong_side.py [--seeds 11 12 21 24] [--radius 5] [--shift 2.5] [--every 6]

Per seed: the virtual user's take of lhole, its wrong side as in
`bench/faithful.py` (the crossing shifted ``--shift``, 2.5 by default, the sign by the seed's
parity), one plan. The final path's origin deviation (every 0.25 of travel,
to the rough polyline) is split between the points whose closest rough
segment lies in the shifted stretch and the rest. Then at every ``--every``-th
sample of the fully shifted stretch, a grid of placements (the origin within
1 along x and 4 along y of the sample's, turned by up to ±1.2 rad) gives the
closest a valid placement comes to the user's path: with any of those turns
("any turn"), and with the draw's rules (`planner.smoothing.towards_user`:
turns within ±0.4 rad, corners within the smoothing's limit).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

if not __package__:  # run as a file (`python bench/X.py`): the repository root, not bench/, heads the import path
    sys.path[0] = str(Path(__file__).resolve().parents[1])

from passage.quiet import import_pybullet_quietly  # noqa: E402

import_pybullet_quietly()

from bench.faithful import origin_distances, segment_distances  # noqa: E402
from planner import quiet_ompl  # noqa: E402
from planner.pipeline import InteractivePlanner  # noqa: E402
from planner.rough_variants import wrong_side  # noqa: E402
from planner.smoothing import RoughPath  # noqa: E402
from planner.virtual_user import capture  # noqa: E402
from sim import World, load_scene  # noqa: E402
from sim.space import wrap_angle  # noqa: E402

SHIFT = 2.5
#: The grid of placements around a sample: origin offsets along x and y [scene units], turns [rad].
OFFSETS_X = np.arange(-1.0, 1.01, 0.5)
OFFSETS_Y = np.arange(-4.0, 4.01, 0.1)
TURNS = np.linspace(-1.2, 1.2, 25)
DRAW_TURN = 0.4


def closest_placements(
    world: World, rough: RoughPath, q: np.ndarray, poly: np.ndarray, limit: float
) -> tuple[float, float]:
    """The least distance to the rough origin polyline ``poly`` of a valid placement near ``q``: any turn, the draw's rules."""
    a, b = poly[:-1], poly[1:]
    best_any = best_rule = math.inf
    for dx in OFFSETS_X:
        for dy in OFFSETS_Y:
            p = np.array([q[0] + dx, q[1] + dy])
            d = float(segment_distances(p[None], a, b)[0][0])
            if d >= best_any and d >= best_rule:
                continue
            for turn in TURNS:
                c = np.array([p[0], p[1], wrap_angle(float(q[2] + turn))])
                if not world.is_valid(c):
                    continue
                best_any = min(best_any, d)
                if abs(turn) <= DRAW_TURN + 1e-9 and d < best_rule and rough.corner_distances(c[None])[0] <= limit:
                    best_rule = d
    return best_any, best_rule


def main() -> int:
    """Plan each seed's wrong side and print one line per seed; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[11, 12, 21, 24])
    ap.add_argument("--radius", type=float, default=5.0)
    ap.add_argument("--shift", type=float, default=SHIFT, help="how far the crossing moves [scene units]")
    ap.add_argument("--every", type=int, default=6, help="scan every N-th sample of the shifted stretch")
    args = ap.parse_args()
    quiet_ompl()
    scene = load_scene("lhole", {"radius": args.radius})
    with World(scene) as world:
        for seed in args.seeds:
            take = list(capture(scene, seed=seed).samples)
            shift = args.shift if seed % 2 else -args.shift
            samples = wrong_side(world, take, shift=shift)
            before = np.array([s.q for s in take])
            poly = np.array([s.q for s in samples])
            weight = np.abs(poly[:, 1] - before[:, 1]) / args.shift  # how much of the shift each sample got
            depth = max(s.penetration for s in samples)
            rep = InteractivePlanner(world, seed=seed).plan(samples, max_penetration=depth).report
            if not rep.success:
                print(f"seed {seed}: no path", flush=True)
                continue
            d, seg = origin_distances(scene.space, np.array(rep.path), poly)
            shifted = (weight[seg] > 0) | (weight[seg + 1] > 0)
            rough = RoughPath(world, [s.q for s in samples])
            limit = max(0.5, depth)  # the smoothing's limit for this take
            scan = [
                closest_placements(world, rough, poly[i], poly[:, :2], limit)
                for i in np.flatnonzero(weight > 0.999)[:: args.every]
            ]
            any_turn = np.array([s[0] for s in scan])
            rules = np.array([s[1] for s in scan])
            print(
                f"seed {seed}, shift {shift:+}, {depth:.2f} deep: origin mean {d.mean():.2f} max {d.max():.2f} "
                f"(in the {'shifted stretch' if shifted[int(np.argmax(d))] else 'rest'}); "
                f"the shifted stretch {shifted.mean():.0%} of the path, mean {d[shifted].mean():.2f}, the rest "
                f"{d[~shifted].mean():.2f}; closest valid placement at {len(scan)} samples: any turn "
                f"{any_turn[np.isfinite(any_turn)].mean():.2f}, the draw's rules {rules[np.isfinite(rules)].mean():.2f} "
                f"({int((~np.isfinite(rules)).sum())} with none in the grid)",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""How close to a wrong side's rough path the part can be at all, by the analytic L-hole model, beside the plan.

Usage: .venv/bin/python bench/reachable.py [--seeds 15 21] [--radius 5] [--shift 2.5] [--every 1] [--corner]

Per seed: the virtual user's take of lhole, its wrong side as in
`bench/faithful.py` (the crossing moved ``--shift``, the sign by the seed's
parity), one plan. Then for each rough sample (every ``--every``-th), the
origin distance to the nearest valid placement by the test suite's analytic
model (`tests.geometry_model`: the L's arms and the walls as rectangles; run
from a checkout), a bound that no planner's path can beat at that sample:

- *any turn*: exact per yaw (the valid origins at a yaw lie outside the four
  convex C-obstacles, wall (+) (-arm), eroded by the scene's tolerance; the
  nearest is on the part of their boundary no other one covers), over yaws
  every 0.002 rad;
- *turn within 0.25 / 0.5* of the sample's own yaw: the same, the yaws limited;
- with ``--corner``, *the corner rule*: a valid placement whose corner measure
  (the largest displacement of the arms' 8 corners from the closest placement
  of the rough path, densified every 0.1) is within the smoothing's limit (the
  take's depth, at least 0.5), searched on a grid of origins 0.05 apart within 4
  of the sample and turns within 0.8 of its yaw every 0.01 (slow: minutes a path).

Printed beside them: the plan's origin mean (the bench's measure, the path's
points to the rough polyline) and the reverse mean (each sample's distance to
the path's origin polyline), which is the one these bounds bound.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull

if not __package__:  # run as a file (`python bench/X.py`): the repository root, not bench/, heads the import path
    sys.path[0] = str(Path(__file__).resolve().parents[1])

from passage.quiet import import_pybullet_quietly  # noqa: E402

import_pybullet_quietly()

from bench.faithful import origin_deviation, segment_distances  # noqa: E402
from planner import quiet_ompl  # noqa: E402
from planner.pipeline import InteractivePlanner  # noqa: E402
from planner.rough_variants import wrong_side  # noqa: E402
from planner.virtual_user import capture  # noqa: E402
from sim import World, load_scene  # noqa: E402
from sim.space import wrap_angles  # noqa: E402

# the test suite's independent model, imported by name: it is no part of the package mypy checks
_MODEL = importlib.import_module("tests.geometry_model")
l_part, walls = _MODEL.l_part, _MODEL.walls


def c_obstacles(yaw: float, radius: float, tol: float) -> list[np.ndarray]:
    """The half-planes (n_x, n_y, c; inside where n.x + c < 0) of each arm-wall C-obstacle at ``yaw``, eroded by ``tol``."""
    out = []
    for arm in l_part(0.0, 0.0, yaw):
        for wall in walls(radius):
            pts = (wall[:, None, :] - arm[None, :, :]).reshape(-1, 2)
            eq = ConvexHull(pts).equations.copy()
            eq[:, 2] += tol
            out.append(eq)
    return out


def _inside_interval(p0: np.ndarray, p1: np.ndarray, eq: np.ndarray) -> tuple[float, float] | None:
    """The open interval of t where p0 + t (p1 - p0) is inside ``eq`` (a shared edge stays outside)."""
    lo, hi = -math.inf, math.inf
    for n0, n1, c in eq:
        a = n0 * (p1[0] - p0[0]) + n1 * (p1[1] - p0[1])
        b = n0 * p0[0] + n1 * p0[1] + c + 1e-9
        if abs(a) < 1e-15:
            if b >= 0:
                return None
            continue
        if a > 0:
            hi = min(hi, -b / a)
        else:
            lo = max(lo, -b / a)
    return (lo, hi) if lo < hi else None


def free_boundary(polys: list[np.ndarray], low: np.ndarray, high: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The pieces of the C-obstacles' edges that no other one covers, clipped to the bounds."""
    segs = []
    for k, eq in enumerate(polys):
        lines = eq[np.argsort(np.arctan2(eq[:, 1], eq[:, 0]))]
        m = len(lines)
        verts = []
        for i in range(m):
            (a1, b1, c1), (a2, b2, c2) = lines[i], lines[(i + 1) % m]
            det = a1 * b2 - a2 * b1
            verts.append(np.array([(-c1 * b2 + c2 * b1) / det, (-a1 * c2 + a2 * c1) / det]))
        for i in range(m):
            p0, p1 = verts[i - 1], verts[i]
            keep = [(0.0, 1.0)]
            for j, other in enumerate(polys):
                cut = None if j == k else _inside_interval(p0, p1, other)
                if cut is None:
                    continue
                keep = [
                    piece
                    for s, e in keep
                    for piece in ((s, min(e, cut[0])), (max(s, cut[1]), e))
                    if piece[1] > piece[0]
                ]
            for s, e in keep:
                a, b = p0 + s * (p1 - p0), p0 + e * (p1 - p0)
                lo_t, hi_t = 0.0, 1.0
                for ax in range(2):
                    for bound, sign in ((low[ax], 1.0), (high[ax], -1.0)):
                        da, db = sign * (b[ax] - a[ax]), sign * (a[ax] - bound)
                        if abs(da) < 1e-15:
                            lo_t = lo_t if db >= 0 else 2.0
                        elif da > 0:
                            lo_t = max(lo_t, -db / da)
                        else:
                            hi_t = min(hi_t, -db / da)
                if lo_t <= hi_t:
                    t = np.array([lo_t, hi_t])
                    segs.append((a + t[0] * (b - a), a + t[1] * (b - a)))
    return segs


def nearest_valid(
    points: np.ndarray, yaw: float, radius: float, tol: float, low: np.ndarray, high: np.ndarray
) -> np.ndarray:
    """Each point's distance to the nearest valid origin at ``yaw`` (0 where the point itself is valid)."""
    polys = c_obstacles(yaw, radius, tol)
    inside = np.zeros(len(points), dtype=bool)
    for eq in polys:
        inside |= np.all(points @ eq[:, :2].T + eq[:, 2] < 0, axis=1)
    out = np.zeros(len(points))
    if inside.any():
        segs = free_boundary(polys, low, high)
        a, b = np.array([s[0] for s in segs]), np.array([s[1] for s in segs])
        out[inside] = segment_distances(points[inside], a, b)[0]
    return out


def turn_bounds(
    rough: np.ndarray, windows: tuple[float, ...], radius: float, tol: float, low: np.ndarray, high: np.ndarray
) -> np.ndarray:
    """Per window and sample: the nearest valid origin with the turn within the window of the sample's yaw."""
    best = np.full((len(windows), len(rough)), np.inf)
    for yaw in np.arange(-math.pi, math.pi, 0.002):
        off = np.abs(wrap_angles(yaw - rough[:, 2]))
        use = off <= max(windows)
        if not use.any():
            continue
        d = np.full(len(rough), np.inf)
        d[use] = nearest_valid(rough[use, :2], float(yaw), radius, tol, low, high)
        for w, window in enumerate(windows):
            ok = off <= window
            best[w, ok] = np.minimum(best[w, ok], d[ok])
    return best


def _corners(xy: np.ndarray, yaw: np.ndarray, local: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    return np.asarray(np.einsum("nij,cj->nci", rot, local) + xy[:, None, :])


def corner_bound(
    rough: np.ndarray, limit: float, radius: float, tol: float, low: np.ndarray, high: np.ndarray
) -> np.ndarray:
    """Per sample: the nearest valid origin whose corner measure is within ``limit`` (grid search, see the module doc)."""
    local = np.vstack(l_part(0.0, 0.0, 0.0))
    dense = [rough[0]]
    for a, b in zip(rough[:-1], rough[1:]):
        turn = float(wrap_angles(b[2] - a[2]))
        n = max(1, int(np.ceil(max(float(np.linalg.norm(b[:2] - a[:2])), 17.0 * abs(turn)) / 0.1)))
        dense += [np.array([*(a[:2] + t * (b[:2] - a[:2])), a[2] + t * turn]) for t in np.arange(1, n + 1) / n]
    dq = np.asarray(dense)
    placed = _corners(dq[:, :2], dq[:, 2], local)
    offs = np.arange(-4.0, 4.0 + 1e-9, 0.05)
    grid = np.stack(np.meshgrid(offs, offs), -1).reshape(-1, 2)
    grid = grid[np.linalg.norm(grid, axis=1) <= 4.0]
    out = np.full(len(rough), np.inf)
    for i, u in enumerate(rough):
        near = placed[np.linalg.norm(dq[:, :2] - u[:2], axis=1) <= limit + 4.0]
        cand = []
        for yaw in u[2] + np.arange(-0.8, 0.8 + 1e-9, 0.01):
            pts = u[:2] + grid
            ok = np.all((pts >= low) & (pts <= high), axis=1)
            for eq in c_obstacles(float(wrap_angles(yaw)), radius, tol):
                ok &= ~np.all(pts @ eq[:, :2].T + eq[:, 2] < 0, axis=1)
            idx = np.flatnonzero(ok)
            cand.append(np.column_stack([pts[idx], np.full(len(idx), yaw), np.linalg.norm(grid[idx], axis=1)]))
        c = np.vstack(cand)
        c = c[np.argsort(c[:, 3], kind="stable")]
        for s in range(0, len(c), 4000):
            chunk = c[s : s + 4000]
            at = _corners(chunk[:, :2], chunk[:, 2], local)
            gap = np.full(len(chunk), np.inf)
            for r in range(0, len(near), 200):
                gap = np.minimum(gap, np.linalg.norm(at[:, None] - near[None, r : r + 200], axis=-1).max(-1).min(-1))
            hit = np.flatnonzero(gap <= limit)
            if len(hit):
                out[i] = chunk[hit[0], 3]
                break
    return out


def main() -> int:
    """Plan each seed's wrong side, bound it, print one line per seed; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[15, 21])
    ap.add_argument("--radius", type=float, default=5.0)
    ap.add_argument("--shift", type=float, default=2.5)
    ap.add_argument("--every", type=int, default=1, help="bound every N-th sample")
    ap.add_argument("--corner", action="store_true", help="also the corner rule's bound (minutes a path)")
    args = ap.parse_args()
    quiet_ompl()
    scene = load_scene("lhole", {"radius": args.radius})
    low, high = np.asarray(scene.bounds_low), np.asarray(scene.bounds_high)
    with World(scene) as world:
        for seed in args.seeds:
            take = list(capture(scene, seed=seed).samples)
            samples = wrong_side(world, take, shift=args.shift if seed % 2 else -args.shift)
            depth = max(s.penetration for s in samples)
            rep = InteractivePlanner(world, seed=seed).plan(samples, max_penetration=depth).report
            rough = np.array([s.q for s in samples])
            if not rep.success:
                print(f"seed {seed}: no path", flush=True)
                continue
            path = np.array(rep.path)
            mean, _ = origin_deviation(scene.space, path, rough)
            sub = rough[:: args.every]
            reverse = segment_distances(sub[:, :2], path[:-1, :2], path[1:, :2])[0]
            turns = turn_bounds(sub, (0.25, 0.5, math.pi), args.radius, scene.tolerance, low, high)
            line = (
                f"seed {seed}, shift {args.shift if seed % 2 else -args.shift:+}, {depth:.2f} deep: plan origin mean "
                f"{mean:.2f}, reverse {reverse.mean():.2f}; bound any turn {turns[2].mean():.2f} (max "
                f"{turns[2].max():.2f}), turn within 0.5 {turns[1].mean():.2f}, within 0.25 {turns[0].mean():.2f}"
            )
            if args.corner:
                corner = corner_bound(sub, max(0.5, depth), args.radius, scene.tolerance, low, high)
                line += f", the corner rule {corner.mean():.2f} (max {corner.max():.2f})"
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

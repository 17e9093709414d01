"""Smoothing that keeps the user's way of moving, and the deviation measure.

OMPL's PathSimplifier shortens freely; the paper's point is a path that keeps
the user's way of moving. So the path is simplified window by window, and a
window's shortcut is kept only if it stays within the deviation limit of the
rough path (or is no worse than before); otherwise the window stays as it was.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planner.ompl_setup import OmplContext
from planner.verify import simplify_path
from sim import World
from sim.space import ConfigLike, interpolate, transform_points


def _densify(world: World, path: Sequence[ConfigLike], step: float) -> list[np.ndarray]:
    out: list[np.ndarray] = [np.asarray(path[0], dtype=np.float64)]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(world.distance_bound(a, b) / step)))
        out.extend(interpolate(world.space, a, b, i / n) for i in range(1, n + 1))
    return out


def _part_points(world: World) -> np.ndarray:
    pts = world.scene.part.points()
    if world.space == "se2":
        pts = pts.copy()
        pts[:, 2] = 0.0
    return np.unique(np.round(pts, 9), axis=0)


def placements(world: World, configs: Sequence[ConfigLike]) -> np.ndarray:
    """The part's corner points placed at each configuration (N x C x 3)."""
    pts = _part_points(world)
    return np.stack([transform_points(world.space, q, pts) for q in configs])


def deviation(
    world: World, path: Sequence[ConfigLike], rough: Sequence[ConfigLike], step: float = 0.5
) -> dict[str, float]:
    """Workspace distance from ``path`` to ``rough``: ``{mean, max}`` [scene units].

    For each configuration along ``path`` (every ``step`` of part travel), the
    distance to the closest rough-path configuration, where the distance of
    two placements is the largest displacement of any of the part's corners.
    """
    if len(path) == 0 or len(rough) == 0:
        return {"mean": 0.0, "max": 0.0}
    p = placements(world, _densify(world, path, step))
    r = placements(world, _densify(world, rough, step))
    best = np.full(len(p), np.inf)
    for i0 in range(0, len(r), 256):  # bounded memory: P x 256 x C at a time
        chunk = r[i0 : i0 + 256]
        d = np.linalg.norm(p[:, None, :, :] - chunk[None, :, :, :], axis=3).max(axis=2)
        best = np.minimum(best, d.min(axis=1))
    return {"mean": float(best.mean()), "max": float(best.max())}


def smooth_within(
    ctx: OmplContext,
    path: Sequence[ConfigLike],
    rough: Sequence[ConfigLike],
    *,
    limit: float,
    window: int = 12,
    max_time: float = 0.5,
) -> list[np.ndarray]:
    """Simplify ``path`` with OMPL window by window, keeping each window within ``limit`` of ``rough``.

    Args:
        ctx: OMPL bound to the world.
        path: A valid path.
        rough: The user's rough path.
        limit: Largest deviation [scene units] a shortcut may introduce
            (a window already further than that may not get worse).
        window: Path vertices per window.
        max_time: Total simplifier time [s], shared by the windows.
    """
    world = ctx.world
    cfgs = [np.asarray(q, dtype=np.float64) for q in path]
    if len(cfgs) < 3:
        return cfgs
    out: list[np.ndarray] = [cfgs[0]]
    starts = list(range(0, len(cfgs) - 1, window))
    per_window = max_time / max(1, len(starts))
    for s in starts:
        chunk = cfgs[s : min(len(cfgs), s + window + 1)]
        if len(chunk) >= 3:
            simplified = simplify_path(ctx, chunk, max_time=per_window)
            before = deviation(world, chunk, rough)["max"]
            after = deviation(world, simplified, rough)["max"]
            if after <= max(limit, before) + 1e-9 and world.check_path(simplified).valid:
                chunk = simplified
        out.extend(np.asarray(q, dtype=np.float64) for q in chunk[1:])
    return out

"""Smoothing that keeps the user's way of moving, and the deviation measure.

A free shortcutting shortens freely; the paper's point is a path that keeps
the user's way of moving. So the path is shortcut window by window, and each
straight jump of a shortcut is taken only if it stays within the deviation
limit of the rough path: a shortcut never takes the path beyond the limit,
and a detour beyond it is cut wherever a jump within the limit can.

Two measures of deviation: the corner measure (the largest displacement of
any of the part's corners from the closest rough-path placement) and the
origin measure (the distance of the part's origin from the rough path's
origin polyline).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
from scipy.spatial.distance import cdist

from planner.report import NO_DEVIATION
from sim import PartSpec, World
from sim.space import ConfigLike, interpolate, place_points

#: Part travel [scene units] between the configurations compared for deviation.
DEVIATION_STEP = 1.0


def _densify(world: World, path: Sequence[ConfigLike], step: float) -> np.ndarray:
    """Configurations along ``path`` at most ``step`` of part travel apart."""
    return _densify_counts(world, path, step)[0]


def _densify_counts(world: World, path: Sequence[ConfigLike], step: float) -> tuple[np.ndarray, np.ndarray]:
    """`_densify`, and how many configurations each motion adds after its start (len(path) - 1)."""
    if world.space == "se2":  # vectorised: linear in x, y and along the short way in yaw
        q = np.asarray(path, dtype=np.float64).reshape(len(path), 3)
        d = q[1:] - q[:-1]
        d[:, 2] = (d[:, 2] + math.pi) % (2 * math.pi) - math.pi
        bound = np.hypot(d[:, 0], d[:, 1]) + world.part_radius * np.abs(d[:, 2])  # `World.distance_bound`
        counts = np.maximum(1, np.ceil(bound / step)).astype(np.int64)
        seg = np.repeat(np.arange(len(d)), counts)
        k = np.arange(len(seg)) - np.repeat(np.cumsum(counts) - counts, counts) + 1  # 1..n within each segment
        return np.vstack([q[:1], q[seg] + (k / counts[seg])[:, None] * d[seg]]), counts
    out: list[np.ndarray] = [np.asarray(path[0], dtype=np.float64)]
    ns: list[int] = []
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(math.ceil(world.distance_bound(a, b) / step)))
        out.extend(interpolate(world.space, a, b, i / n) for i in range(1, n + 1))
        ns.append(n)
    return np.asarray(out), np.asarray(ns, dtype=np.int64)


@functools.lru_cache(maxsize=16)
def _part_corners(part: PartSpec, space: str) -> np.ndarray:
    pts = part.points()
    if space == "se2":
        pts = pts.copy()
        pts[:, 2] = 0.0
    return np.unique(np.round(pts, 9), axis=0)


def part_corners(world: World) -> np.ndarray:
    """The part's distinct corners in its frame (z dropped for se2), cached per part."""
    return _part_corners(world.scene.part, world.space)


def placements(world: World, configs: Sequence[ConfigLike] | np.ndarray, pts: np.ndarray | None = None) -> np.ndarray:
    """The part's corner points placed at each configuration (N x C x 3)."""
    return place_points(world.space, configs, part_corners(world) if pts is None else pts)


class RoughPath:
    """The rough path's placements, computed once, for fast deviation queries.

    Args:
        world: The world (its part and space).
        rough: The rough path's configurations.
        step: Part travel between compared configurations [scene units].
    """

    def __init__(self, world: World, rough: Sequence[ConfigLike], step: float = DEVIATION_STEP) -> None:
        self.world = world
        self.step = step
        self._pts = part_corners(world)
        self._k = 2 if world.space == "se2" else 3  # se2 placements all lie in z = 0
        placed = placements(world, _densify(world, rough, step), self._pts) if len(rough) else np.zeros((0, 1, 3))
        # one contiguous (R x k) array per corner, for scipy's C distance loops
        self._corners = [np.ascontiguousarray(placed[:, c, : self._k]) for c in range(placed.shape[1])]
        self._n = len(placed)
        dense = _densify(world, rough, step) if len(rough) else np.zeros((0, 3))
        self._origins = np.ascontiguousarray(dense[:, : self._k])

    def deviation(self, path: Sequence[ConfigLike], *, origin: bool = True) -> dict[str, float]:
        """Workspace distance from ``path`` to the rough path [scene units].

        For each configuration along ``path`` (every ``step`` of part travel):
        ``mean``/``max``, the distance to the closest rough-path
        configuration, where the distance of two placements is the largest
        displacement of any of the part's corners; ``origin_mean``/``origin_max``
        (with ``origin``), the distance of the part's origin to the closest
        point of the rough path's origins (densified every ``step``).
        """
        if len(path) == 0 or self._n == 0:
            return {k: 0.0 for k in NO_DEVIATION if origin or not k.startswith("origin")}
        dense = _densify(self.world, path, self.step)
        out = self._corner_deviation(dense)
        if origin:
            o = np.sqrt(cdist(dense[:, : self._k], self._origins, "sqeuclidean").min(axis=1))
            out["origin_mean"], out["origin_max"] = float(o.mean()), float(o.max())
        return out

    def motion_deviations(self, path: Sequence[ConfigLike]) -> tuple[np.ndarray, np.ndarray]:
        """The largest corner and origin deviation of each motion of ``path`` (two arrays of len(path) - 1).

        The same measure as `deviation` on each motion alone, in one pass over the whole path.
        """
        if len(path) < 2 or self._n == 0:
            return np.zeros(max(0, len(path) - 1)), np.zeros(max(0, len(path) - 1))
        dense, counts = _densify_counts(self.world, path, self.step)
        corner = self._corner_distances(dense)
        origin = np.sqrt(cdist(dense[:, : self._k], self._origins, "sqeuclidean").min(axis=1))
        starts = np.cumsum(counts) - counts  # index of each motion's first vertex in ``dense``

        def per_motion(v: np.ndarray) -> np.ndarray:
            # a motion's points: its first vertex, then its own ``counts`` points
            return np.maximum(v[starts], np.maximum.reduceat(v[1:], starts))

        return per_motion(corner), per_motion(origin)

    def _corner_distances(self, dense: np.ndarray) -> np.ndarray:
        p = placements(self.world, dense, self._pts)
        # squared corner displacements, corner by corner (P x R each); the worst corner
        # per pair, then the closest rough configuration per path configuration
        k = self._k
        worst = cdist(p[:, 0, :k], self._corners[0], "sqeuclidean")
        for c in range(1, len(self._corners)):
            np.maximum(worst, cdist(p[:, c, :k], self._corners[c], "sqeuclidean"), out=worst)
        return np.asarray(np.sqrt(worst.min(axis=1)))

    def _corner_deviation(self, dense: np.ndarray) -> dict[str, float]:
        best = self._corner_distances(dense)
        return {"mean": float(best.mean()), "max": float(best.max())}


def deviation(world: World, path: Sequence[ConfigLike], rough: Sequence[ConfigLike]) -> dict[str, float]:
    """Workspace distance from ``path`` to ``rough`` (see `RoughPath.deviation`)."""
    return RoughPath(world, rough).deviation(path)


def shortcut(
    world: World,
    path: Sequence[ConfigLike],
    rough: RoughPath | None = None,
    limit: float = math.inf,
    *,
    slack: float = math.inf,
) -> list[np.ndarray]:
    """Greedy shortcuts of a valid piecewise-straight path, checked by `World.check_motion`.

    From each kept vertex, the farthest vertex a valid straight motion
    reaches: the last vertex is tried first and the jump halved on every
    failure, down to the next vertex (whose motion is part of the valid path).
    Deterministic, and O(log n) motion checks per kept vertex, where OMPL's
    random vertex reduction spends about two per vertex of the input.

    With a ``rough`` path, a jump also fails when its corner deviation from
    it exceeds ``limit``, however far the piece it replaces was: a detour
    beyond the limit is cut only by jumps within it, never traded for
    another one. With a finite ``slack`` it also fails when its deviation,
    by the corner or by the origin measure, exceeds the largest of the
    piece it replaces by more than ``slack``: a shortcut may straighten the
    path, not take it away from where the user moved (a limit set by the
    user's deepest push would otherwise let a jump stray that far in free
    space too).
    """
    cfgs = [np.asarray(q, dtype=np.float64) for q in path]
    out = cfgs[:1]
    i, n = 0, len(cfgs)
    local = rough is not None and math.isfinite(slack)
    # each motion's deviation (corner, origin), for the pieces a jump replaces
    own_corner, own_origin = rough.motion_deviations(cfgs) if local and rough is not None else (None, None)

    def far(a: int, b: int) -> bool:
        if rough is None:
            return False
        dev = rough.deviation([cfgs[a], cfgs[b]], origin=local)
        if dev["max"] > limit + 1e-9:
            return True
        if not local:
            return False
        assert own_corner is not None and own_origin is not None
        return bool(
            dev["max"] > float(own_corner[a:b].max()) + slack + 1e-9
            or dev["origin_max"] > float(own_origin[a:b].max()) + slack + 1e-9
        )

    while i < n - 1:
        j = n - 1
        while j > i + 1 and (far(i, j) or not world.check_motion(cfgs[i], cfgs[j]).valid):
            j = i + (j - i) // 2
        out.append(cfgs[j])
        i = j
    return out


def smooth_within(
    world: World,
    path: Sequence[ConfigLike],
    rough: RoughPath,
    *,
    limit: float,
    window: int = 12,
    slack: float = math.inf,
) -> list[np.ndarray]:
    """Shortcut ``path`` window by window, keeping each window within ``limit`` of ``rough``.

    Each window gets `shortcut` with the rough path: every straight jump is
    valid and lies within ``limit`` of the rough path (and within ``slack``
    of the deviation of the piece it replaces); a piece beyond the limit (a
    connection's detour) stays only where no jump within it replaces it.

    Args:
        world: The world whose motion check the shortcuts pass.
        path: A valid path.
        rough: The user's rough path.
        limit: Largest deviation [scene units] a shortcut may reach.
        window: Path vertices per window.
        slack: How much farther from ``rough`` [scene units] than the piece
            it replaces a shortcut may go, by either measure (`shortcut`).
    """
    cfgs = [np.asarray(q, dtype=np.float64) for q in path]
    if len(cfgs) < 3:
        return cfgs
    out: list[np.ndarray] = [cfgs[0]]
    for s in range(0, len(cfgs) - 1, window):
        chunk = cfgs[s : min(len(cfgs), s + window + 1)]
        if len(chunk) >= 3:
            chunk = shortcut(world, chunk, rough, limit, slack=slack)
        out.extend(chunk[1:])
    return out

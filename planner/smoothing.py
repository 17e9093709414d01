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
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree
from scipy.spatial.distance import cdist

from planner.report import NO_DEVIATION
from sim import PartSpec, World
from sim.space import (
    POSITION_DIM,
    ConfigLike,
    axis_angle_quaternion,
    config_dim,
    displacement_bounds,
    interpolate,
    interpolate_many,
    place_points,
    poses,
    quat_angle,
    wrap_angles,
)

#: Part travel [scene units] between the configurations compared for deviation.
DEVIATION_STEP = 1.0


def _densify(world: World, path: Sequence[ConfigLike], step: float) -> np.ndarray:
    """Configurations along ``path`` at most ``step`` of part travel apart."""
    return _densify_counts(world, path, step)[0]


def _densify_counts(world: World, path: Sequence[ConfigLike], step: float) -> tuple[np.ndarray, np.ndarray]:
    """`_densify`, and how many configurations each motion adds after its start (len(path) - 1)."""
    q = np.asarray(path, dtype=np.float64).reshape(len(path), config_dim(world.space))
    bound = displacement_bounds(world.space, q[:-1], q[1:], world.part_radius)  # `World.distance_bound`
    counts = np.maximum(1, np.ceil(bound / step)).astype(np.int64)
    seg = np.repeat(np.arange(len(counts)), counts)
    k = np.arange(len(seg)) - np.repeat(np.cumsum(counts) - counts, counts) + 1  # 1..n within each segment
    return np.vstack([q[:1], interpolate_many(world.space, q[seg], q[seg + 1], k / counts[seg])]), counts


@functools.lru_cache(maxsize=16)
def _part_corners(part: PartSpec, space: str) -> np.ndarray:
    pts = part.points()
    if space == "se2":
        pts = pts.copy()
        pts[:, 2] = 0.0
    pts = np.unique(np.round(pts, 9), axis=0)
    # a point's displacement between two placements is convex in the point: its largest over the part is
    # reached at a vertex of the part's hull, so the others add nothing to the corner measure
    try:
        hull = ConvexHull(pts[:, :2] if space == "se2" else pts)
    except (QhullError, ValueError):  # a flat part (or fewer than a simplex's points): keep them all
        return pts
    return np.asarray(pts[np.sort(hull.vertices)])


def part_corners(world: World) -> np.ndarray:
    """The part's distinct hull corners in its frame (z dropped for se2), cached per part."""
    return _part_corners(world.scene.part, world.space)


def placements(world: World, configs: Sequence[ConfigLike] | np.ndarray, pts: np.ndarray | None = None) -> np.ndarray:
    """The part's corner points placed at each configuration (N x C x 3)."""
    return place_points(world.space, configs, part_corners(world) if pts is None else pts)


@dataclass(frozen=True)
class OriginProfile:
    """The origin distance from the rough path along a path (`RoughPath.origin_profile`).

    Attributes:
        travel: Part travel from the path's start to each point [scene units].
        origin: Origin distance at each point [scene units].
        vertex: Index of each path vertex among the points.
    """

    travel: np.ndarray
    origin: np.ndarray
    vertex: np.ndarray


#: How many corners, far apart, give the corner measure's lower bound (`RoughPath.corner_distances`).
PROBE_CORNERS = 4
#: Parts with at most this many hull corners are measured against every rough placement, without pruning.
FEW_CORNERS = 32
#: How many corners, far apart, bound the measure of a pair from below before it is measured over every
#: corner (parts of more than `FEW_CORNERS`): a pair whose bound is no closer than the best found is
#: never measured in full.
BOUND_CORNERS = 24
#: Pairs per configuration measured in full in each round of `RoughPath._refine`, the lowest bounds first.
REFINE_ROUND = 2


def _spread(pts: np.ndarray, count: int) -> list[int]:
    """Indices of up to ``count`` of ``pts`` far apart: the farthest from their centroid, then farthest-first."""
    d = np.linalg.norm(pts - pts.mean(axis=0), axis=1)
    out = [int(np.argmax(d))]
    gap = np.linalg.norm(pts - pts[out[0]], axis=1)
    while len(out) < min(count, len(pts)):
        out.append(int(np.argmax(gap)))
        gap = np.minimum(gap, np.linalg.norm(pts - pts[out[-1]], axis=1))
    return out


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
        self._k = POSITION_DIM[world.space]  # se2 placements all lie in z = 0
        dense = _densify(world, rough, step) if len(rough) else np.zeros((0, config_dim(world.space)))
        self._n = len(dense)
        self._rot, self._pos = poses(world.space, dense)  # R x 3 x 3, R x 3
        # corners far apart, farthest first: the first few key the k-d tree, more bound a pair from below
        self._bound = _spread(self._pts, max(BOUND_CORNERS, PROBE_CORNERS))
        self._probe = self._bound[:PROBE_CORNERS]
        self._tree = None
        if self._n:
            probes = placements(world, dense, self._pts[self._probe])[:, :, : self._k]
            self._tree = cKDTree(probes.reshape(self._n, -1))
        # each corner's monomials, so that a pair's squared displacement of all corners is one product
        x, y, z = self._pts[:, 0], self._pts[:, 1], self._pts[:, 2]
        self._monomials = np.column_stack(
            [x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z, 2 * x, 2 * y, 2 * z, np.ones_like(x)]
        ).T
        # a part of few corners: all of them placed along the rough path, for the plain product of every pair
        self._placed = (
            np.ascontiguousarray(placements(world, dense, self._pts)[:, :, : self._k].transpose(1, 0, 2))
            if self._n and len(self._pts) <= FEW_CORNERS
            else None
        )  # C x R x k
        self._bound_placed = (
            placements(world, dense, self._pts[self._bound])[:, :, : self._k]
            if self._n and self._placed is None
            else None
        )  # R x B x k
        self._origins = np.ascontiguousarray(dense[:, : self._k])
        self._origin_tree = cKDTree(self._origins) if self._n else None
        # the origin polyline's segments, and half the longest (how far past the nearest origin to look)
        self._links = np.diff(self._origins, axis=0)
        self._half_link = 0.5 * float(np.linalg.norm(self._links, axis=1).max(initial=0.0))

    def deviation(self, path: Sequence[ConfigLike], *, origin: bool = True) -> dict[str, float]:
        """Workspace distance from ``path`` to the rough path [scene units].

        For each configuration along ``path`` (every ``step`` of part travel):
        ``mean``/``max``, the distance to the closest rough-path
        configuration, where the distance of two placements is the largest
        displacement of any of the part's corners; ``origin_mean``/``origin_max``
        (with ``origin``), the distance of the part's origin to the rough
        path's origin polyline (`polyline_distances`: exact, where the
        smoothing's `origin_distances` reads up to half a step more). The
        origin's mean is over the origin's own travel (`travel_mean`), as a
        distance along a path is averaged: a turn in place moves the part's
        rim, so the configurations come dense there, but not the origin, and
        counted one by one they read a wrong side's mean up to 0.2 high.
        """
        if len(path) == 0 or self._n == 0:
            return {k: 0.0 for k in NO_DEVIATION if origin or not k.startswith("origin")}
        dense = _densify(self.world, path, self.step)
        out = self._corner_deviation(dense)
        if origin:
            o = self.polyline_distances(dense)
            out["origin_mean"], out["origin_max"] = travel_mean(dense[:, : self._k], o), float(o.max())
        return out

    def origin_distances(self, configs: np.ndarray) -> np.ndarray:
        """The distance of each configuration's origin to the closest densified rough-path origin.

        The smoothing's measure: quick (one k-d tree query), and at most half
        a densified step (``step`` of part travel) above `polyline_distances`.
        """
        if self._origin_tree is None:
            return np.full(len(configs), np.inf)
        return np.asarray(self._origin_tree.query(np.asarray(configs)[:, : self._k])[0], dtype=np.float64)

    def nearest_origin(self, position: np.ndarray) -> np.ndarray:
        """The densified rough-path origin closest to ``position``'s origin (k)."""
        return np.asarray(self._origins[int(np.argmin(((self._origins - position[: self._k]) ** 2).sum(axis=1)))])

    def polyline_distances(self, configs: np.ndarray) -> np.ndarray:
        """The distance of each configuration's origin to the rough path's origin polyline, exact (the report's).

        The nearest densified origin, at d, bounds the distance; a segment with a point within d has an end
        within d plus half its length, so only the segments at the origins that near are measured (a k-d
        tree finds them). Between two samples the origins move straight, so the polyline is the path's.
        """
        pts = np.asarray(configs)[:, : self._k]
        n = len(pts)
        if self._origin_tree is None:
            return np.full(n, np.inf)
        d0 = np.asarray(self._origin_tree.query(pts)[0], dtype=np.float64).reshape(n)
        if self._n < 2 or n == 0:
            return d0
        near = self._origin_tree.query_ball_point(pts, d0 + self._half_link + 1e-12)
        counts = np.fromiter((len(x) for x in near), dtype=np.int64, count=n)
        idx = np.fromiter((i for x in near for i in x), dtype=np.int64, count=int(counts.sum()))
        who = np.repeat(np.arange(n), counts)
        seg = np.clip(np.concatenate([idx - 1, idx]), 0, self._n - 2)  # the segments on either side
        who = np.concatenate([who, who])
        a, ab = self._origins[seg], self._links[seg]
        t = np.clip(np.einsum("ij,ij->i", pts[who] - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
        d = np.linalg.norm(pts[who] - (a + t[:, None] * ab), axis=1)
        np.minimum.at(d0, who, d)
        return d0

    def corner_distances(self, configs: np.ndarray) -> np.ndarray:
        """The corner measure of each configuration: its largest corner displacement from the closest rough placement."""
        return self._corner_distances(configs)

    def origin_profile(self, path: Sequence[ConfigLike]) -> OriginProfile:
        """The origin distance along ``path`` (every ``step`` of part travel), for pointwise comparisons."""
        dense, counts = _densify_counts(self.world, path, self.step)
        q = np.asarray(path, dtype=np.float64).reshape(len(path), config_dim(self.world.space))
        travel = displacement_bounds(self.world.space, q[:-1], q[1:], self.world.part_radius)
        cum = np.concatenate([[0.0], np.cumsum(np.repeat(travel / counts, counts))])
        return OriginProfile(cum, self.origin_distances(dense), np.concatenate([[0], np.cumsum(counts)]))

    def motion_deviations(self, path: Sequence[ConfigLike]) -> tuple[np.ndarray, np.ndarray]:
        """The largest corner and origin deviation of each motion of ``path`` (two arrays of len(path) - 1).

        The same measure as `deviation` on each motion alone, in one pass over the whole path.
        """
        if len(path) < 2 or self._n == 0:
            return np.zeros(max(0, len(path) - 1)), np.zeros(max(0, len(path) - 1))
        dense, counts = _densify_counts(self.world, path, self.step)
        corner = self._corner_distances(dense)
        origin = self.origin_distances(dense)
        starts = np.cumsum(counts) - counts  # index of each motion's first vertex in ``dense``

        def per_motion(v: np.ndarray) -> np.ndarray:
            # a motion's points: its first vertex, then its own ``counts`` points
            return np.maximum(v[starts], np.maximum.reduceat(v[1:], starts))

        return per_motion(corner), per_motion(origin)

    def _corner_distances(self, dense: np.ndarray, first: int = 8) -> np.ndarray:
        """The corner measure of each configuration of ``dense``, exact, with most rough placements pruned.

        A few of the corners (`PROBE_CORNERS`, far apart), their coordinates side by side, make a point
        per placement; the largest coordinate difference of two such points is at most the measure. So
        the measure is taken exactly against the ``first`` rough placements nearest in that (Chebyshev)
        distance, then against all within the best of those (a k-d tree finds both). Beyond the
        nearest, only the pairs that a bound from more corners does not rule out are measured in full
        (`_refine`).
        """
        n = len(dense)
        if self._tree is None or n == 0:  # no rough path: nothing is close
            return np.full(n, np.inf)
        if self._placed is not None:
            return self._every_pair(dense)
        few = placements(self.world, dense, self._pts[self._bound])[:, :, : self._k]
        keys = few[:, : len(self._probe)].reshape(n, -1)  # the probe corners lead the bound's
        rot, pos = poses(self.world.space, dense)
        m = min(first, self._n)
        _, near = self._tree.query(keys, k=m, p=np.inf)
        near = np.asarray(near).reshape(n, m)
        best = np.maximum(self._pair_sq(rot, pos, np.arange(n), near[:, 0]), 0.0)  # the nearest, in full
        self._refine(rot, pos, few, np.repeat(np.arange(n), m - 1), near[:, 1:].reshape(-1), best)
        i, j = self._ball_pairs(keys, np.sqrt(best))
        self._refine(rot, pos, few, i, j, best)
        return np.asarray(np.sqrt(np.maximum(best, 0.0)))

    def corner_capped(self, configs: np.ndarray, cap: float) -> np.ndarray:
        """The corner measure of each configuration where it is at most ``cap`` (`corner_distances`), else inf.

        Only the rough placements within ``cap`` by the probe corners' bound (`_corner_distances`) can
        be that close, so only those are measured; the closest of them is the closest of all when it
        is within ``cap``. A part of few corners is measured against every rough placement instead, as
        `corner_distances` measures it: one product per corner is cheaper than the pruning's queries.
        """
        n = len(configs)
        out = np.full(n, np.inf)
        if self._tree is None or n == 0:
            return out
        if self._placed is not None:
            out = self._every_pair(np.asarray(configs))
            out[out > cap] = np.inf
            return out
        few = placements(self.world, configs, self._pts[self._bound])[:, :, : self._k]
        i, j = self._ball_pairs(few[:, : len(self._probe)].reshape(n, -1), cap)
        if len(i):
            rot, pos = poses(self.world.space, configs)
            above = np.nextafter(cap * cap, np.inf)  # a pair exactly at the cap still counts
            best = np.full(n, above)
            self._refine(rot, pos, few, i, j, best)
            out = np.where(best < above, np.sqrt(np.maximum(best, 0.0)), np.inf)
            out[out > cap] = np.inf
        return out

    def _ball_pairs(self, keys: np.ndarray, radius: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(query, rough placement) index pairs within ``radius`` of each key by the probe corners' bound."""
        assert self._tree is not None
        balls = self._tree.query_ball_point(keys, radius * (1.0 + 1e-9) + 1e-12, p=np.inf, return_sorted=False)
        sizes = np.fromiter((len(b) for b in balls), dtype=np.int64, count=len(keys))
        if not sizes.sum():
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        j = np.concatenate([np.asarray(b, dtype=np.int64) for b in balls])
        return np.repeat(np.arange(len(keys)), sizes), j

    def _refine(
        self, rot: np.ndarray, pos: np.ndarray, few: np.ndarray, i: np.ndarray, j: np.ndarray, best: np.ndarray
    ) -> None:
        """Lower ``best[i]`` (squared) to the measure of each pair (pose ``i``, rough pose ``j``) below it, in place.

        Exact, and cheaper than measuring every pair over every corner: a pair's largest squared
        displacement of `BOUND_CORNERS` of the corners (``few``: those corners placed at each pose,
        N x B x k) is at most its measure, so a pair whose bound is not below ``best`` cannot lower it.
        The rest are measured in full in rounds, the lowest bounds of each configuration first
        (`REFINE_ROUND`), and what the new best rules out is dropped.
        """
        if not len(i):
            return
        bound = self._few_sq(few, i, j)
        keep = bound < best[i]
        order = np.lexsort((bound[keep], i[keep]))
        i, j, bound = i[keep][order], j[keep][order], bound[keep][order]
        while len(i):
            rank = np.arange(len(i)) - np.searchsorted(i, i)  # place among its configuration's pairs
            now = rank < REFINE_ROUND
            np.minimum.at(best, i[now], self._pair_sq(rot, pos, i[now], j[now]))
            rest = ~now
            rest[rest] = bound[rest] < best[i[rest]]
            i, j, bound = i[rest], j[rest], bound[rest]

    def _few_sq(self, few: np.ndarray, i: np.ndarray, j: np.ndarray, block: int = 1_000_000) -> np.ndarray:
        """The largest squared displacement of the bound corners between pose ``i`` and rough pose ``j``."""
        assert self._bound_placed is not None
        out = np.empty(len(i))
        step = max(1, block // few[0].size)
        for s in range(0, len(i), step):
            gap = few[i[s : s + step]] - self._bound_placed[j[s : s + step]]
            out[s : s + step] = np.einsum("pck,pck->pc", gap, gap).max(axis=1)
        return out

    def _every_pair(self, dense: np.ndarray, block: int = 2_000_000) -> np.ndarray:
        """`_corner_distances` by every pair and corner: faster than pruning when the part has few corners."""
        assert self._placed is not None
        p = placements(self.world, dense, self._pts)[:, :, : self._k]
        out = np.empty(len(dense))
        rows = max(1, block // max(1, self._n))
        for s in range(0, len(dense), rows):
            q = p[s : s + rows]
            worst = cdist(q[:, 0], self._placed[0], "sqeuclidean")
            for c in range(1, len(self._placed)):
                np.maximum(worst, cdist(q[:, c], self._placed[c], "sqeuclidean"), out=worst)
            out[s : s + rows] = worst.min(axis=1)
        return np.asarray(np.sqrt(out))

    def _pair_sq(
        self, rot: np.ndarray, pos: np.ndarray, i: np.ndarray, j: np.ndarray, block: int = 1_000_000
    ) -> np.ndarray:
        """The largest squared corner displacement between pose ``i`` and rough pose ``j``, pair by pair.

        A corner x moves by M x + d (M and d: the two rotations' and positions' differences); its squared
        length x'M'Mx + 2 d'Mx + d'd is a quadratic in x, so all corners' are one product of the pair's ten
        coefficients with the corners' monomials.
        """
        out = np.empty(len(i))
        step = max(1, block // max(1, self._monomials.shape[1]))
        for s in range(0, len(i), step):
            a, b = i[s : s + step], j[s : s + step]
            mm = rot[a] - self._rot[b]
            d = pos[a] - self._pos[b]
            g = np.einsum("pki,pkj->pij", mm, mm)
            h = np.einsum("pki,pk->pi", mm, d)
            coef = np.column_stack(
                [g[:, 0, 0], g[:, 1, 1], g[:, 2, 2], g[:, 0, 1], g[:, 0, 2], g[:, 1, 2], h, np.einsum("pk,pk->p", d, d)]
            )
            out[s : s + step] = (coef @ self._monomials).max(axis=1)
        return out

    def _corner_deviation(self, dense: np.ndarray) -> dict[str, float]:
        best = self._corner_distances(dense)
        return {"mean": float(best.mean()), "max": float(best.max())}


def travel_mean(points: np.ndarray, values: np.ndarray) -> float:
    """The mean of ``values`` (one per point) over the travel along ``points`` (N x k), by trapezoids.

    Each stretch between two points counts by its length, so the mean is per unit of travel; with no
    travel at all, the plain mean.
    """
    v = np.asarray(values, dtype=np.float64)
    if len(v) < 2:
        return float(v.mean()) if len(v) else 0.0
    lengths = np.linalg.norm(np.diff(np.asarray(points, dtype=np.float64), axis=0), axis=1)
    total = float(lengths.sum())
    if total <= 0.0:
        return float(v.mean())
    return float((0.5 * (v[:-1] + v[1:]) * lengths).sum() / total)


def deviation(world: World, path: Sequence[ConfigLike], rough: Sequence[ConfigLike]) -> dict[str, float]:
    """Workspace distance from ``path`` to ``rough`` (see `RoughPath.deviation`)."""
    return RoughPath(world, rough).deviation(path)


#: Turns [rad] tried with each move of a vertex's origin towards the user's path (about the origin; se3:
#: about each world axis): where the wall is in the way of a move alone, a turn lets the part keep the
#: user's position and swing the end that is in the way. Smallest first (0, -0.05, 0.05, ...): of two
#: moves equally close to the user, by the origin and by the corners, the draw keeps the smaller turn.
DRAW_TURNS = tuple(sorted((float(a) for a in np.round(np.linspace(-0.4, 0.4, 17), 3)), key=lambda a: (abs(a), a)))
#: How far along the way from a vertex's origin to the user's path a move goes.
DRAW_FRACTIONS = (1.0, 0.75, 0.5, 0.25)
#: Vertices whose origin lies within this of the user's path [scene units] are left as they are.
DRAW_FROM = 1.0
#: Moves tried per vertex, pass and fraction (the closest to the user first), and passes over the path.
DRAW_TRIES = 12
DRAW_PASSES = 2
#: Rounds in which a vertex whose every valid move its motions block gets a vertex halfway along
#: each of them, and the draw one more pass (a detour's peak the neighbours pin in place).
DRAW_SPLITS = 2
#: The least gain in origin distance [scene units] for which a vertex is moved.
DRAW_GAIN = 0.1


def valid_between(world: World, before: ConfigLike, q: ConfigLike, after: ConfigLike) -> bool:
    """Whether ``q`` is valid and so are the motions to it from ``before`` and from it to ``after``."""
    return world.is_valid(q) and motions_clear(world, before, q, after)


def motions_clear(world: World, before: ConfigLike, q: ConfigLike, after: ConfigLike) -> bool:
    """Whether the motions to ``q`` from ``before`` and from it to ``after`` are valid (``q`` itself is not asked).

    The motion on to ``after`` is checked first: the draw moves vertices in
    path order, so ``before`` was drawn towards the user already and
    ``after`` not yet, and the motion on is the one that fails (56 of the 57
    failed motions in the draws of the three r5 bench takes). The answer is
    the same in either order; a failure found first costs the other
    motion's checks no more.
    """
    return world.check_motion(q, after).valid and world.check_motion(before, q).valid


@functools.lru_cache(maxsize=2)
def _draw_turns(space: str) -> np.ndarray:
    """The turns of `DRAW_TURNS` in order: se2, yaw offsets; se3, xyzw quaternions about each world axis
    (the turn of 0 once)."""
    if space == "se2":
        return np.asarray(DRAW_TURNS)
    quats = []
    for a in DRAW_TURNS:
        axes = ((0.0, 0.0, 1.0),) if a == 0.0 else ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
        quats += [axis_angle_quaternion(axis, a) for axis in axes]
    return np.asarray(quats)


@functools.lru_cache(maxsize=2)
def _draw_turn_angles(space: str) -> np.ndarray:
    """How far [rad] each turn of `_draw_turns` turns the part (se3: the angle of each quaternion)."""
    if space == "se2":
        return np.abs(np.asarray(DRAW_TURNS))
    return np.asarray([quat_angle(q, (0.0, 0.0, 0.0, 1.0)) for q in _draw_turns(space)])


def draw_swings(space: str, radius: float) -> np.ndarray:
    """How far each turn of `_draw_turns` swings a point ``radius`` from the origin: its chord, 2 r sin(a / 2)."""
    return 2.0 * radius * np.sin(_draw_turn_angles(space) / 2.0)


def _draw_moves(space: str, q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``q`` with its origin moved each of `DRAW_FRACTIONS` of the way to ``target`` and turned by each of
    `DRAW_TURNS` (M x dim: by fraction, then by turn)."""
    k = target.shape[0]
    turns = _draw_turns(space)
    origins = q[None, :k] + np.asarray(DRAW_FRACTIONS)[:, None] * (target - q[:k])[None, :]  # F x k
    out = np.repeat(q[None, :], len(DRAW_FRACTIONS) * len(turns), axis=0)
    out[:, :k] = np.repeat(origins, len(turns), axis=0)
    if space == "se2":
        out[:, 2] = wrap_angles(q[2] + np.tile(turns, len(DRAW_FRACTIONS)))
    else:  # each turn applied after the vertex's own rotation (Hamilton product turn * q)
        ax, ay, az, aw = turns[:, 0], turns[:, 1], turns[:, 2], turns[:, 3]
        bx, by, bz, bw = q[3], q[4], q[5], q[6]
        rot = np.column_stack(
            [
                aw * bx + ax * bw + ay * bz - az * by,
                aw * by - ax * bz + ay * bw + az * bx,
                aw * bz + ax * by - ay * bx + az * bw,
                aw * bw - ax * bx - ay * by - az * bz,
            ]
        )
        out[:, 3:] = np.tile(rot, (len(DRAW_FRACTIONS), 1))
    return out


def towards_user(
    world: World, path: Sequence[ConfigLike], rough: RoughPath, *, limit: float, checks: int
) -> list[np.ndarray]:
    """``path`` with each inner vertex whose origin strayed from the user's path drawn back towards it.

    A connected path keeps the seeds, and a seed retracted out of a wall the
    user pushed deep into lands about the push's depth away, by a move that
    frees the whole part, while the user's hand is at the part's origin.
    Each vertex whose origin lies farther than `DRAW_FROM` from the rough
    path's origins is tried with its origin moved `DRAW_FRACTIONS` of the way
    to the closest of them and turned by `DRAW_TURNS` (a turn about the
    origin frees the end in the wall where a move alone cannot). The moves
    that keep the vertex's corner deviation within ``limit`` (or within its
    own motions' deviation, if larger) plus the swing of the move's own turn
    (`draw_swings`: the chord its turn moves the part's farthest point) are
    tried closest to the user first. The swing is the price of the user's
    position: where the wall holds the part off the user's path at the
    user's heading, a turn lets it follow the hand, and a turn of a rad
    moves the far corners 2 r sin(a / 2) however close the origin comes (on
    lhole r5's wrong sides the cap alone kept the origin 1.04 from the user
    on average where the walls allow 0.34; docs/benchmarks.md); a move
    without a turn gets none. Closest first means by the origin's distance,
    and of the turns at one distance, by the corner deviation (the user's
    own orientation there first, not the first
    turn the limit allows), `DRAW_TRIES` of them at each fraction (a vertex
    the wall keeps from the user's position at its closest turns still moves
    part of the way); the first that is valid, gains at least `DRAW_GAIN`
    and leaves both motions to its neighbours valid is taken.
    `DRAW_PASSES` passes (a moved vertex lets its neighbour move further;
    a vertex tried in vain is tried again only once it or a neighbour has
    moved, as its moves would be answered the same), until ``checks``
    collision checks are spent: a count, so the outcome does not depend on
    the machine's load.

    Args:
        world: The world whose checks the moved path passes.
        path: A valid path.
        rough: The user's rough path.
        limit: Largest corner deviation [scene units] a move may reach.
        checks: Budget of the whole pass [collision checks].
    """
    cfgs = [np.asarray(q, dtype=np.float64) for q in path]
    n = len(cfgs)
    if n < 3 or checks <= 0:
        return cfgs
    # the caps come from the path as connected: passes cannot ratchet a vertex's corner deviation up
    own_corner, _ = rough.motion_deviations(cfgs)
    # a turned move may stray by the corners as far as its own turn swings the part's rim on top of the cap
    swings = draw_swings(world.space, world.part_radius)
    end = world.collision_checks + checks
    # a vertex tried in vain is tried again only once it or a neighbour has moved: its moves, their
    # caps and both motions would be the same, and so would their checks' answers
    retry = [True] * n
    passes = DRAW_PASSES
    splits = 0
    done = 0
    while done < passes:
        done += 1
        origin = rough.origin_distances(np.asarray(cfgs))
        pinned: list[int] = []  # vertices whose every valid move their motions blocked
        for i in range(1, n - 1):
            if origin[i] <= DRAW_FROM or not retry[i]:
                continue
            if world.collision_checks >= end:
                return cfgs
            retry[i] = False
            q = cfgs[i]
            cap = max(limit, float(own_corner[i - 1]), float(own_corner[i])) + 1e-9
            moves = _draw_moves(world.space, q, rough.nearest_origin(q))
            gain = rough.origin_distances(moves)
            near = np.flatnonzero(gain <= origin[i] - DRAW_GAIN)
            allow = cap + swings[near % len(swings)]  # the moves run by fraction, then by turn
            corner = rough.corner_capped(moves[near], float(allow.max(initial=cap)))
            corner[corner > allow] = np.inf
            ok = near[np.isfinite(corner)]
            # the origin's distance first (a fraction's turns share it exactly), then the corners; rounded so
            # that corners equal but for rounding go by the turns' order, the smaller turn first
            ok = ok[np.lexsort((np.round(corner[np.isfinite(corner)], 9), gain[ok]))]
            first = np.flatnonzero(np.r_[True, gain[ok][1:] != gain[ok][:-1]])  # each fraction's first
            rank = np.arange(len(ok)) - np.repeat(first, np.diff(np.r_[first, len(ok)]))
            blocked = False  # some move was valid, but not its motions
            for m in ok[rank < DRAW_TRIES]:
                if not world.is_valid(moves[m]):  # `valid_between`, the vertex apart from its motions
                    continue
                blocked = True
                if motions_clear(world, cfgs[i - 1], moves[m], cfgs[i + 1]):
                    cfgs[i] = moves[m]
                    retry[i - 1] = retry[i] = retry[i + 1] = True
                    break
            else:
                if blocked:
                    pinned.append(i)
        if pinned and splits < DRAW_SPLITS and world.collision_checks < end:
            # halfway along each motion of a pinned vertex: points of valid motions, and each free to move
            # where the whole motion was not
            splits += 1
            passes += 1
            cfgs, retry = _split_at(world, cfgs, retry, pinned)
            n = len(cfgs)
            own_corner, _ = rough.motion_deviations(cfgs)
    return cfgs


def _split_at(
    world: World, cfgs: list[np.ndarray], retry: list[bool], pinned: Sequence[int]
) -> tuple[list[np.ndarray], list[bool]]:
    """``cfgs`` with a vertex halfway along each motion to and from the ``pinned`` ones; those and the new ones retried.

    A motion is split only where both halves pass `World.check_motion` themselves: the check
    samples a motion where its distances lead it, so a half is sampled at other points than the
    whole and may graze a wall the whole's samples passed by (lhole r5, a wrong side of seed 27: a
    half 0.0017 deep, beyond the tolerance, and the dense check then threw the whole smoothing away).
    """
    cut = set(pinned) | {i + 1 for i in pinned}  # the motions (i - 1, i) for i in cut
    out: list[np.ndarray] = [cfgs[0]]
    again: list[bool] = [retry[0]]
    for i in range(1, len(cfgs)):
        if i in cut:
            mid = np.asarray(interpolate(world.space, cfgs[i - 1], cfgs[i], 0.5), dtype=np.float64)
            if world.check_motion(cfgs[i - 1], mid).valid and world.check_motion(mid, cfgs[i]).valid:
                out.append(mid)
                again.append(True)
        out.append(cfgs[i])
        again.append(True if i in cut or i + 1 in cut else retry[i])
    return out, again


def _strays(
    rough: RoughPath,
    cfgs: Sequence[np.ndarray],
    a: int,
    ends: Sequence[int],
    limit: float,
    slack: float,
    own_corner: np.ndarray | None,
    profile: OriginProfile | None,
    *,
    vertex_corner: np.ndarray | None = None,
    across: bool = False,
) -> list[bool]:
    """Whether each jump from ``cfgs[a]`` to a vertex of ``ends`` strays too far from ``rough`` (see `shortcut`).

    With ``across``, a jump between two vertices beyond the limit may reach
    as far as they do even over vertices within it (`cut_beyond`'s last
    pass); else only when every vertex it replaces is beyond the limit too,
    by ``vertex_corner``, the corner deviation of each vertex of ``cfgs``
    (`RoughPath.corner_distances`; with a slack and without ``across``, the
    callers have it already).

    ``own_corner`` holds the corner deviations of the motions of ``cfgs``
    (`RoughPath.motion_deviations`) and ``profile`` their origin distances
    (`RoughPath.origin_profile`), both None without a slack. The jumps are
    measured together (one densified batch, one query of each measure): the
    shortcut asks about a kept vertex's few jumps in turn, and one call per
    jump cost more in numpy's overhead than in the measures themselves.
    """
    if not len(ends):
        return []
    world = rough.world
    local = math.isfinite(slack) and own_corner is not None and profile is not None
    q = np.asarray([cfgs[a], *(cfgs[b] for b in ends)], dtype=np.float64)
    # each jump densified as `_densify` does it alone: its start, then ``counts`` points on to its end
    bound = displacement_bounds(world.space, np.repeat(q[:1], len(ends), axis=0), q[1:], world.part_radius)
    counts = np.maximum(1, np.ceil(bound / rough.step)).astype(np.int64)
    jump_of = np.repeat(np.arange(len(ends)), counts)
    k = np.arange(len(jump_of)) - np.repeat(np.cumsum(counts) - counts, counts) + 1
    dense = interpolate_many(world.space, q[np.zeros_like(jump_of)], q[jump_of + 1], k / counts[jump_of])
    first = np.cumsum(counts + 1) - counts - 1  # where each jump's start sits once the starts are put in
    dense = np.insert(dense, first - np.arange(len(ends)), q[0], axis=0)
    origin = rough.origin_distances(dense) if local else None
    corner = rough.corner_distances(dense)
    # the least corner deviation of the vertices from ``a`` on: whether a jump replaces only vertices beyond
    # the limit, its ends included
    held = None
    if local and not across:
        assert vertex_corner is not None
        held = np.minimum.accumulate(vertex_corner[a : max(ends) + 1])

    def strays(m: int, b: int) -> bool:
        part = slice(int(first[m]), int(first[m] + counts[m] + 1))  # jump m's points in ``dense``
        worst = float(corner[part].max())
        # with the slack's rules a jump that replaces only vertices beyond the limit, its ends included, may
        # reach as far as its ends do: they stay on the path anyway. A jump over a vertex within the limit
        # keeps to it, so that vertex, a detour's neighbour, stays for `cut_beyond` to jump from (with
        # ``across``, its last pass, only the ends count)
        tips = float(corner[part.start]), float(corner[part.stop - 1])
        beyond = float(held[b - a]) if held is not None else min(tips)
        cap = max(limit, *tips) if local and beyond > limit + 1e-9 else limit
        if worst > cap + 1e-9:
            return True
        if not local:
            return False
        assert profile is not None and own_corner is not None and origin is not None
        # the origin, point by point: at each fraction of its length the jump may be at most the slack
        # farther from the user's path than the piece at the same fraction of its own (a piece close to the
        # user but for one far vertex would otherwise let a jump stay that far all along)
        lo, hi = int(profile.vertex[a]), int(profile.vertex[b])
        span = profile.travel[hi] - profile.travel[lo]
        jump = origin[part]
        if span <= 0.0:
            if jump.max() > float(profile.origin[lo : hi + 1].max()) + slack + 1e-9:
                return True
        else:
            piece = np.interp(
                np.linspace(0.0, 1.0, len(jump)), (profile.travel[lo : hi + 1] - profile.travel[lo]) / span,
                profile.origin[lo : hi + 1],
            )  # fmt: skip
            if (jump > piece + slack + 1e-9).any():
                return True
        return worst > float(own_corner[a:b].max()) + slack + 1e-9

    return [strays(m, b) for m, b in enumerate(ends)]


#: How many vertices past a run of vertices beyond the limit `cut_beyond` tries to jump to.
CUT_REACH = 4


def cut_beyond(
    world: World, path: Sequence[ConfigLike], rough: RoughPath, *, limit: float, slack: float = math.inf
) -> list[np.ndarray]:
    """``path`` without the vertices beyond ``limit`` of ``rough`` that a valid jump within it replaces.

    `shortcut` keeps a window's ends, and its halving tries only some jumps
    from each kept vertex: a detour beyond the limit can survive next to a
    jump within it. Here each run of vertices whose corner deviation exceeds
    ``limit`` is cut by a straight jump from the vertex before it to the
    first one after it, or to one of the `CUT_REACH` next, the nearest first,
    if the jump is valid and passes `shortcut`'s deviation rules.

    With a slack, a last pass then thins what is left beyond the limit
    (where a wall holds the part there, the jump around a run goes through
    the wall): from each vertex beyond the limit, the longest valid jump
    over one up to `CUT_REACH` + 1 vertices to another vertex beyond it, by
    `shortcut`'s rules but reaching as far as its two ends do, even over
    vertices within the limit. Only now: before, those vertices are the
    ends the cuts above jump from (a jump over one, between two runs, left
    the second run with no vertex within the limit before it, and so
    uncut). So go a connection's peak inside such a run, which the draw
    pulled only part of the way back (lhole r5, the wrong side of seed 48
    planned with seed 1048: a vertex 5.23 from the user by its origin
    between two at 3.48 and 4.46), and a loop whose doubling back dips
    within the limit (the shipped take's wrong side, seed 7).
    """
    cfgs = [np.asarray(q, dtype=np.float64) for q in path]
    if len(cfgs) < 3:
        return cfgs
    local = math.isfinite(slack)

    def measures() -> tuple[np.ndarray | None, OriginProfile | None]:
        return (rough.motion_deviations(cfgs)[0], rough.origin_profile(cfgs)) if local else (None, None)

    corner = list(rough.corner_distances(np.asarray(cfgs)))
    k = 1
    while k < len(cfgs) - 1:
        if corner[k] <= limit + 1e-9:
            k += 1
            continue
        m = k
        while m < len(cfgs) - 1 and corner[m] > limit + 1e-9:
            m += 1
        own_corner, profile = measures()
        reach = range(m, min(len(cfgs), m + 1 + CUT_REACH))
        answers = _strays(
            rough, cfgs, k - 1, reach, limit, slack, own_corner, profile, vertex_corner=np.asarray(corner)
        )
        for j, strays in zip(reach, answers):
            if not strays and world.check_motion(cfgs[k - 1], cfgs[j]).valid:
                del cfgs[k:j], corner[k:j]
                break
        else:
            k = m
    if local:
        # the last pass, once no run is cut any more: the vertices within the limit have served as the cuts'
        # ends, and a jump between two vertices beyond the limit may now pass over them too
        own_corner, profile = measures()
        i = 1
        while i < len(cfgs) - 2:
            if corner[i] > limit + 1e-9:
                far = [j for j in range(min(len(cfgs) - 1, i + 2 + CUT_REACH), i + 1, -1) if corner[j] > limit + 1e-9]
                for j, strays in zip(far, _strays(rough, cfgs, i, far, limit, slack, own_corner, profile, across=True)):
                    if not strays and world.check_motion(cfgs[i], cfgs[j]).valid:
                        del cfgs[i + 1 : j], corner[i + 1 : j]
                        own_corner, profile = measures()
                        break
            i += 1
    return cfgs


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
    by the corner or by the origin measure, exceeds the largest of the piece
    it replaces by more than ``slack``: a shortcut may straighten the path,
    not take it away from where the user moved (a limit set by the user's
    deepest push would otherwise let a jump stray that far in free space
    too). Bounded so by the piece, a jump that replaces only vertices beyond
    the limit, its two ends included, may reach as far as the farther end:
    the ends stay on the path whatever the jump does, and where a wall holds
    the part beyond the limit no jump within it exists. A jump over a vertex
    within the limit keeps to the limit: `cut_beyond` jumps from such
    vertices, and passes over them only last.
    """
    cfgs = [np.asarray(q, dtype=np.float64) for q in path]
    out = cfgs[:1]
    i, n = 0, len(cfgs)
    local = rough is not None and math.isfinite(slack)
    # each motion's corner deviation and the origin's along the path, for the pieces a jump replaces, and
    # each vertex's corner deviation, for whether a jump replaces only vertices beyond the limit
    own_corner = rough.motion_deviations(cfgs)[0] if local and rough is not None else None
    profile = rough.origin_profile(cfgs) if local and rough is not None else None
    vertex_corner = rough.corner_distances(np.asarray(cfgs)) if local and rough is not None else None

    while i < n - 1:
        # the jumps tried from vertex i, the last first and halved on every failure, down to the next vertex
        tries = [n - 1]
        while tries[-1] > i + 1:
            tries.append(i + (tries[-1] - i) // 2)
        longer = tries[:-1]  # the last, to the next vertex, is a motion of the valid path
        far = (
            [False] * len(longer)
            if rough is None
            else _strays(rough, cfgs, i, longer, limit, slack, own_corner, profile, vertex_corner=vertex_corner)
        )
        j = next((b for b, f in zip(longer, far) if not f and world.check_motion(cfgs[i], cfgs[b]).valid), i + 1)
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
    draw_checks: int = 0,
) -> list[np.ndarray]:
    """Shortcut ``path`` window by window, keeping each window within ``limit`` of ``rough``.

    With ``draw_checks``, the vertices that strayed from the user's path are
    drawn back towards it first (`towards_user`, within that many checks).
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
        draw_checks: Budget of `towards_user` [collision checks] (0: not drawn).
    """
    cfgs = [np.asarray(q, dtype=np.float64) for q in path]
    if len(cfgs) < 3:
        return cfgs
    if draw_checks > 0:
        cfgs = towards_user(world, cfgs, rough, limit=limit, checks=draw_checks)
    out: list[np.ndarray] = [cfgs[0]]
    for s in range(0, len(cfgs) - 1, window):
        chunk = cfgs[s : min(len(cfgs), s + window + 1)]
        if len(chunk) >= 3:
            chunk = shortcut(world, chunk, rough, limit, slack=slack)
        out.extend(chunk[1:])
    # a detour beyond the limit at a window's end, or between the halving's jumps, is cut where a jump can
    return cut_beyond(world, out, rough, limit=limit, slack=slack)

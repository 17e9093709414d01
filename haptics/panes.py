"""The orthographic views of the window: a 2D projection of the scene (`Pane`), hulls and cuts of shapes in it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise, K x 2) of 2D points (N x 2), by the monotone chain.

    It runs some thirty times a frame (every piece of the part, the ghost and
    the goal in every view), so the points are turned into Python floats in
    one call and the turn test is written out.
    """
    arr = np.asarray(points, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"convex_hull takes N x 2 points, got shape {arr.shape}")
    pts: list[tuple[float, float]] = sorted({(x, y) for x, y in arr.tolist()})
    if len(pts) <= 2:
        return np.asarray(pts)

    def chain(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2:
                o, a = out[-2], out[-1]
                if (a[0] - o[0]) * (p[1] - o[1]) - (a[1] - o[1]) * (p[0] - o[0]) > 0:
                    break
                out.pop()
            out.append(p)
        return out

    return np.array(chain(pts)[:-1] + chain(pts[::-1])[:-1])


@dataclass(frozen=True)
class Pane:
    """One orthographic view: two world axes mapped onto a rectangle of the window.

    Attributes:
        label: What the view is called on screen ("top (x-y)"), or "" for none.
        axes: World axes (0 x, 1 y, 2 z) drawn rightward and upward.
        origin: Window pixel of the view's top-left corner [px].
        scale: Pixels per scene unit.
        low: World coordinate of the left edge along ``axes[0]`` [scene units].
        high: World coordinate of the top edge along ``axes[1]`` [scene units].
        clip: The view's rectangle (x, y, w, h) [px] drawing is clipped to, or None (no clip).
        cut: The world axis the view looks along, when obstacles are shown cut through the
            part's position on it (their full silhouettes pale behind), or None: shown whole.
    """

    label: str
    axes: tuple[int, int]
    origin: tuple[float, float]
    scale: float
    low: float
    high: float
    clip: tuple[int, int, int, int] | None = None
    cut: int | None = None

    def to_screen(self, points: np.ndarray) -> list[tuple[float, float]]:
        """World points (N x k, k > both axes; scene units) as window pixels."""
        pts = np.asarray(points, dtype=np.float64)
        pts = pts.reshape(-1, pts.shape[-1])
        u, v = pts[:, self.axes[0]], pts[:, self.axes[1]]
        sx = self.origin[0] + (u - self.low) * self.scale
        sy = self.origin[1] + (self.high - v) * self.scale
        return [(float(a), float(b)) for a, b in zip(sx, sy)]

    def direction(self, vec: tuple[float, ...] | np.ndarray) -> np.ndarray:
        """A world vector's projection as a screen direction (y grows downward), unnormalised."""
        return np.array([float(vec[self.axes[0]]), -float(vec[self.axes[1]])])


#: The se3 views: label, axes, and the 2 x 2 grid cell (column, row); the top-right cell holds the 3D view.
SE3_PANES: tuple[tuple[str, tuple[int, int], tuple[int, int]], ...] = (
    ("top (x-y)", (0, 1), (0, 0)),
    ("front (x-z)", (0, 2), (0, 1)),
    ("side (y-z)", (1, 2), (1, 1)),
)
#: Pixels between two views of the grid.
PANE_GAP = 14


def section(points: np.ndarray, axis: int, at: float, axes: tuple[int, int]) -> np.ndarray | None:
    """The cut of the convex hull of ``points`` (N x 3) by the plane ``axis = at``, as a polygon in ``axes``.

    Every segment between two points that crosses the plane is intersected
    with it; the hull's edges are among those segments, so the convex hull of
    the crossings is the exact cut. Returns K x 2 (counter-clockwise) or None
    where the plane misses the shape.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    d = pts[:, axis] - at
    i, j = np.triu_indices(len(pts), k=1)
    di, dj = d[i], d[j]
    cross = (di * dj <= 0.0) & ~((di == 0.0) & (dj == 0.0))
    on = pts[d == 0.0]
    t = di[cross] / (di[cross] - dj[cross])
    hits = pts[i[cross]] + t[:, None] * (pts[j[cross]] - pts[i[cross]])
    allp = np.vstack([hits, on]) if len(on) else hits
    if len(allp) < 3:
        return None
    hull = convex_hull(allp[:, list(axes)])
    return hull if len(hull) >= 3 else None

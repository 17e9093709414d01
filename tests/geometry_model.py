"""An independent model of the lhole scene, built from the documented numbers alone (docs/scenes.md).

It shares no code with `sim`: rectangles in the plane and a separating-axis
test, so a path that `sim` calls collision-free is checked by other means.
"""

from __future__ import annotations

import math

import numpy as np


def rect(cx: float, cy: float, hx: float, hy: float) -> np.ndarray:
    """Corners of an axis-aligned rectangle (4 x 2)."""
    return np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])


def walls(radius: float) -> list[np.ndarray]:
    """The wall x in [-3.5, 3.5], y in [-30, 30], minus the hole |y| < radius."""
    top = rect(0.0, (30.0 + radius) / 2.0, 3.5, (30.0 - radius) / 2.0)
    bottom = rect(0.0, -(30.0 + radius) / 2.0, 3.5, (30.0 - radius) / 2.0)
    return [top, bottom]


def l_part(x: float, y: float, yaw: float) -> list[np.ndarray]:
    """The L part's two arms placed at (x, y, yaw)."""
    long_arm = rect(0.0, 0.0, 13.5, 2.25)
    short_arm = rect(13.5 - 2.25, -2.25 + 6.5, 2.25, 6.5)
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    return [a @ rot.T + np.array([x, y]) for a in (long_arm, short_arm)]


def _overlap_depth(a: np.ndarray, b: np.ndarray) -> float:
    """Separating-axis overlap of two convex polygons: > 0 overlap depth, <= 0 separated."""
    best = math.inf
    for poly in (a, b):
        for i in range(len(poly)):
            e = poly[(i + 1) % len(poly)] - poly[i]
            n = np.array([-e[1], e[0]]) / np.linalg.norm(e)
            pa, pb = a @ n, b @ n
            o = min(pa.max() - pb.min(), pb.max() - pa.min())
            best = min(best, o)
    return best


def penetration(q: tuple[float, float, float] | list[float] | np.ndarray, radius: float) -> float:
    """Largest overlap depth (separating-axis measure) of the part at q with the wall; <= 0 means free."""
    return max(_overlap_depth(arm, w) for arm in l_part(*q) for w in walls(radius))


def path_penetration(path: list[list[float]], radius: float, step: float = 0.01) -> float:
    """Largest overlap along a piecewise-straight SE(2) path, sampled every ``step`` of part travel."""
    worst = penetration(path[0], radius) if path else math.inf  # a lone vertex is scored, an empty path fails
    for a, b in zip(path[:-1], path[1:]):
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        dyaw = (b[2] - a[2] + math.pi) % (2 * math.pi) - math.pi
        length = float(np.hypot(*(b[:2] - a[:2]))) + 17.3 * abs(dyaw)
        n = max(1, math.ceil(length / step))
        for i in range(n + 1):
            t = i / n
            q = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * dyaw)
            worst = max(worst, penetration(q, radius))
    return worst

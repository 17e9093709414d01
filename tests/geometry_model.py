"""An independent model of the lhole and lhole3d scenes, built from their documented numbers alone
(docs/scenes.md).

It shares no code with `sim` (nor with the second engine): boxes and a
separating-axis test, so a path that `sim` calls collision-free is checked by
other means. The numbers are the scenes' description, written out here again
on purpose:

* the L part: a long arm 27 along x centred on the part's origin and a short
  arm 13 up +y at the long arm's +x end, both 4.5 thick (and 4.5 deep in 3D);
* lhole: a wall 7 thick (x in [-3.5, 3.5]) from y = -30 to 30 with a hole of
  half-width ``radius`` about y = 0, tall along z (penetration is in-plane);
* lhole3d: a plate 7 thick spanning y, z in [-30, 30] with a square hole
  |y| < radius, |z| < radius.

For two boxes the smallest overlap of their projections on the 15 candidate
axes (the 3 face normals of each and the 9 cross products of their edges) is
the exact penetration depth when they overlap, and minus a lower bound of
their distance when they do not. A configuration's penetration is the largest
such depth over the (part box, obstacle box) pairs, as the scene's own measure.

Configurations are (x, y, yaw) in the plane and (x, y, z, qx, qy, qz, qw) in
space; an SE(3) motion is straight in translation and the shortest-arc slerp
in rotation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

ARM = 4.5
LONG_ARM = 27.0
SHORT_ARM = 13.0
WALL = 7.0
SPAN = 30.0


def rect(cx: float, cy: float, hx: float, hy: float) -> Array:
    """Corners of an axis-aligned rectangle (4 x 2)."""
    return np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])


def walls(radius: float) -> list[Array]:
    """The wall x in [-3.5, 3.5], y in [-30, 30], minus the hole |y| < radius."""
    top = rect(0.0, (SPAN + radius) / 2.0, WALL / 2, (SPAN - radius) / 2.0)
    bottom = rect(0.0, -(SPAN + radius) / 2.0, WALL / 2, (SPAN - radius) / 2.0)
    return [top, bottom]


def l_part(x: float, y: float, yaw: float) -> list[Array]:
    """The L part's two arms placed at (x, y, yaw)."""
    t = ARM / 2
    long_arm = rect(0.0, 0.0, LONG_ARM / 2, t)
    short_arm = rect(LONG_ARM / 2 - t, -t + SHORT_ARM / 2, t, SHORT_ARM / 2)
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    return [a @ rot.T + np.array([x, y]) for a in (long_arm, short_arm)]


def _overlap_depth(a: Array, b: Array) -> float:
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


def _point_segment(p: Array, a: Array, b: Array) -> float:
    """Distance from point ``p`` to the segment from ``a`` to ``b``."""
    ab = b - a
    t = min(1.0, max(0.0, float((p - a) @ ab) / float(ab @ ab)))
    return float(np.linalg.norm(p - (a + t * ab)))


def _polygon_gap(a: Array, b: Array) -> float:
    """Distance between two convex polygons that do not overlap: the least corner-to-edge distance either way."""
    return min(
        _point_segment(p, q[i], q[(i + 1) % len(q)]) for x, q in ((a, b), (b, a)) for p in x for i in range(len(q))
    )


def signed_distance_2d(q: Sequence[float], radius: float) -> float:
    """The lhole signed distance of the part at ``q``: minus the deepest overlap, else the smallest gap.

    Where an arm and a wall overlap, the separating-axis overlap is the
    exact depth; where none do, the gap of two convex polygons is the least
    distance from a corner of one to an edge of the other.
    """
    x, y, yaw = (float(v) for v in q)
    pairs = [(arm, w) for arm in l_part(x, y, yaw) for w in walls(radius)]
    depth = max(_overlap_depth(arm, w) for arm, w in pairs)
    if depth > 0.0:
        return -depth
    return min(_polygon_gap(arm, w) for arm, w in pairs)


# --- space: oriented boxes -------------------------------------------------------------------

#: The L's arms as (centre in the part frame, half extents).
PART_BOXES_3D: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.0, 0.0, 0.0), (LONG_ARM / 2, ARM / 2, ARM / 2)),
    ((LONG_ARM / 2 - ARM / 2, -ARM / 2 + SHORT_ARM / 2, 0.0), (ARM / 2, SHORT_ARM / 2, ARM / 2)),
)


def plate_boxes(radius: float) -> list[tuple[Array, Array]]:
    """The lhole3d plate as four axis-aligned boxes (centre, half extents) around the square hole."""
    band = (SPAN - radius) / 2.0
    mid = (SPAN + radius) / 2.0
    w = WALL / 2
    return [
        (np.array([0.0, 0.0, mid]), np.array([w, SPAN, band])),
        (np.array([0.0, 0.0, -mid]), np.array([w, SPAN, band])),
        (np.array([0.0, mid, 0.0]), np.array([w, band, radius])),
        (np.array([0.0, -mid, 0.0]), np.array([w, band, radius])),
    ]


def part_radius_3d() -> float:
    """Distance from the part's origin to its farthest corner."""
    corners = [np.abs(np.asarray(c)) + np.asarray(h) for c, h in PART_BOXES_3D]
    return max(float(np.linalg.norm(c)) for c in corners)


def rotation_matrices(quats: Array) -> Array:
    """(N, 3, 3) rotation matrices of (N, 4) xyzw unit quaternions."""
    q = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=1),
        ],
        axis=1,
    )


def obb_depths(
    ca: Array, ra: Array, ha: Sequence[float], cb: Sequence[float] | Array, hb: Sequence[float] | Array
) -> Array:
    """Separating-axis depth of N oriented boxes A against one axis-aligned box B.

    Args:
        ca: (N, 3) centres of A.
        ra: (N, 3, 3) orientations of A (columns are A's axes).
        ha: A's half extents.
        cb: B's centre.
        hb: B's half extents (B's axes are the world's).

    Returns:
        (N,) the smallest projection overlap over the 15 axes: > 0 the
        penetration depth, <= 0 separated (by at least its magnitude).
    """
    n = ca.shape[0]
    a_axes = np.transpose(ra, (0, 2, 1))  # (N, 3 axes, 3)
    b_axes = np.broadcast_to(np.eye(3), (n, 3, 3))
    cross = np.cross(a_axes[:, :, None, :], b_axes[:, None, :, :]).reshape(n, 9, 3)
    axes = np.concatenate([a_axes, b_axes, cross], axis=1)  # (N, 15, 3)
    norms = np.linalg.norm(axes, axis=2)
    usable = norms > 1e-9  # parallel edges give no axis
    axes = axes / np.where(usable, norms, 1.0)[:, :, None]
    ext_a = np.abs(np.einsum("nkd,nid->nki", axes, a_axes)) @ np.asarray(ha, dtype=float)
    ext_b = np.abs(axes) @ np.asarray(hb, dtype=float)
    gap = np.abs(np.einsum("nkd,nd->nk", axes, np.asarray(cb, dtype=float) - ca))
    overlap = np.where(usable, ext_a + ext_b - gap, np.inf)
    depths: Array = overlap.min(axis=1)
    return depths


def penetrations_3d(configs: Array, radius: float) -> Array:
    """(N,) lhole3d penetration of the part at each (N, 7) configuration."""
    rot = rotation_matrices(configs[:, 3:])
    worst = np.full(configs.shape[0], -np.inf)
    for centre, half in PART_BOXES_3D:
        ca = configs[:, :3] + rot @ np.asarray(centre)
        for cb, hb in plate_boxes(radius):
            worst = np.maximum(worst, obb_depths(ca, rot, half, cb, hb))
    return worst


def slerp(qa: Array, qb: Array, t: Array) -> Array:
    """(N, 4) shortest-arc interpolation from xyzw quaternion qa to qb at fractions t."""
    qa = qa / np.linalg.norm(qa)
    qb = qb / np.linalg.norm(qb)
    d = float(qa @ qb)
    if d < 0:
        qb, d = -qb, -d
    theta = math.acos(min(1.0, d))
    if theta < 1e-9:
        out = qa[None, :] + t[:, None] * (qb - qa)[None, :]
    else:
        out = (np.sin((1 - t) * theta)[:, None] * qa + np.sin(t * theta)[:, None] * qb) / math.sin(theta)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def _segment_3d(a: Array, b: Array, step: float) -> Array:
    """Configurations along a straight SE(3) motion, the part's points moving at most ``step`` apart."""
    d = abs(float(a[3:] @ b[3:]) / float(np.linalg.norm(a[3:]) * np.linalg.norm(b[3:])))
    angle = 2.0 * math.acos(min(1.0, d))
    length = float(np.linalg.norm(b[:3] - a[:3])) + part_radius_3d() * angle
    t = np.linspace(0.0, 1.0, max(1, math.ceil(length / step)) + 1)
    pos = a[None, :3] + t[:, None] * (b[:3] - a[:3])[None, :]
    return np.concatenate([pos, slerp(a[3:], b[3:], t)], axis=1)


# --- both ------------------------------------------------------------------------------------

Config = Sequence[float] | Array


def penetration(q: Config, radius: float) -> float:
    """Largest overlap depth of the part at ``q`` with the wall (plane) or plate (space); <= 0 means free."""
    if len(q) == 7:
        return float(penetrations_3d(np.asarray(q, dtype=float)[None, :], radius)[0])
    x, y, yaw = (float(v) for v in q)
    return max(_overlap_depth(arm, w) for arm in l_part(x, y, yaw) for w in walls(radius))


def path_penetration(path: Sequence[Config], radius: float, step: float = 0.01) -> float:
    """Largest overlap along a piecewise-straight path, sampled every ``step`` of part travel.

    A path of one configuration scores that configuration's own overlap; an
    empty path has no score and raises ValueError.
    """
    if len(path) == 0:
        raise ValueError("an empty path has no penetration")
    if len(path) == 1:
        return penetration(path[0], radius)
    if len(path[0]) == 7:
        pts = [np.asarray(q, dtype=float) for q in path]
        dense = np.concatenate([_segment_3d(a, b, step) for a, b in zip(pts[:-1], pts[1:])])
        return float(penetrations_3d(dense, radius).max())
    dense = []
    for a_, b_ in zip(path[:-1], path[1:]):
        a = np.asarray(a_, dtype=float)
        b = np.asarray(b_, dtype=float)
        dyaw = (b[2] - a[2] + math.pi) % (2 * math.pi) - math.pi
        length = float(np.hypot(*(b[:2] - a[:2]))) + 17.3 * abs(dyaw)
        n = max(1, math.ceil(length / step))
        t = np.arange(n + 1) / n
        dense.append(np.stack([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * dyaw], axis=1))
    return float(penetrations_2d(np.concatenate(dense), radius).max())


def penetrations_2d(configs: Array, radius: float) -> Array:
    """(N,) lhole penetration of the part at each (N, 3) configuration: `penetration`, for many at once.

    The same separating-axis test: for a rectangle of the part and one of the wall, the axes are the
    wall's (x, y) and the rectangle's own two edge directions.
    """
    q = np.asarray(configs, dtype=float).reshape(-1, 3)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    rot = np.stack([np.stack([c, -s], axis=1), np.stack([s, c], axis=1)], axis=1)  # (N, 2, 2)
    one, zero = np.ones_like(c), np.zeros_like(c)
    axes = np.stack([np.stack([one, zero], 1), np.stack([zero, one], 1), np.stack([c, s], 1), np.stack([-s, c], 1)], 1)
    worst = np.full(q.shape[0], -np.inf)
    for arm in l_part(0.0, 0.0, 0.0):
        pts = np.einsum("nij,kj->nki", rot, arm) + q[:, None, :2]  # (N, 4 corners, 2)
        pa = np.einsum("nkd,nad->nak", pts, axes)  # (N, 4 axes, 4 corners)
        for wall in walls(radius):
            pb = np.einsum("kd,nad->nak", wall, axes)
            overlap = np.minimum(pa.max(axis=2) - pb.min(axis=2), pb.max(axis=2) - pa.min(axis=2))
            worst = np.maximum(worst, overlap.min(axis=1))
    return worst


def eroded_l_part(x: float, y: float, yaw: float, erosion: float) -> list[Array]:
    """The L part's two arms with every face moved inwards by ``erosion``, placed at (x, y, yaw)."""
    t = ARM / 2
    long_arm = rect(0.0, 0.0, LONG_ARM / 2 - erosion, t - erosion)
    short_arm = rect(LONG_ARM / 2 - t, -t + SHORT_ARM / 2, t - erosion, SHORT_ARM / 2 - erosion)
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    return [a @ rot.T + np.array([x, y]) for a in (long_arm, short_arm)]


def polygons_penetration(part: Sequence[Array], radius: float) -> float:
    """The deepest separating-axis overlap of ``part``'s convex polygons with the lhole walls (<= 0: free)."""
    return max(_overlap_depth(a, w) for a in part for w in walls(radius))


def wall_depths(q: Config, radius: float) -> dict[str, float]:
    """Per lhole wall, by name, the L part's deepest separating-axis overlap at ``q`` (<= 0: minus a gap bound)."""
    part = l_part(float(q[0]), float(q[1]), float(q[2]))
    top, bottom = walls(radius)
    return {name: max(_overlap_depth(a, w) for a in part) for name, w in (("wall_top", top), ("wall_bottom", bottom))}

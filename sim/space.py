"""Configuration conventions, in one place.

* Units are scene units (the paper's; think millimetres). Angles are radians.
* SE(2): ``q = [x, y, yaw]``; the part moves in the z = 0 plane, yaw about +z.
* SE(3): ``q = [x, y, z, qx, qy, qz, qw]``; quaternions are ``xyzw``, as in
  PyBullet and Rerun.
* The displacement metric ``displacement_bound(q_a, q_b, radius)`` bounds how
  far any point of a part of the given radius moves along the straight
  interpolation from ``q_a`` to ``q_b``: translation + radius * rotation angle.
  Signed distance is 1-Lipschitz in it, which is what makes the motion checks
  and the dense verification sound.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.errors import SceneError

SpaceName = Literal["se2", "se3"]
Vec = NDArray[np.float64]
#: Anything that reads as a configuration or vector: a sequence of floats or a float array.
ConfigLike = Sequence[float] | NDArray[np.float64]

#: Number of numbers in a configuration, per space.
CONFIG_DIM: dict[str, int] = {"se2": 3, "se3": 7}
#: Number of translational coordinates, per space.
POSITION_DIM: dict[str, int] = {"se2": 2, "se3": 3}


def config_dim(space: str) -> int:
    """Length of a configuration vector in ``space`` (3 for se2, 7 for se3)."""
    try:
        return CONFIG_DIM[space]
    except KeyError:
        raise SceneError(f"unknown space {space!r}; valid: {', '.join(CONFIG_DIM)}") from None


def wrap_angle(a: float) -> float:
    """The angle ``a`` [rad] wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def wrap_angles(a: ArrayLike) -> NDArray[np.float64]:
    """`wrap_angle` of every angle of ``a`` [rad], as an array."""
    return np.asarray((np.asarray(a, dtype=np.float64) + math.pi) % (2.0 * math.pi) - math.pi)


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The xyzw quaternion of a rotation by ``yaw`` [rad] about +z."""
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def normalize_config(space: str, q: ConfigLike) -> Vec:
    """``q`` as a float array with yaw wrapped (se2) or the quaternion unit-normed (se3)."""
    out = np.asarray(q, dtype=np.float64).copy()
    if out.shape != (config_dim(space),):
        raise SceneError(f"a {space} configuration has {config_dim(space)} numbers, got {out.shape}")
    if space == "se2":
        out[2] = wrap_angle(float(out[2]))
    else:
        n = float(np.linalg.norm(out[3:]))
        if not math.isfinite(n) or n < 1e-9:
            raise SceneError("an se3 configuration needs a non-zero quaternion [qx, qy, qz, qw]")
        out[3:] /= n
        if out[6] < 0.0:  # one sign per rotation keeps distances and dedup simple
            out[3:] *= -1.0
    return out


def config_to_pose(space: str, q: ConfigLike) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """PyBullet ``(position, xyzw quaternion)`` of the part at configuration ``q``."""
    if space == "se2":
        return (float(q[0]), float(q[1]), 0.0), yaw_quaternion(float(q[2]))
    return (float(q[0]), float(q[1]), float(q[2])), (float(q[3]), float(q[4]), float(q[5]), float(q[6]))


def pose_to_config(space: str, position: ConfigLike, quaternion: ConfigLike) -> Vec:
    """The configuration of a part at a PyBullet pose (the inverse of `config_to_pose`)."""
    if space == "se2":
        x, y, z, w = quaternion
        yaw = 2.0 * math.atan2(z, w)
        return normalize_config(space, [position[0], position[1], yaw])
    return normalize_config(space, [*position[:3], *quaternion])


def quat_angle(qa: ConfigLike, qb: ConfigLike) -> float:
    """Rotation angle [rad] between two unit xyzw quaternions."""
    d = abs(sum(float(qa[i]) * float(qb[i]) for i in range(4)))
    return 2.0 * math.acos(min(1.0, d))


def rotation_angle(space: str, q_a: ConfigLike, q_b: ConfigLike) -> float:
    """Angle [rad] of the rotation taking ``q_a``'s orientation to ``q_b``'s."""
    if space == "se2":
        return abs(wrap_angle(float(q_b[2]) - float(q_a[2])))
    return quat_angle(q_a[3:7], q_b[3:7])


def translation(space: str, q_a: ConfigLike, q_b: ConfigLike) -> float:
    """Euclidean distance [scene units] between the origins of ``q_a`` and ``q_b``."""
    if space == "se2":
        return math.hypot(float(q_b[0]) - float(q_a[0]), float(q_b[1]) - float(q_a[1]))
    return math.sqrt(sum((float(q_b[i]) - float(q_a[i])) ** 2 for i in range(3)))


def displacement_bound(space: str, q_a: ConfigLike, q_b: ConfigLike, radius: float) -> float:
    """Upper bound [scene units] on how far any point of the part moves from q_a to q_b.

    Args:
        space: "se2" or "se3".
        q_a: First configuration.
        q_b: Second configuration.
        radius: Largest distance [scene units] from the part's origin to any of
            its points (about the rotation axis, for se2).
    """
    return translation(space, q_a, q_b) + radius * rotation_angle(space, q_a, q_b)


def slerp(qa: Vec, qb: Vec, t: float) -> Vec:
    """Spherical interpolation of unit xyzw quaternions, shortest arc."""
    d = float(np.dot(qa, qb))
    if d < 0.0:
        qb = -qb
        d = -d
    if d > 0.9995:
        out = qa + t * (qb - qa)
        return out / np.linalg.norm(out)
    th = math.acos(d)
    s = math.sin(th)
    return (math.sin((1.0 - t) * th) * qa + math.sin(t * th) * qb) / s


def interpolate(space: str, q_a: ConfigLike, q_b: ConfigLike, t: float) -> Vec:
    """The configuration a fraction ``t`` in [0, 1] of the way from q_a to q_b (shortest rotation)."""
    if space == "se2":
        ax, ay, ayaw = float(q_a[0]), float(q_a[1]), float(q_a[2])
        dyaw = wrap_angle(float(q_b[2]) - ayaw)
        return np.array([ax + t * (float(q_b[0]) - ax), ay + t * (float(q_b[1]) - ay), wrap_angle(ayaw + t * dyaw)])
    # `slerp` and `normalize_config` in plain floats: this runs at every step of every motion check
    a = [float(v) for v in q_a]
    b = [float(v) for v in q_b]
    if len(a) != 7 or len(b) != 7:
        raise SceneError(f"an se3 configuration has 7 numbers, got {len(a)} and {len(b)}")
    qa, qb = a[3:7], b[3:7]
    d = qa[0] * qb[0] + qa[1] * qb[1] + qa[2] * qb[2] + qa[3] * qb[3]
    if d < 0.0:
        qb, d = [-v for v in qb], -d
    if d > 0.9995:
        wa, wb = 1.0 - t, t
    else:
        th = math.acos(d)
        s = math.sin(th)
        wa, wb = math.sin((1.0 - t) * th) / s, math.sin(t * th) / s
    q = [wa * x + wb * y for x, y in zip(qa, qb)]
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not math.isfinite(n) or n < 1e-9:
        raise SceneError("an se3 configuration needs a non-zero quaternion [qx, qy, qz, qw]")
    if q[3] < 0.0:
        n = -n
    return np.array([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])] + [v / n for v in q])


def interpolate_many(
    space: str, q_a: NDArray[np.float64], q_b: NDArray[np.float64], t: NDArray[np.float64]
) -> NDArray[np.float64]:
    """`interpolate` row by row: ``q_a[i]`` to ``q_b[i]`` at ``t[i]`` (N x dim arrays, N fractions), vectorised."""
    a = np.asarray(q_a, dtype=np.float64)
    b = np.asarray(q_b, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if space == "se2":
        d = wrap_angles(b[:, 2] - a[:, 2])
        yaw = wrap_angles(a[:, 2] + t * d)
        return np.column_stack([a[:, :2] + t[:, None] * (b[:, :2] - a[:, :2]), yaw])
    qa, qb = a[:, 3:], b[:, 3:].copy()
    dot = np.einsum("ij,ij->i", qa, qb)
    flip = dot < 0.0
    qb[flip] *= -1.0
    dot = np.abs(dot)
    near = dot > 0.9995
    th = np.arccos(np.where(near, 0.5, dot))
    s = np.sin(th)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * th) / s)
    wb = np.where(near, t, np.sin(t * th) / s)
    q = wa[:, None] * qa + wb[:, None] * qb
    q /= np.linalg.norm(q, axis=1)[:, None]  # `normalize_config`: unit norm, w >= 0
    q[q[:, 3] < 0.0] *= -1.0
    return np.column_stack([a[:, :3] + t[:, None] * (b[:, :3] - a[:, :3]), q])


def displacement_bounds(
    space: str, q_a: NDArray[np.float64], q_b: NDArray[np.float64], radius: float
) -> NDArray[np.float64]:
    """`displacement_bound` row by row (N x dim arrays), vectorised."""
    a = np.asarray(q_a, dtype=np.float64)
    b = np.asarray(q_b, dtype=np.float64)
    if space == "se2":
        turn = np.abs(wrap_angles(b[:, 2] - a[:, 2]))
        return np.asarray(np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]) + radius * turn)
    dot = np.minimum(1.0, np.abs(np.einsum("ij,ij->i", a[:, 3:], b[:, 3:])))
    return np.asarray(np.linalg.norm(b[:, :3] - a[:, :3], axis=1) + radius * 2.0 * np.arccos(dot))


def axis_angle_quaternion(axis: ConfigLike, angle: float) -> Vec:
    """The xyzw quaternion of a rotation by ``angle`` [rad] about ``axis``."""
    ax = np.asarray(axis, dtype=np.float64)
    n = float(np.linalg.norm(ax))
    if n < 1e-12:
        return np.array([0.0, 0.0, 0.0, 1.0])
    s = math.sin(0.5 * angle) / n
    return np.array([ax[0] * s, ax[1] * s, ax[2] * s, math.cos(0.5 * angle)])


def quat_multiply(a: ConfigLike, b: ConfigLike) -> Vec:
    """Hamilton product ``a * b`` of xyzw quaternions (apply b, then a)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def rotate_vector(quat: ConfigLike, v: ConfigLike) -> Vec:
    """``v`` rotated by the unit xyzw quaternion ``quat``."""
    x, y, z, w = quat
    u = np.array([x, y, z])
    vv = np.asarray(v, dtype=np.float64)
    return vv + 2.0 * np.cross(u, np.cross(u, vv) + w * vv)


def rotate_points(quat: ConfigLike, points: NDArray[np.float64]) -> NDArray[np.float64]:
    """`rotate_vector` for each row of ``points`` (N x 3), vectorised."""
    x, y, z, w = (float(c) for c in quat)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if (x, y, z, w) == (0.0, 0.0, 0.0, 1.0):
        return pts.copy()
    u = np.broadcast_to(np.array([x, y, z]), pts.shape)
    return np.asarray(pts + 2.0 * np.cross(u, np.cross(u, pts) + w * pts))


def transform_points(space: str, q: ConfigLike, points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Points given in the part frame (N x 3), placed in the world at configuration ``q``."""
    pos, quat = config_to_pose(space, q)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    x, y, z, w = quat
    u = np.array([x, y, z])
    t = 2.0 * np.cross(np.broadcast_to(u, pts.shape), pts)
    return pts + w * t + np.cross(np.broadcast_to(u, pts.shape), t) + np.asarray(pos)


def quaternions_to_matrices(quats: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrices (N x 3 x 3) of unit xyzw quaternions (N x 4)."""
    x, y, z, w = quats[:, 0], quats[:, 1], quats[:, 2], quats[:, 3]
    out = np.empty((len(quats), 3, 3))
    out[:, 0, 0] = 1 - 2 * (y * y + z * z)
    out[:, 0, 1] = 2 * (x * y - z * w)
    out[:, 0, 2] = 2 * (x * z + y * w)
    out[:, 1, 0] = 2 * (x * y + z * w)
    out[:, 1, 1] = 1 - 2 * (x * x + z * z)
    out[:, 1, 2] = 2 * (y * z - x * w)
    out[:, 2, 0] = 2 * (x * z - y * w)
    out[:, 2, 1] = 2 * (y * z + x * w)
    out[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def poses(
    space: str, configs: Sequence[ConfigLike] | NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Every configuration's rotation matrix and position (N x 3 x 3, N x 3): a point x goes to R x + p."""
    q = np.asarray(configs, dtype=np.float64).reshape(len(configs), config_dim(space))
    if space == "se2":
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        rot = np.zeros((len(q), 3, 3))
        rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
        return rot, np.column_stack([q[:, :2], np.zeros(len(q))])
    return quaternions_to_matrices(q[:, 3:7]), np.ascontiguousarray(q[:, :3])


def place_points(
    space: str, configs: Sequence[ConfigLike] | NDArray[np.float64], points: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Part-frame points (C x 3) placed at every configuration: N x C x 3, vectorised.

    The batch form of `transform_points`, for deviation measures over whole paths.
    """
    q = np.asarray(configs, dtype=np.float64).reshape(len(configs), -1)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if space == "se2":
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        out = np.empty((len(q), len(pts), 3))
        out[:, :, 0] = c[:, None] * pts[None, :, 0] - s[:, None] * pts[None, :, 1] + q[:, 0, None]
        out[:, :, 1] = s[:, None] * pts[None, :, 0] + c[:, None] * pts[None, :, 1] + q[:, 1, None]
        out[:, :, 2] = pts[None, :, 2]
        return out
    rot = quaternions_to_matrices(q[:, 3:7])
    return np.einsum("nij,cj->nci", rot, pts) + q[:, None, :3]

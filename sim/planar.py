"""The planar slice of an SE(3) scene: the part kept flat, turning only about the vertical.

A person moving a part through an assembly first tries to keep it flat and
turn it in the plane; a sampling planner in six dimensions does not know that
and, in a narrow passage such as `lhole3d`'s square hole, rarely finds the
planar screw motion. `planar_slice` turns an SE(3) scene whose start and goal
lie in one horizontal plane, with orientations that differ by a turn about +z,
into an SE(2) scene with the same (3D) geometry: the obstacles shifted so the
plane is z = 0, the start orientation baked into the part. `PlanarSlice.lift`
maps its configurations back to the SE(3) scene.

`plane_slice` generalises it for the virtual user: the plane through the
start may be any (given by a ``frame`` rotation whose x-y plane it is), and
the part may be held in another orientation (``base``) while it moves in that
plane — a person turns a part to face a slot, then slides and turns it in
the slot's plane. The goal must lie in the plane; when its orientation is not
a turn of ``base`` about the plane's normal, the slice's goal keeps yaw 0 and
the user turns the part to the goal orientation at the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from sim.space import ConfigLike, Vec, normalize_config, quat_multiply, rotate_vector, yaw_quaternion
from sim.spec import BoxShape, MeshShape, ObstacleSpec, PartSpec, Quat, SceneSpec, Shape, Vec3

#: Start and goal must share z within this [scene units], and their relative
#: rotation must be about +z within this [rad], for a planar slice to exist.
PLANE_TOLERANCE = 1e-6


@dataclass(frozen=True)
class PlanarSlice:
    """An SE(2) scene that is a slice of an SE(3) scene.

    Attributes:
        scene: The SE(2) scene (same shapes; obstacles shifted by ``-z``; the
            part rotated by ``base``).
        z: Height of the slice's plane in the SE(3) scene [scene units].
        base: The start orientation, xyzw, baked into the slice's part (in the slice's frame).
        frame: Orientation of the slice's frame in the SE(3) scene, xyzw (identity: the horizontal plane).
    """

    scene: SceneSpec
    z: float
    base: Quat
    frame: Quat = (0.0, 0.0, 0.0, 1.0)

    def lift(self, q: ConfigLike) -> Vec:
        """The SE(3) configuration ``[x, y, z, qx, qy, qz, qw]`` of slice configuration ``[x, y, yaw]``."""
        quat = quat_multiply(self.frame, quat_multiply(yaw_quaternion(float(q[2])), self.base))
        pos = rotate_vector(self.frame, (float(q[0]), float(q[1]), self.z))
        return normalize_config("se3", [float(pos[0]), float(pos[1]), float(pos[2]), *quat])


def _moved(shape: Shape, rotation: Quat, offset: Vec3) -> Shape:
    """``shape`` rotated by ``rotation`` about its owner's origin, then shifted by ``offset``."""
    pos = rotate_vector(rotation, shape.position) + np.asarray(offset)
    orn = quat_multiply(rotation, shape.orientation)
    new_pos = (float(pos[0]), float(pos[1]), float(pos[2]))
    new_orn = (float(orn[0]), float(orn[1]), float(orn[2]), float(orn[3]))
    if isinstance(shape, BoxShape):
        return BoxShape(shape.half_extents, new_pos, new_orn)
    assert isinstance(shape, MeshShape)
    return replace(shape, position=new_pos, orientation=new_orn)


def _moved_part(part: PartSpec, rotation: Quat) -> PartSpec:
    """The part with every shape (its original ones too) rotated by ``rotation`` about its origin."""
    zero: Vec3 = (0.0, 0.0, 0.0)
    return replace(
        part,
        shapes=tuple(_moved(s, rotation, zero) for s in part.shapes),
        original=tuple(_moved(s, rotation, zero) for s in part.original),
    )


def _moved_obstacle(obstacle: ObstacleSpec, rotation: Quat, offset: Vec3) -> ObstacleSpec:
    """The obstacle with every shape (its original ones too) rotated about the origin, then shifted."""
    return replace(
        obstacle,
        shapes=tuple(_moved(s, rotation, offset) for s in obstacle.shapes),
        original=tuple(_moved(s, rotation, offset) for s in obstacle.original),
    )


def relative_yaw(base: ConfigLike, quat: ConfigLike) -> float | None:
    """The yaw [rad] with ``quat = Rz(yaw) * base``, or None when the relative rotation is not about +z."""
    b = np.asarray(base, dtype=np.float64)
    conj = np.array([-b[0], -b[1], -b[2], b[3]])
    r = quat_multiply(quat, conj)
    if math.hypot(float(r[0]), float(r[1])) > PLANE_TOLERANCE:
        return None
    return 2.0 * math.atan2(float(r[2]), float(r[3]))


def planar_slice(scene: SceneSpec) -> PlanarSlice | None:
    """The planar SE(2) slice of an SE(3) scene through its start, or None when the goal is not in it."""
    if scene.space != "se3":
        return None
    start = normalize_config("se3", scene.start)
    goal = normalize_config("se3", scene.goal)
    z = float(start[2])
    if abs(float(goal[2]) - z) > PLANE_TOLERANCE or not (scene.bounds_low[2] <= z <= scene.bounds_high[2]):
        return None
    base: Quat = (float(start[3]), float(start[4]), float(start[5]), float(start[6]))
    yaw = relative_yaw(base, goal[3:])
    if yaw is None:
        return None
    identity: Quat = (0.0, 0.0, 0.0, 1.0)
    part = _moved_part(scene.part, base)
    obstacles = tuple(_moved_obstacle(o, identity, (0.0, 0.0, -z)) for o in scene.obstacles)
    flat = replace(
        scene,
        name=f"{scene.name}-planar",
        space="se2",
        bounds_low=tuple(scene.bounds_low[:2]),
        bounds_high=tuple(scene.bounds_high[:2]),
        start=(float(start[0]), float(start[1]), 0.0),
        goal=(float(goal[0]), float(goal[1]), yaw),
        part=part,
        obstacles=obstacles,
    )
    return PlanarSlice(scene=flat, z=z, base=base)


def _conj(q: ConfigLike) -> Quat:
    return (-float(q[0]), -float(q[1]), -float(q[2]), float(q[3]))


def plane_slice(scene: SceneSpec, frame: Quat, hold: Quat) -> PlanarSlice | None:
    """The SE(2) slice of an SE(3) scene in the plane through its start spanned by ``frame``'s x and y axes.

    Args:
        scene: An SE(3) scene.
        frame: The slice frame's orientation in the scene, xyzw.
        hold: The part's orientation in the scene while it moves (at slice yaw 0), xyzw.

    Returns:
        The slice, or None when the scene is not SE(3) or the goal is not in the plane.
    """
    if scene.space != "se3":
        return None
    inv = _conj(frame)
    start = normalize_config("se3", scene.start)
    goal = normalize_config("se3", scene.goal)
    s_pos = rotate_vector(inv, start[:3])
    g_pos = rotate_vector(inv, goal[:3])
    z = float(s_pos[2])
    if abs(float(g_pos[2]) - z) > PLANE_TOLERANCE:
        return None
    lo, hi = np.asarray(scene.bounds_low), np.asarray(scene.bounds_high)
    corners = np.array(
        [rotate_vector(inv, [c[0], c[1], c[2]]) for c in np.array(np.meshgrid(*zip(lo, hi))).T.reshape(-1, 3)]
    )
    low, high = corners.min(axis=0), corners.max(axis=0)
    if not (low[2] <= z <= high[2]):
        return None
    base = quat_multiply(inv, hold)
    base_q: Quat = (float(base[0]), float(base[1]), float(base[2]), float(base[3]))
    yaw = relative_yaw(base_q, quat_multiply(inv, goal[3:]))
    part = _moved_part(scene.part, base_q)
    obstacles = tuple(_moved_obstacle(o, inv, (0.0, 0.0, -z)) for o in scene.obstacles)
    flat = replace(
        scene,
        name=f"{scene.name}-plane",
        space="se2",
        bounds_low=(float(low[0]), float(low[1])),
        bounds_high=(float(high[0]), float(high[1])),
        start=(float(s_pos[0]), float(s_pos[1]), 0.0),
        goal=(float(g_pos[0]), float(g_pos[1]), 0.0 if yaw is None else yaw),
        part=part,
        obstacles=obstacles,
    )
    return PlanarSlice(scene=flat, z=z, base=base_q, frame=frame)

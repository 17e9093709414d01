"""Turning shape specs into PyBullet collision and visual shapes."""

from __future__ import annotations

from collections.abc import Sequence

import pybullet as p

from sim.errors import SceneError
from sim.spec import BoxShape, MeshShape, Shape


def _mesh_kwargs(shape: MeshShape, concave: bool) -> dict[str, object]:
    if not shape.vertices:
        raise SceneError(f"mesh {shape.path!r} has no vertices")
    kw: dict[str, object] = {"vertices": [list(v) for v in shape.vertices]}
    if concave:
        kw["indices"] = [int(i) for f in shape.faces for i in f]
        kw["flags"] = p.GEOM_FORCE_CONCAVE_TRIMESH
    return kw


def create_collision_shape(client: int, shapes: Sequence[Shape], *, concave_ok: bool) -> int:
    """One PyBullet collision shape (a compound when there are several children).

    Args:
        client: PyBullet client id.
        shapes: The children, in the owner's frame.
        concave_ok: Whether a mesh may be kept as a concave triangle mesh
            (static obstacles only; a moving or penetrable part must be convex
            pieces, see NOTES.md).
    """
    if not shapes:
        raise SceneError("a body needs at least one shape")
    first = shapes[0]
    if len(shapes) == 1 and isinstance(first, MeshShape):
        concave = concave_ok and len(first.faces) > 0
        return int(
            p.createCollisionShape(
                p.GEOM_MESH,
                meshScale=[1.0, 1.0, 1.0],
                collisionFramePosition=list(first.position),
                collisionFrameOrientation=list(first.orientation),
                physicsClientId=client,
                **_mesh_kwargs(first, concave),  # type: ignore[arg-type]
            )
        )
    if all(isinstance(s, BoxShape) for s in shapes):
        return int(
            p.createCollisionShapeArray(
                shapeTypes=[p.GEOM_BOX] * len(shapes),
                halfExtents=[list(s.half_extents) for s in shapes],  # type: ignore[union-attr]
                collisionFramePositions=[list(s.position) for s in shapes],
                collisionFrameOrientations=[list(s.orientation) for s in shapes],
                physicsClientId=client,
            )
        )
    # mixed or several meshes: convex meshes and boxes as one compound of hulls
    types: list[int] = []
    kw_half: list[list[float]] = []
    kw_verts: list[list[list[float]]] = []
    for s in shapes:
        if isinstance(s, BoxShape):
            types.append(p.GEOM_BOX)
            kw_half.append(list(s.half_extents))
            kw_verts.append([])
        else:
            types.append(p.GEOM_MESH)
            kw_half.append([0.0, 0.0, 0.0])
            kw_verts.append([list(v) for v in s.vertices])
    return int(
        p.createCollisionShapeArray(
            shapeTypes=types,
            halfExtents=kw_half,
            vertices=kw_verts,
            collisionFramePositions=[list(s.position) for s in shapes],
            collisionFrameOrientations=[list(s.orientation) for s in shapes],
            physicsClientId=client,
        )
    )


def create_visual_shape(client: int, shapes: Sequence[Shape], color: Sequence[float]) -> int:
    """A visual shape for the GUI (boxes only; meshes show through their collision shape)."""
    boxes = [s for s in shapes if isinstance(s, BoxShape)]
    if not boxes or len(boxes) != len(shapes):
        return -1
    return int(
        p.createVisualShapeArray(
            shapeTypes=[p.GEOM_BOX] * len(boxes),
            halfExtents=[list(s.half_extents) for s in boxes],
            visualFramePositions=[list(s.position) for s in boxes],
            visualFrameOrientations=[list(s.orientation) for s in boxes],
            rgbaColors=[list(color)] * len(boxes),
            physicsClientId=client,
        )
    )

"""Turning shape specs into PyBullet collision and visual shapes."""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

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


def piece_file(shape: MeshShape) -> str:
    """A `.obj` file holding the mesh's vertices (PyBullet takes its convex hull), named by content hash.

    Files live in ``pieces/`` beside the decomposition cache (see `sim.mesh`),
    or in the temporary folder when that cannot be written.
    """
    import numpy as np

    from sim.mesh import default_cache_dir

    if not shape.vertices:
        raise SceneError(f"mesh {shape.path!r} has no vertices")
    verts = np.asarray(shape.vertices, dtype=np.float64)
    faces = shape.faces
    if not faces:  # PyBullet's .obj reader needs faces; any closed surface over the vertices will do
        from sim.mesh import TriMesh, convex_hull

        faces = tuple(map(tuple, convex_hull(TriMesh(verts, np.zeros((0, 3), dtype=np.int64))).faces.tolist()))  # type: ignore[arg-type]
        verts = convex_hull(TriMesh(verts, np.zeros((0, 3), dtype=np.int64))).vertices
    key = hashlib.sha256(np.ascontiguousarray(verts).tobytes() + repr(faces).encode()).hexdigest()[:32]
    text = "".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in verts.tolist())
    text += "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces)
    for folder in (default_cache_dir().parent / "pieces", Path(tempfile.gettempdir()) / "passage-pieces"):
        path = folder / f"{key}.obj"
        if path.is_file():
            return str(path)
        try:
            folder.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(text)
            os.replace(tmp, path)
            return str(path)
        except OSError:
            continue
    raise SceneError(f"cannot write a convex piece of mesh {shape.path!r} to disk for PyBullet")


def _is_convex(shape: MeshShape) -> bool:
    """Whether a mesh with faces is convex (then PyBullet's hull of it is exact and penetrable)."""
    import numpy as np

    from sim.mesh import TriMesh, is_convex

    try:
        return is_convex(TriMesh(np.asarray(shape.vertices, dtype=np.float64), np.asarray(shape.faces, dtype=np.int64)))
    except SceneError:
        return False


def create_collision_shape(client: int, shapes: Sequence[Shape], *, concave_ok: bool) -> int:
    """One PyBullet collision shape (a compound when there are several children).

    Args:
        client: PyBullet client id.
        shapes: The children, in the owner's frame.
        concave_ok: Whether a mesh may be kept as a concave triangle mesh
            (static obstacles only; a moving or penetrable part must be convex
            pieces: PyBullet gives no depth inside a concave mesh).
    """
    if not shapes:
        raise SceneError("a body needs at least one shape")
    first = shapes[0]
    if len(shapes) == 1 and isinstance(first, MeshShape):
        concave = concave_ok and len(first.faces) > 0 and not _is_convex(first)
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
    # (createCollisionShapeArray takes meshes only as files: one convex piece per file)
    types: list[int] = []
    kw_half: list[list[float]] = []
    kw_files: list[str] = []
    for s in shapes:
        if isinstance(s, BoxShape):
            types.append(p.GEOM_BOX)
            kw_half.append(list(s.half_extents))
            kw_files.append("")
        else:
            types.append(p.GEOM_MESH)
            kw_half.append([0.0, 0.0, 0.0])
            kw_files.append(piece_file(s))
    return int(
        p.createCollisionShapeArray(
            shapeTypes=types,
            halfExtents=kw_half,
            fileNames=kw_files,
            meshScales=[[1.0, 1.0, 1.0]] * len(shapes),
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

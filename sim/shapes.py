"""Turning shape specs into PyBullet collision and visual shapes, and bodies of any number of pieces.

A PyBullet compound holds at most `MAX_COMPOUND_CHILDREN` children (Bullet's
``MAX_COMPOUND_COLLISION_SHAPES``): more boxes crash the process, more mesh
pieces are dropped without a word. `create_body` therefore builds a body of
up to 16 pieces as one compound (the fast path every built-in scene takes)
and a body of more pieces as one multi-link body: the base holds the first 16,
each further link (a fixed joint at the base's frame) the next 16. One body
id per part or obstacle keeps every caller's view simple: ``getClosestPoints``
on the body covers all its links, and the body's id names the obstacle.
"""

from __future__ import annotations

import functools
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


def piece_folders() -> tuple[str, str]:
    """Where `piece_file` keeps pieces: ``pieces/`` beside the decomposition cache (see `sim.decompose`), else in the temporary folder."""
    from sim.decompose import default_cache_dir

    return _piece_folders(str(default_cache_dir()))


@functools.lru_cache(maxsize=8)
def _piece_folders(cache: str) -> tuple[str, str]:
    """`piece_folders` for the decomposition cache ``cache``."""
    return str(Path(cache).parent / "pieces"), str(Path(tempfile.gettempdir()) / "passage-pieces")


def piece_file(shape: MeshShape, folders: tuple[str, str] | None = None) -> str:
    """A `.obj` file holding the mesh's vertices (PyBullet takes its convex hull), named by content hash.

    Files live in ``pieces/`` beside the decomposition cache (see `sim.decompose`),
    or in the temporary folder when that cannot be written (``folders``:
    `piece_folders`, found once for many pieces).
    """
    import numpy as np

    if not shape.vertices:
        raise SceneError(f"mesh {shape.path!r} has no vertices")
    verts = np.asarray(shape.vertices, dtype=np.float64)
    faces = shape.faces
    if not faces:  # PyBullet's .obj reader needs faces; any closed surface over the vertices will do
        from sim.mesh import TriMesh, convex_hull

        hull = convex_hull(TriMesh(verts, np.zeros((0, 3), dtype=np.int64)))
        faces = tuple(map(tuple, hull.faces.tolist()))  # type: ignore[arg-type]
        verts = hull.vertices
    key = hashlib.sha256(np.ascontiguousarray(verts).tobytes() + repr(faces).encode()).hexdigest()[:32]
    text = ""  # written only when the file is not there yet (a cached load finds every one)
    for folder in folders or piece_folders():
        name = os.path.join(folder, f"{key}.obj")
        if os.path.isfile(name):  # a plain stat: a cached load finds every piece's file
            return name
        path = Path(name)
        text = text or "".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in verts.tolist()) + "".join(
            f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces
        )
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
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


def concave_mesh(shapes: Sequence[Shape]) -> MeshShape | None:
    """The one mesh of ``shapes`` when a static body keeps it as a concave triangle mesh, else None.

    That is a body of a single mesh with faces that is not convex (a convex one
    is kept as its hull, which is exact and penetrable).
    """
    if len(shapes) != 1:
        return None
    first = shapes[0]
    if isinstance(first, MeshShape) and len(first.faces) > 0 and not _is_convex(first):
        return first
    return None


#: Most children one PyBullet compound holds (Bullet's ``MAX_COMPOUND_COLLISION_SHAPES``).
MAX_COMPOUND_CHILDREN = 16


def chunks(shapes: Sequence[Shape], size: int = MAX_COMPOUND_CHILDREN) -> list[tuple[Shape, ...]]:
    """``shapes`` cut into consecutive groups of at most ``size`` (one compound each)."""
    return [tuple(shapes[i : i + size]) for i in range(0, len(shapes), size)]


def create_collision_shape(client: int, shapes: Sequence[Shape], *, concave_ok: bool) -> int:
    """One PyBullet collision shape (a compound when there are several children).

    Args:
        client: PyBullet client id.
        shapes: The children, in the owner's frame, at most `MAX_COMPOUND_CHILDREN`
            (`create_body` splits more into links).
        concave_ok: Whether a mesh may be kept as a concave triangle mesh
            (static obstacles only; a moving or penetrable part must be convex
            pieces: PyBullet gives no depth inside a concave mesh).

    Raises:
        SceneError: no shapes, or more than one compound holds.
    """
    if not shapes:
        raise SceneError("a body needs at least one shape")
    if len(shapes) > MAX_COMPOUND_CHILDREN:
        raise SceneError(
            f"a PyBullet compound holds at most {MAX_COMPOUND_CHILDREN} shapes, got {len(shapes)} "
            "(create_body splits them into links)"
        )
    first = shapes[0]
    if len(shapes) == 1 and isinstance(first, MeshShape):
        concave = concave_ok and concave_mesh(shapes) is not None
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
    folders = piece_folders()
    for s in shapes:
        if isinstance(s, BoxShape):
            types.append(p.GEOM_BOX)
            kw_half.append(list(s.half_extents))
            kw_files.append("")
        else:
            types.append(p.GEOM_MESH)
            kw_half.append([0.0, 0.0, 0.0])
            kw_files.append(piece_file(s, folders))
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


def create_body(
    client: int,
    shapes: Sequence[Shape],
    *,
    mass: float,
    concave_ok: bool,
    color: Sequence[float],
    position: Sequence[float] = (0.0, 0.0, 0.0),
    orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
) -> int:
    """One PyBullet body holding every shape, however many (see the module doc).

    Args:
        client: PyBullet client id.
        shapes: The body's children, in its frame.
        mass: Total mass (0: a static body); a multi-link body shares it
            among its links by their number of pieces.
        concave_ok: As for `create_collision_shape`.
        color: RGBA of the visual shape (GUI only).
        position: Initial base position, world frame [scene units].
        orientation: Initial base orientation, xyzw.

    Returns:
        The body's unique id.
    """
    groups = chunks(shapes)
    cols = [create_collision_shape(client, g, concave_ok=concave_ok) for g in groups]
    vis = [create_visual_shape(client, g, color) for g in groups]
    share = [mass * len(g) / len(shapes) for g in groups]
    n = len(groups) - 1
    links: dict[str, object] = {}
    if n:
        links = {
            "linkMasses": share[1:],
            "linkCollisionShapeIndices": cols[1:],
            "linkVisualShapeIndices": vis[1:],
            "linkPositions": [[0.0, 0.0, 0.0]] * n,
            "linkOrientations": [[0.0, 0.0, 0.0, 1.0]] * n,
            "linkInertialFramePositions": [[0.0, 0.0, 0.0]] * n,
            "linkInertialFrameOrientations": [[0.0, 0.0, 0.0, 1.0]] * n,
            "linkParentIndices": [0] * n,
            "linkJointTypes": [p.JOINT_FIXED] * n,
            "linkJointAxis": [[0.0, 0.0, 1.0]] * n,
        }
    return int(
        p.createMultiBody(
            baseMass=share[0],
            baseCollisionShapeIndex=cols[0],
            baseVisualShapeIndex=vis[0],
            basePosition=list(position),
            baseOrientation=list(orientation),
            physicsClientId=client,
            **links,  # type: ignore[arg-type]
        )
    )


def body_links(client: int, body: int) -> tuple[int, ...]:
    """The link indices of a body: ``-1`` (the base) and every further link, for per-link settings."""
    return (-1, *range(p.getNumJoints(body, physicsClientId=client)))

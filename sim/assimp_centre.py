"""The robot's centre as OMPL.app computes it: the mean of every vertex Assimp imports from the file.

OMPL.app places its robot by its centre (``RigidBodyGeometry::getRobotCenter``):
the mean of the vertices of every mesh in the imported scene, each mesh as
often as the scene's nodes instance it. Its loader (Assimp) runs
``JoinIdenticalVertices``, so a mesh's vertex is one per distinct corner
tuple (position, normal, texture coordinates) of one COLLADA primitive
element (``<triangles>``, ``<polylist>``, ``<polygons>``, ``<lines>``), not one
per position. Three things move that mean away from the mean of the shape's
own positions:

* line primitives count: SketchUp writes a model's edges as ``<lines>``
  besides its faces (alpha's robot: 5,896 face vertices and 4,352 line
  vertices in 1,781 line elements);
* a corner counts once per normal it has (a box's corner three times, a
  double-sided face's corners twice);
* an instanced geometry counts once per instance (spirelli's robot: five
  triangle meshes of 2,008 vertices, 5,076 vertices walked).

Measured against Assimp 5.2 itself (the Debian library through pyassimp,
not a dependency; `bench/assimp_centres.py`) on OMPL.app's 16 robots, this
module's centre agrees to 2e-6. The mean of the loaded triangle mesh's vertices was 0.11 off on
alpha's robot: coal then found alpha-1.2's shipped solution up to 0.1
deep in the puzzle's other half, and finds it free with this centre.

Where Assimp would make up normals (``GenNormals``: a face's own normal on
each of its corners), they are made up here the same way.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.errors import SceneError
from sim.mesh import face_cross

#: Two corners at the same position are one vertex when each of their other attributes
#: (normal, texture coordinates) is within this distance of the other's. Assimp compares them in
#: single precision: measured on OMPL.app's robots, it joins escape's normals 1.2e-7 apart
#: and keeps alpha's 8.9e-6 apart; no robot has a gap in between.
JOIN_EPSILON = 1e-6


def _corner_rows(prim: Any, per_face: int) -> NDArray[np.float64]:
    """One row per distinct corner of a bound primitive set: position, then normal and texture coordinates."""
    vi = np.asarray(prim.vertex_index, dtype=np.int64).reshape(-1, per_face)
    pos = np.asarray(prim.vertex, dtype=np.float64)[vi]  # (faces, corners, 3)
    cols = [pos]
    normal, normal_index = getattr(prim, "normal", None), getattr(prim, "normal_index", None)
    if normal is not None and normal_index is not None and len(normal):
        cols.append(np.asarray(normal, dtype=np.float64)[np.asarray(normal_index, dtype=np.int64).reshape(vi.shape)])
    elif per_face == 3:  # Assimp's GenNormals: the face's own normal on each corner
        n = face_cross(pos)
        n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
        cols.append(np.repeat(n[:, None, :], 3, axis=1))
    for coords, index in zip(getattr(prim, "texcoordset", ()) or (), getattr(prim, "texcoord_indexset", ()) or ()):
        c = np.asarray(coords, dtype=np.float64)
        cols.append(c[np.asarray(index, dtype=np.int64).reshape(vi.shape)])
    rows = np.concatenate(cols, axis=2).reshape(-1, sum(c.shape[2] for c in cols))
    return _joined(rows.astype(np.float32).astype(np.float64), [c.shape[2] for c in cols])


def _joined(rows: NDArray[np.float64], widths: list[int]) -> NDArray[np.float64]:
    """One row per corner Assimp keeps: the same position, and every other attribute within `JOIN_EPSILON`.

    Assimp finds a corner's twins by position (a few units in the last place
    of a float) and then compares the other attributes with `JOIN_EPSILON`;
    the first of a group is kept.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    rows, first = np.unique(rows, axis=0, return_index=True)
    rows = rows[np.argsort(first)]  # in the order the corners come, as Assimp walks them
    if len(widths) == 1:  # positions only (edge lines): nothing else to compare
        return rows
    _, where = np.unique(rows[:, :3], axis=0, return_inverse=True)
    # one coordinate per position, far apart from any other, so that only corners at one position pair up
    keyed = np.column_stack([where.reshape(-1).astype(np.float64) * 1e3, rows[:, 3:]])
    pairs = cKDTree(keyed).query_pairs(JOIN_EPSILON, output_type="ndarray")
    edges = np.cumsum([3, *widths[1:]])
    for lo, hi in zip(edges[:-1], edges[1:]):  # each attribute on its own, as Assimp compares them
        if len(pairs):
            gap = np.linalg.norm(rows[pairs[:, 0], lo:hi] - rows[pairs[:, 1], lo:hi], axis=1)
            pairs = pairs[gap <= JOIN_EPSILON]
    if not len(pairs):
        return rows
    n = len(rows)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    _, keep = np.unique(label, return_index=True)
    return rows[np.sort(keep)]


def assimp_vertices(path: Path) -> NDArray[np.float64]:
    """The positions of every vertex Assimp would import from a COLLADA file, in the file's own frame.

    Raises:
        SceneError: the file is not readable COLLADA, or holds no primitive.
    """
    import collada  # pycollada: trimesh's own COLLADA reader

    try:
        doc = collada.Collada(str(path), ignore=[collada.common.DaeUnsupportedError, collada.common.DaeBrokenRefError])
    except Exception as e:  # pycollada raises many kinds on a bad file
        raise SceneError(f"cannot read COLLADA {str(path)!r}: {e}") from None
    parts: list[NDArray[np.float64]] = []
    for geometry in doc.scene.objects("geometry") if doc.scene is not None else ():
        for prim in geometry.primitives():
            if isinstance(prim, collada.lineset.BoundLineSet):
                parts.append(_corner_rows(prim, 2)[:, :3])
                continue
            if isinstance(prim, (collada.polylist.BoundPolylist, collada.polygons.BoundPolygons)):
                prim = prim.triangleset()
            if isinstance(prim, collada.triangleset.BoundTriangleSet) and len(prim):
                parts.append(_corner_rows(prim, 3)[:, :3])
    if not parts:
        raise SceneError(f"COLLADA {str(path)!r} holds no triangles or lines")
    return np.vstack(parts)


def assimp_centre(path: Path) -> NDArray[np.float64]:
    """OMPL.app's centre of a COLLADA robot, in the file's own frame (see the module doc)."""
    return np.asarray(assimp_vertices(path).mean(axis=0), dtype=np.float64)

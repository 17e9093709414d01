"""Closed, outward-wound test meshes built from numbers alone: finely gridded boxes.

They share no code with `sim`: a test measures `sim` on them against what
their numbers say (where a box's face lies).
"""

from __future__ import annotations

import numpy as np


def grid_box(lo: tuple[float, float, float], hi: tuple[float, float, float], k: int) -> tuple[np.ndarray, np.ndarray]:
    """The box from ``lo`` to ``hi``, each face a k x k grid (2 k^2 triangles); vertices and faces, outward."""
    verts: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    t = np.linspace(0.0, 1.0, k + 1)
    uu, vv = np.meshgrid(t, t, indexing="ij")
    ij = np.arange((k + 1) ** 2).reshape(k + 1, k + 1)
    quad = np.stack([ij[:-1, :-1], ij[1:, :-1], ij[1:, 1:], ij[:-1, 1:]], axis=-1).reshape(-1, 4)
    tri = np.concatenate([quad[:, [0, 1, 2]], quad[:, [0, 2, 3]]])
    low, size = np.asarray(lo, dtype=np.float64), np.subtract(hi, lo)
    for axis in range(3):
        for side in (0.0, 1.0):
            pts = np.zeros(((k + 1) ** 2, 3))
            a, b = (axis + 1) % 3, (axis + 2) % 3
            pts[:, axis], pts[:, a], pts[:, b] = side, uu.ravel(), vv.ravel()
            f = tri if side == 1.0 else tri[:, ::-1]  # (a, b, axis) is right-handed: +axis outward at side 1
            faces.append(f + sum(len(x) for x in verts))
            verts.append(low + size * pts)
    # the faces' grids share their edges: one vertex for each corner, so the box is closed
    v, inverse = np.unique(np.round(np.vstack(verts), 9), axis=0, return_inverse=True)
    return v, inverse.reshape(-1)[np.vstack(faces)]

"""Closed, outward-wound test meshes built from numbers alone: finely gridded boxes and a torus.

They share no code with `sim`: a test measures `sim` on them against what
their numbers say (a box's face, a torus's inner radius).
"""

from __future__ import annotations

import math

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


def torus(major: float, minor: float, around: int, across: int) -> tuple[np.ndarray, np.ndarray]:
    """A torus about +z through the origin: ``around`` x ``across`` quads (two triangles each), outward.

    Its inner surface's vertices lie ``major - minor`` from the axis; between
    them the flat faces come nearer, by at most ``(major - minor) (1 - cos(pi / around))``.
    """
    u = np.arange(around) * 2.0 * math.pi / around
    v = np.arange(across) * 2.0 * math.pi / across
    uu, vv = np.meshgrid(u, v, indexing="ij")
    rho = major + minor * np.cos(vv)
    verts = np.stack([rho * np.cos(uu), rho * np.sin(uu), minor * np.sin(vv)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(around), np.arange(across), indexing="ij")
    a, b = i * across + j, ((i + 1) % around) * across + j
    c, d = ((i + 1) % around) * across + (j + 1) % across, i * across + (j + 1) % across
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return verts, faces

"""The window's 3D view: an oblique parallel projection of the scene, painted as shaded faces far to near."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from haptics.colors import mix
from sim.mesh import face_cross
from sim.spec import BOX_FACES

#: Where the 3D view looks from (a direction toward the viewer): the start side, from the left, above.
VIEW_FROM = (-0.72, -0.52, 0.46)
#: Light direction of the 3D view's shading.
LIGHT = (-0.3, -0.55, 0.78)


@dataclass(frozen=True)
class Axonometric:
    """The 3D view: an oblique parallel projection of the scene into a rectangle of the window.

    Attributes:
        label: Its title on screen.
        clip: Its rectangle (x, y, w, h) [px].
        right: World direction drawn rightward (unit).
        up: World direction drawn upward (unit).
        toward: World direction toward the viewer (unit).
        centre: Window pixel of the world origin [px].
        scale: Pixels per scene unit.
    """

    label: str
    clip: tuple[int, int, int, int]
    right: tuple[float, float, float]
    up: tuple[float, float, float]
    toward: tuple[float, float, float]
    centre: tuple[float, float]
    scale: float

    @staticmethod
    def fit(label: str, clip: tuple[int, int, int, int], points: np.ndarray) -> Axonometric:
        """The view of ``points`` (N x 3, scene units) filling ``clip`` below its title."""
        toward = np.asarray(VIEW_FROM, dtype=np.float64)
        toward /= np.linalg.norm(toward)
        right = np.cross((0.0, 0.0, 1.0), toward)
        right /= np.linalg.norm(right)
        up = np.cross(toward, right)
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        u, v = pts @ right, pts @ up
        x, y, w, h = clip
        scale = 0.92 * min(w / float(u.max() - u.min()), (h - 24) / float(v.max() - v.min()))
        cx = x + w / 2 - scale * float(u.max() + u.min()) / 2
        cy = y + 24 + (h - 24) / 2 + scale * float(v.max() + v.min()) / 2
        return Axonometric(label, clip, tuple(right), tuple(up), tuple(toward), (cx, cy), scale)  # type: ignore[arg-type]

    def to_screen(self, points: np.ndarray) -> list[tuple[float, float]]:
        """World points (N x 3, scene units) as window pixels."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        u, v = pts @ np.asarray(self.right), pts @ np.asarray(self.up)
        return [(self.centre[0] + self.scale * a, self.centre[1] - self.scale * b) for a, b in zip(u, v)]

    def depth(self, points: np.ndarray) -> float:
        """How near the mean of ``points`` is to the viewer (larger: nearer)."""
        return float(np.asarray(points, dtype=np.float64).reshape(-1, 3).mean(axis=0) @ np.asarray(self.toward))


@dataclass(frozen=True)
class Face:
    """One flat polygon of the 3D view.

    Attributes:
        points: Its corners, world frame (K x 3) [scene units].
        color: Its shaded colour.
        depth: Nearness to the viewer (painted far to near).
    """

    points: np.ndarray
    color: tuple[int, int, int]
    depth: float


def shape_faces(view: Axonometric, corners: np.ndarray, color: tuple[int, int, int], box: bool) -> list[Face]:
    """The faces of one shape (its ``corners``, world frame) that turn toward the viewer, shaded.

    A box shows its (up to three) visible faces; any other shape its convex
    silhouette as one flat face.
    """
    pts = np.asarray(corners, dtype=np.float64).reshape(-1, 3)
    toward, light = np.asarray(view.toward), np.asarray(LIGHT) / np.linalg.norm(LIGHT)
    if not box:
        return [Face(pts, mix(color, (0, 0, 0), 0.85), view.depth(pts))]
    centre = pts.mean(axis=0)
    faces = []
    for idx in BOX_FACES:
        quad = pts[list(idx)]
        n = quad.mean(axis=0) - centre
        norm = float(np.linalg.norm(n))
        if norm < 1e-12 or float(n @ toward) <= 0.0:
            continue
        shade = 0.6 + 0.4 * max(0.0, float(n @ light) / norm)
        faces.append(Face(quad, mix(color, (0, 0, 0), shade), view.depth(quad)))
    return faces


def mesh_faces(view: Axonometric, vertices: np.ndarray, faces: np.ndarray, color: tuple[int, int, int]) -> list[Face]:
    """Every triangle of a concave mesh (``vertices`` in the world frame, ``faces`` M x 3), shaded, far to near.

    All triangles are kept, whatever their winding: painted far to near, the
    near ones cover the far ones, as a solid's front covers its back.
    """
    tri = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)[np.asarray(faces, dtype=np.int64).reshape(-1, 3)]
    n = face_cross(tri)
    norm = np.linalg.norm(n, axis=1)
    keep = norm > 1e-12
    tri, n = tri[keep], n[keep] / norm[keep, None]
    light = np.asarray(LIGHT) / np.linalg.norm(LIGHT)
    shade = 0.6 + 0.4 * np.abs(n @ light)
    depth = tri.mean(axis=1) @ np.asarray(view.toward)
    order = np.argsort(depth, kind="stable")
    return [Face(tri[i], mix(color, (0, 0, 0), float(shade[i])), float(depth[i])) for i in order]

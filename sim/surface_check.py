"""Whether the part's own triangles meet the obstacles', for a part whose convex pieces bulge past it.

The world checks convex pieces (PyBullet measures nothing else against a
moving part). A part the exact cut cannot take is cut by the slicer or
CoACD instead, and their pieces reach past the part's surface: escape's
robot (32,414 faces in 29,931 planes) in 256 sliced pieces bulges up to
0.67, where OMPL.app's own solution passes the wall 0.006 away, so ten of its
states read as collisions that are not there. For such a part
(`sim.spec.PartSpec.approximate`) the world asks this check wherever the
pieces read a collision: the part's original triangles against the
obstacles' original triangles, as the meshes were given.

Two triangle surfaces meet exactly where an edge of one pierces a triangle
of the other: where two triangles that are not coplanar cross, the segment
they share ends on an edge of one of them. So the check casts each edge of
the part as a ray segment against the obstacles' triangles, and each edge of
the obstacles against the part's triangles. Each set of triangles stays in
its own frame (the part's moves with it, the obstacles' do not), so both ray
structures are built once and only the edges are moved per query. The rays
are Intel's Embree (`embreex`), an engine apart from PyBullet, which reads
the pieces, and from coal, which certifies the final path: the check adds a
third engine and takes nothing from the certificate. Embree works in single
precision: at escape's size (60 units) a crossing shallower than about 1e-5
may go unseen, a hundredth of the scene's tolerance.

Surfaces that do not meet may still nest: the part wholly inside an
obstacle, or an obstacle wholly inside the part. Each connected component is
then wholly inside or wholly outside the other solid, so one vertex of it
decides (`nested`), asked of the original solids: a box by its faces, a
closed mesh by its `sim.inside.InsideGrid`. An open mesh bounds no solid and
holds nothing, as for coal. (The pieces cannot decide this: an obstacle in
the hollow of a bulging piece is inside the piece and outside the part.)

Measured on escape's 326 shipped states and 800 of them moved by N(0, 2.5 and
5 x the resolution) and turned by N(0, 0.02) rad: PyBullet's pieces read 25
states in collision that coal finds free, the pieces with this check none;
neither misses one coal finds. A check costs about 3 ms there (docs/scenes.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from sim.bsp import open_edges
from sim.inside import InsideGrid
from sim.mesh import TriMesh, is_convex, unique_rows
from sim.mesh_repair import component_vertices
from sim.spec import BOX_FACES, BoxShape, MeshShape, SceneSpec, Shape

#: A box's 12 triangles over its `BoxShape.corners`: each face of `BOX_FACES` split along a diagonal.
BOX_TRIANGLES = np.array([t for a, b, c, d in BOX_FACES for t in ((a, b, c), (a, c, d))], dtype=np.int64)


def shape_triangles(shape: Shape) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A shape's vertices (owner's frame) and triangles: a mesh's own faces, a box's 12; a mesh without faces, its hull's."""
    corners = shape.corners()
    if isinstance(shape, BoxShape):
        return corners, BOX_TRIANGLES.copy()
    faces = np.asarray(shape.faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        faces = np.asarray(ConvexHull(corners).simplices, dtype=np.int64)
    return corners, faces


def _soup(shapes: Sequence[Shape]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """All the shapes' vertices and triangles as one mesh (indices offset)."""
    verts: list[NDArray[np.float64]] = []
    faces: list[NDArray[np.int64]] = []
    n = 0
    for s in shapes:
        v, f = shape_triangles(s)
        verts.append(v)
        faces.append(f + n)
        n += len(v)
    return np.vstack(verts), np.vstack(faces)


class _Rays:
    """Triangles in an Embree scene, asked whether ray segments meet them."""

    def __init__(self, triangles: NDArray[np.float64]) -> None:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self.scene = rtcore_scene.EmbreeScene()
        TriangleMesh(self.scene, np.ascontiguousarray(triangles, dtype=np.float32))

    def any_hit(self, origins: NDArray[np.floating], dirs: NDArray[np.floating], lengths: NDArray[np.floating]) -> bool:
        """Whether any ray segment (origin, unit direction, length) meets a triangle (single precision, as Embree reads)."""
        if len(origins) == 0:
            return False
        f32 = np.float32
        hit = self.scene.run(
            np.ascontiguousarray(origins, dtype=f32),
            np.ascontiguousarray(dirs, dtype=f32),
            dists=np.ascontiguousarray(lengths, dtype=f32),
            query="OCCLUDED",
        )
        return bool(np.any(np.asarray(hit) >= 0))


def _edges(verts: NDArray[np.float64], faces: NDArray[np.int64]) -> tuple[NDArray[np.float32], ...]:
    """The mesh's distinct edges as (origins, unit directions, lengths), single precision; degenerate ones left out."""
    e = np.sort(np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    e = unique_rows(e)[0]
    o = verts[e[:, 0]]
    d = verts[e[:, 1]] - o
    length = np.linalg.norm(d, axis=1)
    keep = length > 0.0
    o, d, length = o[keep], d[keep] / length[keep, None], length[keep]
    return o.astype(np.float32), d.astype(np.float32), length.astype(np.float32)


class _Solid:
    """One original shape as a solid: its inside test and one vertex per component.

    A box or a convex mesh is asked by its hull's faces, a closed concave
    mesh by its `InsideGrid` (cached, as the world's own); an open mesh bounds
    no solid and holds nothing (as for coal).
    """

    def __init__(self, shape: Shape) -> None:
        verts, faces = shape_triangles(shape)
        self.marks = component_vertices(verts, faces)
        self.planes: NDArray[np.float64] | None = None
        self.grid: InsideGrid | None = None
        mesh = TriMesh(verts, faces)
        if isinstance(shape, BoxShape) or not shape.faces or is_convex(mesh):
            self.planes = np.asarray(ConvexHull(verts).equations, dtype=np.float64)
        elif not open_edges(faces):
            self.grid = InsideGrid.cached(mesh)

    def holds(self, points: NDArray[np.float64]) -> bool:
        """Whether any point (its frame) lies inside."""
        if self.planes is not None:
            return bool(np.any(np.all(points @ self.planes[:, :3].T + self.planes[:, 3] <= 0.0, axis=1)))
        return self.grid is not None and bool(self.grid.holds(points).any())


class SurfaceCheck:
    """The part's original triangles against the obstacles' original triangles (see the module doc).

    Args:
        scene: The scene: its part's and obstacles' `original_shapes`.
    """

    def __init__(self, scene: SceneSpec) -> None:
        pv, pf = _soup(scene.part.original_shapes())
        ov, of = _soup([s for o in scene.obstacles for s in o.original_shapes()])
        self._part_rays = _Rays(pv[pf])  # the part's triangles, in its frame
        self._world_rays = _Rays(ov[of])  # the obstacles' triangles, in the world
        self._part_edges = _edges(pv, pf)
        self._world_edges = _edges(ov, of)
        self._part_solids = [_Solid(x) for x in scene.part.original_shapes()]
        self._world_solids = [_Solid(x) for o in scene.obstacles for x in o.original_shapes()]

    @staticmethod
    def _rotation(orn: Sequence[float]) -> NDArray[np.float64]:
        from sim.space import quaternions_to_matrices

        q = np.asarray([orn], dtype=np.float64)
        return quaternions_to_matrices(q / np.linalg.norm(q))[0]

    def crossing(self, pos: Sequence[float], orn: Sequence[float]) -> bool:
        """Whether the part placed at ``pos``, ``orn`` (xyzw) has an edge through an obstacle's triangle, or the other way."""
        rot = self._rotation(orn).astype(np.float32)
        t = np.asarray(pos, dtype=np.float32)
        o, d, length = self._part_edges
        if self._world_rays.any_hit(o @ rot.T + t, d @ rot.T, length):
            return True
        o, d, length = self._world_edges
        return self._part_rays.any_hit((o - t) @ rot, d @ rot, length)

    def nested(self, pos: Sequence[float], orn: Sequence[float]) -> bool:
        """Whether a component of the part lies inside an obstacle or one of an obstacle inside the part.

        Meaningful only where the surfaces do not meet (`crossing` is False):
        each component is then wholly inside or wholly outside each solid.
        """
        rot = self._rotation(orn)
        t = np.asarray(pos, dtype=np.float64)
        for part in self._part_solids:
            marks = part.marks @ rot.T + t
            if any(w.holds(marks) for w in self._world_solids):
                return True
        return any(p.holds((w.marks - t) @ rot) for w in self._world_solids for p in self._part_solids)

    def apart(self, pos: Sequence[float], orn: Sequence[float]) -> bool:
        """Whether the part at this pose is free of every obstacle: no surface crossing, no nesting."""
        return not self.crossing(pos, orn) and not self.nested(pos, orn)


def needs_surface_check(scene: SceneSpec) -> bool:
    """Whether the world should check the part's own triangles: its pieces bulge and its original has triangles."""
    return scene.part.approximate and any(isinstance(s, MeshShape) for s in scene.part.original)

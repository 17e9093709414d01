"""A scene in a second collision engine, coal, on its original geometry: each configuration's signed distance.

`CoalScene` holds the scene's shapes as they were given
(`ObstacleSpec.original_shapes`, `PartSpec.original_shapes`): boxes as
``coal.Box``, meshes as ``coal.BVHModelOBBRSS`` of their own triangles,
never PyBullet's convex pieces. `coal_scene` builds one per scene and keeps
it while the scene lives. The path certificate (`planner.certificate`) and
the endpoint check of OMPL.app problems (`sim.endpoint_shift`) ask it.

A configuration is valid when no pair of a part shape and an obstacle shape
is deeper than a tolerance:

* box against box: ``coal.distance`` is the exact signed distance (negative
  inside); valid when it is ``>= -tolerance``. A depth beyond the tolerance
  is taken only once the test for meshes below confirms the pair: where two
  boxes touch within about 1e-6, coal's box pair answers depths that are not
  there (-DBL_MAX, or 23.2 where the analytic model finds 9.4e-7 of
  clearance).
* any pair with a mesh: ``coal.collide`` tests the surfaces (coal measures no
  depth between triangle meshes and ignores a negative security margin on
  them). Where they cross, the part is translated by ``tolerance`` along
  each of a few directions (coal's contact normals, then the coordinate
  axes); if one translation frees the pair, its translational penetration
  depth is at most ``tolerance`` and the configuration counts as contact,
  not collision. A translation frees the pair only if the surfaces are then
  apart *and* neither shape holds the other: a closed mesh (no open edge) is
  asked by ray parity (`sim.mesh.PointParity`) whether it holds a point of
  each connected component of the other shape (a box holding a mesh is seen
  by coal, which tests a box as a solid). So a move that takes the part
  wholly inside a closed obstacle does not count. An open mesh has no
  inside: against it, only the surfaces count. The test is sound (it never
  accepts a deeper penetration) and conservative (a contact within tolerance
  that no tried direction frees is rejected). At the configuration itself, a
  surface test cannot see a part entirely inside a closed mesh (see
  `planner.certificate` for why a dense path cannot get there unseen).

The signed distance is capped at `CAP`: exact for box pairs; for mesh pairs
``coal.distance`` where the surfaces are apart, and where they touch within
tolerance the negated shortest translation that freed them (a lower bound
of the true signed distance, in steps of a quarter tolerance).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.bsp import open_edges
from sim.mesh import PointParity
from sim.mesh_repair import component_vertices
from sim.space import POSITION_DIM, ConfigLike, config_to_pose, quaternions_to_matrices
from sim.spec import BoxShape, SceneSpec, Shape

#: Distances beyond this [scene units] are not computed (as PyBullet's query distance caps the path's).
CAP = 4.0
#: Fractions of the tolerance tried, in order, as translations that free a mesh pair in contact.
_SHIFTS = (1.0, 0.5, 0.25)


@dataclass(frozen=True)
class Violation:
    """Where the second engine rejects a path: the first sample in collision.

    Attributes:
        sample: Index of the sample along the whole path (0 is ``path[0]``).
        segment: Index ``i`` of the path segment ``path[i] -> path[i + 1]`` holding it.
        t: Fraction [0, 1] along that segment.
        q: The configuration.
        obstacle: Name of the obstacle the part is in.
        depth: How deep [scene units]: exact for a box pair; for a mesh pair
            an upper bound, the shortest translation tried that frees the pair
            (``inf`` when none up to the part's size did).
        point: A contact point, world frame [scene units] (coal's).
        normal: coal's contact normal, world frame (unit, or zero when unknown).
    """

    sample: int
    segment: int
    t: float
    q: tuple[float, ...]
    obstacle: str
    depth: float
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def describe(self) -> str:
        """One line for failure reports and logs."""
        depth = "more than the tolerance" if math.isinf(self.depth) else f"{self.depth:.4g}"
        return (
            f"coal finds the part in obstacle {self.obstacle!r}, {depth} deep, at sample {self.sample} "
            f"(segment {self.segment}, t = {self.t:.3f}, q = {[round(v, 4) for v in self.q]})"
        )


@dataclass
class _Piece:
    """One coal geometry: a box or a BVH of a mesh's own triangles, with its frame in the owner's frame."""

    geom: Any
    box: bool
    rotation: NDArray[np.float64]
    position: NDArray[np.float64]
    radius: float  # bounding radius about ``position`` [scene units]
    low: NDArray[np.float64]  # owner-frame AABB (obstacles: world frame)
    high: NDArray[np.float64]
    tf: Any = None  # its coal.Transform3s in the world: fixed for obstacles, updated per query for the part
    local: Any = None  # its coal.Transform3s in the owner's frame
    #: A mesh's vertices and faces, in its frame (None for a box): `seeds` and `inside` are made from them on first use.
    verts: NDArray[np.float64] | None = None
    faces: NDArray[np.int64] | None = None

    @cached_property
    def seeds(self) -> NDArray[np.float64]:
        """One point of each connected component, in the piece's frame (a box: its centre)."""
        if self.verts is None or self.faces is None:
            return np.zeros((1, 3))
        return component_vertices(self.verts, self.faces)

    @cached_property
    def inside(self) -> PointParity | None:
        """A closed mesh's inside test (ray parity on its triangles, in its frame); None for a box or an open mesh."""
        if self.verts is None or self.faces is None or open_edges(self.faces):
            return None
        return PointParity(self.verts[self.faces])


#: Obstacle shapes up to this many are all queried; beyond it, only those whose box is near the part shape.
_CULL_ABOVE = 8


class CoalScene:
    """The coal geometry of one scene, built once (see `coal_scene`) and queried per configuration.

    Coal's request, result and transform objects are made once and reused:
    making them costs more than a box-box distance.

    Args:
        scene: The scene; its original shapes are used.
    """

    def __init__(self, scene: SceneSpec) -> None:
        import coal

        # no reference to the scene itself: the cache holds this object while the scene lives (`coal_scene`)
        self.space = scene.space
        self.part = [_piece(s) for s in scene.part.original_shapes()]
        self.obstacles: list[tuple[str, _Piece]] = [
            (o.name, _piece(s)) for o in scene.obstacles for s in o.original_shapes()
        ]
        for pc in self.part:
            pc.local = coal.Transform3s(pc.rotation, pc.position)
            pc.tf = coal.Transform3s(pc.local)
        for _, ob in self.obstacles:
            ob.tf = coal.Transform3s(ob.rotation, ob.position)
        self._pose = coal.Transform3s()
        # one functor per pair (made on first use): coal keeps its GJK guess between neighbouring samples
        self._functors: dict[tuple[int, int], Any] = {}
        # pairs known farther than CAP until this much path travel (see `check`); reset per path
        self._far_until: dict[tuple[int, int], float] = {}
        self._low = np.array([p.low for _, p in self.obstacles])
        self._high = np.array([p.high for _, p in self.obstacles])
        self._all = np.arange(len(self.obstacles))
        original = np.vstack([s.corners() for s in scene.part.original_shapes()])
        pts = np.vstack([original, scene.part.points()])
        if self.space == "se2":
            pts = pts[:, :2]
        #: Part radius [scene units] of the sampling metric: the pieces' and the original shapes' points.
        self.radius = float(np.max(np.linalg.norm(pts, axis=1)))
        self._dreq = coal.DistanceRequest()
        self._dres = coal.DistanceResult()
        self._creq = coal.CollisionRequest()
        self._creq.enable_contact = True
        self._creq.num_max_contacts = 4
        self._cres = coal.CollisionResult()

    def new_path(self) -> None:
        """Forget what `check` learned along the last path (its ``travel`` starts again at 0)."""
        self._far_until.clear()

    def _place(self, q: ConfigLike) -> None:
        """Set every part shape's coal transform for configuration ``q`` (composed in coal, not numpy)."""
        import coal

        pos, (x, y, z, w) = config_to_pose(self.space, q)
        self._pose.setQuatRotation(coal.Quaternion(w, x, y, z))
        self._pose.setTranslation(np.array(pos))
        for pc in self.part:
            pc.tf = self._pose * pc.local

    def _near(self, pc: _Piece) -> NDArray[np.intp]:
        """Indices of the obstacle shapes that may lie within `CAP` of part shape ``pc`` (placed)."""
        if len(self.obstacles) <= _CULL_ABOVE:
            return self._all
        pos = np.asarray(pc.tf.getTranslation(), dtype=np.float64)
        gap = np.maximum(np.maximum(self._low - pos, pos - self._high), 0.0)
        reach = pc.radius + CAP
        return np.flatnonzero(np.einsum("ij,ij->i", gap, gap) <= reach * reach)

    def check(self, q: ConfigLike, tolerance: float, travel: float | None = None) -> tuple[float, Violation | None]:
        """Signed distance (capped at `CAP`, see the module doc) and, if deeper than ``tolerance``, where.

        Args:
            q: The configuration.
            tolerance: Allowed depth [scene units].
            travel: Where ``q`` lies along a path, as the displacement bound
                from the path's start [scene units]; given for the samples of
                one path in order, a pair found farther than `CAP` by ``e`` is
                not asked again within ``e`` more travel (it cannot come
                nearer than `CAP`: distance is 1-Lipschitz in that metric).
        """
        import coal

        self._place(q)
        best = CAP
        res = self._dres
        skip = self._far_until
        for j, pc in enumerate(self.part):
            for k in self._near(pc):
                if travel is not None and skip.get((j, int(k)), -1.0) > travel:
                    continue
                name, ob = self.obstacles[int(k)]
                if pc.box and ob.box:
                    fn = self._functors.get((j, int(k)))
                    if fn is None:
                        fn = self._functors[j, int(k)] = coal.ComputeDistance(pc.geom, ob.geom)
                    res.clear()
                    d = float(fn(pc.tf, ob.tf, self._dreq, res))
                    if -tolerance <= d < math.inf:
                        if travel is not None and d > CAP:
                            skip[j, int(k)] = travel + (d - CAP)
                        best = min(best, d)
                        continue
                    # where the boxes touch within about 1e-6 the pair answers a depth that is not there
                    # (-DBL_MAX at 5.6e-7 from wall_bottom by the analytic model, -23.2 at 9.4e-7 from
                    # wall_top; lhole r5): a depth is taken only once the collision test and the freeing
                    # shifts find the pair in collision beyond the tolerance, else asked as any other pair
                    hit = self._collide(pc.geom, pc.tf, ob)
                    if (
                        hit is not None
                        and -2.0 * self.radius <= d
                        and self._freeing_shift(pc, ob, hit[1], tolerance) is None
                    ):
                        point = 0.5 * (np.asarray(res.getNearestPoint1()) + np.asarray(res.getNearestPoint2()))
                        return d, _where(q, name, -d, point, np.asarray(res.normal, dtype=np.float64))
                else:
                    hit = self._collide(pc.geom, pc.tf, ob)
                if hit is None:
                    res.clear()
                    d = float(coal.distance(pc.geom, pc.tf, ob.geom, ob.tf, self._dreq, res))
                    if travel is not None and d > CAP:
                        skip[j, int(k)] = travel + (d - CAP)
                    best = min(best, max(d, 0.0))
                    continue
                point, normals = hit
                freed = self._freeing_shift(pc, ob, normals, tolerance)
                if freed is None:
                    depth = self._freeing_shift(pc, ob, normals, tolerance, upward=True)
                    n = normals[0] if normals else np.zeros(3)
                    deep = math.inf if depth is None else depth
                    return -min(deep, 2.0 * self.radius), _where(q, name, deep, point, n)
                best = min(best, -freed)
        return best, None

    def _collide(self, geom: Any, tf: Any, ob: _Piece) -> tuple[NDArray[np.float64], list[NDArray[np.float64]]] | None:
        """None when the surfaces do not meet; else a contact point and coal's contact normals."""
        import coal

        res = self._cres
        res.clear()
        if not coal.collide(geom, tf, ob.geom, ob.tf, self._creq, res):
            return None
        contacts = res.getContacts()
        point = np.asarray(contacts[0].pos, dtype=np.float64) if contacts else np.zeros(3)
        return point, [np.asarray(c.normal, dtype=np.float64) for c in contacts]

    def _freeing_shift(
        self, pc: _Piece, ob: _Piece, normals: list[NDArray[np.float64]], tolerance: float, *, upward: bool = False
    ) -> float | None:
        """The shortest tried translation [scene units] of part shape ``pc`` that frees it from ``ob``, or None.

        Without ``upward``: translations of at most ``tolerance`` (None: deeper than it).
        With ``upward``: doubling from ``2 * tolerance`` to the part's diameter (an upper bound of the depth).
        """

        k = POSITION_DIM[self.space]  # se2 prisms are tall: only in-plane moves can free them
        dirs = [n * s for n in normals if np.linalg.norm(n[:k]) > 1e-9 for s in (1.0, -1.0)]
        for i in range(k):
            for s in (1.0, -1.0):
                e = np.zeros(3)
                e[i] = s
                dirs.append(e)
        if upward:
            amounts: list[float] = []
            a = 2.0 * max(tolerance, 1e-9)
            while a < 2.0 * self.radius + 2.0 * a:
                amounts.append(a)
                a *= 2.0
        else:
            amounts = [f * tolerance for f in _SHIFTS] if tolerance > 0 else []
        rot = np.asarray(pc.tf.getRotation(), dtype=np.float64)
        pos = np.asarray(pc.tf.getTranslation(), dtype=np.float64)
        found: float | None = None
        for n in dirs:
            n = n / float(np.linalg.norm(n))
            for a in amounts:
                if found is not None and a >= found:
                    continue
                if self._apart(pc, rot, pos + a * n, ob):
                    found = a
                elif not upward:
                    break  # a smaller move along this direction will not free it either
        return found

    def _apart(self, pc: _Piece, rot: NDArray[np.float64], pos: NDArray[np.float64], ob: _Piece) -> bool:
        """Whether part shape ``pc`` placed at ``rot``, ``pos`` (world) is apart from ``ob``: no surface meets, no holding."""
        import coal

        if self._collide(pc.geom, coal.Transform3s(rot, pos), ob) is not None:
            return False
        return not (
            _holds(ob, ob.rotation, ob.position, pc, rot, pos) or _holds(pc, rot, pos, ob, ob.rotation, ob.position)
        )


def _holds(
    outer: _Piece,
    outer_rot: NDArray[np.float64],
    outer_pos: NDArray[np.float64],
    inner: _Piece,
    inner_rot: NDArray[np.float64],
    inner_pos: NDArray[np.float64],
) -> bool:
    """Whether the closed mesh ``outer`` holds a component of ``inner`` (each placed by its world rotation, position).

    Only for shapes whose surfaces do not meet: each component of ``inner`` is
    then wholly inside or wholly outside ``outer``, so one point of it decides.
    """
    inside = outer.inside
    if inside is None:
        return False
    world = inner.seeds @ inner_rot.T + inner_pos
    return bool(np.any(inside.inside((world - outer_pos) @ outer_rot)))


def _where(
    q: ConfigLike, name: str, depth: float, point: NDArray[np.float64], normal: NDArray[np.float64]
) -> Violation:
    n = np.asarray(normal, dtype=np.float64)
    norm = float(np.linalg.norm(n))
    n = n / norm if norm > 1e-12 else np.zeros(3)
    return Violation(
        sample=-1,
        segment=-1,
        t=0.0,
        q=tuple(float(v) for v in q),
        obstacle=name,
        depth=float(depth),
        point=(float(point[0]), float(point[1]), float(point[2])),
        normal=(float(n[0]), float(n[1]), float(n[2])),
    )


def _piece(shape: Shape) -> _Piece:
    """The coal geometry of one original shape."""
    import coal

    quat = np.array([shape.orientation], dtype=np.float64)
    rot = quaternions_to_matrices(quat / np.linalg.norm(quat))[0]
    pos = np.asarray(shape.position, dtype=np.float64)
    corners = shape.corners()
    low, high = corners.min(axis=0), corners.max(axis=0)
    if isinstance(shape, BoxShape):
        h = np.asarray(shape.half_extents, dtype=np.float64)
        return _Piece(coal.Box(*(2.0 * h)), True, rot, pos, float(np.linalg.norm(h)), low, high)
    verts = np.asarray(shape.vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(shape.faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        from sim.mesh import TriMesh, convex_hull

        hull = convex_hull(TriMesh(verts, faces))
        verts, faces = hull.vertices, hull.faces
    model = coal.BVHModelOBBRSS()
    model.beginModel(len(faces), len(verts))
    model.addVertices(verts)
    model.addTriangles(faces)
    model.endModel()
    radius = float(np.max(np.linalg.norm(verts, axis=1)))
    # the inside test's seeds and triangles are made on first use: most pairs never need them
    return _Piece(model, False, rot, pos, radius, low, high, verts=verts, faces=faces)


#: Built coal scenes by scene identity; an entry goes when its scene is collected.
_CACHE: dict[int, tuple[weakref.ref[SceneSpec], CoalScene]] = {}


def coal_scene(scene: SceneSpec) -> CoalScene:
    """The coal geometry of ``scene``, built on first use and cached while the scene lives."""
    key = id(scene)
    hit = _CACHE.get(key)
    if hit is not None and hit[0]() is scene:
        return hit[1]
    built = CoalScene(scene)
    cache = _CACHE  # held by the callback: at interpreter exit the module global may already be gone

    def forget(_ref: weakref.ref[SceneSpec]) -> None:
        cache.pop(key, None)

    _CACHE[key] = (weakref.ref(scene, forget), built)
    return built

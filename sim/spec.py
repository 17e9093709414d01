"""Frozen specifications of a scene: its space, bounds, start, goal, part and obstacles."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from sim.errors import SceneError
from sim.space import CONFIG_DIM, POSITION_DIM, SpaceName, normalize_config

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


#: Corner indices of a box's six faces, in `BoxShape.corners` order (index = 4 * (x > 0) + 2 * (y > 0) + (z > 0)),
#: each counter-clockwise seen from outside.
BOX_FACES = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))


@dataclass(frozen=True)
class BoxShape:
    """A box, as one convex child of a part or an obstacle.

    Attributes:
        half_extents: Half sizes along the box's own x, y, z [scene units].
        position: Centre in the owner's frame [scene units].
        orientation: Orientation in the owner's frame, xyzw quaternion.
    """

    half_extents: Vec3
    position: Vec3 = (0.0, 0.0, 0.0)
    orientation: Quat = (0.0, 0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if len(self.half_extents) != 3 or not all(math.isfinite(h) and h > 0 for h in self.half_extents):
            raise SceneError(f"a box needs three positive half extents, got {self.half_extents}")

    def corners(self) -> np.ndarray:
        """The 8 corners (8 x 3) in the owner's frame."""
        from sim.space import rotate_points

        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        local = signs * np.asarray(self.half_extents)
        return rotate_points(self.orientation, local) + np.asarray(self.position)


@dataclass(frozen=True)
class MeshShape:
    """A triangle mesh, loaded from a file, as part of a part or an obstacle.

    Attributes:
        path: Mesh file (`.obj`, `.stl`, `.dae`), absolute.
        scale: Scale applied to the mesh's vertices (per axis).
        position: Placement of the mesh frame in the owner's frame [scene units].
        orientation: Orientation of the mesh frame, xyzw quaternion.
        vertices: The mesh's vertices after scale, in the mesh frame (N x 3),
            filled by the loader so bounds and radii need no file access.
        faces: Triangle indices (M x 3).
    """

    path: str
    scale: Vec3 = (1.0, 1.0, 1.0)
    position: Vec3 = (0.0, 0.0, 0.0)
    orientation: Quat = (0.0, 0.0, 0.0, 1.0)
    vertices: tuple[Vec3, ...] = ()
    faces: tuple[tuple[int, int, int], ...] = ()

    @classmethod
    def from_arrays(
        cls,
        path: str,
        vertices: np.ndarray,
        faces: np.ndarray,
        position: Vec3 = (0.0, 0.0, 0.0),
        orientation: Quat = (0.0, 0.0, 0.0, 1.0),
    ) -> MeshShape:
        """A mesh shape from vertex (N x 3) and face (M x 3) arrays, as plain tuples."""
        verts = tuple((float(a), float(b), float(c)) for a, b, c in np.asarray(vertices, dtype=np.float64))
        tris = tuple((int(a), int(b), int(c)) for a, b, c in np.asarray(faces, dtype=np.int64))
        return cls(path=path, position=position, orientation=orientation, vertices=verts, faces=tris)

    def corners(self) -> np.ndarray:
        """The vertices (N x 3) in the owner's frame."""
        from sim.space import rotate_points

        v = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        return rotate_points(self.orientation, v) + np.asarray(self.position)


Shape = BoxShape | MeshShape


@dataclass(frozen=True)
class ObstacleSpec:
    """One named, static obstacle made of one or more shapes.

    Attributes:
        name: Name used in contacts and failure reports.
        shapes: The obstacle's convex children, in world coordinates.
        color: RGBA for viewers.
        original: The obstacle as given, before any convex decomposition
            (boxes, and meshes with their own triangles), in world
            coordinates; empty when ``shapes`` are the original. The second
            engine's certificate checks paths against it, never the pieces.
        group: The whole object this obstacle is a piece of, for the relaxed
            rules' "one obstacle at a time" (a wall with a hole is built of
            several boxes, named apart so reports say which side blocks, but a
            part passing the hole touches one wall); None: the obstacle itself.
    """

    name: str
    shapes: tuple[Shape, ...]
    color: tuple[float, float, float, float] = (0.55, 0.57, 0.62, 1.0)
    original: tuple[Shape, ...] = ()
    group: str | None = None

    def original_shapes(self) -> tuple[Shape, ...]:
        """``original`` if given, else ``shapes``: the geometry as the scene gave it."""
        return self.original or self.shapes

    @property
    def whole(self) -> str:
        """What the relaxed rules count as one obstacle: `group`, else `name`."""
        return self.group if self.group is not None else self.name


@dataclass(frozen=True)
class PartSpec:
    """The moving part: a rigid body made of shapes in its own frame.

    Attributes:
        name: Name for viewers and reports.
        shapes: Convex children in the part frame [scene units].
        color: RGBA for viewers.
        original: The part as given, before convex decomposition, in the part
            frame; empty when ``shapes`` are the original (see `ObstacleSpec`).
        feel: Coarser convex pieces covering the part, for what a person feels
            and sees (the teleop proxy, its window, the virtual user, the
            penetration limit); empty when ``shapes`` serve. A part cut exactly
            into many pieces has both: the exact ones keep the planner's checks
            true to the geometry, the coarse ones keep the proxy's physics
            fast and its penetration limit that of the part, not of its
            thinnest sliver (`SceneSpec.for_feel`).
        approximate: Whether ``shapes`` only approximate ``original``: an
            approximate cut (the slicer's or CoACD's) whose pieces bulge past
            the part's surface. The world then checks the original triangles
            wherever the pieces read a collision (`sim.surface_check`).
    """

    name: str
    shapes: tuple[Shape, ...]
    color: tuple[float, float, float, float] = (0.95, 0.55, 0.15, 1.0)
    original: tuple[Shape, ...] = ()
    feel: tuple[Shape, ...] = ()
    approximate: bool = False

    def original_shapes(self) -> tuple[Shape, ...]:
        """``original`` if given, else ``shapes``: the geometry as the scene gave it."""
        return self.original or self.shapes

    def feel_shapes(self) -> tuple[Shape, ...]:
        """``feel`` if given, else ``shapes``: the pieces the teleop proxy moves."""
        return self.feel or self.shapes

    def points(self) -> np.ndarray:
        """Every corner or vertex of the part (N x 3), in the part frame."""
        return np.vstack([s.corners() for s in self.shapes])

    def radius(self, space: str) -> float:
        """Largest distance [scene units] from the origin to a point of the part.

        For se2 it is measured in the plane (about the yaw axis), which is the
        lever arm that matters for a rotation about +z.
        """
        pts = self.points()
        if space == "se2":
            pts = pts[:, :2]
        return float(np.max(np.linalg.norm(pts, axis=1)))


@dataclass(frozen=True)
class SceneSpec:
    """A complete planning problem.

    Attributes:
        name: Scene name (a built-in name or the file's stem).
        params: The parameters it was built with (e.g. ``{"radius": 5.0}``).
        space: "se2" or "se3".
        bounds_low: Lower bounds of the part origin's position [scene units].
        bounds_high: Upper bounds of the part origin's position [scene units].
        start: Start configuration.
        goal: Goal configuration.
        part: The moving part.
        obstacles: The static obstacles.
        tolerance: Signed distance [scene units] down to which a configuration
            still counts as valid (contact, not collision).
        resolution: Largest point displacement [scene units] between two
            checks of a motion; with the tolerance it bounds what can slip
            between checks (see docs/pipeline.md, "Collision checking").
        source: Where the scene came from (``builtin`` or a file path).
    """

    name: str
    params: dict[str, float]
    space: SpaceName
    bounds_low: tuple[float, ...]
    bounds_high: tuple[float, ...]
    start: tuple[float, ...]
    goal: tuple[float, ...]
    part: PartSpec
    obstacles: tuple[ObstacleSpec, ...]
    tolerance: float = 1e-3
    resolution: float = 0.05
    source: str = "builtin"
    extra: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.space not in CONFIG_DIM:
            raise SceneError(f"scene {self.name!r}: unknown space {self.space!r}; valid: se2, se3")
        k = POSITION_DIM[self.space]
        if len(self.bounds_low) != k or len(self.bounds_high) != k:
            raise SceneError(f"scene {self.name!r}: bounds need {k} numbers each for {self.space}")
        if any(lo >= hi for lo, hi in zip(self.bounds_low, self.bounds_high)):
            raise SceneError(f"scene {self.name!r}: every lower bound must be below its upper bound")
        for label, q in (("start", self.start), ("goal", self.goal)):
            if len(q) != CONFIG_DIM[self.space] or not all(math.isfinite(v) for v in q):
                raise SceneError(f"scene {self.name!r}: {label} needs {CONFIG_DIM[self.space]} finite numbers")
            normalize_config(self.space, q)
        if not self.obstacles:
            raise SceneError(f"scene {self.name!r}: no obstacles")
        names = [o.name for o in self.obstacles]
        if len(set(names)) != len(names):
            raise SceneError(f"scene {self.name!r}: obstacle names must be unique, got {names}")
        if not (self.tolerance >= 0 and self.resolution > 0):
            raise SceneError(f"scene {self.name!r}: tolerance must be >= 0 and resolution > 0")

    @property
    def verified_depth(self) -> float:
        """Deepest penetration [scene units] a densely verified path can hide: tolerance + resolution / 2.

        Motion checks accept a configuration down to ``-tolerance`` and, near
        contact, check every ``resolution`` of part travel; signed distance
        changes by at most the travel, so between two accepted checks the part
        is never deeper than this. A second engine that samples elsewhere on
        the same path holds it to the same bound.
        """
        return self.tolerance + 0.5 * self.resolution

    def for_feel(self) -> SceneSpec:
        """The scene as a person feels and sees it: the part in its coarse pieces (`PartSpec.feel`).

        The same scene (name, parameters, endpoints, obstacles), so a take
        recorded in it is planned in the scene itself; itself when the part
        has no coarse pieces and its pieces are exact. The pieces are all a
        person feels: the proxy's physics pushes them, so a world of this
        scene does not look again at the original triangles where they
        collide (`PartSpec.approximate` is off), and its distances and
        contacts are the pieces' as the forces are.
        """
        if not self.part.feel and not self.part.approximate:
            return self
        return replace(
            self, part=replace(self.part, shapes=self.part.feel or self.part.shapes, feel=(), approximate=False)
        )

    def describe(self) -> dict[str, object]:
        """The ``{name, params}`` block of reports and recordings."""
        return {"name": self.name, "params": dict(self.params)}


def penetration_limit(scene: SceneSpec) -> float:
    """Largest allowed penetration [scene units]: 0.9 x half the thinnest child of the part or an obstacle.

    A box of half-thickness h cannot be crossed without being penetrated h
    deep somewhere on the way, by the part's children as by the obstacles'.
    For se2 only the in-plane extents count (the prisms are tall). Mesh
    children are bounded by their vertices' box. The teleop proxy's limit and
    the virtual user's penetration budget are both this bound; so the part
    counts in the pieces they move (`PartSpec.feel_shapes`).
    """
    k = POSITION_DIM[scene.space]
    halves: list[float] = []
    for shape in [*scene.part.feel_shapes(), *(s for o in scene.obstacles for s in o.shapes)]:
        if isinstance(shape, BoxShape):
            halves.append(min(shape.half_extents[:k]))
        elif shape.vertices:
            v = np.asarray(shape.vertices, dtype=np.float64)
            halves.append(float(np.min(v.max(axis=0)[:k] - v.min(axis=0)[:k])) / 2.0)
    return 0.9 * min(halves) if halves else 1.0

"""The scene in a Rerun recording: its geometry for display, the layout, and the stream every stage logs into.

`SceneLog` holds the recording stream and the ``stage`` and ``capture_time``
timelines, places the part, and logs the scene itself (``scene/``).
`review.capture_log` and `review.pipeline_log` add the other stages, and
`review.logger.RerunLogger` puts them together around one ``.rrd`` file.

Display convention: 2D (se2) scenes are prisms extruded tall along z only so
that PyBullet measures penetration in the plane (a thin slab would let the
part slip over an obstacle in z); they are drawn flattened to thin slabs,
with paths, trees and seeds lifted just above them, so the top-down view
reads like the paper's figures.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

from sim.space import config_to_pose, displacement_bound, interpolate, quat_multiply, transform_points
from sim.spec import BoxShape, MeshShape, SceneSpec, Shape

if TYPE_CHECKING:
    from planner.connect import Edge


__all__ = ["SceneGeometry", "SceneLog", "animation_frames", "default_blueprint", "penetration_color"]

Rgba = tuple[int, int, int, int]

#: Half thickness [scene units] of a flattened 2D part; obstacles span [-2 * this, 0].
FLAT_HALF = 0.5
#: Height [scene units] at which 2D paths, trees and seeds are drawn (above every slab).
LIFT_2D = 1.0
#: Largest part-point displacement [scene units] between two frames of the result animation.
ANIMATION_STEP = 0.5
#: At most this many frames animate the result.
MAX_ANIMATION_FRAMES = 600
#: Length [scene units] of an interference normal arrow.
ARROW_LENGTH = 3.0

FREE_SEED: Rgba = (60, 200, 90, 255)
CONTACT_SEED: Rgba = (250, 150, 30, 255)
START_TREE: Rgba = (40, 190, 60, 255)
GOAL_TREE: Rgba = (50, 110, 240, 255)
RESULT: Rgba = (250, 250, 250, 255)
FAILURE: Rgba = (230, 30, 30, 255)
LOW_PEN: Rgba = (70, 160, 255, 255)
HIGH_PEN: Rgba = (235, 40, 40, 255)


def rgba(color: Sequence[float], alpha: float | None = None) -> Rgba:
    """An RGBA in [0, 1] as 0-255 ints, with an optional alpha override."""
    r, g, b, a = (float(c) for c in color)
    if alpha is not None:
        a = alpha
    return (round(255 * r), round(255 * g), round(255 * b), round(255 * a))


def with_alpha(c: Rgba, alpha: int) -> Rgba:
    return (c[0], c[1], c[2], alpha)


def penetration_color(pen: float, max_pen: float) -> Rgba:
    """Blue (free) to red (deepest) for a penetration depth [scene units]."""
    t = 0.0 if max_pen <= 0 else min(1.0, max(0.0, pen / max_pen))
    return tuple(round(a + t * (b - a)) for a, b in zip(LOW_PEN, HIGH_PEN))  # type: ignore[return-value]


class SceneGeometry:
    """The scene's shapes prepared for display (flattened for se2), and the part placed at configurations."""

    def __init__(self, scene: SceneSpec) -> None:
        self.scene = scene
        self.flat = scene.space == "se2"
        # the part as given, not its convex pieces: alpha's robot is 1,008 triangles however it is cut
        # (its 1,086 exact pieces drawn at every sample made a demo's log pass 549 MB)
        shown = scene.part.original_shapes()
        self.part_boxes = [s for s in (self._display(s, part=True) for s in shown) if isinstance(s, BoxShape)]
        self.part_meshes = [self._mesh_points(s, part=True) for s in shown if isinstance(s, MeshShape)]

    def _display(self, shape: Shape, *, part: bool) -> Shape:
        if not self.flat or not isinstance(shape, BoxShape):
            return shape
        hx, hy, _ = shape.half_extents
        x, y, _ = shape.position
        z = 0.0 if part else -FLAT_HALF  # obstacles: a slab with its top at z = 0
        return BoxShape((hx, hy, FLAT_HALF), (x, y, z), shape.orientation)

    def _mesh_points(self, shape: MeshShape, *, part: bool) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        pts = shape.corners()
        if self.flat:
            pts = pts.copy()
            lo, hi = (-FLAT_HALF, FLAT_HALF) if part else (-2 * FLAT_HALF, 0.0)
            pts[:, 2] = np.clip(pts[:, 2], lo, hi)
        faces = np.asarray(shape.faces, dtype=np.int64).reshape(-1, 3)
        if len(faces) == 0 and len(pts) >= 4:  # a piece given by its vertices only: draw its hull
            from sim.mesh import TriMesh, convex_hull

            hull = convex_hull(TriMesh(pts, faces))
            pts, faces = hull.vertices, hull.faces
        return pts, faces

    def obstacle_boxes(self, shapes: Sequence[Shape]) -> list[BoxShape]:
        """The display boxes of an obstacle's shapes."""
        out = []
        for s in shapes:
            d = self._display(s, part=False)
            if isinstance(d, BoxShape):
                out.append(d)
        return out

    def obstacle_meshes(self, shapes: Sequence[Shape]) -> list[tuple[NDArray[np.float64], NDArray[np.int64]]]:
        """Vertices (world frame) and faces of an obstacle's mesh shapes."""
        return [self._mesh_points(s, part=False) for s in shapes if isinstance(s, MeshShape)]

    def point(self, q: Sequence[float]) -> tuple[float, float, float]:
        """Where a configuration's origin is drawn."""
        pos, _ = config_to_pose(self.scene.space, q)
        return (pos[0], pos[1], LIFT_2D) if self.flat else pos

    def points(self, configs: Sequence[Sequence[float]]) -> NDArray[np.float64]:
        """Drawn origins of many configurations (N x 3)."""
        return np.array([self.point(q) for q in configs], dtype=np.float64).reshape(-1, 3)

    def part_boxes_at(self, configs: Sequence[Sequence[float]], color: Rgba) -> rr.Boxes3D | None:
        """The part's boxes placed at every configuration, as one ``Boxes3D`` in the world frame."""
        if not self.part_boxes or not configs:
            return None
        centers, halves, quats = [], [], []
        local = np.array([b.position for b in self.part_boxes], dtype=np.float64)
        for q in configs:
            _, q_rot = config_to_pose(self.scene.space, q)
            centers.append(transform_points(self.scene.space, q, local))
            for b in self.part_boxes:
                halves.append(b.half_extents)
                quats.append(quat_multiply(q_rot, b.orientation))
        return rr.Boxes3D(
            centers=np.vstack(centers),
            half_sizes=np.array(halves),
            quaternions=np.array(quats),
            colors=[color] * len(halves),
            fill_mode="solid",
        )

    def part_mesh_at(self, configs: Sequence[Sequence[float]], color: Rgba) -> rr.Mesh3D | None:
        """The part's meshes placed at every configuration, merged into one ``Mesh3D``."""
        if not self.part_meshes or not configs:
            return None
        verts, tris, offset = [], [], 0
        for q in configs:
            for pts, faces in self.part_meshes:
                verts.append(transform_points(self.scene.space, q, pts))
                tris.append(faces + offset)
                offset += len(pts)
        return rr.Mesh3D(vertex_positions=np.vstack(verts), triangle_indices=np.vstack(tris), albedo_factor=color)


def default_blueprint(scene: SceneSpec | None = None) -> rrb.Blueprint:
    """The layout: the 3D scene (top-down for 2D scenes), penetration, force (each its own plot), retraction, the text log."""
    eye = None
    if scene is not None:
        lo = np.array(scene.bounds_low, dtype=np.float64)
        hi = np.array(scene.bounds_high, dtype=np.float64)
        cx, cy = float(lo[0] + hi[0]) / 2, float(lo[1] + hi[1]) / 2
        span = float(max(hi[0] - lo[0], hi[1] - lo[1]))
        if scene.space == "se2":
            eye = rrb.EyeControls3D(
                position=(cx, cy - 1e-3 * span, 1.1 * span), look_target=(cx, cy, 0.0), eye_up=(0.0, 1.0, 0.0)
            )
        else:
            cz = float(lo[2] + hi[2]) / 2
            eye = rrb.EyeControls3D(
                position=(cx - 0.6 * span, cy - 0.9 * span, cz + 0.7 * span),
                look_target=(cx, cy, cz),
                eye_up=(0.0, 0.0, 1.0),
            )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="scene", origin="/", contents=["+ /**", "- /log"], eye_controls=eye),
            rrb.Vertical(
                # apart: penetration (<= the max, about 1) beside force (hundreds) would read as a flat 0
                rrb.TimeSeriesView(
                    name="penetration [scene units]", origin="/user", contents=["+ $origin/penetration"]
                ),
                rrb.TimeSeriesView(name="force [force units]", origin="/user", contents=["+ $origin/force"]),
                rrb.TimeSeriesView(name="retraction (PD, steps)", origin="/retraction"),
                rrb.TextLogView(name="stages", origin="/"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


class SceneLog:
    """The recording stream, its two timelines and the scene: the base of every stage's logging.

    The stream and the state below are made by `review.logger.RerunLogger`.
    """

    _rec: rr.RecordingStream
    _stage: int
    _geom: SceneGeometry | None
    _blueprint_sent: bool
    _live_samples: int

    # --- time ------------------------------------------------------------------------------

    def _next_stage(self) -> int:
        """Advance the ``stage`` timeline and make it the only active one."""
        self._stage += 1
        self._rec.reset_time()
        self._rec.set_time("stage", sequence=self._stage)
        return self._stage

    def _advance(self, n: int) -> list[int]:
        """The current stage tick and the next ``n`` (which become current), for columns sent at once."""
        first = self._stage
        self._stage += n
        self._rec.reset_time()
        self._rec.set_time("stage", sequence=self._stage)
        return list(range(first, first + n + 1))

    def _at_capture(self, t: float) -> None:
        self._rec.reset_time()
        self._rec.set_time("capture_time", duration=float(t))

    def _geometry(self, scene: SceneSpec | None = None) -> SceneGeometry:
        if scene is not None and (self._geom is None or self._geom.scene is not scene):
            self._geom = SceneGeometry(scene)
        if self._geom is None:
            raise RuntimeError("RerunLogger: log_scene must come before anything placed in the scene")
        return self._geom

    def _log_part(self, entity: str, color: Rgba) -> None:
        """The part's geometry in its own frame, static, under ``entity`` (moved by its Transform3D)."""
        g = self._geometry()
        if g.part_boxes:
            self._rec.log(
                entity,
                rr.Boxes3D(
                    centers=[b.position for b in g.part_boxes],
                    half_sizes=[b.half_extents for b in g.part_boxes],
                    quaternions=[b.orientation for b in g.part_boxes],
                    colors=[color] * len(g.part_boxes),
                    fill_mode="solid",
                ),
                static=True,
            )
        for k, (pts, faces) in enumerate(g.part_meshes):
            self._rec.log(
                f"{entity}/mesh_{k}",
                rr.Mesh3D(vertex_positions=pts, triangle_indices=faces, albedo_factor=color),
                static=True,
            )

    def _log_pose(self, entity: str, q: Sequence[float]) -> None:
        pos, quat = config_to_pose(self._geometry().scene.space, q)
        self._rec.log(entity, rr.Transform3D(translation=pos, quaternion=rr.Quaternion(xyzw=quat)))

    def _send_poses(self, entity: str, index: rr.TimeColumn, configs: Sequence[Sequence[float]]) -> None:
        """One Transform3D per configuration along ``index`` (a single chunk)."""
        space = self._geometry().scene.space
        poses = [config_to_pose(space, q) for q in configs]
        self._rec.send_columns(
            entity,
            [index],
            rr.Transform3D.columns(translation=[p for p, _ in poses], quaternion=[q for _, q in poses]),
        )

    def _log_ghosts(
        self, entity: str, configs: Sequence[Sequence[float]], color: Rgba, *, static: bool = False
    ) -> None:
        """The part at each configuration, in the world frame, under ``entity`` (boxes) and ``entity/mesh``."""
        g = self._geometry()
        boxes = g.part_boxes_at(configs, color)
        if boxes is not None:
            self._rec.log(entity, boxes, static=static)
        mesh = g.part_mesh_at(configs, color)
        if mesh is not None:
            self._rec.log(f"{entity}/mesh", mesh, static=static)

    def _strips(self, edges: Sequence[Edge]) -> list[NDArray[np.float64]]:
        g = self._geometry()
        return [g.points([a, b]) for a, b in edges]

    # --- the StageLogger protocol -------------------------------------------------------------

    def log_scene(self, scene: SceneSpec) -> None:
        """The obstacles, the part at start and goal, and the bounds (``scene/``), static."""
        g = self._geometry(scene)
        if not self._blueprint_sent:  # once: the teleop and then the pipeline both log the scene
            self._rec.send_blueprint(default_blueprint(scene), make_active=True, make_default=True)
            self._blueprint_sent = True
        self._rec.log("scene", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for ob in scene.obstacles:
            color = rgba(ob.color)
            boxes = g.obstacle_boxes(ob.shapes)
            entity = f"scene/obstacles/{ob.name}"
            if boxes:
                self._rec.log(
                    entity,
                    rr.Boxes3D(
                        centers=[b.position for b in boxes],
                        half_sizes=[b.half_extents for b in boxes],
                        quaternions=[b.orientation for b in boxes],
                        colors=[color] * len(boxes),
                        fill_mode="solid",
                        labels=[ob.name] * len(boxes),
                        show_labels=False,
                    ),
                    static=True,
                )
            for k, (pts, faces) in enumerate(g.obstacle_meshes(ob.shapes)):
                self._rec.log(
                    f"{entity}/mesh_{k}",
                    rr.Mesh3D(vertex_positions=pts, triangle_indices=faces, albedo_factor=color),
                    static=True,
                )
        part_color = rgba(scene.part.color)
        self._log_part("scene/part", part_color)
        pos, quat = config_to_pose(scene.space, scene.start)
        self._rec.log("scene/part", rr.Transform3D(translation=pos, quaternion=rr.Quaternion(xyzw=quat)), static=True)
        self._log_ghosts("scene/goal", [scene.goal], with_alpha(part_color, 90), static=True)
        lo, hi = list(scene.bounds_low), list(scene.bounds_high)
        if scene.space == "se2":
            lo, hi = [*lo, -2 * FLAT_HALF], [*hi, LIFT_2D]
        self._rec.log(
            "scene/bounds",
            rr.Boxes3D(
                mins=[lo], sizes=[np.subtract(hi, lo)], colors=[(120, 120, 120, 255)], fill_mode="MajorWireframe"
            ),
            static=True,
        )
        self._next_stage()
        self._rec.log("log", rr.TextLog(f"scene {scene.name} {scene.params} ({scene.space})", level="INFO"))

    def log_text(self, text: str, level: str = "INFO") -> None:
        """A line for the stage text log (``log``), at the current stage."""
        if self._stage == 0:
            self._next_stage()
        self._rec.log("log", rr.TextLog(text, level=level))


def animation_frames(scene: SceneSpec, path: Sequence[Sequence[float]]) -> list[tuple[float, ...]]:
    """Configurations along ``path``, no part point moving more than ~`ANIMATION_STEP` between frames.

    At most `MAX_ANIMATION_FRAMES` frames; the waypoints' end is always the last frame.
    """
    if not path:
        return []
    radius = scene.part.radius(scene.space)
    lengths = [displacement_bound(scene.space, a, b, radius) for a, b in zip(path[:-1], path[1:])]
    total = sum(lengths)
    step = max(ANIMATION_STEP, total / MAX_ANIMATION_FRAMES)
    frames: list[tuple[float, ...]] = [tuple(float(v) for v in path[0])]
    for a, b, length in zip(path[:-1], path[1:], lengths):
        n = max(1, math.ceil(length / step))
        for k in range(1, n + 1):
            frames.append(tuple(float(v) for v in interpolate(scene.space, a, b, k / n)))
    return frames

"""The Rerun stage logger: every stage of a session and its planning, on two timelines.

`RerunLogger` implements `planner.stage_log.StageLogger` (and the teleop's
`log_capture_sample`) with a `rerun.RecordingStream` of its own, never the
global one, so two loggers (or a test and a run) never mix. It writes to a
temporary file beside the target and renames it into place on `close()`: a
run that raises leaves any earlier `.rrd` untouched.

Entity roots (DESIGN.md, "Rerun entity roots"):

``scene/``        obstacles and the part (``Boxes3D``, or ``Mesh3D`` for meshes), static
``user/``         the rough path coloured by penetration, the part per sample,
                  penetration and force magnitude as ``Scalars`` (``capture_time``)
``retraction/<i>/`` sample i's descent: configurations visited, PD and step lengths per step
``seeds/``        free and contact seeds: points and part ghosts, two colours
``connection/<k>/`` segment k: start tree (green) and goal tree (blue), its path and outcome
``result/``       the final path, the part animated along it
``failure/``      only on failure: the nearest pair (red ghosts), interference arrows, the suggestion
``log``           the stage text log

Timelines: ``capture_time`` (seconds since the capture started) for the
session, ``stage`` (a sequence advanced by every pipeline event and every
retraction step or animation frame) for the pipeline.

Display convention: 2D (se2) scenes are prisms extruded tall along z only so
that PyBullet measures penetration in the plane (NOTES.md); they are drawn
flattened to thin slabs, with paths, trees and seeds lifted just above them,
so the top-down view reads like the paper's figures.
"""

from __future__ import annotations

import math
import os
import tempfile
import uuid
import weakref
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

from sim.space import config_to_pose, displacement_bound, interpolate, quat_multiply, transform_points
from sim.spec import BoxShape, MeshShape, SceneSpec, Shape

if TYPE_CHECKING:
    from planner.connect import Connection, Edge
    from planner.report import Failure, PlanReport
    from planner.retraction import Retraction
    from planner.seeds import Seed
    from sim.recording import Sample

__all__ = ["RerunLogger", "default_blueprint"]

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


def _rgba(color: Sequence[float], alpha: float | None = None) -> Rgba:
    """An RGBA in [0, 1] as 0-255 ints, with an optional alpha override."""
    r, g, b, a = (float(c) for c in color)
    if alpha is not None:
        a = alpha
    return (round(255 * r), round(255 * g), round(255 * b), round(255 * a))


def _with_alpha(c: Rgba, alpha: int) -> Rgba:
    return (c[0], c[1], c[2], alpha)


def penetration_color(pen: float, max_pen: float) -> Rgba:
    """Blue (free) to red (deepest) for a penetration depth [scene units]."""
    t = 0.0 if max_pen <= 0 else min(1.0, max(0.0, pen / max_pen))
    return tuple(round(a + t * (b - a)) for a, b in zip(LOW_PEN, HIGH_PEN))  # type: ignore[return-value]


class _Geometry:
    """The scene's shapes prepared for display (flattened for se2), and the part placed at configurations."""

    def __init__(self, scene: SceneSpec) -> None:
        self.scene = scene
        self.flat = scene.space == "se2"
        self.part_boxes = [
            s for s in (self._display(s, part=True) for s in scene.part.shapes) if isinstance(s, BoxShape)
        ]
        self.part_meshes = [self._mesh_points(s, part=True) for s in scene.part.shapes if isinstance(s, MeshShape)]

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
    """The layout: the 3D scene (top-down for 2D scenes), penetration and force, retraction, the text log."""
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
                rrb.TimeSeriesView(
                    name="penetration and force",
                    origin="/user",
                    contents=["+ $origin/penetration", "+ $origin/force"],
                ),
                rrb.TimeSeriesView(name="retraction (PD, steps)", origin="/retraction"),
                rrb.TextLogView(name="stages", origin="/"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


class RerunLogger:
    """A stage logger that writes one ``.rrd`` recording.

    Args:
        path: The ``.rrd`` file to write; it appears (atomically) on `close()`.
        application_id: Rerun application id of the recording.

    Use it as a context manager: on a normal exit the file is committed; when
    the block raises, the temporary file is discarded and an existing file at
    ``path`` is left as it was.
    """

    def __init__(self, path: str | os.PathLike[str], *, application_id: str = "passage") -> None:
        self.path = Path(path)
        if self.path.is_dir():
            from sim.errors import ParameterError

            raise ParameterError(f"rrd output {str(self.path)!r} is a directory")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent)
        os.close(fd)
        self._tmp: Path | None = Path(tmp)
        # a logger dropped without close() (or a crash past the context manager) leaves no stray file
        self._discard = weakref.finalize(self, _unlink, tmp)
        self._rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
        self._rec.set_log_time_enabled(False)
        self._rec.set_log_tick_enabled(False)
        self._rec.save(str(self._tmp))
        self._blueprint_sent = False
        self._stage = 0
        self._geom: _Geometry | None = None
        self._live_samples = 0
        self._capture_max_pen = 0.0
        self._closed = False

    # --- lifecycle -------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        """Whether the logger has been closed (committed or aborted)."""
        return self._closed

    def _finish(self, commit: bool) -> None:
        if self._closed:
            return
        self._closed = True
        tmp, self._tmp = self._tmp, None
        try:
            if commit and not self._blueprint_sent:
                self._rec.send_blueprint(default_blueprint(), make_active=True, make_default=True)
            self._rec.flush(timeout_sec=60.0)
            self._rec.disconnect()  # closes the file sink
        finally:
            if tmp is not None:
                self._discard.detach()
                if commit:
                    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; an .rrd is an ordinary file
                    os.replace(tmp, self.path)
                else:
                    tmp.unlink(missing_ok=True)

    def close(self) -> None:
        """Flush and atomically move the recording to ``path`` (idempotent)."""
        self._finish(commit=True)

    def abort(self) -> None:
        """Discard the recording; ``path`` is left as it was (idempotent)."""
        self._finish(commit=False)

    def __enter__(self) -> RerunLogger:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        self._finish(commit=et is None)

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

    def _geometry(self, scene: SceneSpec | None = None) -> _Geometry:
        if scene is not None and (self._geom is None or self._geom.scene is not scene):
            self._geom = _Geometry(scene)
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
            color = _rgba(ob.color)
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
        part_color = _rgba(scene.part.color)
        self._log_part("scene/part", part_color)
        pos, quat = config_to_pose(scene.space, scene.start)
        self._rec.log("scene/part", rr.Transform3D(translation=pos, quaternion=rr.Quaternion(xyzw=quat)), static=True)
        self._log_ghosts("scene/goal", [scene.goal], _with_alpha(part_color, 90), static=True)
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

    def log_capture_sample(self, sample: Sample, *, commanded: Sequence[float] | None = None) -> None:
        """One live teleop sample on ``capture_time``: the part's pose, penetration, force, and the device's command.

        Args:
            sample: The captured sample.
            commanded: The configuration the device asked for (the proxy target), if any.
        """
        g = self._geometry()
        if self._live_samples == 0:
            self._log_part("user/part", _rgba(g.scene.part.color))
            self._log_part("user/commanded", (200, 200, 255, 70))
        self._live_samples += 1
        self._at_capture(sample.t)
        self._log_pose("user/part", sample.q)
        if commanded is not None:
            self._log_pose("user/commanded", commanded)
        self._rec.log("user/penetration", rr.Scalars(float(sample.penetration)))
        self._rec.log("user/force", rr.Scalars(float(np.linalg.norm(sample.force))))

    def log_rough_path(self, samples: Sequence[Sample]) -> None:
        """The rough path as segments coloured by penetration, and per sample the part, penetration and force.

        When the samples were already streamed live (`log_capture_sample`),
        only the path itself is added, so the time series are not doubled.
        """
        g = self._geometry()
        pts = g.points([s.q for s in samples])
        pens = np.array([s.penetration for s in samples], dtype=np.float64)
        max_pen = float(pens.max()) if len(pens) else 0.0
        if len(samples) >= 2:
            seg_pen = np.maximum(pens[:-1], pens[1:])
            self._rec.log(
                "user/rough_path",
                rr.LineStrips3D(
                    np.stack([pts[:-1], pts[1:]], axis=1),
                    colors=[penetration_color(float(p), max_pen) for p in seg_pen],
                    radii=rr.Radius.ui_points(2.0),
                ),
                static=True,
            )
        self._rec.log(
            "user/samples",
            rr.Points3D(
                pts, colors=[penetration_color(float(p), max_pen) for p in pens], radii=rr.Radius.ui_points(2.5)
            ),
            static=True,
        )
        if self._live_samples == 0 and samples:
            self._log_part("user/part", _rgba(g.scene.part.color))
            times = rr.TimeColumn("capture_time", duration=[float(s.t) for s in samples])
            self._send_poses("user/part", times, [s.q for s in samples])
            self._rec.send_columns("user/penetration", [times], rr.Scalars.columns(scalars=pens))
            forces = [float(np.linalg.norm(s.force)) for s in samples]
            self._rec.send_columns("user/force", [times], rr.Scalars.columns(scalars=forces))
        self._next_stage()
        self._rec.log(
            "log",
            rr.TextLog(f"rough path: {len(samples)} samples, up to {max_pen:.3g} deep", level="INFO"),
        )

    def log_retraction(self, index: int, retraction: Retraction) -> None:
        """Sample ``index``'s descent: visited configurations, then PD and step lengths per step."""
        g = self._geometry()
        root = f"retraction/{index}"
        visited = [s.q for s in retraction.trace]
        pts = g.points(visited)
        self._next_stage()
        self._rec.log(
            f"{root}/visited",
            rr.Points3D(
                pts,
                colors=[penetration_color(s.penetration, retraction.initial_penetration) for s in retraction.trace],
                radii=rr.Radius.ui_points(3.0),
            ),
        )
        if len(pts) >= 2:
            self._rec.log(
                f"{root}/descent", rr.LineStrips3D([pts], colors=[CONTACT_SEED], radii=rr.Radius.ui_points(1.5))
            )
        self._log_part(f"{root}/part", _with_alpha(CONTACT_SEED, 110))
        ticks = rr.TimeColumn("stage", sequence=self._advance(len(retraction.trace) - 1))
        self._send_poses(f"{root}/part", ticks, visited)
        for name, values in (
            ("pd", [st.penetration for st in retraction.trace]),
            ("step_translation", [st.step_translation for st in retraction.trace]),
            ("step_rotation", [st.step_rotation for st in retraction.trace]),
        ):
            self._rec.send_columns(f"{root}/{name}", [ticks], rr.Scalars.columns(scalars=values))
        outcome = "retracted" if retraction.success else "could not retract"
        self._rec.log(
            f"{root}/outcome",
            rr.TextLog(
                f"sample {index}: {outcome}, {retraction.initial_penetration:.3g} -> {retraction.penetration:.3g} deep "
                f"in {retraction.iterations} iterations ({retraction.restarts} restarts)",
                level="INFO" if retraction.success else "WARN",
            ),
        )

    def log_seeds(self, seeds: Sequence[Seed]) -> None:
        """Free and contact seeds as points and part ghosts, in two colours."""
        g = self._geometry()
        self._next_stage()
        for kind, color in (("free", FREE_SEED), ("contact", CONTACT_SEED)):
            group = [s for s in seeds if s.kind == kind]
            if not group:
                continue
            self._rec.log(
                f"seeds/{kind}/points",
                rr.Points3D(
                    g.points([s.q for s in group]),
                    colors=[color if s.valid else FAILURE for s in group],
                    radii=rr.Radius.ui_points(4.0),
                    labels=[f"seed {seeds.index(s)} (sample {s.sample_index})" for s in group],
                    show_labels=False,
                ),
            )
            self._log_ghosts(f"seeds/{kind}/ghosts", [s.q for s in group], _with_alpha(color, 60))
        self._rec.log(
            "seeds/path",
            rr.LineStrips3D(
                [g.points([s.q for s in seeds])], colors=[(200, 200, 200, 160)], radii=rr.Radius.ui_points(1.0)
            ),
        )

    def log_connection(self, connection: Connection) -> None:
        """One segment: its two trees (unless the straight motion was valid), its path and outcome."""
        g = self._geometry()
        root = f"connection/{connection.segment}"
        self._next_stage()
        if not connection.straight:
            self._rec.log(
                f"{root}/start_tree",
                rr.LineStrips3D(
                    self._strips(connection.start_tree), colors=[START_TREE], radii=rr.Radius.ui_points(1.0)
                ),
            )
            self._rec.log(
                f"{root}/goal_tree",
                rr.LineStrips3D(self._strips(connection.goal_tree), colors=[GOAL_TREE], radii=rr.Radius.ui_points(1.0)),
            )
        if connection.path:
            self._rec.log(
                f"{root}/path",
                rr.LineStrips3D([g.points(connection.path)], colors=[RESULT], radii=rr.Radius.ui_points(1.5)),
            )
        how = (
            "straight"
            if connection.straight
            else f"RRTConnect, {connection.attempts} attempts, {connection.num_nodes} nodes"
        )
        outcome = "connected" if connection.success else "NOT connected"
        self._rec.log(
            f"{root}/outcome",
            rr.TextLog(
                f"segment {connection.segment}: {outcome} ({how}, {connection.time_s:.3f} s)",
                level="INFO" if connection.success else "WARN",
            ),
        )

    def log_result(self, report: PlanReport) -> None:
        """The final path and the part animated along it (one ``stage`` step per frame)."""
        g = self._geometry()
        self._next_stage()
        verdict = "path found, verified" if report.success else "no path"
        t = report.times_s
        self._rec.log(
            "result/summary",
            rr.TextLog(
                f"{verdict}: {len(report.path)} waypoints, {report.num_seeds} seeds, {report.num_retractions} "
                f"retractions, {report.num_nodes} nodes, T_all {t.total:.3f} s (T_R {t.retraction:.3f}, "
                f"T_C {t.connection:.3f}, T_S {t.smoothing:.3f})",
                level="INFO" if report.success else "WARN",
            ),
        )
        if not report.path:
            return
        self._rec.log(
            "result/path",
            rr.LineStrips3D([g.points(report.path)], colors=[RESULT], radii=rr.Radius.ui_points(3.0)),
        )
        self._log_part("result/part", _rgba(g.scene.part.color))
        frames = animation_frames(g.scene, report.path)
        self._send_poses("result/part", rr.TimeColumn("stage", sequence=self._advance(len(frames) - 1)), frames)

    def log_failure(self, failure: Failure) -> None:
        """The nearest pair as two red ghosts, the interference as arrows, the suggestion as text."""
        g = self._geometry()
        self._next_stage()
        q_a, q_b = failure.nearest_pair
        self._log_ghosts("failure/nearest_pair/a", [q_a], _with_alpha(FAILURE, 150))
        self._log_ghosts("failure/nearest_pair/b", [q_b], _with_alpha(FAILURE, 90))
        self._rec.log(
            "failure/gap",
            rr.LineStrips3D([g.points([q_a, q_b])], colors=[FAILURE], radii=rr.Radius.ui_points(2.0)),
        )
        if failure.interference:
            origins = np.array([i.point for i in failure.interference], dtype=np.float64).reshape(-1, 3)
            if g.flat:
                origins[:, 2] = LIFT_2D
            vectors = np.array([i.normal for i in failure.interference], dtype=np.float64).reshape(-1, 3) * ARROW_LENGTH
            self._rec.log(
                "failure/interference",
                rr.Arrows3D(
                    origins=origins,
                    vectors=vectors,
                    colors=[FAILURE] * len(origins),
                    labels=[f"{i.obstacle} ({i.side}) {i.depth:.3g}" for i in failure.interference],
                ),
            )
        self._rec.log("failure/suggestion", rr.TextLog(failure.suggestion, level="WARN"))

    def log_text(self, text: str, level: str = "INFO") -> None:
        """A line for the stage text log (``log``), at the current stage."""
        if self._stage == 0:
            self._next_stage()
        self._rec.log("log", rr.TextLog(text, level=level))


def _unlink(path: str) -> None:
    Path(path).unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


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

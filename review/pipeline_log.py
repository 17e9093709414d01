"""The pipeline in a Rerun recording: retraction, seeds, connection, result and failure, on the ``stage`` timeline."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from review.scene_log import (
    ARROW_LENGTH,
    CONTACT_SEED,
    FAILURE,
    FREE_SEED,
    GOAL_TREE,
    LIFT_2D,
    RESULT,
    START_TREE,
    SceneLog,
    animation_frames,
    penetration_color,
    rgba,
    with_alpha,
)

if TYPE_CHECKING:
    from planner.connect import Connection
    from planner.report import Failure, PlanReport
    from planner.retraction import Retraction
    from planner.seeds import Seed


class PipelineLog(SceneLog):
    """Logs each stage of the pipeline as it is reported (the `planner.stage_log.StageLogger` events)."""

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
        self._log_part(f"{root}/part", with_alpha(CONTACT_SEED, 110))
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
            self._log_ghosts(f"seeds/{kind}/ghosts", [s.q for s in group], with_alpha(color, 60))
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
        self._log_part("result/part", rgba(g.scene.part.color))
        frames = animation_frames(g.scene, report.path)
        self._send_poses("result/part", rr.TimeColumn("stage", sequence=self._advance(len(frames) - 1)), frames)

    def log_failure(self, failure: Failure) -> None:
        """The nearest pair as two red ghosts, the interference as arrows, the suggestion as text."""
        g = self._geometry()
        self._next_stage()
        q_a, q_b = failure.nearest_pair
        self._log_ghosts("failure/nearest_pair/a", [q_a], with_alpha(FAILURE, 150))
        self._log_ghosts("failure/nearest_pair/b", [q_b], with_alpha(FAILURE, 90))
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
        lines = failure.deficit_lines()
        if lines:
            self._rec.log("failure/clearance_deficit", rr.TextLog("; ".join(lines), level="WARN"))

"""The capture in a Rerun recording: live teleop samples and the rough path (``user/``, on ``capture_time``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from review.scene_log import SceneLog, penetration_color, rgba

if TYPE_CHECKING:
    from sim.recording import Sample


class CaptureLog(SceneLog):
    """Logs the user's capture: the part, penetration and force per sample, and the rough path."""

    def log_capture_sample(self, sample: Sample, *, commanded: Sequence[float] | None = None) -> None:
        """One live teleop sample on ``capture_time``: the part's pose, penetration, force, and the device's command.

        Args:
            sample: The captured sample.
            commanded: The configuration the device asked for (the proxy target), if any.
        """
        g = self._geometry()
        if self._live_samples == 0:
            self._log_part("user/part", rgba(g.scene.part.color))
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
            self._log_part("user/part", rgba(g.scene.part.color))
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

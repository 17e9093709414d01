"""The Rerun stage logger: every stage of a session and its planning, on two timelines, in one ``.rrd``.

`RerunLogger` implements `planner.stage_log.StageLogger` (and the teleop's
`log_capture_sample`) with a `rerun.RecordingStream` of its own, never the
global one, so two loggers (or a test and a run) never mix. It writes to a
temporary file beside the target and renames it into place on `close()`: a
run that raises leaves any earlier `.rrd` untouched.

Entity roots:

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
"""

from __future__ import annotations

import os
import tempfile
import uuid
import weakref
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING

import rerun as rr

from review.capture_log import CaptureLog
from review.pipeline_log import PipelineLog
from review.scene_log import SceneGeometry, default_blueprint

if TYPE_CHECKING:
    pass


__all__ = ["RerunLogger", "default_blueprint"]


class RerunLogger(CaptureLog, PipelineLog):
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
        self._geom: SceneGeometry | None = None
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


def _unlink(path: str) -> None:
    Path(path).unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask

"""Running the pipeline on a rough path with its outputs: report, Rerun recording, picture.

Shared by `passage play`, `passage demo` and `passage teleop`. Outputs are
written atomically at the end, so a failed run never clobbers earlier ones.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

from planner.pipeline import InteractivePlanner, PipelineParams, PipelineResult
from planner.report import write_report
from planner.stage_log import NullLogger, StageLogger
from sim import ParameterError, World
from sim.recording import Recording


@dataclass(frozen=True)
class Outputs:
    """Where a run writes its results (None: not written).

    Attributes:
        report: The report JSON.
        rrd: The Rerun recording.
        picture: A PNG of the scene, rough path, seeds and final path.
    """

    report: Path | None = None
    rrd: Path | None = None
    picture: Path | None = None

    def check_writable(self) -> None:
        """Raise `ParameterError` before any work when an output cannot be written."""
        for p in (self.report, self.rrd, self.picture):
            if p is not None:
                check_writable(p)


#: A seed the command draws (`drawn_seed`) lies below this.
SEED_RANGE = 1_000_000


def drawn_seed(seed: int | None, again: str) -> int:
    """``seed``, or one drawn and printed with how to use it ``again``: a plan without a seed can be repeated.

    Drawn by the command, not by the planner, so that the report names it (its ``seed``).
    """
    if seed is not None:
        return seed
    seed = secrets.randbelow(SEED_RANGE)
    print(f"seed {seed} (drawn; {again.format(seed=seed)})")
    return seed


def check_writable(path: str | os.PathLike[str], what: str = "output") -> None:
    """Raise `ParameterError` (exit 2, nothing written) when ``path`` cannot be written.

    Args:
        path: The file about to be written (its folders may not exist yet).
        what: How the message names it (e.g. "output", "--out").
    """
    p = Path(path)
    if p.is_dir():
        raise ParameterError(f"{what} {str(p)!r} is a directory")
    probe = p.parent.resolve()
    while not probe.exists():
        probe = probe.parent
    if not os.access(probe, os.W_OK):
        raise ParameterError(f"cannot write {what} {str(p)!r}: {str(probe)!r} is not writable")


@contextlib.contextmanager
def stage_logger(rrd: Path | None) -> Iterator[StageLogger]:
    """A Rerun logger saving to ``rrd``, or the null logger."""
    if rrd is None:
        yield NullLogger()
        return
    from review.logger import RerunLogger

    with RerunLogger(rrd) as log:
        yield log


def run_pipeline(
    recording: Recording,
    outputs: Outputs,
    *,
    seed: int | None = None,
    params: PipelineParams | None = None,
) -> PipelineResult:
    """Plan ``recording`` in a fresh World of its scene, writing the requested outputs."""
    outputs.check_writable()
    scene = recording.scene_spec()
    with World(scene) as world, stage_logger(outputs.rrd) as log:
        for w in recording.warnings:
            log.log_text(w, "WARN")
        planner = InteractivePlanner(world, params, logger=log, seed=seed)
        result = planner.plan(recording.samples, max_penetration=recording.header.max_penetration)
    result = replace(result, report=replace(result.report, rough_path_device=recording.header.device))
    if outputs.picture is not None:
        from review.picture import save_picture

        save_picture(
            outputs.picture,
            scene,
            rough=recording.configs,
            seeds=result.seeds,
            path_configs=result.report.path,
            failure=result.report.failure,
        )
    if outputs.report is not None:
        write_report(outputs.report, result.report)
    return result

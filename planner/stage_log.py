"""The stage logger handed in to the pipeline: a protocol and the null logger.

The pipeline calls these hooks as it goes; the application layer's Rerun
logger (`review.logger`) implements them. `sim` and `planner` never import
rerun, so they run without a viewer.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

from sim import SceneSpec
from sim.recording import Sample

if TYPE_CHECKING:
    from planner.connect import Connection
    from planner.report import Failure, PlanReport
    from planner.retraction import Retraction
    from planner.seeds import Seed


class StageLogger(Protocol):
    """What the pipeline reports, stage by stage (the Rerun entity roots in brackets)."""

    def log_scene(self, scene: SceneSpec) -> None:
        """The obstacles and the part (``scene/``)."""

    def log_rough_path(self, samples: Sequence[Sample]) -> None:
        """The captured rough path, with penetration and force (``user/``)."""

    def log_retraction(self, index: int, retraction: Retraction) -> None:
        """One in-collision sample's descent (``retraction/``); ``index`` is the sample's."""

    def log_seeds(self, seeds: Sequence[Seed]) -> None:
        """The seeds, free and contact (``seeds/``)."""

    def log_connection(self, connection: Connection) -> None:
        """Both trees of one segment and its outcome (``connection/``)."""

    def log_result(self, report: PlanReport) -> None:
        """The final path and the part animated along it (``result/``)."""

    def log_failure(self, failure: Failure) -> None:
        """The nearest pair, the interference and the suggestion (``failure/``)."""

    def log_text(self, text: str, level: str = "INFO") -> None:
        """A line for the stage text log."""


class NullLogger:
    """A logger that drops everything (the default)."""

    def log_scene(self, scene: SceneSpec) -> None:
        """Drop."""

    def log_rough_path(self, samples: Sequence[Sample]) -> None:
        """Drop."""

    def log_retraction(self, index: int, retraction: Retraction) -> None:
        """Drop."""

    def log_seeds(self, seeds: Sequence[Seed]) -> None:
        """Drop."""

    def log_connection(self, connection: Connection) -> None:
        """Drop."""

    def log_result(self, report: PlanReport) -> None:
        """Drop."""

    def log_failure(self, failure: Failure) -> None:
        """Drop."""

    def log_text(self, text: str, level: str = "INFO") -> None:
        """Drop."""

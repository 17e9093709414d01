"""The plan report (`report.json`, its fields in docs/contracts.md), as frozen dataclasses."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from planner.certificate import Certificate

#: The deviation of a plan without a path.
NO_DEVIATION: dict[str, float] = {"mean": 0.0, "max": 0.0, "origin_mean": 0.0, "origin_max": 0.0}


@dataclass(frozen=True)
class Times:
    """Wall-clock times of a plan [s], split as the paper's Table 1.

    Attributes:
        total: T_all: everything from rough path (or start/goal) to verified path.
        retraction: T_R: the random retraction of in-collision samples.
        connection: T_C: connecting seeds (or start and goal) with OMPL.
        smoothing: T_S: shortcutting the path and verifying it.
    """

    total: float = 0.0
    retraction: float = 0.0
    connection: float = 0.0
    smoothing: float = 0.0


@dataclass(frozen=True)
class Interference:
    """One contact that blocks a failed segment.

    Attributes:
        obstacle: Obstacle name.
        point: Contact point on the obstacle, world frame [scene units].
        normal: Direction the part would have to move to get out, world frame.
        depth: How deep the part is in (positive), or how far apart (negative) [scene units].
        side: Where it was measured: "a" (the nearest pair's start side), "b"
            (its goal side), or "user" (the segment's deepest rough-path
            sample, where the user was blocked; depths there are positive).
    """

    obstacle: str
    point: tuple[float, ...]
    normal: tuple[float, ...]
    depth: float
    side: str


@dataclass(frozen=True)
class Failure:
    """Why a plan failed, for the user who re-plans and the designer who resizes.

    Attributes:
        segment: Index of the seed pair that could not be connected.
        nearest_pair: The closest configurations of the two trees (start side, goal side).
        gap: Distance between them: ``config`` (OMPL's C-space metric) and
            ``workspace`` (bound on part-point travel) [scene units].
        interference: Contacts at the user's deepest sample of the segment
            and at both configurations of the pair.
        suggestion: Plain-words advice.
        clearance_deficit: The smallest erosion of the part per side [scene
            units] at which the segment connects (the part that much thinner on
            every side, or the opening twice that wider), or None when not
            found (or not searched: the user's path was never in collision).
        opening_deficit: For scenes with a hole parameter, how much wider
            [scene units] the hole must be for the segment to connect (the
            part as it is), or None. Not twice ``clearance_deficit`` in
            general: a thinner part also turns in less room.
    """

    segment: int
    nearest_pair: tuple[tuple[float, ...], tuple[float, ...]]
    gap: dict[str, float]
    interference: tuple[Interference, ...]
    suggestion: str
    clearance_deficit: float | None = None
    opening_deficit: float | None = None

    def deficit_lines(self) -> tuple[str, ...]:
        """How much room is missing, in the designer's words: one line per known deficit."""
        out: list[str] = []
        if self.clearance_deficit is not None:
            d = self.clearance_deficit
            out.append(f"clearance deficit: {d:.3g} per side (the part {2 * d:.3g} thinner)")
        if self.opening_deficit is not None:
            out.append(f"or the opening {self.opening_deficit:.3g} wider")
        return tuple(out)


@dataclass(frozen=True)
class PlanReport:
    """The outcome of a plan, baseline or interactive (`report.json`).

    Attributes:
        success: True when an exact, verified path was found.
        scene: ``{name, params}`` of the scene.
        times_s: Time split [s].
        num_nodes: Configurations added to all OMPL trees or roadmaps.
        num_retractions: In-collision configurations retracted.
        num_seeds: Seeds connected (2 for a start-goal plan).
        collision_checks: Every signed-distance query made.
        path: The final path's configurations.
        path_verified: Dense re-check of the path at the scene's resolution passed.
        path_min_distance: Smallest signed distance along the path [scene units].
        user_deviation: Distance from the final path to the rough path [scene
            units]: ``mean``/``max`` by the corner measure (the largest
            displacement of any part corner from the closest rough-path
            placement), ``origin_mean``/``origin_max`` by the part's origin
            (its distance to the rough path's origin polyline; the mean over
            the origin's travel, so a turn in place adds nothing to it).
        failure: Why it failed, or None.
        method: "basic_birrt", "interactive", or an OMPL planner name.
        seed: The seed of the run, if any.
        rough_path_device: What drove the rough path the plan followed: its
            recording's device ("gamepad", "virtual_user", "guided_user:FILE",
            ...); None for a plan without one (a planner alone).
        certificate: The path re-checked by the second engine on the original
            geometry (`planner.certificate`), or None when there is no path.
            A success needs a valid certificate.

    Raises:
        ValueError: ``success`` without a valid certificate.
    """

    success: bool
    scene: dict[str, Any]
    times_s: Times
    num_nodes: int
    num_retractions: int
    num_seeds: int
    collision_checks: int
    path: tuple[tuple[float, ...], ...]
    path_verified: bool
    path_min_distance: float
    user_deviation: dict[str, float] = field(default_factory=lambda: dict(NO_DEVIATION))
    failure: Failure | None = None
    method: str = "interactive"
    seed: int | None = None
    certificate: Certificate | None = None
    rough_path_device: str | None = None

    def __post_init__(self) -> None:
        if self.success and not certified(self.certificate):
            raise ValueError("a successful plan report needs a valid certificate from the second engine")

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready dict of the report (`report.json`)."""
        d = asdict(self)
        d["path"] = [list(q) for q in self.path]
        if not math.isfinite(self.path_min_distance):
            d["path_min_distance"] = None
        d["certificate"] = None if self.certificate is None else self.certificate.to_dict()
        return d


def certified(certificate: Certificate | None) -> bool:
    """Whether a path has a certificate and it is valid."""
    return certificate is not None and certificate.valid


def certificate_failure(certificate: Certificate) -> Failure | None:
    """The failure record of a path the second engine rejects (None when it accepts it).

    The segment is the final path's (``path[i] -> path[i + 1]``); the nearest
    pair is the rejected configuration twice, the interference coal's contact.
    """
    w = certificate.where
    if w is None:
        return None
    return Failure(
        segment=w.segment,
        nearest_pair=(w.q, w.q),
        gap={"config": 0.0, "workspace": 0.0},
        interference=(Interference(w.obstacle, w.point, w.normal, w.depth, "a"),),
        suggestion=(
            f"the path passed PyBullet's check of the convex pieces, but {w.describe()}: "
            "the pieces miss part of the original geometry (decompose finer, or check the mesh)"
        ),
    )


def as_tuple(q: Sequence[float]) -> tuple[float, ...]:
    """A configuration as a tuple of plain floats (for frozen reports)."""
    return tuple(float(v) for v in q)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and a rename, so a crash never leaves half a file."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o644)  # mkstemp makes it private; a report is meant to be read
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_report(path: str | os.PathLike[str], report: PlanReport) -> None:
    """Write ``report`` as JSON to ``path`` atomically."""
    atomic_write_text(path, json.dumps(report.to_dict(), indent=2) + "\n")

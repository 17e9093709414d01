"""The re-planning loop's planning side (the paper's Fig. 2): plan a take, splice it after what is connected.

A take is planned from the last good seed to the goal; after a failure the
connected segments become the `Prefix` of the next take, and a successful
take's path is spliced after the prefix and verified densely as a whole, so
the report always covers the scene's start to its goal.

The work is in pure functions (`anchor_take`, `extend_prefix`, `splice`,
`spliced_report`); `plan_take` runs them on one recording in one World, and
`plan_worker` is the spawned process's entry point, which streams the
pipeline's progress (`ProgressLogger`) and the outcome on a queue.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.certificate import Certificate, certify
from planner.endpoints import anchor_take, endpoint_gaps
from planner.pipeline import InteractivePlanner, PipelineParams, PipelineResult
from planner.report import NO_DEVIATION, Failure, PlanReport, Times, certificate_failure, certified, write_report
from planner.smoothing import RoughPath
from planner.stage_log import StageLogger
from sim import PassageError, SceneSpec, World
from sim.recording import Sample, load_recording
from sim.space import ConfigLike

if TYPE_CHECKING:
    from haptics.overlay import PlanOverlay
    from planner.connect import Connection
    from planner.retraction import Retraction
    from planner.seeds import Seed

Config = tuple[float, ...]


@dataclass(frozen=True)
class Prefix:
    """What is connected so far: a valid path from the scene's start to the last good seed.

    Attributes:
        path: Configurations from the scene's start to `seed` (one config when nothing is connected yet).
        rough: The rough-path samples behind ``path`` (for the user-deviation measure).
        segments: Seed pairs connected so far.
        seeds: Seeds behind ``path``, not counting `seed` itself (it is the next take's first seed).
        num_nodes: Tree vertices spent on earlier takes, failed segments included.
        num_retractions: Retractions made in earlier takes.
        collision_checks: Signed-distance queries made in earlier takes.
        times: Time spent planning earlier takes [s].
        takes: Takes planned so far.
    """

    path: tuple[Config, ...]
    rough: tuple[Sample, ...] = ()
    segments: int = 0
    seeds: int = 0
    num_nodes: int = 0
    num_retractions: int = 0
    collision_checks: int = 0
    times: Times = field(default_factory=Times)
    takes: int = 0

    def __post_init__(self) -> None:
        if not self.path:
            raise ValueError("a prefix holds at least its seed")

    @classmethod
    def at(cls, q: ConfigLike) -> Prefix:
        """The empty prefix at ``q`` (the scene's start): nothing connected yet."""
        return cls(path=(tuple(float(v) for v in q),))

    @property
    def seed(self) -> Config:
        """The last good seed: where the next take starts."""
        return self.path[-1]


def _plain(q: ConfigLike) -> Config:
    return tuple(float(v) for v in q)


def _failed(result: PipelineResult) -> Connection | None:
    return next((c for c in result.connections if not c.success), None)


def _seed_index(seeds: Sequence[Seed], q: Config) -> int:
    """The rough-path sample index of the seed at ``q``."""
    for s in seeds:
        if s.q == q:
            return s.sample_index
    return 0


def extend_prefix(prefix: Prefix, result: PipelineResult, samples: Sequence[Sample]) -> Prefix:
    """The prefix after a failed take: its connected segments appended, up to the failed segment's start seed.

    Args:
        prefix: The prefix the take started from (its seed is the take's first sample).
        result: The pipeline's result on the anchored take.
        samples: The anchored take the result came from.
    """
    path = list(prefix.path)
    ok = [c for c in result.connections if c.success]
    for c in ok:
        path.extend(_plain(q) for q in c.path[1:])
    failed = _failed(result)
    end = _seed_index(result.seeds, failed.q_a) if failed is not None else len(samples) - 1
    rep = result.report
    return Prefix(
        path=tuple(path),
        rough=prefix.rough + tuple(samples[: end + 1]),
        segments=prefix.segments + len(ok),
        seeds=prefix.seeds + len(ok),
        num_nodes=prefix.num_nodes + rep.num_nodes,
        num_retractions=prefix.num_retractions + rep.num_retractions,
        collision_checks=prefix.collision_checks + rep.collision_checks,
        times=_add_times(prefix.times, rep.times_s),
        takes=prefix.takes + 1,
    )


def splice(prefix: Prefix, path: Sequence[ConfigLike]) -> tuple[Config, ...]:
    """``path`` (from the prefix's seed to the goal) after the prefix's path; the seed appears once."""
    tail = [_plain(q) for q in path]
    if not tail:
        return ()
    if tail[0] == prefix.seed:
        tail = tail[1:]
    return prefix.path + tuple(tail)


def _add_times(a: Times, b: Times, extra_smoothing: float = 0.0) -> Times:
    return Times(
        total=a.total + b.total + extra_smoothing,
        retraction=a.retraction + b.retraction,
        connection=a.connection + b.connection,
        smoothing=a.smoothing + b.smoothing + extra_smoothing,
    )


def spliced_report(world: World, prefix: Prefix, result: PipelineResult, samples: Sequence[Sample]) -> PlanReport:
    """The report of the whole plan: the prefix, then the take's result, verified densely as one path.

    On success the spliced path (scene start to goal) is re-checked with
    ``world.check_path`` at the scene's resolution and certified by the
    second engine (`planner.certificate.certify`), unless it is the take's
    own path (nothing connected before it), which the pipeline has already
    checked and certified; on failure the failed
    segment is numbered along the whole plan. Times, nodes, retractions and
    collision checks include every earlier take.

    Args:
        world: The world of the scene (the dense check runs in it).
        prefix: What was connected before this take.
        result: The pipeline's result on the anchored take.
        samples: The anchored take.
    """
    rep = result.report
    t0 = time.perf_counter()
    checks0 = world.collision_checks
    failure: Failure | None = None
    certificate: Certificate | None = None
    cert_s = 0.0
    if rep.success:
        path = splice(prefix, rep.path)
        if path == rep.path and rep.certificate is not None:
            # nothing was connected before this take: the pipeline checked and certified this very path
            verified, min_d, certificate = rep.path_verified, rep.path_min_distance, rep.certificate
        else:
            check = world.check_path(path)
            verified, min_d = check.valid, check.min_distance
            certificate = certify(world.scene, path)  # the whole spliced path, on the original geometry
            cert_s = certificate.seconds
        if verified:
            failure = certificate_failure(certificate)
        rough = [s.q for s in prefix.rough] + [s.q for s in samples]
        deviation = RoughPath(world, rough).deviation(path)
    else:
        path, verified, min_d = (), False, math.nan
        deviation = dict(NO_DEVIATION)
        if rep.failure is not None:
            failure = replace(rep.failure, segment=rep.failure.segment + prefix.segments)
    t_v = time.perf_counter() - t0 - cert_s
    scene = world.scene
    ends = endpoint_gaps(path, scene.start, scene.goal, space=scene.space, radius=world.part_radius)
    return PlanReport(
        success=rep.success and verified and ends.ok and certified(certificate),
        scene=rep.scene,
        times_s=_add_times(prefix.times, rep.times_s, t_v),
        num_nodes=prefix.num_nodes + rep.num_nodes,
        num_retractions=prefix.num_retractions + rep.num_retractions,
        num_seeds=prefix.seeds + rep.num_seeds,
        collision_checks=prefix.collision_checks + rep.collision_checks + (world.collision_checks - checks0),
        path=path,
        path_verified=verified,
        path_min_distance=min_d,
        user_deviation=deviation,
        failure=failure,
        method=rep.method,
        seed=rep.seed,
        certificate=certificate,
    )


def overlay_of(failure: Failure, prefix: Prefix) -> PlanOverlay:
    """The window's picture of a failed plan (`haptics.PlanOverlay`), from the planner's failure record."""
    from haptics.overlay import OverlayContact, PlanOverlay

    return PlanOverlay(
        nearest_pair=failure.nearest_pair,
        contacts=tuple(OverlayContact(i.obstacle, i.point, i.normal, i.depth, i.side) for i in failure.interference),
        suggestion=failure.suggestion,
        prefix=prefix.path,
        seed=prefix.seed,
        segment=failure.segment,
        deficit=failure.deficit_lines(),
    )


# --- progress, streamed from the planning process -------------------------------------------------


@dataclass(frozen=True)
class Progress:
    """One progress event of the pipeline, for the window.

    Attributes:
        stage: The stage running: "start", "retraction", "connection", "smoothing",
            "failure analysis", "verification" or "done".
        text: One line about what just happened (e.g. "connection 12/52: segment 11 connected").
        t: Seconds since the planning started [s].
        running: What the pipeline is doing from this event on (e.g. "connecting segment 12 of 52"),
            until the next event; "" when not known.
    """

    stage: str
    text: str
    t: float
    running: str = ""


#: The pipeline's line when a failed segment gets extra seeds (they add segments to connect).
RESEEDED = re.compile(r"re-seeded from (\d+) rough-path samples")
#: The pipeline's lines about one segment's connection ("segment 3: searching again for 1.2 s per attempt").
SEGMENT_LINE = re.compile(r"^segment (\d+): (.*)$")


class ProgressLogger:
    """A stage logger that forwards every event to ``inner`` and reports the stage to ``put``.

    The pipeline has no hook of its own for "smoothing started": it is the
    moment the last segment connects. Retraction events are throttled to one
    per ``min_interval``.

    Args:
        inner: The logger that records (the Rerun logger, or the null logger).
        put: Receives each `Progress` (e.g. a multiprocessing queue's ``put``).
        hold_result: Do not forward ``log_result`` (the caller logs the spliced result itself).
        min_interval: Least time between two retraction events [s].
    """

    def __init__(
        self,
        inner: StageLogger,
        put: Callable[[Progress], None],
        *,
        hold_result: bool = False,
        min_interval: float = 0.05,
    ) -> None:
        self.inner = inner
        self._put = put
        self.hold_result = hold_result
        self.min_interval = min_interval
        self.segments = 0
        self.connected = 0
        self.retracted = 0
        self._t0 = time.perf_counter()
        self._last_retraction = -math.inf

    def report(self, stage: str, text: str, running: str = "") -> None:
        """Send one progress event (``running``: what goes on from now)."""
        self._put(Progress(stage, text, time.perf_counter() - self._t0, running))

    def _connecting(self, segment: int) -> str:
        return f"connecting segment {segment} of {self.segments} (seeds {segment} and {segment + 1})"

    def log_scene(self, scene: SceneSpec) -> None:
        """Forward; the planning has started."""
        self.inner.log_scene(scene)
        self.report("start", f"planning in {scene.name} {scene.params}", "reading the rough path")

    def log_rough_path(self, samples: Sequence[Sample]) -> None:
        """Forward; retraction starts."""
        self.inner.log_rough_path(samples)
        self.report(
            "retraction", f"retraction: seeds from {len(samples)} samples", "retracting the samples in collision"
        )

    def log_retraction(self, index: int, retraction: Retraction) -> None:
        """Forward; report at most one per ``min_interval``."""
        self.inner.log_retraction(index, retraction)
        self.retracted += 1
        now = time.perf_counter()
        if now - self._last_retraction >= self.min_interval:
            self._last_retraction = now
            self.report(
                "retraction",
                f"retraction: {self.retracted} retracted (sample {index})",
                f"retracting the samples in collision ({self.retracted} done)",
            )

    def log_seeds(self, seeds: Sequence[Seed]) -> None:
        """Forward; connection starts."""
        self.inner.log_seeds(seeds)
        self.segments = max(0, len(seeds) - 1)
        self.report("connection", f"connection 0/{self.segments}: {len(seeds)} seeds", self._connecting(0))

    def log_connection(self, connection: Connection) -> None:
        """Forward; one segment done (smoothing starts after the last)."""
        self.inner.log_connection(connection)
        if connection.success:
            self.connected += 1
        self.segments = max(self.segments, self.connected)
        outcome = "connected" if connection.success else "FAILED"
        done = connection.success and self.connected == self.segments
        if not connection.success:
            running = f"analysing why segment {connection.segment} failed (contacts, clearance)"
        elif done:
            running = "smoothing and the dense re-check"
        else:
            running = self._connecting(connection.segment + 1)
        text = f"connection {self.connected}/{self.segments}: segment {connection.segment} {outcome}"
        self.report("connection", text, running)
        if done:
            self.report("smoothing", "smoothing and the dense re-check", running)

    def log_result(self, report: PlanReport) -> None:
        """Forward unless held (then the caller reports "done" after its own result)."""
        if not self.hold_result:
            self.inner.log_result(report)
            self.report("done", "path found" if report.success else "no path")

    def log_failure(self, failure: Failure) -> None:
        """Forward; the failure is analysed."""
        self.inner.log_failure(failure)
        self.report(
            "failure analysis",
            f"segment {failure.segment} failed: {len(failure.interference)} contacts",
            "writing the report",
        )

    def log_text(self, text: str, level: str = "INFO") -> None:
        """Forward; re-seeding adds segments to connect."""
        self.inner.log_text(text, level)
        m = RESEEDED.search(text)
        if m is not None:
            self.segments += int(m.group(1))
        seg = SEGMENT_LINE.match(text)
        if seg is not None:
            # a retry of the segment running: it is still the one searched, now this way
            self.report(
                "connection",
                f"connection {self.connected}/{self.segments}: {text}",
                f"{self._connecting(int(seg.group(1)))}: {seg.group(2)}",
            )


# --- one take, planned ------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlanJob:
    """One take to plan after a prefix (what the parent sends the planning process).

    Attributes:
        recording: The take (`.jsonl`).
        report: Where the report of the whole plan goes.
        rrd: Where the take's Rerun recording goes (None: not written).
        prefix: What is connected already (`Prefix.at` the scene's start for a first take).
        seed: The pipeline's seed.
        params: Pipeline parameters (None: the defaults).
    """

    recording: str
    report: str
    rrd: str | None
    prefix: Prefix
    seed: int | None = None
    params: PipelineParams | None = None


@dataclass(frozen=True)
class PlanOutcome:
    """What planning one take gave.

    Attributes:
        status: "ok" (a verified path from start to goal), "no_path" (the report
            holds the failure), "error" or "cancelled".
        message: One line for the user.
        report: The report of the whole plan (None on error).
        prefix: After a failure, the prefix for the next take (None otherwise).
    """

    status: str
    message: str
    report: PlanReport | None = None
    prefix: Prefix | None = None


def _ignore(progress: Progress) -> None:
    """Drop a progress event."""


def plan_take(job: PlanJob, progress: Callable[[Progress], None] = _ignore) -> PlanOutcome:
    """Plan ``job``'s take from the prefix's seed to the goal, splice, verify, write the report (and ``.rrd``).

    Raises:
        PassageError: the recording cannot be read, or an output cannot be written.
    """
    from passage.run import stage_logger

    rec = load_recording(job.recording)
    scene = rec.scene_spec()
    rrd = Path(job.rrd) if job.rrd is not None else None
    with World(scene) as world, stage_logger(rrd) as inner:
        log = ProgressLogger(inner, progress, hold_result=True)
        for w in rec.warnings:
            log.log_text(w, "WARN")
        if job.prefix.takes:
            log.log_text(f"take {job.prefix.takes + 1}: re-recorded from seed {job.prefix.segments}")
        samples = anchor_take(rec.samples, job.prefix.seed, scene.goal, space=scene.space, radius=world.part_radius)
        planner = InteractivePlanner(world, job.params, logger=log, seed=job.seed)
        result = planner.plan(samples, max_penetration=rec.header.max_penetration, start=job.prefix.seed)
        log.report("verification", "the spliced path, densely re-checked")
        report = replace(spliced_report(world, job.prefix, result, samples), rough_path_device=rec.header.device)
        inner.log_result(report)
        log.report("done", "path found and verified" if report.success else "no path")
        nxt = extend_prefix(job.prefix, result, samples) if not report.success else None
    write_report(job.report, report)
    if report.success:
        takes = job.prefix.takes + 1
        msg = (
            f"path found and verified: {len(report.path)} configurations, {report.times_s.total:.2f} s"
            f" over {takes} take{'s' if takes > 1 else ''}"
        )
        return PlanOutcome("ok", msg, report)
    why = report.failure.suggestion if report.failure is not None else "no path"
    return PlanOutcome("no_path", f"no path: {why}", report, nxt)


def plan_worker(job: PlanJob, results: Any) -> None:
    """The planning process: put ``("progress", Progress)`` events, then ``("done", PlanOutcome)`` on ``results``."""
    try:
        from planner import quiet_ompl

        quiet_ompl()  # a spawned process starts with OMPL's info lines on
        outcome = plan_take(job, lambda p: results.put(("progress", p)))
    except PassageError as e:
        outcome = PlanOutcome("error", str(e))
    except Exception as e:  # noqa: BLE001 - reported to the parent, which owns the exit status
        outcome = PlanOutcome("error", f"the pipeline crashed: {type(e).__name__}: {e}")
    results.put(("done", outcome))

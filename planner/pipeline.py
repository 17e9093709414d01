"""The interactive pipeline: rough path -> seeds (retraction) -> connection -> smoothing -> verified path.

Times are split as the paper's Table 1: T_all (total), T_R (seed selection
and retraction), T_C (connection), T_S (smoothing and verification).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass, field, replace

import numpy as np
from threadpoolctl import threadpool_limits

from planner.budget import Stop, check_cost
from planner.certificate import certify
from planner.connect import Connection, ConnectParams, connect
from planner.endpoints import ANCHOR_TOLERANCE, anchor_take, endpoint_gaps
from planner.failure import DeficitParams, analyze_failure
from planner.ompl_setup import OmplContext, reseed_ompl
from planner.report import NO_DEVIATION, Failure, PlanReport, Times, certificate_failure, certified
from planner.retraction import Retraction, RetractionParams, retract
from planner.seeds import EXTRA_TRIES, Seed, SeedParams, close_reach, far_reach, make_seeds, seeds_from
from planner.smoothing import RoughPath, part_corners, smooth_within
from planner.stage_log import NullLogger, StageLogger
from sim import ParameterError, World
from sim.recording import Recording, Sample
from sim.space import POSITION_DIM, ConfigLike

#: The plan's default purse [piece checks]: a check of a part of n convex pieces costs max(3, n)
#: (`planner.budget.check_cost`), as in the virtual user's `planner.virtual_user.Purse`. How it was
#: chosen: docs/benchmarks.md, "The plan's check budget" (the check counts today's plans use, and the margin).
PLAN_PURSE = 600_000
#: The plan's default time budget [s]: a guard for a slow machine, far beyond what `PLAN_PURSE` takes here.
TIME_BUDGET = 300.0


@dataclass(frozen=True)
class PipelineParams:
    """Parameters of the whole pipeline.

    Attributes:
        seeds: How samples become seeds.
        retraction: The random retraction.
        connect: The seed connection.
        smoothing_window: Path vertices per smoothing window; larger windows
            shortcut more but are rejected more often by the deviation limit.
        deviation_limit: Largest deviation from the rough path a shortcut may
            add [scene units]; None means the recording's max penetration
            (at least 0.5).
        smoothing_slack: How much farther from the rough path than the piece
            it replaces a shortcut may go [scene units], by the corner and
            the origin measure (None: only the limit), so that a take pushed
            deep into one wall does not let shortcuts stray that far where
            the user moved freely. 0.1: with 0.5 the chords of a user's
            curve in free space stayed up to 0.5 off it, the larger part of
            a wrong side's excess over what the walls allow
            (docs/benchmarks.md, "Faithfulness to the user").
        draw_checks: The least budget [collision checks] of drawing the
            connected path's vertices back towards the user's path before
            the shortcuts (`planner.smoothing.towards_user`; 0: not drawn).
        draw_purse: The draw's budget in piece checks, as ``plan_purse``
            counts them (`planner.budget.check_cost`); the draw gets the
            larger of the two. A part of few pieces gets 15,000 checks: a
            take pushed 3.4 deep through the wrong side of lhole r5's hole
            needed 8,939 to draw its vertices back, and with 3,000 kept its
            origin 1.17 from the user on average, 0.59 with them
            (docs/benchmarks.md). A part of many pieces, whose checks cost as
            many times more, keeps ``draw_checks``.
        segment_checks: The budget of one segment's connection [collision
            checks], all its attempts and re-seedings together: a pair of
            seeds not joined within it is blocked, and the plan ends with its
            failure. A count, not a time, so that whether a plan is found
            does not depend on the machine's load (None: no count limit).
        seed_checks: The budget of the take's first seeding, its
            retractions [collision checks], within the plan's time and
            ``plan_checks``: once spent the descent under way ends and the
            samples in collision after it are not retracted; the free ones,
            and the goal, are still seeds, so the connection joins the last
            retracted seed to the next free one, guided by the user's samples
            between (`planner.seeds.make_seeds`). A take's seeding is
            otherwise bounded only by its length (None: no count limit).
        plan_checks: The budget of the whole plan's retraction, re-seeding
            and connection [collision checks]: once spent no descent goes on
            and no attempt starts, and the plan ends with a failure (None: no
            count limit beyond ``plan_purse`` and ``segment_checks``). The
            failure search's probes plan within it (`planner.failure`), so a
            probe that fails spends its budget, not a segment budget for
            every seed pair it made plus its retraction and re-seeding.
        plan_purse: The plan's budget in piece checks, its retraction,
            re-seeding and connection together: each collision check costs
            `planner.budget.check_cost` (max(3, the part's pieces)), so a part
            of many pieces gets as many fewer checks, each of which takes as
            much longer. Once spent the plan ends as at ``plan_checks``, and
            its failure says that the budget ran out. It, not the clock, ends
            a plan that is not found, so that a plan with a given seed is the
            same on a loaded machine as on a quiet one (None: no such limit).
        time_budget: Overall limit [s] from the start of the plan, a guard
            for slow machines far beyond what ``plan_purse`` takes here: no
            connection attempt starts after it and each one is cut to it, so
            the plan ends with a failure report soon after (smoothing and the
            dense check of a found path are not cut).
        deficit: How a failure's clearance deficit is searched (None: not
            searched); when ``time_budget`` is at least twice its budget,
            that much is kept free at the end of ``time_budget`` (connections
            stop that much earlier), so a failed plan still ends within the
            budget on a slow machine; a shorter plan keeps nothing free, and
            the search gets only what is left.
        certify: Re-check a found path with the second engine, as every
            reported plan is; off only for the failure search's probes
            (`planner.failure`), which read ``path_verified`` (PyBullet's
            dense check) and show nobody their path. Without a certificate a
            report is never a success.
    """

    seeds: SeedParams = field(default_factory=SeedParams)
    retraction: RetractionParams = field(default_factory=RetractionParams)
    connect: ConnectParams = field(default_factory=ConnectParams)
    smoothing_window: int = 20
    deviation_limit: float | None = None
    smoothing_slack: float | None = 0.1
    draw_checks: int = 3000
    draw_purse: int = 45_000
    segment_checks: int | None = 40_000
    seed_checks: int | None = 40_000
    plan_checks: int | None = None
    plan_purse: int | None = PLAN_PURSE
    time_budget: float = TIME_BUDGET
    deficit: DeficitParams | None = field(default_factory=DeficitParams)
    certify: bool = True

    def __post_init__(self) -> None:
        if not self.time_budget > 0:
            raise ParameterError(f"time budget must be > 0 s, got {self.time_budget}")
        if self.segment_checks is not None and self.segment_checks < 1:
            raise ParameterError(f"segment check budget must be >= 1, got {self.segment_checks}")
        if self.seed_checks is not None and self.seed_checks < 1:
            raise ParameterError(f"seed check budget must be >= 1, got {self.seed_checks}")
        if self.plan_checks is not None and self.plan_checks < 1:
            raise ParameterError(f"plan check budget must be >= 1, got {self.plan_checks}")
        if self.plan_purse is not None and self.plan_purse < 1:
            raise ParameterError(f"plan's piece-check budget must be >= 1, got {self.plan_purse}")
        if self.smoothing_slack is not None and not self.smoothing_slack >= 0:
            raise ParameterError(f"smoothing slack must be >= 0, got {self.smoothing_slack}")
        if self.draw_checks < 0:
            raise ParameterError(f"draw check budget must be >= 0, got {self.draw_checks}")
        if self.draw_purse < 0:
            raise ParameterError(f"draw piece-check budget must be >= 0, got {self.draw_purse}")
        if self.smoothing_window < 2:
            raise ParameterError("smoothing window must be >= 2 vertices")


@dataclass(frozen=True)
class PipelineResult:
    """Everything the pipeline made, beyond the report (for viewers and re-planning).

    Attributes:
        report: The plan report.
        seeds: The seeds connected.
        connections: One per connected (or failed) segment.
    """

    report: PlanReport
    seeds: tuple[Seed, ...]
    connections: tuple[Connection, ...]


class InteractivePlanner:
    """The paper's interactive planner on one World.

    Args:
        world: The world to plan in (its scene is the real, exact one).
        params: Pipeline parameters.
        logger: Stage logger (a null logger by default).
        seed: Seed for the retraction's randomness and OMPL's: each plan
            restarts OMPL's seed generator from a stream of its own
            (`planner.ompl_setup.reseed_ompl`), so its searches do not depend
            on what ran before in the process (None: OMPL's as it is).
    """

    def __init__(
        self,
        world: World,
        params: PipelineParams | None = None,
        *,
        logger: StageLogger | None = None,
        seed: int | None = None,
    ) -> None:
        self.world = world
        self.params = params or PipelineParams()
        self.logger: StageLogger = logger or NullLogger()
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        # OMPL's seeds, one per plan, from a stream apart from the retraction's (which they leave as it was)
        self._ompl_seeds = None if seed is None else np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
        self.extra_retractions = 0
        part_corners(world)  # the part's geometry once per world, before any plan is timed

    @staticmethod
    def _can_reseed(a: Seed, b: Seed, tried: AbstractSet[int]) -> bool:
        """Whether rough samples lie strictly between two seeds and no re-seeding covered them yet."""
        lo, hi = a.sample_index, b.sample_index
        return hi - lo >= 2 and any(j not in tried for j in range(lo + 1, hi))

    def _reseed(
        self, a: Seed, b: Seed, configs: Sequence[ConfigLike], tried: set[int], stop: Stop | None = None
    ) -> list[Seed]:
        """Valid, retracted rough-path samples strictly between two seeds (until ``stop``, the segment's budget).

        The samples are thinned to one per ``reseed_spacing`` of part travel;
        samples in ``tried`` (an earlier re-seeding covered them) are skipped,
        and the samples between the two seeds are added to it, so no pair is
        re-seeded twice.
        """
        lo, hi = a.sample_index, b.sample_index
        if not self._can_reseed(a, b, tried):
            return []
        world = self.world
        spacing = self.params.seeds.reseed_spacing
        picked = []
        last = configs[lo]
        for j in range(lo + 1, hi):
            if j in tried or world.distance_bound(last, configs[j]) < spacing:
                continue
            last = configs[j]
            d = world.signed_distance(configs[j], 0.0)  # only in or out matters here
            picked.append((j, d, max(0.0, -d)))
        tried.update(range(lo + 1, hi))
        found: list[tuple[int, Retraction]] = []
        extra = seeds_from(world, configs, picked, self.params.retraction, self.rng, found, stop=stop)
        for index, r in found:
            self.logger.log_retraction(index, r)
        self.extra_retractions += len(found)
        return [s for s in extra if s.valid]

    def _same_side(self, a: Seed, b: Seed, configs: Sequence[ConfigLike], stop: Stop | None = None) -> Seed | None:
        """Retract ``b``'s sample again, starting from ``a``'s correction, if that brings it nearer ``a``.

        Two neighbouring samples deep in a wall can be pushed out on opposite
        faces; moving the second by the first one's correction keeps the pair
        on one side, where a short motion joins them. The descent ends at
        ``stop`` (the segment's budget). A seed so moved farther from its
        sample than a seed may be (`planner.seeds.far_reach` of its depth) is
        refused, as `planner.seeds.seeds_from` refuses it: else each
        re-retracted seed hands its correction on to the next, and a chain of
        them drags the seeds out of the hole the user was in (in an
        lhole3d_mesh take, to 6.6-9.5 from their samples where the limit was
        4.9-5.8, until a pair straddled the hole's entry).
        """
        if b.kind != "contact":
            return None
        world = self.world
        q_b = world.normalize(configs[b.sample_index])
        delta = np.asarray(a.q) - world.normalize(configs[a.sample_index])
        if world.space == "se3":
            delta[3:] = 0.0
        r = retract(world, q_b, self.params.retraction, self.rng, hint=world.normalize(q_b + delta), stop=stop)
        self.logger.log_retraction(b.sample_index, r)
        self.extra_retractions += 1
        if not r.success or world.distance_bound(a.q, r.q) >= world.distance_bound(a.q, b.q):
            return None
        if world.distance_bound(q_b, r.q) > far_reach(b.original_penetration):
            return None
        return replace(b, q=r.q, valid=True, retraction=r)

    def _way(self, seeds: Sequence[Seed], i: int, configs: Sequence[ConfigLike]) -> np.ndarray | None:
        """The user's direction from seed i's sample to seed i + 1's (a unit vector of the origin's), or None.

        Where the two samples' origins lie closer than ``reseed_spacing`` (the
        part turned on the spot), the samples of the neighbouring seeds are
        taken; None if they are that close too.
        """
        k = POSITION_DIM[self.world.space]
        for lo, hi in ((i, i + 1), (max(0, i - 1), min(len(seeds) - 1, i + 2))):
            a = np.asarray(configs[seeds[lo].sample_index][:k], dtype=np.float64)
            chord = np.asarray(configs[seeds[hi].sample_index][:k], dtype=np.float64) - a
            length = float(np.linalg.norm(chord))
            if length > self.params.seeds.reseed_spacing:
                return chord / length
        return None

    def _held_seeds(
        self, lo: int, hi: int, way: np.ndarray, configs: Sequence[ConfigLike], stop: Stop | None = None
    ) -> list[Seed]:
        """Seeds of the rough samples strictly between ``lo`` and ``hi``, each retracted at its own progress along ``way``.

        Each sample is retracted with its origin held along the user's way
        (`planner.retraction.retract`'s ``hold``), so its seed keeps the
        user's insertion depth and finds the turn and offset at which the
        part fits there. The samples are thinned to one per
        ``reseed_spacing`` of part travel. Each descent starts from the last
        seed's turn and offset moved on by the user's progress since its
        sample, so the seeds turn together; where that lands farther from the
        sample than `planner.seeds.close_reach` of its depth, fresh descents
        are tried too and the nearest seed is kept, as in the first seeding. The descents end at
        ``stop`` (the segment's budget); a sample that cannot be retracted so
        is left out.

        The turn is free, but a descent whose origin lands farther across
        the way from its sample than `planner.seeds.far_reach` of the
        sample's depth is not kept (`across`), the bound of every seed's
        distance from its sample. Held, the part can slide along an
        obstacle's face, and where the way is closed each descent starts
        from the last seed's offset and slides on: on the r2.2 take with
        seed 2 (a hole too small for the part) the seeds walked down
        wall_top's face one sample at a time, to y = -19 where the user was
        at y = 4.6-6.2, 24 across the way, and the failure was reported
        there. A sample with no descent within the bound is left out.
        """
        world = self.world
        spacing = self.params.seeds.reseed_spacing
        k = len(way)
        out: list[Seed] = []
        last = configs[lo]
        prev: tuple[np.ndarray, np.ndarray] | None = None  # the last seed and its sample
        for j in range(lo + 1, hi):
            if stop is not None and stop.reached(world.collision_checks):
                break
            if world.distance_bound(last, configs[j]) < spacing:
                continue
            last = configs[j]
            q = world.normalize(configs[j])
            pen = world.penetration(q)
            if pen <= 0.0 and world.in_bounds(q):
                out.append(Seed(tuple(q.tolist()), j, "free", True, 0.0))
                prev = (q, q)
                continue
            hint = None
            if prev is not None:  # the last seed's turn and offset, at this sample's progress
                hint = prev[0].copy()
                hint[:k] += float((q[:k] - prev[1][:k]) @ way) * way
            best: Retraction | None = None
            for h in (hint, *([None] * EXTRA_TRIES)):
                r = retract(world, q, self.params.retraction, self.rng, hint=h, stop=stop, hold=way)
                self.logger.log_retraction(j, r)
                self.extra_retractions += 1
                if not r.success or across(q, r.q, way) > far_reach(pen):
                    continue  # slid along a face away from where the user was: no seed of the user's
                if best is None or world.distance_bound(q, r.q) < world.distance_bound(q, best.q):
                    best = r
                if best is not None and world.distance_bound(q, best.q) <= close_reach(pen):
                    break
            if best is None:
                continue
            out.append(Seed(best.q, j, "contact", True, pen, best))
            prev = (np.asarray(best.q), q)
        return out

    def plan(
        self, samples: Sequence[Sample], *, max_penetration: float = 0.0, start: ConfigLike | None = None
    ) -> PipelineResult:
        """Plan from ``start`` (default the scene's start) to the scene's goal, guided by a rough path.

        The rough path is anchored to both ends first (`planner.endpoints.anchor_take`):
        a take that stops short of the goal gets the goal as its last sample, and
        the connection from its last seed to the goal is a segment like any
        other, within the time budget. The report's ``success`` is true only
        for a verified path whose first configuration is ``start`` and whose
        last is the goal.

        Args:
            samples: The rough path (at least one sample).
            max_penetration: The take's max penetration [scene units] (the smoothing's deviation limit).
            start: Where the path must start: the scene's start, or a re-plan's last good seed.
        """
        # The plan's numpy work is many products of a few thousand rows (the smoothing's corner measure
        # above all). OpenBLAS splits each over its threads, and on a machine whose cores are busy the
        # threads wait for each other: on OMPL.app's alpha-1.5 at load 6, one thread took the smoothing
        # from 19.7 s to 8.6 s (docs/benchmarks.md). The results do not depend on it.
        with threadpool_limits(limits=1, user_api="blas"):
            return self._plan(samples, max_penetration=max_penetration, start=start)

    def _plan(self, samples: Sequence[Sample], *, max_penetration: float, start: ConfigLike | None) -> PipelineResult:
        if len(samples) < 1:
            raise ParameterError("a rough path needs at least one sample")
        world, params, log = self.world, self.params, self.logger
        scene = world.scene
        start_q = scene.start if start is None else tuple(float(v) for v in start)
        take_gap = world.distance_bound(samples[-1].q, scene.goal)
        samples = anchor_take(samples, start_q, scene.goal, space=world.space, radius=world.part_radius)
        configs = [s.q for s in samples]
        checks0 = world.collision_checks
        t0 = time.perf_counter()
        # the budget bounds the whole plan, retraction and a failure's deficit search included
        end = t0 + params.time_budget
        reserve = 0.0
        if params.deficit is not None and params.time_budget >= 2.0 * params.deficit.budget:
            reserve = params.deficit.budget
        deadline = end - reserve
        # the plan's own count: its retraction, re-seeding and connection end there
        cost = check_cost(scene)
        purse_checks = None if params.plan_purse is None else max(1, params.plan_purse // cost)
        plan_stop = Stop(deadline).within(checks0, params.plan_checks).within(checks0, purse_checks)
        log.log_scene(world.scene)
        log.log_rough_path(samples)

        # T_R: seeds, retracting what is in collision, within the seeding's budget like every later search
        seed_stop = plan_stop.within(checks0, params.seed_checks)
        seeds, retractions = make_seeds(world, configs, params.seeds, params.retraction, self.rng, stop=seed_stop)
        for index, r in retractions:
            log.log_retraction(index, r)
        t_r = time.perf_counter() - t0
        if seed_stop.reached(world.collision_checks) and retractions:
            log.log_text(
                f"the seeding's budget was spent at sample {retractions[-1][0]}: samples in collision after it "
                "were not retracted",
                "WARN",
            )
        bad = [s for s in seeds if not s.valid]
        for s in bad:
            log.log_text(
                f"sample {s.sample_index}: could not retract (left {s.retraction and s.retraction.penetration:.3g} deep); dropped",
                "WARN",
            )
        seeds = [s for s in seeds if s.valid] if len(seeds) - len(bad) >= 2 else seeds
        log.log_seeds(seeds)
        log.log_text(f"{len(seeds)} seeds from {len(samples)} samples; {len(retractions)} retracted")

        # T_C: connect neighbouring seeds
        tc = time.perf_counter()
        connections: list[Connection] = []
        failure: Failure | None = None
        path: list[tuple[float, ...]] = []
        rough_q = np.asarray(configs, dtype=np.float64)

        def guide(k: int) -> np.ndarray:
            """The user's samples from seed k's to seed k + 1's: where their connection is searched first."""
            lo, hi = sorted((seeds[k].sample_index, seeds[k + 1].sample_index))
            return rough_q[lo : hi + 1]

        if self._ompl_seeds is not None:
            reseed_ompl(int(self._ompl_seeds.integers(1, 2**31)))
        with OmplContext(world) as ctx:
            i = 0
            reseeded: set[int] = set()
            # the trees are only for a logger to show: without one, a long failed search
            # is not followed by seconds of copying its vertices and edges into Python
            cparams = params.connect if not isinstance(log, NullLogger) else replace(params.connect, keep_trees=False)
            quick = replace(
                cparams, retries=0, time_limit=cparams.quick_time_limit, check_limit=cparams.quick_check_limit
            )
            same_sided: set[int] = set()
            stepped_back: set[int] = set()  # each sample's seed moved to its far neighbour's side once
            across: set[tuple[int, int]] = set()  # pairs (sample indices) re-seeded at the user's progress
            spent_nodes = 0
            # each segment's check budget starts at its first attempt (a re-seeded segment keeps its start)
            budget_from: dict[int, int] = {}

            def forget_after(k: int) -> None:
                """Seeds were put after seed k: the pairs after segment k are new, each gets a budget of its own.

                (Only a step back leaves a later segment's budget behind.)
                """
                for j in [j for j in budget_from if j > k]:
                    del budget_from[j]

            def spent(check_end: int | None) -> bool:
                """Whether the plan's time or the segment's checks are used up."""
                return Stop(deadline, check_end).reached(world.collision_checks)

            while i < len(seeds) - 1:
                budget_from.setdefault(i, world.collision_checks)
                check_end = plan_stop.within(budget_from[i], params.segment_checks).checks
                if plan_stop.reached(world.collision_checks):
                    stopped = Connection(i, seeds[i].q, seeds[i + 1].q, False, (), False, 0, 0, 0.0)
                    connections.append(stopped)
                    log.log_connection(stopped)
                    break
                # one quick attempt; if the user's path holds samples between the two
                # seeds, their guidance beats blind retries: re-seed from them first
                can_reseed = self._can_reseed(seeds[i], seeds[i + 1], reseeded) and time.perf_counter() < deadline
                conn = connect(
                    ctx, i, seeds[i].q, seeds[i + 1].q, quick if can_reseed else cparams, self.rng,
                    retraction=params.retraction, deadline=deadline, check_deadline=check_end, guide=guide(i),
                )  # fmt: skip
                if not conn.success and can_reseed:
                    extra = self._reseed(seeds[i], seeds[i + 1], configs, reseeded, Stop(deadline, check_end))
                    if extra:
                        log.log_text(f"segment {i}: re-seeded from {len(extra)} rough-path samples between its seeds")
                        seeds[i + 1 : i + 1] = extra
                        forget_after(i)
                        spent_nodes += conn.num_nodes  # counted, not logged: the segment is re-made
                        continue
                if (
                    not conn.success
                    and seeds[i + 1].sample_index not in same_sided | stepped_back
                    and not spent(check_end)
                ):
                    same_sided.add(seeds[i + 1].sample_index)
                    moved = self._same_side(seeds[i], seeds[i + 1], configs, Stop(deadline, check_end))
                    if moved is not None:
                        log.log_text(f"segment {i}: seed {i + 1} retracted again on the side of seed {i}")
                        seeds[i + 1] = moved
                        spent_nodes += conn.num_nodes
                        continue
                # or the near seed is the one pushed out on the wrong side: retract it again on the
                # far seed's side and join it again to the seed before it, one step back
                if not conn.success and i > 0 and seeds[i].sample_index not in stepped_back and not spent(check_end):
                    stepped_back.add(seeds[i].sample_index)
                    moved = self._same_side(seeds[i + 1], seeds[i], configs, Stop(deadline, check_end))
                    if moved is not None:
                        log.log_text(
                            f"segment {i}: seed {i} moved to the side of seed {i + 1}; segment {i - 1} joined again"
                        )
                        seeds[i] = moved
                        back = connections.pop()
                        spent_nodes += conn.num_nodes + back.num_nodes
                        del path[len(path) - len(back.path) + (i > 1) :]  # the prefix before segment i - 1
                        i -= 1
                        budget_from.pop(i)  # a new pair: a budget of its own
                        continue
                if not conn.success and can_reseed and not spent(check_end):
                    conn = connect(
                        ctx, i, seeds[i].q, seeds[i + 1].q, cparams, self.rng,
                        retraction=params.retraction, deadline=deadline, check_deadline=check_end, guide=guide(i),
                    )  # fmt: skip
                # a pair that straddles a hole's entry or exit (seeds backed out on one side, pushed on on
                # the other): the run of contact seeds around it made again at the user's progress along
                # the pair's way, turned to fit there, and joined again from the free seed before the run
                way = self._way(seeds, i, configs) if not conn.success and not spent(check_end) else None
                if way is not None:
                    lo, hi = i, i + 1
                    while lo > 0 and seeds[lo].kind == "contact":
                        lo -= 1
                    while hi < len(seeds) - 1 and seeds[hi].kind == "contact":
                        hi += 1
                    span = (seeds[lo].sample_index, seeds[hi].sample_index)
                    if span not in across:
                        across.add(span)
                        held = self._held_seeds(*span, way, configs, Stop(deadline, check_end))
                        if held:
                            log.log_text(
                                f"segment {i}: seeds {lo + 1}-{hi - 1} made again from {len(held)} rough-path "
                                f"samples held at the user's progress; joined again from seed {lo}"
                            )
                            seeds[lo + 1 : hi] = held
                            kept = {s.sample_index for s in held}
                            same_sided |= kept  # their side is the user's: not moved to a neighbour's
                            stepped_back |= kept
                            reseeded.update(range(span[0] + 1, span[1]))  # nor re-seeded by a free descent
                            spent_nodes += conn.num_nodes
                            while len(connections) > lo:  # the path back to seed lo
                                back = connections.pop()
                                spent_nodes += back.num_nodes
                                del path[len(path) - len(back.path) + bool(connections) :]
                            i = lo
                            forget_after(i - 1)
                            continue
                # last resort while the segment's budget lasts: the same pair with ever longer
                # searches, then searches of the longest kind until the budget is spent
                longer = cparams
                doublings = 0
                while not conn.success and not spent(check_end):
                    if doublings < cparams.escalations:
                        longer = replace(longer, time_limit=2.0 * longer.time_limit, check_limit=2 * longer.check_limit)
                        doublings += 1
                    log.log_text(f"segment {i}: searching again, {longer.check_limit} checks per attempt")
                    spent_nodes += conn.num_nodes
                    conn = connect(
                        ctx, i, seeds[i].q, seeds[i + 1].q, longer, self.rng,
                        retraction=params.retraction, deadline=deadline, check_deadline=check_end, guide=guide(i),
                    )  # fmt: skip
                connections.append(conn)
                log.log_connection(conn)
                if not conn.success:
                    break
                path.extend(conn.path if not path else conn.path[1:])
                i += 1
            t_c = time.perf_counter() - tc
            # the purse spent: the plan's count ended it (before the failure's own search counts on)
            out_of_purse = purse_checks is not None and world.collision_checks >= checks0 + purse_checks
            last = connections[-1] if connections else None
            ok = bool(connections) and all(c.success for c in connections) and len(connections) == len(seeds) - 1
            if ok:
                connections = [replace(c, segment=k) for k, c in enumerate(connections)]

            # T_S: smoothing within the deviation limit, then the dense re-check
            ts = time.perf_counter()
            rough = RoughPath(world, configs)
            verified, min_d = False, math.nan
            final: list[ConfigLike] = []
            if ok:
                limit = params.deviation_limit
                if limit is None:
                    limit = max(0.5, max_penetration)
                slack = math.inf if params.smoothing_slack is None else params.smoothing_slack
                smoothed = smooth_within(
                    world, path, rough, limit=limit, window=params.smoothing_window, slack=slack,
                    draw_checks=params.draw_checks and max(params.draw_checks, params.draw_purse // cost),
                )  # fmt: skip
                check = world.check_path(smoothed)
                final = list(smoothed)
                if not check.valid:  # never trade validity for smoothness
                    log.log_text("smoothed path failed the dense check; keeping the connected path", "WARN")
                    check = world.check_path(path)
                    final = list(path)
                verified, min_d = check.valid, check.min_distance
            elif last is not None:
                out_of_time = time.perf_counter() >= deadline  # before the failure's own search spends the rest
                pen = [max(0.0, -world.signed_distance(q, 0.0)) for q in configs]
                pair = last.nearest_pair or (last.q_a, last.q_b)
                gap = float(ctx.space.distance(ctx.to_state(pair[0]), ctx.to_state(pair[1])))
                failure = analyze_failure(
                    world, last, seeds, pen, gap, samples=samples if params.deficit else None, deficit=params.deficit,
                    seed=int(self.rng.integers(1 << 30)),
                    deadline=end,
                )  # fmt: skip
                if take_gap > ANCHOR_TOLERANCE and last.segment == len(seeds) - 2:
                    failure = replace(
                        failure,
                        suggestion=f"the take ended {take_gap:.1f} from the goal and its end could not be "
                        f"connected to the goal; {failure.suggestion}",
                    )
                if out_of_purse:  # the cause, not the geometry: a user who reads only the gap would re-record
                    failure = replace(
                        failure,
                        suggestion=f"the plan's check budget ({params.plan_purse:,} piece checks, {purse_checks:,} "
                        f"checks at {cost} a check) ran out before segment {last.segment} was joined: give the plan "
                        f"a larger check budget{_budget_hint(params.plan_purse, last.segment, len(seeds) - 1)}; "
                        f"{failure.suggestion}",
                    )
                elif out_of_time:
                    failure = replace(
                        failure,
                        suggestion=f"the plan's time budget ({params.time_budget:g} s) ran out before segment "
                        f"{last.segment} was joined: give the plan more time; {failure.suggestion}",
                    )
                log.log_failure(failure)
                log.log_text(failure.suggestion, "WARN")
            t_s = time.perf_counter() - ts

        total = time.perf_counter() - t0
        # the second engine on the original geometry (its own time: certificate.seconds, not T_all)
        certificate = certify(world.scene, final) if final and params.certify else None
        if certificate is not None and verified and failure is None:
            failure = certificate_failure(certificate)
        dev = rough.deviation(final) if final else dict(NO_DEVIATION)
        ends = endpoint_gaps(final, start_q, scene.goal, space=world.space, radius=world.part_radius)
        if ok and verified and not ends.ok:  # never a success: say so rather than hide it
            log.log_text(f"the path ends {ends.goal:.3g} from the goal and {ends.start:.3g} from the start", "WARN")
        report = PlanReport(
            success=ok and verified and ends.ok and certified(certificate),
            scene=world.scene.describe(),
            times_s=Times(total=total, retraction=t_r, connection=t_c, smoothing=t_s),
            num_nodes=spent_nodes + sum(c.num_nodes for c in connections),
            num_retractions=len(retractions) + self.extra_retractions,
            num_seeds=len(seeds),
            collision_checks=world.collision_checks - checks0,
            path=tuple(tuple(float(v) for v in q) for q in final),
            path_verified=verified,
            path_min_distance=min_d,
            user_deviation=dev,
            failure=failure,
            method="interactive",
            seed=self.seed,
            certificate=certificate,
        )
        log.log_result(report)
        return PipelineResult(report=report, seeds=tuple(seeds), connections=tuple(connections))


def _budget_hint(purse: int | None, segment: int, segments: int) -> str:
    """How large a check budget would likely do, from how far the plan got: ``segment`` of ``segments``.

    The segments are joined in order, so a plan that ran out at segment k
    of n spent its budget on about k of them; twice the pace so far leaves
    room for the narrow ones ahead (escape's guided take ran out at segment
    222 of 565 and needed 3.9 times the default). Nothing is said before the
    first segment is joined.
    """
    if purse is None or segment < 1 or segments <= segment:
        return ""
    need = 2.0 * purse * segments / segment
    rounded = float(f"{need:.2g}")
    return f" (--check-budget, about {rounded:,.0f}: it ran out at segment {segment} of {segments})"


def across(q: ConfigLike, seed: ConfigLike, way: np.ndarray) -> float:
    """How far [scene units] the part's origin at ``seed`` lies from its place at ``q`` across ``way`` (a unit vector)."""
    k = len(way)
    d = np.asarray(seed[:k], dtype=np.float64) - np.asarray(q[:k], dtype=np.float64)
    return float(np.linalg.norm(d - (d @ way) * way))


def plan_recording(
    recording: Recording,
    params: PipelineParams | None = None,
    *,
    seed: int | None = None,
    logger: StageLogger | None = None,
) -> PlanReport:
    """Plan a recording in a World of its own scene (opened and closed here)."""
    scene = recording.scene_spec()
    with World(scene) as world:
        planner = InteractivePlanner(world, params, logger=logger, seed=seed)
        result = planner.plan(recording.samples, max_penetration=recording.header.max_penetration)
    return result.report

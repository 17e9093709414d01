"""Failure analysis: what blocks a segment, and what the designer could change.

The record is made where the user was blocked: the interference is measured
at the deepest rough-path sample of the failed segment (the obstacles the
user pushed into, the contact points, and how deep, positive), and at the
trees' nearest pair, which the connection picks near the user's path. The
clearance deficit is the smallest erosion of the part, per side, at which the
same segment connects, searched down from the largest erosion on eroded copies of the part.

The search is a continuation: the first probe plans the segment from the
user's samples, and every later probe from the path the last successful
probe found (a little thicker part, or a little narrower hole, is a small
step away from it: its samples are shallow, their retraction is short and
the neighbouring seeds join by straight motions). Near the threshold the
passage closes to nothing, and a probe guided only by the user's deep
samples would give up above it. Probes spend a count of collision checks,
not seconds, so the value does not depend on the machine's load.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from planner.connect import Connection
from planner.report import Failure, Interference
from planner.seeds import Seed
from planner.virtual_user import shrink_part
from sim import ParameterError, World
from sim.mesh import inradius_bound
from sim.recording import Sample
from sim.scenes import BUILTIN_SCENES, WALL_SPAN
from sim.space import POSITION_DIM, interpolate
from sim.spec import BoxShape, SceneSpec

#: Contacts within this distance [scene units] of the nearest pair count as blocking.
INTERFERENCE_MARGIN = 1.0


@dataclass(frozen=True)
class DeficitParams:
    """How the clearance deficit is searched.

    Attributes:
        tolerance: Bisection stops when the bracket is this narrow [scene
            units]: the erosion per side, or the hole's half-width (the
            opening's width is twice that).
        first_checks: The segment budget [collision checks] (the pipeline's
            ``segment_checks``) of a search's probes until one connects: they
            plan from the user's samples, deep in the obstacles.
        probe_checks: The segment budget [collision checks] of the probes
            after that, each guided by the last successful probe's path: where
            a way exists a small step away, these find it at once, so one that
            spends this budget has most likely met a closed passage.
        max_probes: Probes of each search (the erosion's, the opening's).
        search_checks: The budget of each search [collision checks], all its
            probes together (their whole plans, retraction included): a probe
            starts only while its own budget is left. A count, so that the
            deficit found for a recording and a seed does not depend on the
            machine's load.
        probe_budget: Wall-clock cap of each probe's plan [s], for a slow
            machine.
        budget: Wall-clock cap of the whole search [s], the part's erosion
            first (half of it, or all for scenes without a hole
            parameter), then the opening; for a slow machine, like
            ``probe_budget``: the counts end a search first here.
    """

    tolerance: float = 0.025
    first_checks: int = 30_000
    probe_checks: int = 5000
    max_probes: int = 16
    search_checks: int = 60_000
    probe_budget: float = 3.0
    budget: float = 16.0

    def __post_init__(self) -> None:
        if not (self.tolerance > 0 and self.probe_budget > 0 and self.budget > 0):
            raise ParameterError("clearance deficit parameters must be > 0")
        if self.first_checks < 1 or self.probe_checks < 1 or self.search_checks < 1 or self.max_probes < 2:
            raise ParameterError("clearance deficit needs check budgets >= 1 and max_probes >= 2")


#: A failing probe bounds the deficit only if a success lies within this many tolerances above it.
TRUST = 4.0

#: A probe's eroded piece keeps at least this fraction of its inradius.
PROBE_KEEP = 0.05


def max_erosion(scene: SceneSpec) -> float:
    """Largest erosion [scene units] a probe gives the part: all but `PROBE_KEEP` of its thinnest inradius."""
    k = POSITION_DIM[scene.space]
    radii = [
        min(s.half_extents[:k]) if isinstance(s, BoxShape) else inradius_bound(np.asarray(s.vertices))
        for s in scene.part.shapes
    ]
    return (1.0 - PROBE_KEEP) * float(min(radii))


def has_opening(scene: SceneSpec) -> bool:
    """Whether ``scene`` is a built-in scene whose hole is a parameter (its ``radius``)."""
    return scene.source == "builtin" and scene.name in BUILTIN_SCENES and "radius" in scene.params


def _smallest(
    connects: Callable[[float], bool],
    cap: float,
    tolerance: float,
    end: float,
    max_probes: int = 12,
    more: Callable[[], bool] = lambda: True,
) -> float | None:
    """The smallest change in (0, cap] at which ``connects`` holds, searched down from ``cap`` (None if not there).

    A probe that connects is quick and one that does not spends its whole
    budget, so the search gallops down from ``cap`` (steps doubling from
    an eighth of it while probes connect) and bisects once one fails:
    few failing probes when the answer is near ``cap``, as many as a
    bisection otherwise. ``cap`` gets a second probe when the first fails (a
    probe is a randomised search): without it there is no bracket at all.

    A probe is a search with a budget, guided by the last success, so a
    failure is no proof, least of all one far below that success. A failure
    within ``TRUST x tolerance`` below a success is trusted; one farther
    below brackets the bisection, and when the bracket has closed to that
    width it is probed again from the success next to it: a success there
    drops it (and every failure above the new success) and the search goes
    on down. The search ends when the bracket is ``tolerance`` wide, its
    lower end a trusted failure (or 0). At most ``max_probes`` probes, none started after ``end``
    (``time.perf_counter()``) or once ``more()`` is false (the search's
    check budget is spent). The value returned is always one at which
    ``connects`` held.
    """
    hi = cap
    probes = 1
    if not connects(hi):
        probes += 1
        if time.perf_counter() >= end or not more() or not connects(hi):
            return None
    step = max(2.0 * tolerance, cap / 8.0)
    trust = TRUST * tolerance
    fails: dict[float, bool] = {}  # value -> whether it is a trusted failure
    while probes < max_probes and time.perf_counter() < end and more():
        lo = max((f for f in fails if f < hi), default=0.0)
        if lo > 0.0 and not fails[lo] and hi - lo <= trust:
            x = lo  # the bracket's bound was a failure far from any success: try it again from close by
        elif hi - lo <= tolerance:
            break
        else:
            x = hi - min(step, cap / 4.0) if hi - min(step, cap / 4.0) > lo else 0.5 * (lo + hi)
        probes += 1
        if connects(x):
            # a failure dropped means the passage is narrow here: small steps on from it
            hi, step = x, (trust if x in fails else 2.0 * step)
            fails = {f: t for f, t in fails.items() if f < x}
        else:
            fails[x] = hi - x <= trust
            step = 0.5 * (hi - x)
    return hi


#: Part travel [scene units] between the samples of a probe's path that guide the next probe.
GUIDE_SPACING = 0.5


#: A probe: the value tried, the samples that guide it, its segment budget [collision checks] -> its path or
#: None, and the collision checks it made.
Probe = Callable[[float, Sequence[Sample], int], "tuple[list[Sample] | None, int]"]


def _continued(
    probe: Probe, samples: Sequence[Sample], params: DeficitParams
) -> tuple[Callable[[float], bool], Callable[[], bool]]:
    """Whether ``probe`` connects at a value, guided by the path of its last success; and whether checks are left.

    Until a probe connects, the guide is ``samples`` (the user's) and the
    probe's budget ``params.first_checks``; after, the last success's path
    and ``params.probe_checks``. The second callable says whether that much
    is still left of ``params.search_checks``.
    """
    guide: list[Sample] = list(samples)
    continued = False
    left = params.search_checks

    def own() -> int:
        return params.probe_checks if continued else params.first_checks

    def connects(x: float) -> bool:
        nonlocal guide, continued, left
        found, spent = probe(x, guide, own())
        left -= spent
        if found is None:
            return False
        guide, continued = found, True
        return True

    # a probe with less than its budget would fail for want of checks, and prove nothing
    return connects, lambda: left >= own()


def _probe(
    scene: SceneSpec, samples: Sequence[Sample], seed: int, params: DeficitParams, end: float, checks: int
) -> tuple[list[Sample] | None, int]:
    """The pipeline's path through the blocked segment in ``scene`` (None if it finds none within a probe's
    budget), and the collision checks it made.

    A success is a path that PyBullet's dense check verifies (no second engine: nobody is shown a
    probe's path). It comes back as samples every `GUIDE_SPACING` of part travel, to guide the next probe.
    """
    from planner.pipeline import InteractivePlanner, PipelineParams  # the pipeline imports this module

    budget = min(params.probe_budget, end - time.perf_counter())
    if budget <= 0:
        return None, 0
    # the segment's seeds are the probe's start and goal
    probe = replace(scene, start=tuple(samples[0].q), goal=tuple(samples[-1].q))
    # the probe's whole plan (retraction and re-seeding too) within its budget, not each seed pair's; its path
    # is not drawn towards the user: nobody sees it, and the draw's checks came out of the search's budget
    pp = PipelineParams(
        time_budget=budget, deficit=None, segment_checks=checks, plan_checks=checks, certify=False, draw_checks=0
    )
    with World(probe) as w:
        report = InteractivePlanner(w, pp, seed=seed).plan(samples).report
        if not (report.path_verified and report.failure is None and report.path):
            return None, report.collision_checks
        out = [samples[0]]
        for a, b in zip(report.path[:-1], report.path[1:]):
            n = max(1, math.ceil(w.distance_bound(a, b) / GUIDE_SPACING))
            out.extend(
                Sample(
                    out[-1].t + 0.1, tuple(float(v) for v in interpolate(w.space, a, b, k / n)), 0.0, (0.0, 0.0, 0.0)
                )
                for k in range(1, n + 1)
            )
        out[-1] = replace(out[-1], q=tuple(samples[-1].q))
        return out, report.collision_checks


def clearance_deficit(
    scene: SceneSpec,
    samples: Sequence[Sample],
    seed: int,
    params: DeficitParams | None = None,
    *,
    deadline: float | None = None,
) -> float | None:
    """The smallest erosion of the part, per side [scene units], at which the blocked segment connects.

    Each probe erodes every convex piece of the part by ``d`` (the virtual
    user's loosening, down to `PROBE_KEEP` of a piece's inradius) and runs
    the pipeline from one valid seed of the segment to the other, guided by
    the segment's ``samples`` (the user's way) until a probe connects and by
    the last successful probe's path after that, within a count of collision
    checks (``params.first_checks``, then ``params.probe_checks``). The
    largest erosion is tried first, then smaller ones (`_smallest`). The
    value is always an erosion at which a probe found a verified path: an
    upper bound, within ``params.tolerance`` of the largest erosion at which
    a probe that close to a success failed. On the L through the r2.2 hole it
    lands within 0.05 above the analytic value (`tests/test_faithful.py`).

    A part cut exactly into many pieces is eroded in its coarse ones
    (`sim.spec.SceneSpec.for_feel`): the exact cut's slivers would leave no
    erosion to try (alpha's tube: 7e-6, against 3.8 for its 24 coarse
    pieces). The coarse pieces hold the exact ones, so the deficit found so
    is an upper bound for the part itself too.

    Returns:
        The erosion, or None when even the largest erosion does not connect.
    """
    params = params or DeficitParams()
    end = time.perf_counter() + params.budget
    if deadline is not None:
        end = min(end, deadline)
    felt = scene.for_feel()
    connects, more = _continued(
        lambda d, guide, checks: _probe(shrink_part(felt, d, PROBE_KEEP), guide, seed, params, end, checks),
        samples, params,
    )  # fmt: skip
    return _smallest(connects, max_erosion(felt), params.tolerance, end, params.max_probes, more)


def opening_deficit(
    scene: SceneSpec,
    samples: Sequence[Sample],
    seed: int,
    params: DeficitParams | None = None,
    *,
    largest: float,
    deadline: float | None = None,
) -> float | None:
    """How much wider [scene units] a built-in scene's hole must be for the blocked segment to connect.

    The same search as `clearance_deficit`, on the scene's ``radius``
    (the hole's half-width) up to ``largest`` more; the width grows by twice
    that. None for scenes without a hole parameter, or when even the widest
    hole does not connect.
    """
    if not has_opening(scene):
        return None
    builder = BUILTIN_SCENES[scene.name]
    params = params or DeficitParams()
    end = time.perf_counter() + params.budget
    if deadline is not None:
        end = min(end, deadline)
    r = float(scene.params["radius"])
    cap = max(0.0, min(largest, 0.98 * WALL_SPAN - r))
    if cap <= 0:
        return None
    connects, more = _continued(
        lambda g, guide, checks: _probe(builder({**scene.params, "radius": r + g}), guide, seed, params, end, checks),
        samples, params,
    )  # fmt: skip
    grow = _smallest(connects, cap, params.tolerance, end, params.max_probes, more)
    return None if grow is None else 2.0 * grow


def analyze_failure(
    world: World,
    connection: Connection,
    seeds: Sequence[Seed],
    sample_penetration: Sequence[float],
    ompl_distance: float,
    *,
    segment_offset: int = 0,
    samples: Sequence[Sample] | None = None,
    deficit: DeficitParams | None = None,
    seed: int = 0,
    deadline: float | None = None,
) -> Failure:
    """The failure record of a segment that could not be connected.

    Args:
        world: The world.
        connection: The failed connection (with its nearest pair).
        seeds: All seeds (the failed segment is ``connection.segment``).
        sample_penetration: Penetration of every rough-path sample, as
            measured in the world [scene units].
        ompl_distance: OMPL's C-space distance between the nearest pair.
        segment_offset: Added to segment and seed numbers, for a re-planned
            take spliced after ``segment_offset`` already connected segments.
        samples: The rough path: with it, the interference is also measured
            at the segment's deepest sample (side "user"), and the clearance
            deficit is searched.
        deficit: How the clearance deficit is searched (defaults).
        seed: Seed of the deficit search's probes.
        deadline: ``time.perf_counter()`` value past which the deficit search stops.
    """
    pair = connection.nearest_pair or (connection.q_a, connection.q_b)
    q_a, q_b = pair
    gap_ws = world.distance_bound(q_a, q_b)
    interference: list[Interference] = []
    local = connection.segment
    i0 = seeds[local].sample_index
    i1 = seeds[min(local + 1, len(seeds) - 1)].sample_index
    i0, i1 = min(i0, i1), max(i0, i1)
    seg = local + segment_offset
    needed = max(sample_penetration[i0 : i1 + 1], default=0.0)
    if samples is not None and needed > 0:
        # where the user was blocked: the deepest sample of the segment, every obstacle it is in
        deepest = i0 + int(np.argmax(np.asarray(sample_penetration[i0 : i1 + 1])))
        seen_user: set[str] = set()
        for c in world.contacts(samples[deepest].q, max_distance=0.0):
            if c.depth > 0 and c.obstacle not in seen_user:
                seen_user.add(c.obstacle)
                interference.append(Interference(c.obstacle, c.point, c.normal, c.depth, "user"))
    # the obstacles that stand between the pair: within the margin, or as far as the
    # gap itself when the trees stopped short of the obstacles; the closest pair of
    # points per obstacle and side
    reach = max(INTERFERENCE_MARGIN, min(gap_ws, 4.0 * INTERFERENCE_MARGIN * 5))
    for side, q in (("a", q_a), ("b", q_b)):
        seen: set[str] = set()
        for c in world.contacts(q, max_distance=reach, nearest_only=True):  # deepest (closest) first
            if c.obstacle in seen and c.depth < 0:
                continue
            seen.add(c.obstacle)
            interference.append(Interference(c.obstacle, c.point, c.normal, c.depth, side))
    user = sorted({i.obstacle for i in interference if i.side == "user"})
    blockers = user or sorted({i.obstacle for i in interference})
    names = " and ".join(blockers) if blockers else "no obstacle within reach"
    opening = f"the opening between {names}" if len(blockers) > 1 else f"the clearance at {names}"
    lack: float | None = None
    wider: float | None = None
    if samples is not None and needed > 0:
        # the segment from one seed to the other, the user's way in between
        seg_samples = [*samples[i0 : i1 + 1]]
        seg_samples[0] = replace(seg_samples[0], q=tuple(connection.q_a))
        seg_samples[-1] = replace(seg_samples[-1], q=tuple(connection.q_b))
        deficit = deficit or DeficitParams()
        start = time.perf_counter()
        share = 0.5 * deficit.budget if has_opening(world.scene) else deficit.budget
        end = start + deficit.budget if deadline is None else min(deadline, start + deficit.budget)
        lack = clearance_deficit(world.scene, seg_samples, seed, deficit, deadline=min(end, start + share))
        wider = opening_deficit(world.scene, seg_samples, seed, deficit, largest=2.0 * needed, deadline=end)
    if lack is not None or wider is not None:
        ways = []
        if lack is not None:
            ways.append(f"the part must be {2 * lack:.2g} thinner ({lack:.2g} off every side)")
        if wider is not None:
            ways.append(f"{opening} {wider:.2g} wider")
        suggestion = (
            f"Segment {seg} is blocked by {names}, where your path went {needed:.3g} deep: "
            f"{', or '.join(ways)}; or re-record from seed {seg} through another way."
        )
    elif needed > 0:
        suggestion = (
            f"Segment {seg} is blocked by {names}: your path went up to {needed:.3g} deep there. "
            f"Widen {opening} or make the part smaller there (by up to {needed:.3g}), "
            f"or re-record from seed {seg} through another way."
        )
    else:
        suggestion = (
            f"Segment {seg} could not be connected near {names} (gap {gap_ws:.3g}); "
            f"re-record between seed {seg} and seed {seg + 1}, or give the connection more time."
        )
    return Failure(
        segment=seg,
        nearest_pair=(tuple(q_a), tuple(q_b)),
        gap={"config": float(ompl_distance), "workspace": float(gap_ws)},
        interference=tuple(interference),
        suggestion=suggestion,
        clearance_deficit=lack,
        opening_deficit=wider,
    )

"""Connecting neighbouring seeds with OMPL's RRTConnect (the paper's BiRRT), in the same World."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import ompl.base as ob
import ompl.geometric as og

from planner.budget import Stop
from planner.ompl_setup import OmplContext
from planner.retraction import RetractionParams, retract
from planner.smoothing import valid_between
from sim import ParameterError, World
from sim.space import POSITION_DIM, ConfigLike, interpolate, wrap_angles

Edge = tuple[tuple[float, ...], tuple[float, ...]]


@dataclass(frozen=True)
class ConnectParams:
    """How neighbouring seeds are connected.

    An attempt's length is counted in collision checks (the world's
    signed-distance queries), so that a plan's outcome for a given seed does
    not depend on how loaded the machine is; the time limits are only a cap
    that a slow machine reaches first.

    Attributes:
        check_limit: RRTConnect's budget per attempt [collision checks].
        quick_check_limit: The budget of the pipeline's first attempt at a
            pair it can still re-seed from the user's samples [collision
            checks]; a pair that is not joined this fast is re-seeded, which
            beats a longer search.
        time_limit: Wall-clock cap per attempt [s].
        quick_time_limit: Wall-clock cap of the quick attempt [s].
        retries: How many times a failed pair is split at a retracted
            midpoint and retried (recursively).
        range_factor: RRTConnect's range is this times the pair's distance,
            clamped to [min_range, max_range] [scene units].
        min_range: Smallest RRTConnect range [scene units].
        max_range: Largest RRTConnect range [scene units].
        keep_trees: Keep both trees of every attempt (for the review log); the
            pipeline turns it off when it has no logger.
        escalations: After every other rescue failed, the pipeline searches
            the pair again, doubling the attempt's budget (and cap) this many
            times, then at that budget until the segment's budget is spent.
        tube: Radii [scene units] of the tubes around the user's path between
            the two seeds that a pair with a guide is searched in first, narrow
            to wide, and only when all fail is the whole scene searched. The
            attempt's budget is shared: half for the whole scene, the rest for
            the tubes in equal parts. Empty: the whole scene at once.
        whole_scene: Search the whole scene after the tubes (off: only the
            tubes, for probes that ask whether the user's way is open).
    """

    check_limit: int = 4000
    quick_check_limit: int = 600
    time_limit: float = 5.0
    quick_time_limit: float = 1.0
    retries: int = 2
    range_factor: float = 1.0
    min_range: float = 2.0
    max_range: float = 12.0
    keep_trees: bool = True
    escalations: int = 3
    tube: tuple[float, ...] = (3.0, 8.0)
    whole_scene: bool = True

    def __post_init__(self) -> None:
        if not (self.time_limit > 0 and self.quick_time_limit > 0):
            raise ParameterError(
                f"connection time limits must be > 0, got {self.time_limit} and {self.quick_time_limit}"
            )
        if self.check_limit < 1 or self.quick_check_limit < 1:
            raise ParameterError(
                f"connection check limits must be >= 1, got {self.check_limit} and {self.quick_check_limit}"
            )
        if self.retries < 0 or self.escalations < 0:
            raise ParameterError("connection retries and escalations must be >= 0")
        if not all(r > 0 for r in self.tube) or list(self.tube) != sorted(self.tube):
            raise ParameterError(f"connection tube radii must be > 0 and ascending, got {self.tube}")


@dataclass(frozen=True)
class Connection:
    """The outcome of connecting one pair of seeds.

    Attributes:
        segment: Index of the pair (seed i to seed i + 1).
        q_a: The start-side seed.
        q_b: The goal-side seed.
        success: Whether an exact path was found.
        path: Configurations from q_a to q_b (empty on failure).
        straight: The straight motion was valid; no tree was grown.
        num_nodes: Vertices added to both trees over all attempts.
        attempts: RRTConnect runs made (0 when straight).
        time_s: Wall-clock time [s].
        start_tree: Edges of the start-side tree of the last attempt.
        goal_tree: Edges of the goal-side tree of the last attempt.
        nearest_pair: On failure, the closest (start-tree, goal-tree)
            configurations; with a guide, among the vertices near it.
        tube: Radius of the tube the path was found in [scene units]; None
            for the whole scene (or a straight motion, or a failure).
    """

    segment: int
    q_a: tuple[float, ...]
    q_b: tuple[float, ...]
    success: bool
    path: tuple[tuple[float, ...], ...]
    straight: bool
    num_nodes: int
    attempts: int
    time_s: float
    start_tree: tuple[Edge, ...] = ()
    goal_tree: tuple[Edge, ...] = ()
    nearest_pair: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    tube: float | None = None


def tube_centres(space: str, guide: np.ndarray, spacing: float) -> np.ndarray:
    """Positions along the polyline of ``guide``'s origins, at most ``spacing`` apart (N x k).

    Args:
        space: "se2" or "se3".
        guide: Configurations (N x dim), in order along the user's path.
        spacing: Largest gap between consecutive centres [scene units].
    """
    k = POSITION_DIM[space]
    pts = np.asarray(guide, dtype=np.float64).reshape(len(guide), -1)[:, :k]
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing))
        out.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.vstack(out)


def _guide_distance(centres: np.ndarray, configs: np.ndarray) -> np.ndarray:
    """Distance of each row of ``configs``'s origin to the closest centre."""
    k = centres.shape[1]
    return np.asarray(np.sqrt(((configs[:, None, :k] - centres[None, :, :]) ** 2).sum(axis=-1).min(axis=1)))


#: A split's midpoint is retracted with its progress held when the seeds' origins lie this far apart [scene units].
HOLD_MIN = 0.5

#: How far `pull_towards` tries to move a vertex: all the way into the tube, then these fractions of it.
PULL_FRACTIONS = (1.0, 0.5, 0.25)


def pull_towards(
    world: World, path: Sequence[tuple[float, ...]], centres: np.ndarray, radius: float
) -> list[tuple[float, ...]]:
    """``path`` with each inner vertex whose origin lies farther than ``radius`` from ``centres`` moved towards them.

    A vertex moves straight towards its closest centre (the orientation
    kept): into the tube of ``radius`` if the vertex there is valid and the
    motions from the previous vertex and to the next one are, else by
    `PULL_FRACTIONS` of that move, else not at all. A tree path that had
    to leave the narrow tube makes its detour only where the way requires
    it, and the path stays valid (every motion is checked).

    Args:
        world: The world whose checks the moved path passes.
        path: A valid path.
        centres: Positions along the user's path (N x k).
        radius: The narrow tube's radius [scene units].
    """
    out = [tuple(float(v) for v in q) for q in path]
    k = centres.shape[1]
    for i in range(1, len(out) - 1):
        q = np.asarray(out[i], dtype=np.float64)
        d = np.sqrt(((centres - q[:k]) ** 2).sum(axis=1))
        j = int(np.argmin(d))
        if d[j] <= radius:
            continue
        into = (centres[j] - q[:k]) * (1.0 - radius / d[j])  # the move that ends on the tube's rim
        for frac in PULL_FRACTIONS:
            cand = q.copy()
            cand[:k] += frac * into
            moved = tuple(float(v) for v in cand)
            if valid_between(world, out[i - 1], moved, out[i + 1]):
                out[i] = moved
                break
    return out


def _tup(q: ConfigLike) -> tuple[float, ...]:
    return tuple(float(v) for v in q)


def _distance(space: str, radius: float, qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """Displacement-bound distances between configurations broadcast along the last axis."""
    k = POSITION_DIM[space]
    trans = np.linalg.norm(qa[..., :k] - qb[..., :k], axis=-1)
    if space == "se2":
        return trans + radius * np.abs(wrap_angles(qa[..., 2] - qb[..., 2]))
    dots = np.clip(np.abs(np.sum(qa[..., 3:] * qb[..., 3:], axis=-1)), 0.0, 1.0)
    return trans + radius * 2.0 * np.arccos(dots)


def pairwise_distance(space: str, radius: float, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Displacement-bound distances between every row of ``a`` and every row of ``b`` (len(a) x len(b))."""
    return _distance(space, radius, a[:, None, :], b[None, :, :])


def nearest_pair(space: str, radius: float, a: np.ndarray, b: np.ndarray, k: int = 16) -> tuple[int, int]:
    """Indices of the closest (row of ``a``, row of ``b``) by `pairwise_distance`.

    Two trees of a long failed search hold thousands of vertices each, too
    many for all pairs. Candidates come from a k-d tree over an embedding
    (position, and the orientation scaled by ``radius``: yaw as a point on a
    circle, or the quaternion with both signs), ``k`` per row of ``b``; the
    exact metric then picks among them. Small trees are compared in full.
    """
    if len(a) * len(b) <= 1_000_000:
        d = pairwise_distance(space, radius, a, b)
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        return int(i), int(j)
    from scipy.spatial import cKDTree

    def embed(q: np.ndarray, sign: float = 1.0) -> np.ndarray:
        if space == "se2":
            return np.column_stack([q[:, :2], radius * np.cos(q[:, 2]), radius * np.sin(q[:, 2])])
        return np.column_stack([q[:, :3], sign * radius * q[:, 3:]])

    pts = embed(a) if space == "se2" else np.vstack([embed(a), embed(a, -1.0)])
    _, idx = cKDTree(pts).query(embed(b), k=min(k, len(pts)))
    cand = np.asarray(idx).reshape(len(b), -1) % len(a)
    d = _distance(space, radius, a[cand], b[:, None, :])  # each row of b against its k candidates
    j, c = np.unravel_index(int(np.argmin(d)), d.shape)
    return int(cand[j, c]), int(j)


def _near_subsets(near: tuple[np.ndarray, float], pa: np.ndarray, pb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices of each tree within a margin of that tree's closest approach to the guide.

    Each tree gets its own threshold (its smallest distance to the guide,
    plus the margin): a tree that could not reach the blocked place still
    gives the vertices where it came closest.
    """
    centres, margin = near
    da, db = _guide_distance(centres, pa), _guide_distance(centres, pb)
    return pa[da <= da.min() + margin], pb[db <= db.min() + margin]


@dataclass(frozen=True)
class _Attempt:
    success: bool
    path: list[tuple[float, ...]]
    num_nodes: int
    start_tree: tuple[Edge, ...]
    goal_tree: tuple[Edge, ...]
    nearest_pair: tuple[tuple[float, ...], tuple[float, ...]] | None


def _rrtconnect(
    ctx: OmplContext,
    q_a: ConfigLike,
    q_b: ConfigLike,
    stop: Stop,
    params: ConnectParams,
    near: tuple[np.ndarray, float] | None = None,
) -> _Attempt:
    """One RRTConnect search from ``q_a`` to ``q_b`` until ``stop`` (checked every iteration)."""
    ss = ctx.setup
    ss.clear()
    ss.setStartAndGoalStates(ctx.to_state(q_a), ctx.to_state(q_b))
    dist = ctx.world.distance_bound(q_a, q_b)
    planner = ctx.make_planner(
        "rrtconnect", range_=min(params.max_range, max(params.min_range, params.range_factor * dist))
    )
    ss.setPlanner(planner)
    world = ctx.world
    ptc = ob.PlannerTerminationCondition(lambda: stop.reached(world.collision_checks))
    ss.solve(ptc)
    del ptc
    exact = bool(ss.haveExactSolutionPath())
    pd = ob.PlannerData(ctx.si)
    planner.getPlannerData(pd)
    n = int(pd.numVertices())
    # the vertices are read only for the trees kept for a logger, or the nearest pair of a failure
    need = params.keep_trees or not exact
    configs = [ctx.to_config(pd.getVertex(i).getState()) for i in range(n)] if need else []
    tags = [pd.getVertex(i).getTag() for i in range(n)] if need else []
    start_tree: list[Edge] = []
    goal_tree: list[Edge] = []
    if params.keep_trees:
        for i in range(n):
            for j in pd.getEdges(i):
                edge = (_tup(configs[i]), _tup(configs[j]))
                (start_tree if tags[i] == 1 else goal_tree).append(edge)
    nearest = None
    if not exact:
        a_idx = [i for i in range(n) if tags[i] == 1]
        b_idx = [i for i in range(n) if tags[i] == 2]
        if a_idx and b_idx:
            pa = np.array([configs[i] for i in a_idx])
            pb = np.array([configs[i] for i in b_idx])
            if near is not None:  # the trees where the user went, not where they wandered
                pa, pb = _near_subsets(near, pa, pb)
            ia, ib = nearest_pair(ctx.space_name, ctx.world.part_radius, pa, pb)
            nearest = (_tup(pa[ia]), _tup(pb[ib]))
        else:
            nearest = (_tup(q_a), _tup(q_b))
    path: list[tuple[float, ...]] = []
    if exact:
        # trees wander; a tree path between two close seeds is shortened at once (its
        # detours are what would take the final path away from the user's)
        solution = ss.getSolutionPath()
        simplifier = og.PathSimplifier(ctx.si)
        simplifier.reduceVertices(solution)
        simplifier.collapseCloseVertices(solution)
        path = [_tup(q) for q in ctx.path_configs(solution)]
    del planner, pd
    return _Attempt(exact, path, n, tuple(start_tree), tuple(goal_tree), nearest)


def connect(
    ctx: OmplContext,
    segment: int,
    q_a: ConfigLike,
    q_b: ConfigLike,
    params: ConnectParams,
    rng: np.random.Generator,
    *,
    retraction: RetractionParams | None = None,
    deadline: float | None = None,
    check_deadline: int | None = None,
    guide: np.ndarray | None = None,
) -> Connection:
    """Connect two seeds: the straight motion if it is valid, else RRTConnect with retries.

    With a ``guide`` (the user's rough path between the two seeds), each
    search runs first in the tubes of ``params.tube`` around it, narrow to
    wide, and in the whole scene only when they all fail, so the connection
    keeps to where the user moved; a failure's nearest pair is then taken
    among the tree vertices near the guide. On failure the pair is split at
    its midpoint, retracted onto the contact surface, and both halves are
    connected (at most ``params.retries`` deep).

    Args:
        ctx: OMPL bound to the world.
        segment: Index of the pair, for reports.
        q_a: Start-side seed (valid).
        q_b: Goal-side seed (valid).
        params: Time limits and retries.
        rng: Randomness for the midpoint retraction.
        retraction: Parameters for the midpoint retraction.
        deadline: ``time.perf_counter()`` value past which no new attempt
            starts (and each one is cut to it).
        check_deadline: ``world.collision_checks`` value past which no new
            attempt starts (and each one is cut to it): the segment's budget.
        guide: Rough-path configurations from ``q_a``'s sample to ``q_b``'s (N x dim).
    """
    t0 = time.perf_counter()
    world = ctx.world
    qa, qb = _tup(q_a), _tup(q_b)
    if world.check_motion(qa, qb).valid:
        return Connection(segment, qa, qb, True, (qa, qb), True, 0, 0, time.perf_counter() - t0)
    tubes = None
    if guide is not None and len(guide) and params.tube:
        g = np.asarray(guide, dtype=np.float64)
        ends = np.vstack([np.asarray(qa)[None, :], g, np.asarray(qb)[None, :]])
        centres = tube_centres(ctx.space_name, ends, 0.5 * params.tube[0])
        # where the user was blocked: the samples in collision (the whole guide if none)
        stuck = np.array([not world.is_valid(q) for q in g])
        blocked = tube_centres(ctx.space_name, g[stuck], 0.5 * params.tube[0]) if stuck.any() else centres
        tubes = (centres, blocked)
    try:
        return _connect_rec(
            ctx, segment, qa, qb, params, rng, retraction or RetractionParams(), Stop(deadline, check_deadline),
            params.retries, t0, tubes,
        )  # fmt: skip
    finally:
        ctx.set_tube(None)


def _search(
    ctx: OmplContext,
    qa: tuple[float, ...],
    qb: tuple[float, ...],
    params: ConnectParams,
    stop: Stop,
    tubes: tuple[np.ndarray, np.ndarray] | None,
) -> tuple[_Attempt, int, int, float | None]:
    """RRTConnect in each tube around the guide, then the whole scene, until one succeeds.

    ``tubes`` holds the guide's centres and those of its blocked part (its
    samples in collision). Returns the successful (or, on failure, the last)
    attempt, the vertices and attempts over all tubes, and the tube radius of
    the success. A failure's nearest pair is the closest one over all
    attempts, among the vertices nearest the blocked part.
    """
    radii: list[float | None] = [None]
    near = None
    centres = None
    if tubes is not None:
        centres = tubes[0]
        radii = [*params.tube, None] if params.whole_scene else list(params.tube)
        near = (tubes[1], params.tube[0])
    nodes, tries = 0, 0
    best: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    att: _Attempt | None = None
    whole = radii[-1] is None
    n_tubes = max(1, len(radii) - int(whole))
    world = ctx.world
    for radius in radii:
        if tries and stop.reached(world.collision_checks):
            break
        # the budget is shared: the whole scene gets half of it after tubes, the tubes the rest
        share = 1.0 if len(radii) == 1 else (0.5 if radius is None else (1.0 - 0.5 * whole) / n_tubes)
        own = stop.cut(params.time_limit * share, max(1, int(params.check_limit * share)), world.collision_checks)
        if radius is None or centres is None:
            ctx.set_tube(None)
        else:  # a split pair's retracted midpoint may lie off the guide: its ends are always in the tube
            k = centres.shape[1]
            ctx.set_tube(np.vstack([centres, np.asarray(qa)[None, :k], np.asarray(qb)[None, :k]]), radius)
        att = _rrtconnect(ctx, qa, qb, own, params, near)
        nodes += att.num_nodes
        tries += 1
        if att.success:
            ctx.set_tube(None)
            if centres is not None and radius != params.tube[0]:
                # found only in a wider tube (or the whole scene): back towards the user where it can be
                k = centres.shape[1]
                ends = np.vstack([centres, np.asarray(qa)[None, :k], np.asarray(qb)[None, :k]])
                att = replace(att, path=pull_towards(world, att.path, ends, params.tube[0]))
            return att, nodes, tries, radius
        pair = att.nearest_pair
        if pair is not None and (best is None or ctx.world.distance_bound(*pair) < ctx.world.distance_bound(*best)):
            best = pair
    ctx.set_tube(None)
    assert att is not None
    return replace(att, nearest_pair=best), nodes, tries, None


def _connect_rec(
    ctx: OmplContext,
    segment: int,
    qa: tuple[float, ...],
    qb: tuple[float, ...],
    params: ConnectParams,
    rng: np.random.Generator,
    rparams: RetractionParams,
    stop: Stop,
    depth: int,
    t0: float,
    tubes: tuple[np.ndarray, np.ndarray] | None = None,
) -> Connection:
    att, nodes0, tries0, tube = _search(ctx, qa, qb, params, stop, tubes)
    if att.success:
        return Connection(
            segment, qa, qb, True, tuple(att.path), False, nodes0, tries0, time.perf_counter() - t0,
            att.start_tree, att.goal_tree, tube=tube,
        )  # fmt: skip
    if depth > 0 and not stop.reached(ctx.world.collision_checks):
        world = ctx.world
        mid = interpolate(world.space, qa, qb, 0.5)
        # the midpoint keeps its progress from qa to qb where it can: a free descent at a hole's entry
        # backs the part out or pushes it on, next to one of the two seeds, and the split splits
        # nothing; where no placement fits at that progress (a shut wall), it is retracted freely
        k = POSITION_DIM[world.space]
        way = np.asarray(qb[:k]) - np.asarray(qa[:k])
        r = retract(world, mid, rparams, rng, stop=stop, hold=way) if float(np.linalg.norm(way)) > HOLD_MIN else None
        if r is None or not r.success:
            r = retract(world, mid, rparams, rng, stop=stop)
        far = world.distance_bound(r.q, qa) < 1e-6 or world.distance_bound(r.q, qb) < 1e-6
        if r.success and not far:
            left = _connect_rec(ctx, segment, qa, r.q, params, rng, rparams, stop, depth - 1, t0, tubes)
            if left.success:
                right = _connect_rec(ctx, segment, r.q, qb, params, rng, rparams, stop, depth - 1, t0, tubes)
                nodes = nodes0 + left.num_nodes + right.num_nodes
                tries = tries0 + left.attempts + right.attempts
                if right.success:
                    wide = None if left.tube is None or right.tube is None else max(left.tube, right.tube)
                    return Connection(
                        segment, qa, qb, True, left.path + right.path[1:], False, nodes, tries,
                        time.perf_counter() - t0, right.start_tree, right.goal_tree, tube=wide,
                    )  # fmt: skip
                return Connection(
                    segment, qa, qb, False, (), False, nodes, tries, time.perf_counter() - t0,
                    right.start_tree, right.goal_tree, right.nearest_pair,
                )  # fmt: skip
            # the left half failed: its searches count too (nodes and attempts are over all of them)
            nodes0 += left.num_nodes
            tries0 += left.attempts
    return Connection(
        segment, qa, qb, False, (), False, nodes0, tries0, time.perf_counter() - t0,
        att.start_tree, att.goal_tree, att.nearest_pair,
    )  # fmt: skip

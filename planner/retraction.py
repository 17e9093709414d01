"""The Random Retraction Method (the paper's algorithm box), made robust.

A configuration in collision is pushed out to the contact surface by random
descent on the penetration depth: a random direction in translation and
rotation scaled by the step lengths SL_T and SL_R; accept it if the
penetration decreases, else try the opposite direction; double both steps on
success, halve them on failure. Where the paper is silent: an iteration cap,
minimum and maximum step lengths with a restart from the best point so far, a
rotation step scaled by the part's radius (so both move the part's points by
comparable distances), a bisection that lands the last step next to the
contact surface (a small clearance outside it) instead of somewhere in free
space, and an explicit "could not retract".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from planner.budget import Stop
from sim import ParameterError, World
from sim.space import (
    POSITION_DIM,
    ConfigLike,
    Vec,
    axis_angle_quaternion,
    interpolate,
    normalize_config,
    quat_multiply,
    wrap_angle,
)


@dataclass(frozen=True)
class RetractionParams:
    """Parameters of the random retraction.

    Attributes:
        step: Initial translation step SL_T [scene units]; the rotation step
            SL_R is ``step / part radius`` [rad], so both move the part's
            farthest point by about ``step``.
        min_step: Below this SL_T [scene units] the descent restarts from the
            best point with the initial step.
        max_step: SL_T never grows beyond this [scene units].
        trials_per_step: Random directions tried at one step length before it
            is halved (the paper halves after every failure, i.e. 1; a few
            trials keep the step from collapsing where the descent cone is
            narrow, e.g. where several contacts are equally deep).
        max_iterations: Cap on direction trials, over all restarts.
        max_restarts: Restarts allowed before giving up.
        threshold: Stop when the penetration is at most this [scene units];
            None means the scene's tolerance, so the result is valid.
        land_on_contact: Bisect the final step back to the contact surface.
        clearance: Where the landing ends [scene units]: this far outside the
            surface (within the bisection's precision), so that the straight
            motion between two neighbouring seeds on one face does not dip
            below the tolerance where the part turns a little; None means
            twice the scene's motion resolution. 0 lands just outside the
            surface, the paper's PD = 0.
    """

    step: float = 0.5
    min_step: float = 1e-3
    max_step: float = 8.0
    trials_per_step: int = 3
    max_iterations: int = 2000
    max_restarts: int = 6
    threshold: float | None = None
    land_on_contact: bool = True
    clearance: float | None = None

    def __post_init__(self) -> None:
        if self.clearance is not None and not (math.isfinite(self.clearance) and self.clearance >= 0):
            raise ParameterError(f"retraction clearance must be >= 0, got {self.clearance}")
        if not (0 < self.min_step <= self.step <= self.max_step):
            raise ParameterError("retraction steps need 0 < min_step <= step <= max_step")
        if self.max_iterations < 1 or self.max_restarts < 0 or self.trials_per_step < 1:
            raise ParameterError(
                "retraction needs max_iterations >= 1, max_restarts >= 0 and trials_per_step >= 1, got "
                f"{self.max_iterations}, {self.max_restarts} and {self.trials_per_step}"
            )


@dataclass(frozen=True)
class RetractionStep:
    """One accepted iteration of the descent (for the review log).

    Attributes:
        iteration: Trial number at which it was accepted.
        q: The configuration reached.
        penetration: Penetration there [scene units].
        step_translation: SL_T when it was taken [scene units].
        step_rotation: SL_R when it was taken [rad].
    """

    iteration: int
    q: tuple[float, ...]
    penetration: float
    step_translation: float
    step_rotation: float


@dataclass(frozen=True)
class Retraction:
    """The outcome of retracting one configuration.

    Attributes:
        q: The final configuration (the input when it was already valid).
        penetration: Penetration measured at ``q`` [scene units], after the landing too.
        initial_penetration: Penetration of the input [scene units].
        iterations: Direction trials made.
        checks: Penetration queries made.
        success: Whether ``q`` is valid (penetration within the threshold).
        restarts: How many times the step collapsed and was reset.
        trace: Accepted steps, starting with the input; penetration never increases.
    """

    q: tuple[float, ...]
    penetration: float
    initial_penetration: float
    iterations: int
    checks: int
    success: bool
    restarts: int
    trace: tuple[RetractionStep, ...]


def _directions(
    rng: np.random.Generator, dims: int, block: int = 64, hold: np.ndarray | None = None
) -> Iterator[list[float]]:
    """Random unit vectors in ``dims`` dimensions, drawn from ``rng`` a block at a time.

    With ``hold`` (a unit vector of the translation's components), each
    vector's translation has no component along it: the vectors span the
    other ``dims - 1`` dimensions.
    """
    while True:
        u = rng.standard_normal((block, dims))
        if hold is not None:
            k = len(hold)
            u[:, :k] -= np.outer(u[:, :k] @ hold, hold)
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        yield from u.tolist()


def _move(space: str, q: Vec, u: list[float], sl_t: float, sl_r: float) -> Vec:
    """``q`` moved by the unit direction ``u`` scaled by SL_T (translation) and SL_R (rotation)."""
    if space == "se2":  # the hot path: plain floats, no validation round trip
        return np.array([q[0] + u[0] * sl_t, q[1] + u[1] * sl_t, wrap_angle(float(q[2]) + u[2] * sl_r)])
    out = q.copy()
    out[:3] += np.asarray(u[:3]) * sl_t
    d_r = np.asarray(u[3:]) * sl_r
    angle = math.sqrt(float(d_r @ d_r))
    if angle > 0:
        out[3:] = quat_multiply(axis_angle_quaternion(d_r, angle), out[3:])
    return normalize_config(space, out)


def retract(
    world: World,
    q: ConfigLike,
    params: RetractionParams,
    rng: np.random.Generator,
    *,
    hint: ConfigLike | None = None,
    stop: Stop | None = None,
    hold: ConfigLike | None = None,
) -> Retraction:
    """Push ``q`` out of collision onto the contact surface by random descent.

    Args:
        world: The world whose `penetration` is descended.
        q: The configuration to retract.
        params: Step lengths and caps.
        rng: Random directions come from here (seeded by the caller).
        hint: A configuration to start from instead, taken only if it
            penetrates less than ``q`` (e.g. ``q`` moved by the previous
            sample's retraction, which keeps neighbouring seeds on the same
            side of an obstacle).
        stop: The budget the descent belongs to (a plan's or a segment's
            collision checks, a deadline): it ends there like at its
            iteration cap, so a plan's budget bounds its retractions too.
        hold: A direction of the part origin's translation (2 components in
            SE(2), 3 in SE(3)) that the descent does not move along: every
            step turns the part and moves it across that direction only, so
            the origin's coordinate along it stays that of ``q`` (with a
            ``hint``, of the hint). Along the user's way through a hole this
            keeps the user's insertion depth, and the descent finds the turn
            and offset at which the part fits there, where a free descent
            backs the part out or pushes it through.

    Returns:
        The retraction; ``success`` is False ("could not retract") when the
        caps (or ``stop``) ran out first, and then ``q`` is the
        least-penetrating point found.
    """
    space = world.space
    tol = world.scene.tolerance
    thr = tol if params.threshold is None else params.threshold
    clearance = 2.0 * world.scene.resolution if params.clearance is None else params.clearance
    radius = max(world.part_radius, 1e-9)
    held = None
    if hold is not None:
        held = np.asarray(hold, dtype=np.float64).reshape(-1)
        if held.shape != (POSITION_DIM[space],) or not np.linalg.norm(held) > 0:
            raise ParameterError(f"a held direction has the position's components, not all zero; got {hold!r}")
        held = held / np.linalg.norm(held)
    directions = _directions(rng, 3 if space == "se2" else 6, hold=held)
    checks = 0

    def sd(x: Vec) -> float:
        """The counted signed distance, looked up only as far as the clearance; -inf out of bounds."""
        nonlocal checks
        checks += 1
        return world.signed_distance(x, clearance) if world.in_bounds(x) else -math.inf

    def land(inside: Vec, outside: Vec, outside_sd: float) -> tuple[Vec, float]:
        # land only from a step that ends clear of the surface: one that ends within the
        # clearance is on the surface already
        if not params.land_on_contact or outside_sd < clearance:
            return outside, max(0.0, -outside_sd)
        landed, landed_sd = _land(world, inside, outside, outside_sd, sd, clearance)
        return landed, max(0.0, -landed_sd)

    cur = normalize_config(space, q)
    cur_pd = max(0.0, -sd(cur))
    init_pd = cur_pd
    sl_t = params.step
    trace = [RetractionStep(0, tuple(cur.tolist()), cur_pd, sl_t, sl_t / radius)]
    # aim a little inside the valid set, so another query of the seed reads it valid too
    goal = 0.5 * thr
    if hint is not None and cur_pd > thr:
        h = normalize_config(space, hint)
        h_sd = sd(h)
        h_pd = max(0.0, -h_sd)
        if h_pd < cur_pd:
            if h_pd <= thr:
                h, h_pd = land(cur, h, h_sd)
            cur, cur_pd = h, h_pd
            trace.append(RetractionStep(0, tuple(cur.tolist()), cur_pd, sl_t, sl_t / radius))
    it = 0
    restarts = 0
    fails = 0
    while cur_pd > goal and it < params.max_iterations:
        if stop is not None and stop.reached(world.collision_checks):
            break
        it += 1
        sl_r = sl_t / radius
        # a random unit direction in the joint (translation, rotation * radius) space
        u = next(directions)
        accepted: Vec | None = None
        new_sd = new_pd = math.inf
        for sign in (1.0, -1.0):
            cand = _move(space, cur, u, sign * sl_t, sign * sl_r)
            cand_sd = sd(cand)
            if max(0.0, -cand_sd) < cur_pd:
                accepted, new_sd, new_pd = cand, cand_sd, max(0.0, -cand_sd)
                break
        if accepted is not None:
            if new_pd <= goal:
                accepted, new_pd = land(cur, accepted, new_sd)
            cur, cur_pd = accepted, new_pd
            trace.append(RetractionStep(it, tuple(cur.tolist()), cur_pd, sl_t, sl_r))
            sl_t = min(2.0 * sl_t, params.max_step)
            fails = 0
        else:
            fails += 1
            if fails < params.trials_per_step:
                continue
            fails = 0
            sl_t *= 0.5
            if sl_t < params.min_step:
                if restarts >= params.max_restarts:
                    break
                restarts += 1
                # restart from the best point so far (the current one) with a longer step each
                # time: where two contacts push opposite ways the best point is a local minimum
                # of the deepest contact, and only a long step gets over its rim
                sl_t = min(params.max_step, params.step * 3.0**restarts)
    success = cur_pd <= thr
    if success and thr <= tol:
        # the descent reads depths only as far as the clearance; the validity checker reads them
        # with no margin, and the two can disagree at the tolerance (0.0011 against 0.001 in an
        # lhole3d take): a seed it calls valid must be valid to OMPL, or a segment spends its
        # whole budget on a goal state RRTConnect skips as invalid
        checks += 1
        success = world.is_valid(cur)
    return Retraction(
        q=tuple(cur.tolist()),
        penetration=cur_pd,
        initial_penetration=init_pd,
        iterations=it,
        checks=checks,
        success=success,
        restarts=restarts,
        trace=tuple(trace),
    )


def _land(
    world: World, inside: Vec, outside: Vec, outside_sd: float, sd: Callable[[Vec], float], clearance: float
) -> tuple[Vec, float]:
    """Bisect between a penetrating and a clear configuration to the clearance surface.

    Args:
        world: The world (its motion bound sets when the interval is short enough).
        inside: A configuration closer than ``clearance`` (penetrating).
        outside: A configuration at least ``clearance`` clear.
        outside_sd: The signed distance measured at ``outside`` [scene units].
        sd: The signed distance query.
        clearance: Where the landing ends [scene units].

    Returns:
        The clear end of the last bisection interval and the signed distance
        measured there [scene units]: never a value assumed, so a landing that
        ends inside the wall reads as penetrating.
    """
    lo, hi, hi_sd = inside, outside, outside_sd
    target = max(world.scene.tolerance, 1e-4) * 0.5
    for _ in range(30):
        if world.distance_bound(lo, hi) <= target:
            break
        mid = interpolate(world.space, lo, hi, 0.5)
        mid_sd = sd(mid)
        if mid_sd >= clearance:
            hi, hi_sd = mid, mid_sd
        else:
            lo = mid
    return hi, hi_sd

"""From rough path to seeds: thin where free, keep dense in contact, retract what is in collision."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.budget import Stop
from planner.retraction import Retraction, RetractionParams, retract
from sim import ParameterError, World
from sim.space import ConfigLike

#: A retracted seed may move at most FAR_FACTOR x its penetration + FAR_SLACK [scene units] (part travel).
FAR_FACTOR = 3.0
FAR_SLACK = 2.0
#: A retraction that moved the part more than CLOSE_FACTOR x depth + CLOSE_SLACK is retried EXTRA_TRIES times.
CLOSE_FACTOR = 1.5
CLOSE_SLACK = 0.5
EXTRA_TRIES = 2


def far_reach(penetration: float) -> float:
    """How far [scene units of part travel] a seed may lie from its sample, ``penetration`` deep, and still guide."""
    return FAR_FACTOR * penetration + FAR_SLACK


def close_reach(penetration: float) -> float:
    """How far [scene units of part travel] a retraction may move a sample ``penetration`` deep.

    Farther, and fresh descents are tried (`EXTRA_TRIES`) for a nearer seed.
    """
    return CLOSE_FACTOR * penetration + CLOSE_SLACK


@dataclass(frozen=True)
class SeedParams:
    """How samples become seeds.

    Attributes:
        free_spacing: Keep a free sample once the part has travelled this far
            since the last kept one [scene units].
        contact_spacing: The same near obstacles [scene units] (denser).
        contact_margin: A sample is "in contact" when its signed distance is
            below this [scene units].
        duplicate_distance: Seeds closer than this are one [scene units].
        reseed_spacing: Part travel between the rough-path samples a pair that
            would not connect is re-seeded from [scene units]; denser than
            ``contact_spacing``, so new samples fall between the old ones.
    """

    free_spacing: float = 6.0
    contact_spacing: float = 1.0
    contact_margin: float = 1.0
    duplicate_distance: float = 1e-3
    reseed_spacing: float = 0.5

    def __post_init__(self) -> None:
        if not (
            self.free_spacing > 0
            and self.contact_spacing > 0
            and self.reseed_spacing > 0
            and self.duplicate_distance >= 0
        ):
            raise ParameterError("seed spacings must be > 0")


@dataclass(frozen=True)
class Seed:
    """One seed of the connection stage.

    Attributes:
        q: The configuration (valid, unless its retraction failed).
        sample_index: Index of the rough-path sample it came from.
        kind: "free" (kept as captured) or "contact" (retracted onto the contact surface).
        valid: Whether ``q`` is valid.
        original_penetration: Penetration of the captured sample [scene units].
        retraction: The retraction, for contact seeds.
    """

    q: tuple[float, ...]
    sample_index: int
    kind: str
    valid: bool
    original_penetration: float
    retraction: Retraction | None = None


def select_samples(world: World, configs: Sequence[ConfigLike], params: SeedParams) -> list[tuple[int, float, float]]:
    """Pick the samples to seed from: (index, signed distance, penetration) each.

    The first and last samples (start and goal) are always kept; in between, a
    sample is kept once the part has moved ``free_spacing`` since the last
    kept one, or ``contact_spacing`` when it is near or in an obstacle. A
    sample too close to the last kept one for either spacing is passed over
    without a collision check: whether it is near an obstacle cannot change
    that it is dropped.
    """
    n = len(configs)
    if n < 2:
        raise ParameterError("a rough path needs at least two samples")
    closest = min(params.contact_spacing, params.free_spacing)
    picked: list[tuple[int, float, float]] = []
    last: ConfigLike | None = None
    for i, q in enumerate(configs):
        travel = math.inf if last is None or i == n - 1 else world.distance_bound(last, q)
        if travel < closest:
            continue
        d = world.signed_distance(q, max(params.contact_margin, 0.0))  # no need to look further
        near = d < params.contact_margin
        if travel < (params.contact_spacing if near else params.free_spacing):
            continue
        picked.append((i, d, max(0.0, -d)))
        last = q
    return picked


def make_seeds(
    world: World,
    configs: Sequence[ConfigLike],
    seed_params: SeedParams,
    retraction_params: RetractionParams,
    rng: np.random.Generator,
    *,
    stop: Stop | None = None,
) -> tuple[list[Seed], list[tuple[int, Retraction]]]:
    """Seeds from a rough path, and the retractions made (sample index, retraction).

    Free samples are kept; samples in collision are retracted; duplicates
    (consecutive seeds closer than ``duplicate_distance``) are dropped. Once
    ``stop`` is reached (the seeding's budget, or the plan's) the descent
    under way ends as a failed retraction and no other starts: the samples in
    collision after it are left out, the free ones are still kept (they cost
    no check), the goal among them, so the connection joins the last
    retracted seed to the next free one, guided by the user's samples between.
    """
    seeds: list[Seed] = []
    retractions: list[tuple[int, Retraction]] = []
    picked = select_samples(world, configs, seed_params)
    for seed in seeds_from(world, configs, picked, retraction_params, rng, retractions, stop=stop, free_past_stop=True):
        if seeds and world.distance_bound(seeds[-1].q, seed.q) <= seed_params.duplicate_distance:
            if seed.sample_index == len(configs) - 1:
                seeds[-1] = seed  # keep the goal itself
            continue
        seeds.append(seed)
    return seeds, retractions


def seeds_from(
    world: World,
    configs: Sequence[ConfigLike],
    picked: Sequence[tuple[int, float, float]],
    retraction_params: RetractionParams,
    rng: np.random.Generator,
    retractions: list[tuple[int, Retraction]],
    *,
    stop: Stop | None = None,
    free_past_stop: bool = False,
) -> list[Seed]:
    """Seeds of the picked samples: free ones as they are, in-collision ones retracted.

    Each retraction is hinted with the previous one's correction, so
    neighbouring seeds land on the same side of an obstacle (one coherent
    corridor instead of seeds scattered to both sides). Retractions made are
    appended to ``retractions``. Once ``stop`` is reached (the seeding's,
    the segment's or the plan's collision checks, or its deadline) the
    descent under way ends as a failed retraction and the remaining samples
    are left out, so a budget bounds the seeding like the searches after it;
    with ``free_past_stop`` only those in collision are, the free ones are
    kept (they cost no check).
    """
    out: list[Seed] = []
    delta: np.ndarray | None = None
    for i, d, pen in picked:
        spent = stop is not None and stop.reached(world.collision_checks)
        if spent and not free_past_stop:
            break
        q = world.normalize(configs[i])
        # only clearly free samples are kept as they are: one touching within the
        # tolerance may read just outside it in another query, so it is retracted too
        if d >= 0.0 and world.in_bounds(q):
            out.append(Seed(q=tuple(q.tolist()), sample_index=i, kind="free", valid=True, original_penetration=0.0))
            delta = None
            continue
        if spent:
            continue  # no budget left to retract it
        hint = None if delta is None else world.normalize(q + delta)
        r = retract(world, q, retraction_params, rng, hint=hint, stop=stop)
        # (a descent that ran out of iterations would only run out again: no retries for it)
        if r.success and world.distance_bound(q, r.q) > close_reach(pen):
            # it went far: a couple of fresh descents, keep the one that moved the part least
            # (the paper's aim is the nearest configuration on the contact surface)
            for _ in range(EXTRA_TRIES):
                alt = retract(world, q, retraction_params, rng, stop=stop)
                if alt.success and (not r.success or world.distance_bound(q, alt.q) < world.distance_bound(q, r.q)):
                    r = alt
        retractions.append((i, r))
        # a seed thrown far from the user's path guides nothing: it would only
        # pull the connection out of the passage the user found
        near = world.distance_bound(q, r.q) <= far_reach(pen)
        if r.success and not near:
            out.append(Seed(q=r.q, sample_index=i, kind="contact", valid=False, original_penetration=pen, retraction=r))
            continue
        if r.success:
            delta = np.asarray(r.q) - q
            if world.space == "se3":
                delta[3:] = 0.0  # only the translation carries over in 3D
        out.append(Seed(q=r.q, sample_index=i, kind="contact", valid=r.success, original_penetration=pen, retraction=r))
    return out

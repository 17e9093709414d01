"""Failure analysis: what blocks a segment, and what the designer could change."""

from __future__ import annotations

from collections.abc import Sequence

from planner.connect import Connection
from planner.report import Failure, Interference
from planner.seeds import Seed
from sim import World

#: Contacts within this distance [scene units] of the nearest pair count as blocking.
INTERFERENCE_MARGIN = 1.0


def analyze_failure(
    world: World,
    connection: Connection,
    seeds: Sequence[Seed],
    sample_penetration: Sequence[float],
    ompl_distance: float,
    *,
    segment_offset: int = 0,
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
    """
    pair = connection.nearest_pair or (connection.q_a, connection.q_b)
    q_a, q_b = pair
    gap_ws = world.distance_bound(q_a, q_b)
    interference: list[Interference] = []
    # the obstacles that stand between the pair: within the margin, or as far as the
    # gap itself when the trees stopped short of the obstacles; the closest pair of
    # points per obstacle and side
    reach = max(INTERFERENCE_MARGIN, min(gap_ws, 4.0 * INTERFERENCE_MARGIN * 5))
    for side, q in (("a", q_a), ("b", q_b)):
        seen: set[str] = set()
        for c in world.contacts(q, max_distance=reach):  # deepest (closest) first
            if c.obstacle in seen and c.depth < 0:
                continue
            seen.add(c.obstacle)
            interference.append(Interference(c.obstacle, c.point, c.normal, c.depth, side))
    local = connection.segment
    i0 = seeds[local].sample_index
    i1 = seeds[min(local + 1, len(seeds) - 1)].sample_index
    seg = local + segment_offset
    needed = max(sample_penetration[i0 : i1 + 1], default=0.0)
    blockers = sorted({i.obstacle for i in interference})
    names = " and ".join(blockers) if blockers else "no obstacle within reach"
    opening = f"the opening between {names}" if len(blockers) > 1 else f"the clearance at {names}"
    if needed > 0:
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
    )

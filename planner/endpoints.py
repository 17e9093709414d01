"""A plan's two ends: a take anchored to where the plan must start and end, and the check that a path does.

A path counts as a solution only from the scene's start to the scene's goal.
A take (a rough path from the teleop loop) may start a little off the start
and may stop anywhere: a person can let go before the goal, or be stuck at
the wall. `anchor_take` snaps the take's first sample onto the start and its
last onto the goal when they are close, and otherwise adds the start (goal)
as a sample of its own, which the connection then has to reach like any other
seed. `endpoint_gaps` measures how far a path's ends are from the start and
goal, so a report can never call a path that stops short a success.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from sim.recording import Sample
from sim.space import ConfigLike, displacement_bound, normalize_config

#: A take's first (last) sample within this part travel [scene units] of the start (goal) is
#: snapped onto it; farther, the start (goal) is added as a sample of its own.
ANCHOR_TOLERANCE = 0.5

#: A path's end counts as at the start (goal) within this part travel [scene units]: a rounding error.
ENDPOINT_TOLERANCE = 1e-6


def _plain(q: ConfigLike) -> tuple[float, ...]:
    return tuple(float(v) for v in q)


def anchor_take(
    samples: Sequence[Sample],
    start: ConfigLike,
    goal: ConfigLike,
    *,
    space: str,
    radius: float,
    tolerance: float = ANCHOR_TOLERANCE,
) -> list[Sample]:
    """A take's samples made to start exactly at ``start`` and end exactly at ``goal``.

    A first (last) sample within ``tolerance`` of part travel of the start
    (goal) is moved onto it; a farther one gets the start (goal) added before
    (after) it, for the connection to bridge. Anchoring an anchored take
    changes nothing.

    Args:
        samples: The take, in order (at least one).
        start: Where the plan must start (the scene's start, or the last good seed of a re-plan).
        goal: Where it must end (the scene's goal).
        space: "se2" or "se3".
        radius: The part's radius [scene units] (for the travel bound).
        tolerance: Snap distance [scene units].
    """
    if not samples:
        raise ValueError("a take needs at least one sample")
    out = list(samples)
    start_q, goal_q = _plain(start), _plain(goal)
    zero = (0.0, 0.0, 0.0)
    if displacement_bound(space, out[0].q, start_q, radius) <= tolerance:
        out[0] = replace(out[0], q=start_q)
    else:
        out.insert(0, Sample(t=out[0].t, q=start_q, penetration=0.0, force=zero))
    if len(out) >= 2 and displacement_bound(space, out[-1].q, goal_q, radius) <= tolerance:
        out[-1] = replace(out[-1], q=goal_q, penetration=0.0, force=zero)
    else:
        out.append(Sample(t=out[-1].t + 0.1, q=goal_q, penetration=0.0, force=zero))
    return out


@dataclass(frozen=True)
class EndpointGaps:
    """How far a path's ends are from where it must start and end.

    Attributes:
        start: Part travel bound [scene units] from the path's first configuration to the start
            (infinite for an empty path).
        goal: The same from its last configuration to the goal.
    """

    start: float
    goal: float

    @property
    def ok(self) -> bool:
        """Whether the path runs from the start to the goal (within `ENDPOINT_TOLERANCE`)."""
        return self.start <= ENDPOINT_TOLERANCE and self.goal <= ENDPOINT_TOLERANCE


def endpoint_gaps(
    path: Sequence[ConfigLike], start: ConfigLike, goal: ConfigLike, *, space: str, radius: float
) -> EndpointGaps:
    """The gaps between ``path``'s ends and ``start`` / ``goal`` (see `EndpointGaps`)."""
    if len(path) == 0:
        return EndpointGaps(float("inf"), float("inf"))
    first, last = normalize_config(space, path[0]), normalize_config(space, path[-1])
    return EndpointGaps(
        start=displacement_bound(space, first, normalize_config(space, start), radius),
        goal=displacement_bound(space, last, normalize_config(space, goal), radius),
    )

"""Where a search stops: a wall-clock time and a count of the world's collision checks.

One value shared by every stage that spends checks (the retraction's descent,
the re-seeding, RRTConnect's attempts, the baseline), so that a budget given
to a plan bounds all of it and is tested in one place.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from sim.spec import SceneSpec

#: The most convex pieces a part may have for one of its collision checks to cost one check of a budget
#: counted in piece checks (the virtual user's `planner.virtual_user.Purse`, the plan's
#: `planner.pipeline.PipelineParams.plan_purse`).
#: The parts the budgets were measured with, the hole scenes' L (two boxes), zslot's and Twistycool's
#: (three pieces), all cost about the same a check (55-130 µs of CPU: the call's own overhead, OMPL's and
#: one PyBullet call per obstacle, is most of it); alpha's robot of 42 pieces costs 1.6 ms.
REFERENCE_PIECES = 3


def check_cost(scene: SceneSpec) -> int:
    """What one collision check in ``scene`` takes from a budget in piece checks: the part's pieces, at least 3.

    A check tests each of the part's convex pieces against the obstacles: a
    check of alpha's robot (42 pieces) costs 14 checks of a part of up to
    `REFERENCE_PIECES`, and took about that many times the time (1.6 ms of
    CPU against 55-130 µs, docs/benchmarks.md). A smaller part costs
    `REFERENCE_PIECES`, so its budgets are what they were. The count is a
    proxy for the work, not a model of it: PyBullet skips the pieces far
    from the obstacles (the L cut into 42 boxes costs 1.5 times the L of
    two a check), and what a dense obstacle mesh adds (bugtrap's one-piece
    plate in 2,604 triangles: 2.5 ms a check) is not counted.

    A part cut exactly into many pieces and coarsely for the proxy
    (`sim.spec.PartSpec.feel`) counts its coarse pieces: alpha's tube in
    1,117 exact pieces costs about 1.5 times its 24 coarse ones a check
    (2.3 against 1.5 ms where it touches the wall), not 46 times.
    """
    return max(REFERENCE_PIECES, len(scene.part.feel_shapes()))


@dataclass(frozen=True)
class Stop:
    """Where a search stops: a wall-clock time, a count of the world's collision checks, whichever comes first.

    Attributes:
        deadline: ``time.perf_counter()`` value (None: no time limit).
        checks: ``World.collision_checks`` value (None: no count limit).
    """

    deadline: float | None = None
    checks: int | None = None

    def reached(self, world_checks: int) -> bool:
        """Whether either limit is reached, the world having made ``world_checks`` checks so far."""
        return (self.deadline is not None and time.perf_counter() >= self.deadline) or (
            self.checks is not None and world_checks >= self.checks
        )

    def within(self, start: int, budget: int | None) -> Stop:
        """A stage's own stop: ``budget`` checks from the count ``start`` (None: none of its own), never past this stop."""
        if budget is None:
            return self
        end = start + budget
        return Stop(self.deadline, end if self.checks is None else min(end, self.checks))

    def cut(self, seconds: float, checks: int, world_checks: int) -> Stop:
        """An attempt's own stop: ``seconds`` and ``checks`` from now, never past this stop."""
        deadline = time.perf_counter() + seconds
        end = world_checks + checks
        return Stop(
            deadline if self.deadline is None else min(deadline, self.deadline),
            end if self.checks is None else min(end, self.checks),
        )

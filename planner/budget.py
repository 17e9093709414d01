"""Where a search stops: a wall-clock time and a count of the world's collision checks.

One value shared by every stage that spends checks (the retraction's descent,
the re-seeding, RRTConnect's attempts, the baseline), so that a budget given
to a plan bounds all of it and is tested in one place.
"""

from __future__ import annotations

import time
from dataclasses import dataclass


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

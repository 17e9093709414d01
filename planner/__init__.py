"""Planning on a `sim.World`: the baseline planners, the random retraction, the interactive pipeline.

Nothing here imports pygame or rerun; a stage logger is handed in.
"""

from planner.baseline import plan_baseline
from planner.ompl_setup import PLANNERS, OmplContext, quiet_ompl, seed_ompl
from planner.report import Failure, Interference, PlanReport, Times, write_report

__all__ = [
    "PLANNERS",
    "Failure",
    "Interference",
    "OmplContext",
    "PlanReport",
    "Times",
    "plan_baseline",
    "quiet_ompl",
    "seed_ompl",
    "write_report",
]

"""Smoothing with OMPL's PathSimplifier, dense verification, and planner statistics."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import ompl.base as ob
import ompl.geometric as og

from planner.budget import Stop
from planner.ompl_setup import OmplContext
from sim import MotionCheck, World
from sim.space import ConfigLike, Vec


def planner_data_size(ctx: OmplContext, planner: Any) -> int:
    """Number of vertices the planner added to its trees or roadmap.

    BIT* is the exception: in OMPL 2.0.1's bindings, reading its graph
    (``getPlannerData``) leaks its vertices, and with them the space
    information, at exit. For BIT* this is the number of states its validity
    checker was asked about instead: every vertex it keeps is such a sample,
    so it bounds the vertex count from above.
    """
    if isinstance(planner, og.BITstar):
        return ctx.states_checked
    pd = ob.PlannerData(ctx.si)
    planner.getPlannerData(pd)
    return int(pd.numVertices())


def simplify_path(
    ctx: OmplContext, configs: Sequence[ConfigLike], *, max_time: float = 1.0, max_checks: int | None = None
) -> list[Vec]:
    """Shortcut and smooth a valid path with OMPL's PathSimplifier within ``max_time`` [s].

    With ``max_checks`` it also stops after that many of the world's
    collision checks. The simplifier's rounds are bounded, so with
    ``max_time`` infinite the result is a function of the path, the checks
    and OMPL's seed alone, whatever the machine's load.
    """
    if len(configs) < 3:
        return [ctx.world.normalize(q) for q in configs]
    path = ctx.make_path(configs)
    simplifier = og.PathSimplifier(ctx.si)
    if max_checks is None:
        simplifier.simplify(path, float(max_time))
    else:
        world = ctx.world
        stop = Stop(time.perf_counter() + float(max_time), world.collision_checks + int(max_checks))
        simplifier.simplify(path, ob.PlannerTerminationCondition(lambda: stop.reached(world.collision_checks)))
    return ctx.path_configs(path)


def verify_path(world: World, path: Sequence[ConfigLike], resolution: float | None = None) -> MotionCheck:
    """Re-check a path densely at the scene's resolution (or a finer one)."""
    return world.check_path(path, resolution=resolution)

"""The baseline: a plain OMPL planner from start to goal in the World (the paper's basic BiRRT)."""

from __future__ import annotations

import math
import time

import ompl.base as ob

from planner.budget import Stop
from planner.certificate import certify
from planner.ompl_setup import OmplContext, planner_class, seed_ompl
from planner.report import PlanReport, Times, as_tuple, certificate_failure, certified
from planner.verify import planner_data_size, simplify_path, verify_path
from sim import ParameterError, World


def plan_baseline(
    world: World,
    *,
    planner: str = "rrtconnect",
    timeout: float = 60.0,
    seed: int | None = None,
    simplify_time: float = 1.0,
    first_solution: bool = False,
    max_checks: int | None = None,
    simplify_checks: int | None = None,
) -> PlanReport:
    """Plan from the scene's start to its goal with one OMPL planner.

    Only an exact solution counts. The path is simplified, then re-verified
    densely.

    Args:
        world: The world to plan in.
        planner: A name of `planner.ompl_setup.PLANNERS`.
        timeout: Time limit for the planner [s], > 0.
        seed: Seed for OMPL's RNG (effective for the first planner in a process).
        simplify_time: Time limit for the path simplifier [s].
        first_solution: Stop asymptotically optimal planners (BIT*, RRT*,
            PRM*) at their first exact solution, through an objective any path
            satisfies; otherwise they spend the whole limit improving.
        max_checks: Also stop after this many of the world's collision checks
            (None: the time limit only). A budget in checks gives the same
            search on a loaded machine as on a quiet one; the time limit then
            only guards against a machine too slow for the budget
            (``math.inf``: no time limit, the search a function of its checks).
        simplify_checks: Also stop the simplifier after this many checks
            (None: ``simplify_time`` only; with ``simplify_time`` infinite the
            simplified path does not depend on the machine's load either).
    """
    planner_class(planner)
    if not timeout > 0:
        raise ParameterError(f"timeout must be > 0 seconds, got {timeout}")
    for name, count in (("max_checks", max_checks), ("simplify_checks", simplify_checks)):
        if count is not None and count < 1:
            raise ParameterError(f"{name} must be at least 1, got {count}")
    seed_ompl(seed)
    scene = world.scene
    checks0 = world.collision_checks
    t0 = time.perf_counter()
    with OmplContext(world) as ctx:
        ss = ctx.setup
        ss.setStartAndGoalStates(ctx.to_state(scene.start), ctx.to_state(scene.goal))
        objective = None
        if first_solution:
            objective = ob.PathLengthOptimizationObjective(ctx.si)
            objective.setCostThreshold(ob.Cost(math.inf))
            ss.setOptimizationObjective(objective)
        pl = ctx.make_planner(planner)
        ss.setPlanner(pl)
        ss.setup()
        tc = time.perf_counter()
        if max_checks is None:
            ss.solve(float(timeout))
        else:
            stop = Stop(tc + float(timeout), checks0 + int(max_checks))
            ss.solve(ob.PlannerTerminationCondition(lambda: stop.reached(world.collision_checks)))
        t_conn = time.perf_counter() - tc
        exact = bool(ss.haveExactSolutionPath())
        num_nodes = planner_data_size(ctx, pl)
        path: list = []
        t_smooth = 0.0
        verified = False
        min_d = float("nan")
        if exact:
            ts = time.perf_counter()
            raw = ctx.path_configs(ss.getSolutionPath())
            path = simplify_path(ctx, raw, max_time=simplify_time, max_checks=simplify_checks)
            check = verify_path(world, path)
            verified, min_d = check.valid, check.min_distance
            t_smooth = time.perf_counter() - ts
        del pl, ss, objective
    total = time.perf_counter() - t0
    certificate = certify(scene, path) if path else None  # timed on its own, not in T_all
    return PlanReport(
        success=exact and verified and certified(certificate),
        scene=scene.describe(),
        times_s=Times(total=total, retraction=0.0, connection=t_conn, smoothing=t_smooth),
        num_nodes=num_nodes,
        num_retractions=0,
        num_seeds=2,
        collision_checks=world.collision_checks - checks0,
        path=tuple(as_tuple(q) for q in path),
        path_verified=verified,
        path_min_distance=min_d,
        method="basic_birrt" if planner == "rrtconnect" else planner,
        seed=seed,
        failure=certificate_failure(certificate) if certificate is not None and verified else None,
        certificate=certificate,
    )

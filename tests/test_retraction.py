"""The Random Retraction Method: the returned configuration, measured by the world and by an independent model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.budget import Stop
from planner.retraction import RetractionParams, retract
from planner.seeds import SeedParams, make_seeds
from sim import ParameterError, World
from sim.recording import load_recording
from tests.geometry_model import penetration as model_penetration

RECORDINGS = Path(__file__).resolve().parent.parent / "recordings"


@pytest.fixture(scope="module")
def world(lhole5_module: World) -> World:
    return lhole5_module


near_wall = st.tuples(
    st.floats(-16.0, 16.0), st.floats(-12.0, 12.0), st.floats(-math.pi, math.pi), st.integers(0, 2**31 - 1)
)


@settings(max_examples=40, deadline=None)
@given(near_wall)
def test_the_returned_configuration_is_measured_and_no_deeper_than_the_input(
    world: World, case: tuple[float, float, float, int]
) -> None:
    x, y, yaw, seed = case
    r = retract(world, [x, y, yaw], RetractionParams(), np.random.default_rng(seed))
    # the reported depths are the world's at the input and at the returned configuration, asked again here
    # (PyBullet's depth moves by a few 1e-4 with the query's distance cap, below the tolerance)
    assert r.initial_penetration == pytest.approx(world.penetration([x, y, yaw]), abs=world.scene.tolerance)
    assert r.penetration == pytest.approx(world.penetration(r.q), abs=world.scene.tolerance)
    # the model: the returned configuration is no deeper than the input, and out within the tolerance
    before = max(0.0, model_penetration([x, y, yaw], 5.0))
    after = model_penetration(r.q, 5.0)
    assert after <= min(before, world.scene.tolerance) + 1e-6


@settings(max_examples=40, deadline=None)
@given(near_wall)
def test_a_retracted_configuration_is_valid(world: World, case: tuple[float, float, float, int]) -> None:
    x, y, yaw, seed = case
    r = retract(world, [x, y, yaw], RetractionParams(), np.random.default_rng(seed))
    assert r.success, f"could not retract from {case}: left {r.penetration}"
    assert world.is_valid(r.q)
    # and an independent model agrees it is out (within the tolerance)
    assert model_penetration(r.q, 5.0) <= world.scene.tolerance + 1e-6


@settings(max_examples=25, deadline=None)
@given(st.floats(-44.0, -18.0), st.floats(-2.0, 2.0), st.floats(-0.1, 0.1))
def test_a_valid_input_comes_back_unchanged(world: World, x: float, y: float, yaw: float) -> None:
    q = [x, y, yaw]
    assert world.is_valid(q)
    r = retract(world, q, RetractionParams(), np.random.default_rng(0))
    assert r.success and r.iterations == 0
    assert np.allclose(r.q, world.normalize(q))


def test_deep_penetration_lands_on_the_contact_surface(world: World) -> None:
    r = retract(world, [0.0, 0.0, math.pi / 2], RetractionParams(), np.random.default_rng(7))
    assert r.initial_penetration == pytest.approx(5.75, abs=1e-3)
    assert r.success
    # bisection puts it at the clearance (twice the motion resolution) from the surface:
    # next to it, not somewhere in free space; the bisection stops within 5e-4 of travel
    clearance = 2.0 * world.scene.resolution
    assert clearance <= world.signed_distance(r.q) <= clearance + 1e-3
    assert r.penetration == 0.0
    # the model: clear of the wall, and its lower bound on the gap no more than the landing's band
    assert -clearance - 1e-3 <= model_penetration(r.q, 5.0) <= 0.0


def test_zero_clearance_lands_on_the_surface(world: World) -> None:
    r = retract(world, [0.0, 0.0, math.pi / 2], RetractionParams(clearance=0.0), np.random.default_rng(7))
    assert r.success
    assert 0.0 <= world.signed_distance(r.q, 1.0) <= 1e-3


def test_seeds_with_clearance_join_straight_more_often(world: World) -> None:
    # the shipped r5 recording: seeds landed one clearance off the surface are joined by a
    # straight motion more often than seeds landed on it, where the part turning a little
    # between two neighbours dips below the tolerance
    rec = load_recording(RECORDINGS / "lhole_r5.jsonl")
    configs = [s.q for s in rec.samples]

    def straight_failures(clearance: float) -> int:
        params = RetractionParams(clearance=clearance)
        seeds, _ = make_seeds(world, configs, SeedParams(), params, np.random.default_rng(0))
        return sum(not world.check_motion(a.q, b.q).valid for a, b in zip(seeds, seeds[1:]))

    # (22 of 59 pairs on the surface, 3 with the clearance, when this was written)
    assert 2 * straight_failures(2.0 * world.scene.resolution) <= straight_failures(0.0)


def test_caps_give_a_clear_could_not_retract(world: World) -> None:
    r = retract(world, [0.0, 0.0, math.pi / 2], RetractionParams(max_iterations=2), np.random.default_rng(1))
    assert not r.success and r.iterations <= 2
    assert r.penetration > world.scene.tolerance


def test_a_descent_ends_at_its_budgets_check_count(world: World) -> None:
    q = [0.0, 0.0, math.pi / 2]  # the long arm across the wall, 4 deep by the model
    assert model_penetration(q, 5.0) > 1.0
    short = RetractionParams(step=0.02, min_step=0.02, max_step=0.04)  # short steps: hundreds of trials
    assert retract(world, q, short, np.random.default_rng(7)).checks > 100
    c0 = world.collision_checks
    r = retract(world, q, short, np.random.default_rng(7), stop=Stop(checks=c0 + 12))
    # the trial under way when the count is reached is the last: one more check at most (its two directions)
    assert 12 <= world.collision_checks - c0 <= 13
    assert not r.success and r.penetration > world.scene.tolerance
    assert model_penetration(r.q, 5.0) <= model_penetration(q, 5.0)  # what it reached is kept, no deeper


def test_throws_error_if_steps_invalid() -> None:
    with pytest.raises(ParameterError, match="step"):
        RetractionParams(step=0.0)


def test_a_threshold_stops_the_descent_early_but_within_it(world: World) -> None:
    deep = [0.0, 0.0, math.pi / 2]
    stopped_inside = 0
    for seed in range(5):
        loose = retract(world, deep, RetractionParams(threshold=1.0), np.random.default_rng(seed))
        full = retract(world, deep, RetractionParams(), np.random.default_rng(seed))
        assert loose.success and world.penetration(loose.q) <= 1.0 + world.scene.tolerance
        assert loose.iterations <= full.iterations  # the same descent, stopped no later
        stopped_inside += world.penetration(loose.q) > world.scene.tolerance
    assert stopped_inside >= 1  # (seed 1 stops 0.14 deep when this was written)


def test_the_descent_stays_in_bounds_at_the_edge_of_the_scene(world: World) -> None:
    # deep in the top wall next to the bounds (y <= 30): beyond them the part would be free
    for seed in range(3):
        r = retract(world, [0.0, 27.0, 0.0], RetractionParams(), np.random.default_rng(seed))
        assert world.in_bounds(r.q) and abs(r.q[1]) <= 30.0
        if r.success:
            assert model_penetration(r.q, 5.0) <= world.scene.tolerance + 1e-6


def test_checks_are_the_world_queries_made(world: World) -> None:
    before = world.collision_checks
    r = retract(world, [0.0, 0.0, 1.0], RetractionParams(), np.random.default_rng(0))
    assert r.checks == world.collision_checks - before > 0


def test_without_landing_the_last_accepted_step_is_kept_and_measured(world: World) -> None:
    clearance = 2.0 * world.scene.resolution
    gaps = []
    for seed in range(3):
        r = retract(world, [0.0, 0.0, 1.0], RetractionParams(land_on_contact=False), np.random.default_rng(seed))
        assert r.success and r.penetration == pytest.approx(world.penetration(r.q), abs=world.scene.tolerance)
        assert model_penetration(r.q, 5.0) <= world.scene.tolerance + 1e-6
        gaps.append(world.signed_distance(r.q, 5.0))
    # not bisected back to the clearance: the steps end wherever they end (0.27, 1.37, 0.80 when written)
    assert any(g > clearance + 1e-2 for g in gaps)


#: The third check's message, with the defaults max_iterations 2000, max_restarts 6, trials_per_step 3.
_COUNTS = "retraction needs max_iterations >= 1, max_restarts >= 0 and trials_per_step >= 1, got {}, {} and {}"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"clearance": math.inf}, "retraction clearance must be >= 0, got inf"),
        ({"clearance": -0.1}, "retraction clearance must be >= 0, got -0.1"),
        ({"min_step": 0.0}, "retraction steps need 0 < min_step <= step <= max_step"),
        ({"min_step": 0.6}, "retraction steps need 0 < min_step <= step <= max_step"),
        ({"max_step": 0.4}, "retraction steps need 0 < min_step <= step <= max_step"),
        ({"max_iterations": 0}, _COUNTS.format(0, 6, 3)),
        ({"max_restarts": -1}, _COUNTS.format(2000, -1, 3)),
        ({"trials_per_step": 0}, _COUNTS.format(2000, 6, 0)),
    ],
)
def test_bad_retraction_parameters_are_parameter_errors(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ParameterError) as err:
        RetractionParams(**kwargs)  # type: ignore[arg-type]
    assert str(err.value) == message


def test_the_smallest_allowed_retraction_parameters_are_accepted(world: World) -> None:
    # equal steps, one iteration, no restart, one trial a step, landing on the surface itself
    params = RetractionParams(
        min_step=0.5, step=0.5, max_step=0.5, max_iterations=1, max_restarts=0, trials_per_step=1, clearance=0.0
    )
    r = retract(world, [0.0, 0.0, math.pi / 2], params, np.random.default_rng(0))
    assert r.iterations == 1 and r.restarts == 0

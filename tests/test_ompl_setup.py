"""OMPL bound to a World: its metric, its checkers and its tube, against the separating-axis model.

The state space's distance is compared with the travel bound computed here
from the L's documented corners, and the validity checker and motion
validator with `tests.geometry_model` (which shares no code with `sim`), away
from the contact surface where the two may differ by a tolerance.
"""

from __future__ import annotations

import gc
import math
from collections.abc import Iterator

import numpy as np
import ompl.util as ou
import pytest

from planner import ompl_setup
from planner.ompl_setup import (
    PLANNER_LABELS,
    PLANNERS,
    OmplContext,
    in_tube,
    planner_class,
    quiet_ompl,
    reseed_ompl,
    seed_ompl,
)
from sim import ParameterError, World, load_scene
from tests import geometry_model as gm

#: Configurations nearer the contact surface than this [scene units] are not compared with the model.
MARGIN = 0.05


@pytest.fixture(params=["lhole", "lhole3d"])
def ctx(request: pytest.FixtureRequest) -> Iterator[OmplContext]:
    """A fresh context on the radius-5 hole, planar and spatial (one per test: its counts start at 0)."""
    world = World(load_scene(request.param, {"radius": 5.0}))
    with OmplContext(world) as c:
        yield c
    world.close()
    gc.collect()


def _configs(space: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """Random configurations about the wall, where both verdicts occur."""
    xy = np.column_stack([rng.uniform(-20.0, 20.0, n), rng.uniform(-12.0, 12.0, n)])
    if space == "se2":
        return np.column_stack([xy, rng.uniform(-math.pi, math.pi, n)])
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.column_stack([xy, rng.uniform(-12.0, 12.0, n), q])


def _radius(space: str) -> float:
    """The L's radius about its origin: in the plane (about z) or in space, from its documented corners."""
    if space == "se3":
        return gm.part_radius_3d()
    return max(float(np.linalg.norm(c)) for arm in gm.l_part(0.0, 0.0, 0.0) for c in arm)


def _travel(space: str, a: np.ndarray, b: np.ndarray) -> float:
    """Translation plus radius times the rotation angle between ``a`` and ``b``."""
    if space == "se2":
        turn = abs(math.remainder(float(b[2] - a[2]), 2.0 * math.pi))
        return math.dist(a[:2], b[:2]) + _radius(space) * turn
    dot = min(1.0, abs(float(np.dot(a[3:], b[3:]))))
    return math.dist(a[:3], b[:3]) + _radius(space) * 2.0 * math.acos(dot)


def _model_depths(space: str, configs: np.ndarray) -> np.ndarray:
    if space == "se2":
        return gm.penetrations_2d(configs, 5.0)
    return gm.penetrations_3d(configs, 5.0)


def test_ompls_distance_is_the_parts_travel_bound(ctx: OmplContext) -> None:
    rng = np.random.default_rng(3)
    qs = _configs(ctx.space_name, 40, rng)
    for a, b in zip(qs[:-1], qs[1:]):
        d = ctx.si.distance(ctx.to_state(a), ctx.to_state(b))
        assert d == pytest.approx(_travel(ctx.space_name, a, b), rel=1e-9, abs=1e-9)


def test_a_state_holds_the_configuration_it_was_given(ctx: OmplContext) -> None:
    rng = np.random.default_rng(4)
    a, b = _configs(ctx.space_name, 2, rng)
    s = ctx.to_state(a)
    assert np.allclose(ctx.to_config(s), a, atol=1e-12)
    assert ctx.to_state(b, s) is s and np.allclose(ctx.to_config(s), b, atol=1e-12)  # overwritten in place
    path = ctx.make_path([a, b, a])
    assert np.allclose(np.asarray(ctx.path_configs(path)), [a, b, a], atol=1e-12)


def test_the_validity_checker_agrees_with_the_model_and_counts_its_states(ctx: OmplContext) -> None:
    rng = np.random.default_rng(5)
    qs = _configs(ctx.space_name, 300, rng)
    depth = _model_depths(ctx.space_name, qs)
    far = np.abs(depth) > MARGIN
    assert ctx.states_checked == 0  # a fresh context
    verdicts = np.array([ctx.si.isValid(ctx.to_state(q)) for q in qs[far]])
    assert ctx.states_checked == int(far.sum())
    assert 0 < verdicts.sum() < len(verdicts)  # both verdicts occur
    assert (verdicts == (depth[far] < 0)).all()


def test_the_motion_validator_agrees_with_the_model_and_counts_its_motions(ctx: OmplContext) -> None:
    rng = np.random.default_rng(6)
    # motions between free configurations: whether one is valid is decided between its ends
    free = [q for q in _configs(ctx.space_name, 200, rng) if _model_depths(ctx.space_name, q[None])[0] < -MARGIN]
    valid = invalid = 0
    assert ctx.validator.motions == 0  # a fresh context
    for a, b in list(zip(free[:-1:2], free[1::2]))[:12]:
        b = a + (0.3 if len(a) == 3 else 1.0) * (b - a)  # shorter in the plane, so both verdicts occur
        if ctx.space_name == "se3":
            b[3:] /= np.linalg.norm(b[3:])
        worst = gm.path_penetration([list(a), list(b)], 5.0, step=2 * MARGIN)  # within MARGIN of the worst
        if abs(worst) <= MARGIN or _model_depths(ctx.space_name, b[None])[0] > -MARGIN:
            continue
        m0 = ctx.validator.motions
        ok = ctx.si.checkMotion(ctx.to_state(a), ctx.to_state(b))
        assert ctx.validator.motions == m0 + 1
        assert ok == (worst < 0), (a, b, worst)
        valid, invalid = valid + ok, invalid + (not ok)
    assert valid > 0 and invalid > 0, (valid, invalid)


def test_a_tube_bounds_the_search_to_its_box_and_its_radius_until_it_is_lifted(ctx: OmplContext) -> None:
    k = 2 if ctx.space_name == "se2" else 3
    rest = [0.0] if k == 2 else [0.0, 0.0, 0.0, 1.0]
    centres = np.array([[-40.0, 0.0, 1.0][:k], [-30.0, 1.0, 1.0][:k]])
    ctx.set_tube(centres, 8.0)
    try:
        b = ctx.space.getBounds()
        low = [-45.0, -8.0, -7.0][:k]  # x clipped by the scene's bounds (-45)
        high = [-22.0, 9.0, 9.0][:k]
        assert list(b.low) == pytest.approx(low) and list(b.high) == pytest.approx(high)
        inside = np.array([-30.0, 1.0 - 8.0, 1.0][:k] + rest)  # free, on the tube's edge
        outside = np.array([-30.0, 1.0 - 8.01, 1.0][:k] + rest)  # free, just beyond it
        assert _model_depths(ctx.space_name, np.vstack([inside, outside])).max() < 0
        assert ctx.si.isValid(ctx.to_state(inside)) and not ctx.si.isValid(ctx.to_state(outside))
        # a motion is refused where it ends outside the tube, even from inside it
        start = np.array([-30.0, 1.0, 1.0][:k] + rest)
        assert ctx.si.checkMotion(ctx.to_state(start), ctx.to_state(inside))
        assert not ctx.si.checkMotion(ctx.to_state(start), ctx.to_state(outside))
    finally:
        ctx.set_tube(None)
    b = ctx.space.getBounds()
    assert list(b.low) == list(ctx.world.scene.bounds_low) and list(b.high) == list(ctx.world.scene.bounds_high)
    assert ctx.si.isValid(ctx.to_state(outside)) and ctx.si.checkMotion(ctx.to_state(start), ctx.to_state(outside))


def test_ompl_is_seeded_once_per_process_with_a_seed_it_takes(monkeypatch: pytest.MonkeyPatch) -> None:
    taken: list[int] = []
    monkeypatch.setattr(ou.RNG, "setSeed", taken.append)
    for seeds, first in (([None, 5, 6], 5), ([0], 1), ([2**31], 1), ([2**31 + 5, 7], 5)):
        monkeypatch.setattr(ompl_setup, "_seeded", [])  # a fresh process
        taken.clear()
        for s in seeds:
            seed_ompl(s)
        # None seeds nothing; OMPL takes seeds in [1, 2^31); later calls are skipped
        assert taken == [first] and ompl_setup._seeded == [next(s for s in seeds if s is not None)]


def test_reseeding_ompl_restarts_the_rngs_it_makes_next_whatever_was_drawn_before() -> None:
    def draws(seed: int) -> list[float]:
        reseed_ompl(seed)
        return [ou.RNG().uniform01() for _ in range(3)]  # three RNGs made after it: their first numbers

    quiet_ompl()
    first = draws(7)
    [ou.RNG().uniform01() for _ in range(5)]  # the process moves OMPL's seed generator on
    assert draws(7) == first and draws(2**31 + 7) == first  # (OMPL's range is [1, 2^31))
    assert draws(8) != first
    assert ou.getLogLevel() == ou.LOG_WARN  # its error line hidden, the log level as it was


def test_in_tube_is_within_the_radius_of_some_centre_inclusive() -> None:
    centres = np.array([[0.0, 0.0], [10.0, 0.0]])
    assert in_tube(None, (1e9, 1e9))
    assert in_tube((centres, 3.0), (10.0, 3.0)) and in_tube((centres, 3.0), (0.0, -3.0))
    assert not in_tube((centres, 3.0), (5.0, 0.0)) and not in_tube((centres, 3.0), (10.0, 3.001))


def test_planners_are_named_in_any_case_and_an_unknown_name_lists_the_valid_ones(ctx: OmplContext) -> None:
    assert planner_class("RRTConnect") is PLANNERS["rrtconnect"] and set(PLANNER_LABELS) == set(PLANNERS)
    with pytest.raises(ParameterError) as err:
        planner_class("astar")
    assert str(err.value) == f"unknown planner 'astar'; valid: {', '.join(PLANNERS)}"
    ranged = ctx.make_planner("rrtconnect", range_=2.5)
    assert type(ranged) is PLANNERS["rrtconnect"] and ranged.getRange() == 2.5
    assert ctx.make_planner("rrtconnect").getRange() != 2.5
    assert type(ctx.make_planner("PRM")) is PLANNERS["prm"]  # no range to set


def test_ompl_logs_warnings_only_unless_verbose() -> None:
    try:
        quiet_ompl(verbose=True)
        assert ou.getLogLevel() == ou.LOG_INFO
        quiet_ompl()
        assert ou.getLogLevel() == ou.LOG_WARN
    finally:
        quiet_ompl()


def test_a_closed_context_holds_no_ompl_object() -> None:
    with World(load_scene("lhole", {"radius": 5.0})) as world:
        with OmplContext(world) as c:
            assert c.si is not None
        for attr in ("validator", "setup", "si", "space", "_full_bounds"):
            assert not hasattr(c, attr), attr
        c.close()  # twice: nothing left to drop
    gc.collect()

"""Configuration conventions: pose round-trips and the displacement bound (property tests)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from sim.space import (
    config_to_pose,
    displacement_bound,
    displacement_bounds,
    interpolate,
    interpolate_many,
    normalize_config,
    pose_to_config,
    transform_points,
    wrap_angle,
    wrap_angles,
)

coord = st.floats(-40, 40, allow_nan=False)
angle = st.floats(-10, 10, allow_nan=False)
quat = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(lambda v: sum(x * x for x in v) > 0.01)


@given(st.lists(angle, min_size=1, max_size=8))
def test_angles_wrap_into_minus_pi_to_pi_one_turn_apart_at_most(angles: list[float]) -> None:
    wrapped = wrap_angles(angles)
    assert np.all((wrapped >= -math.pi) & (wrapped < math.pi))
    turns = (np.asarray(angles) - wrapped) / (2.0 * math.pi)  # a whole number of turns was taken off
    assert np.allclose(turns, np.round(turns), atol=1e-9)
    assert wrapped.tolist() == [wrap_angle(a) for a in angles]


@given(coord, coord, angle)
def test_se2_pose_round_trip(x: float, y: float, yaw: float) -> None:
    q = normalize_config("se2", [x, y, yaw])
    back = pose_to_config("se2", *config_to_pose("se2", q))
    assert np.allclose(back, q, atol=1e-9)


@given(coord, coord, coord, quat)
def test_se3_pose_round_trip(x: float, y: float, z: float, qv: tuple[float, float, float, float]) -> None:
    q = normalize_config("se3", [x, y, z, *qv])
    back = pose_to_config("se3", *config_to_pose("se3", q))
    assert np.allclose(back, q, atol=1e-9)


@given(coord, coord, angle, coord, coord, angle, st.floats(0, 1))
def test_no_point_moves_more_than_the_bound(
    x0: float, y0: float, a0: float, x1: float, y1: float, a1: float, t: float
) -> None:
    radius = 17.3
    qa, qb = [x0, y0, a0], [x1, y1, a1]
    corner = np.array([[13.5, 10.75, 0.0]])
    mid = interpolate("se2", qa, qb, t)
    moved = np.linalg.norm(transform_points("se2", mid, corner) - transform_points("se2", qa, corner))
    assert moved <= displacement_bound("se2", qa, qb, radius) * t + 1e-6 + 1e-9 * radius


def test_interpolation_takes_the_short_way_round() -> None:
    mid = interpolate("se2", [0, 0, math.pi - 0.1], [0, 0, -math.pi + 0.1], 0.5)
    assert abs(abs(mid[2]) - math.pi) < 1e-9


def _configs(space: str, rng: np.random.Generator, n: int) -> np.ndarray:
    dim = 3 if space == "se2" else 7
    return np.array([normalize_config(space, rng.normal(scale=4.0, size=dim)) for _ in range(n)])


def test_batch_interpolation_is_the_one_by_one_interpolation() -> None:
    rng = np.random.default_rng(5)
    for space in ("se2", "se3"):
        a, b = _configs(space, rng, 300), _configs(space, rng, 300)
        if space == "se3":  # nearly the same rotation (the linear branch), and the same one negated
            b[:50, 3:] = a[:50, 3:] + 1e-4 * rng.normal(size=(50, 4))
            b[50:60, 3:] = -a[50:60, 3:]
        t = rng.uniform(0.0, 1.0, 300)
        t[:3], t[3:6] = 0.0, 1.0
        one = np.array([interpolate(space, qa, qb, x) for qa, qb, x in zip(a, b, t)])
        assert np.allclose(interpolate_many(space, a, b, t), one, atol=1e-12)
        bound = [displacement_bound(space, qa, qb, 3.7) for qa, qb in zip(a, b)]
        assert np.allclose(displacement_bounds(space, a, b, 3.7), bound, atol=1e-9)
    assert interpolate_many("se3", np.zeros((0, 7)), np.zeros((0, 7)), np.zeros(0)).shape == (0, 7)

"""Rough paths of a careless hand, for measuring how faithful a plan stays to its user.

The virtual user's takes are tidy: a planned route and a small drift. A
person's hand is sloppier. These variants start from a take and change it
the way a person would, deterministically per seed:

- `sloppy_hand`: a slow, large wander of position and heading, tapered to
  nothing at both ends (the start and goal stay where they were).
- `wrong_side`: the crossing pushed sideways into one wall: the user squeezes
  along the wrong side of the opening, deep in the obstacle there.
- `narrowed`: the same take, for a scene whose opening is smaller than the
  one it was captured in (`sim.scenes` hole scenes): the user pushes through
  a hole the part does not fit.

Each returns new samples whose ``penetration`` is measured in ``world``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sim import World
from sim.recording import Sample
from sim.space import axis_angle_quaternion, quat_multiply


def _remeasured(world: World, configs: np.ndarray, times: Sequence[float]) -> list[Sample]:
    """Samples at ``configs`` (normalised, inside the scene's bounds), their penetration measured in ``world``."""
    scene = world.scene
    k = len(scene.bounds_low)
    out: list[Sample] = []
    for q, t in zip(configs, times):
        q = np.array(q, dtype=np.float64)
        q[:k] = np.clip(q[:k], scene.bounds_low, scene.bounds_high)
        q = world.normalize(q)
        out.append(Sample(t=float(t), q=tuple(float(v) for v in q), penetration=world.penetration(q)))
    return out


def _taper(n: int, ramp: int) -> np.ndarray:
    """Weights 0 at both ends rising to 1 over ``ramp`` samples."""
    i = np.arange(n, dtype=np.float64)
    return np.clip(np.minimum(i, n - 1 - i) / max(1, ramp), 0.0, 1.0)


def _turn(world: World, q: np.ndarray, angle: float, axis: np.ndarray) -> np.ndarray:
    """``q`` turned by ``angle`` [rad] about ``axis`` (the heading for se2)."""
    q = q.copy()
    if world.space == "se2":
        q[2] += angle
    else:
        q[3:] = quat_multiply(axis_angle_quaternion(axis, angle), q[3:])
    return q


def sloppy_hand(
    world: World,
    samples: Sequence[Sample],
    seed: int,
    *,
    amplitude: float = 2.0,
    turn: float = 0.25,
    ramp: float = 0.1,
) -> list[Sample]:
    """``samples`` with a slow wander of up to ``amplitude`` [scene units] and ``turn`` [rad].

    Two to four slow sine waves per coordinate over the take, random phases,
    tapered over the first and last ``ramp`` of the samples (a tenth by default)
    so the start and goal stay put.
    """
    rng = np.random.default_rng(seed)
    q = np.array([s.q for s in samples], dtype=np.float64)
    n = len(q)
    k = len(world.scene.bounds_low)
    u = np.linspace(0.0, 1.0, n)
    w = _taper(n, int(ramp * n))
    out = q.copy()
    for c in range(k + 1):
        waves = sum(
            rng.uniform(0.4, 1.0) * np.sin(2 * math.pi * rng.uniform(1.0, 3.0) * u + rng.uniform(0, 2 * math.pi))
            for _ in range(2)
        )
        wave = waves / 2.0 * w
        if c < k:
            out[:, c] += amplitude * wave
        else:
            axis = np.array([0.0, 0.0, 1.0])
            out = np.array([_turn(world, out[i], turn * float(wave[i]), axis) for i in range(n)])
    return _remeasured(world, out, [s.t for s in samples])


def wrong_side(world: World, samples: Sequence[Sample], *, shift: float = 2.5, axis: int = 1) -> list[Sample]:
    """``samples`` with the stretch near the obstacles moved ``shift`` [scene units] along coordinate ``axis``.

    The stretch is where the captured part was within 3 units of an
    obstacle; the shift ramps in and out over a quarter of that stretch.
    """
    q = np.array([s.q for s in samples], dtype=np.float64)
    near = np.array([world.signed_distance(x, 3.0) < 3.0 for x in q])
    out = q.copy()
    if near.any():
        idx = np.flatnonzero(near)
        lo, hi = int(idx[0]), int(idx[-1])
        w = np.zeros(len(q))
        w[lo : hi + 1] = _taper(hi - lo + 1, max(1, (hi - lo) // 4))
        out[:, axis] += shift * w
    return _remeasured(world, out, [s.t for s in samples])


def narrowed(world: World, samples: Sequence[Sample]) -> list[Sample]:
    """``samples`` re-measured in ``world`` (a scene whose opening is smaller than the take's)."""
    return _remeasured(world, np.array([s.q for s in samples], dtype=np.float64), [s.t for s in samples])

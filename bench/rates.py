"""Collision-query rates: bare PyBullet against `World.is_valid`, and a run's own queries replayed.

The reference the benchmark's check rates are read against: the same
placement and closest-point queries PyBullet answers for `World`, without
anything around them.
"""

from __future__ import annotations

import math
import multiprocessing
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from sim import SceneSpec, World, load_scene
from sim.world import Query


@dataclass(frozen=True)
class CheckRate:
    """Raw collision-query rate in one scene, measured in a process of its own.

    Attributes:
        radius: Hole half-width of the scene measured [scene units].
        raw_per_s: ``resetBasePositionAndOrientation`` + ``getClosestPoints`` per obstacle, per second,
            at configurations uniform over the bounds (mostly free space: the broad phase culls them).
        world_per_s: `World.is_valid` calls per second at the same configurations.
        samples: Configurations queried.
        raw_near_per_s: The raw rate at configurations within one part radius of the obstacles'
            x range (where the pipeline works: contacts, deep overlaps); NaN if not measured.
        world_near_per_s: `World.is_valid` at those near configurations; NaN if not measured.
    """

    radius: float
    raw_per_s: float
    world_per_s: float
    samples: int
    raw_near_per_s: float = math.nan
    world_near_per_s: float = math.nan


#: At most this many of a run's queries are replayed for `BenchRow.raw_same_per_s`.
REPLAY_QUERIES = 20000


def replay_rate(world: World, queries: Sequence[Query]) -> float:
    """Bare PyBullet queries per second on ``queries`` (a `World.query_log`), NaN if there are none.

    Each query is what `World` asks PyBullet for one check: place the part,
    then closest points to every obstacle within the query's cap. At most
    `REPLAY_QUERIES` of them are replayed, evenly spread over the run.
    """
    if not queries:
        return math.nan
    return bare_rate(world, queries[:: max(1, math.ceil(len(queries) / REPLAY_QUERIES))])


def bare_rate(world: World, queries: Sequence[Query]) -> float:
    """Queries per second of bare PyBullet: place the part, closest points to every obstacle within the cap."""
    import pybullet as p

    cid, part, obstacles = world.client, world.part, world.obstacle_ids
    t0 = time.perf_counter()
    for pos, orn, cap in queries:
        p.resetBasePositionAndOrientation(part, pos, orn, physicsClientId=cid)
        for body in obstacles:
            p.getClosestPoints(part, body, cap, physicsClientId=cid)
    return len(queries) / (time.perf_counter() - t0)


def measure_check_rate(scene: str, scene_params: tuple[tuple[str, float], ...], samples: int = 20000) -> CheckRate:
    """The raw PyBullet query rate and `World.is_valid`'s rate, in free space and near the obstacles."""
    spec = load_scene(scene, dict(scene_params))
    rng = np.random.default_rng(0)
    low = np.asarray(spec.bounds_low, dtype=np.float64)
    high = np.asarray(spec.bounds_high, dtype=np.float64)
    with World(spec) as world:
        raw, wrapped = _rates(world, list(_random_configs(rng, spec, low, high, samples)))
        # near: the part origin within one part radius, along x, of the obstacles' middle
        # (lhole's wall at x = 0); the whole bounds if that misses them
        corners = np.concatenate([s.corners() for ob in spec.obstacles for s in ob.shapes])
        middle = float(corners[:, 0].min() + corners[:, 0].max()) / 2.0
        near_low, near_high = low.copy(), high.copy()
        near_low[0] = max(low[0], middle - world.part_radius)
        near_high[0] = min(high[0], middle + world.part_radius)
        if near_low[0] >= near_high[0]:
            near_low, near_high = low.copy(), high.copy()
        raw_near, wrapped_near = _rates(world, list(_random_configs(rng, spec, near_low, near_high, samples)))
    radius = float(dict(scene_params).get("radius", math.nan))
    return CheckRate(radius, raw, wrapped, samples, raw_near, wrapped_near)


def _rates(world: World, configs: Sequence[np.ndarray]) -> tuple[float, float]:
    """(raw PyBullet queries per second, `World.is_valid` calls per second) over ``configs``."""

    from sim.space import config_to_pose

    qs = [world.normalize(q) for q in configs]
    raw = bare_rate(world, [(*config_to_pose(world.space, q), 0.0) for q in qs])
    t0 = time.perf_counter()
    for q in qs:
        world.is_valid(q)
    return raw, len(qs) / (time.perf_counter() - t0)


def _random_configs(
    rng: np.random.Generator, spec: SceneSpec, low: np.ndarray, high: np.ndarray, n: int
) -> Iterable[np.ndarray]:
    for _ in range(n):
        pos = rng.uniform(low, high)
        if spec.space == "se2":
            yield np.array([pos[0], pos[1], rng.uniform(-math.pi, math.pi)])
        else:
            quat = rng.normal(size=4)
            yield np.concatenate([pos, quat / np.linalg.norm(quat)])


def measure_check_rate_in_process(
    scene: str, scene_params: tuple[tuple[str, float], ...], initializer: Callable[[], None] | None = None
) -> CheckRate:
    """`measure_check_rate` in a spawned process of its own (like every task)."""
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=initializer) as ex:
        return ex.submit(measure_check_rate, scene, scene_params).result()

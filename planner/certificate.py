"""An independent certificate: every reported path re-checked by a second collision engine on the original geometry.

PyBullet plans and verifies against convex pieces (compounds of at most 16
children, decompositions of concave meshes). A certificate re-checks the
final path with `coal <https://github.com/coal-library/coal>`_ (the
maintained successor of HPP-FCL) against the scene's geometry as it was
given (`ObstacleSpec.original_shapes`, `PartSpec.original_shapes`): boxes as
``coal.Box``, meshes as ``coal.BVHModelOBBRSS`` of their own triangles, never
the convex pieces. A piece PyBullet lost, or volume a decomposition missed,
shows up here.

Sampling: every path vertex, and between two vertices enough evenly spaced
configurations that the part moves at most the scene's ``resolution``
[scene units] from one to the next in the displacement-bound metric
(`sim.space.displacement_bound`; the radius covers the pieces and the
original shapes).

A sample is valid when no pair of a part shape and an obstacle shape is
deeper than the scene's `SceneSpec.verified_depth` (tolerance + resolution
/ 2): the bound PyBullet's dense check guarantees between its own checks,
which the certificate's samples fall between. Each sample is asked of the
scene's `sim.coal_scene.CoalScene` (how box pairs and mesh pairs are
judged, and what ``min_distance`` is for a mesh pair, is told there). A
surface test cannot see a part entirely inside a closed mesh at a sample,
but a dense path from a collision-free start (the scene's start is checked
when it loads) cannot get inside without a sample whose surfaces cross more
than the tolerance unless a wall is thinner than the resolution.

``min_distance`` [scene units] is the smallest signed distance found, capped
at `sim.coal_scene.CAP`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.coal_scene import Violation, coal_scene
from sim.space import ConfigLike, displacement_bound, interpolate
from sim.spec import SceneSpec

#: The certificate's engine, as the report names it.
ENGINE = "coal"


@dataclass(frozen=True)
class Certificate:
    """A path re-checked by a second collision engine on the original geometry.

    Attributes:
        valid: True when no sample is deeper than the scene's `verified_depth` in any obstacle.
        min_distance: Smallest signed distance found [scene units], capped at
            `sim.coal_scene.CAP` (see `sim.coal_scene` for mesh pairs); NaN for an empty path.
        samples: Configurations checked.
        seconds: Wall-clock time of the check [s] (geometry built once per scene).
        where: The first sample in collision, or None.
        engine: ``"coal"``.
    """

    valid: bool
    min_distance: float
    samples: int
    seconds: float = 0.0
    where: Violation | None = None
    engine: str = ENGINE

    def to_dict(self) -> dict[str, Any]:
        """The report's ``certificate`` block: engine, valid, min_distance, samples, seconds (+ where if invalid)."""
        d: dict[str, Any] = {
            "engine": self.engine,
            "valid": self.valid,
            "min_distance": self.min_distance if math.isfinite(self.min_distance) else None,
            "samples": self.samples,
            "seconds": self.seconds,
        }
        if self.where is not None:
            w = self.where
            d["where"] = {
                "sample": w.sample,
                "segment": w.segment,
                "t": w.t,
                "q": list(w.q),
                "obstacle": w.obstacle,
                "depth": w.depth if math.isfinite(w.depth) else None,
                "point": list(w.point),
                "normal": list(w.normal),
            }
        return d


def sample_path(space: str, path: Sequence[ConfigLike], radius: float, resolution: float) -> list[tuple[int, float]]:
    """``(segment, t)`` of every sample: each vertex, and steps of at most ``resolution`` between.

    The step is measured by `displacement_bound` with ``radius``. The last
    vertex is ``(len(path) - 2, 1.0)``; a one-vertex path is ``[(0, 0.0)]``.
    """
    if len(path) == 1:
        return [(0, 0.0)]
    out: list[tuple[int, float]] = []
    for i in range(len(path) - 1):
        n = max(1, math.ceil(displacement_bound(space, path[i], path[i + 1], radius) / resolution))
        out.extend((i, j / n) for j in range(n))
    out.append((len(path) - 2, 1.0))
    return out


def certify(scene: SceneSpec, path: Sequence[ConfigLike]) -> Certificate:
    """Re-check ``path`` densely with coal on ``scene``'s original geometry (see the module doc).

    Args:
        scene: The scene the path was planned in.
        path: Configurations in the scene's space, piecewise straight.

    Returns:
        The certificate; it stops at the first sample in collision.
    """
    import coal  # noqa: F401 - the one-time import (seconds, once per process) is not the check's time

    t0 = time.perf_counter()
    if len(path) == 0:
        return Certificate(False, math.nan, 0, time.perf_counter() - t0)
    geo = coal_scene(scene)
    geo.new_path()
    best = math.inf
    samples = sample_path(scene.space, path, geo.radius, scene.resolution)
    lengths = [displacement_bound(scene.space, a, b, geo.radius) for a, b in zip(path[:-1], path[1:])]
    starts = np.concatenate([[0.0], np.cumsum(lengths)]) if lengths else np.zeros(1)
    for k, (i, t) in enumerate(samples):
        if t == 0.0:
            q: ConfigLike = path[i]
        elif t == 1.0:
            q = path[i + 1]
        else:
            q = interpolate(scene.space, path[i], path[i + 1], t)
        travel = float(starts[i]) + (t * lengths[i] if lengths else 0.0)
        d, bad = geo.check(q, scene.verified_depth, travel)
        best = min(best, d)
        if bad is not None:
            where = Violation(k, i, t, bad.q, bad.obstacle, bad.depth, bad.point, bad.normal)
            return Certificate(False, best, k + 1, time.perf_counter() - t0, where)
    return Certificate(True, best, len(samples), time.perf_counter() - t0)

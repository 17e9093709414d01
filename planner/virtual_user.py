"""The virtual user: finds a rough path as a person does with relaxed collisions.

Like a person, it never sees the real scene's exact geometry. It plans in a
loosened copy of the scene — for built-in hole scenes the hole widened (by
default by 1 unit), for any other scene the part scaled down (by default to
0.8) — then moves
along that path with a person's hand: uneven speed, slow drifting jitter, and
capture that is denser in contact (60 Hz) than in free space (10 Hz). In the
real scene the path sinks into the obstacles, so the pipeline does real work.
Deterministic for a given seed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from planner.baseline import plan_baseline
from sim import BoxShape, MeshShape, ParameterError, PartSpec, SceneSpec, World, load_scene
from sim.planar import planar_slice
from sim.recording import RecordingHeader, Sample
from sim.scenes import BUILTIN_SCENES
from sim.space import interpolate


@dataclass(frozen=True)
class VirtualUserParams:
    """How the virtual user loosens the scene and moves.

    Attributes:
        part_scale: Scenes without a hole parameter get the part scaled by this (<= 0.8).
        hole_margin: Built-in hole scenes get their radius widened by this [scene units] (>= 1).
        speed: Mean part-point speed [scene units / s].
        jitter: Amplitude of the hand's drift [scene units].
        free_rate: Capture rate in free space [Hz].
        contact_rate: Capture rate near obstacles [Hz].
        contact_margin: "Near" means a signed distance below this [scene units].
        plan_timeout: Time the user may take to find its way, over all loosenings [s].
        escalations: When stuck, loosen again this many times (hole margin
            doubled each time; the part scaled once more on the last).
    """

    part_scale: float = 0.8
    hole_margin: float = 1.0
    speed: float = 12.0
    jitter: float = 0.25
    free_rate: float = 10.0
    contact_rate: float = 60.0
    contact_margin: float = 1.0
    plan_timeout: float = 30.0
    escalations: int = 2

    def __post_init__(self) -> None:
        if not (0 < self.part_scale <= 0.8 and self.hole_margin >= 1.0):
            raise ParameterError(
                "the virtual user needs part_scale in (0, 0.8] and hole_margin >= 1 (a loosened scene)"
            )
        if not (self.speed > 0 and self.free_rate > 0 and self.contact_rate >= self.free_rate):
            raise ParameterError("virtual user speed and rates must be > 0, contact_rate >= free_rate")


@dataclass(frozen=True)
class VirtualUserPath:
    """A rough path captured by the virtual user.

    Attributes:
        header: Recording header.
        samples: The captured samples (penetration and force measured in the real scene).
        user_s: Wall-clock time the virtual user took to find its way [s].
        loosened: The loosened scene it planned in.
    """

    header: RecordingHeader
    samples: tuple[Sample, ...]
    user_s: float
    loosened: SceneSpec


def _scale_shape(shape: BoxShape | MeshShape, s: float) -> BoxShape | MeshShape:
    if isinstance(shape, BoxShape):
        h = shape.half_extents
        p = shape.position
        # keep 2D prisms tall: only the in-plane size matters there
        return BoxShape((h[0] * s, h[1] * s, h[2]), (p[0] * s, p[1] * s, p[2] * s), shape.orientation)
    verts = tuple((v[0] * s, v[1] * s, v[2] * s) for v in shape.vertices)
    pos = (shape.position[0] * s, shape.position[1] * s, shape.position[2] * s)
    return replace(shape, vertices=verts, position=pos)


def loosen(scene: SceneSpec, params: VirtualUserParams) -> SceneSpec:
    """The loosened copy of ``scene`` the virtual user plans in."""
    if scene.source == "builtin" and scene.name in BUILTIN_SCENES and "radius" in scene.params:
        wider = load_scene(scene.name, {**scene.params, "radius": scene.params["radius"] + params.hole_margin})
        return replace(wider, name=f"{scene.name}-loosened")
    part = PartSpec(
        scene.part.name, tuple(_scale_shape(s, params.part_scale) for s in scene.part.shapes), scene.part.color
    )
    return replace(scene, part=part, name=f"{scene.name}-loosened")


def _jitter_signal(rng: np.random.Generator, dims: int, amplitude: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    freqs = rng.uniform(0.15, 0.8, size=(3, dims))  # slow hand drift [Hz]
    phases = rng.uniform(0, 2 * math.pi, size=(3, dims))
    amps = amplitude * rng.uniform(0.3, 1.0, size=(3, dims)) / 3.0
    return freqs, phases, amps


def capture(
    scene: SceneSpec,
    *,
    seed: int | None = None,
    params: VirtualUserParams | None = None,
    device: str = "virtual_user",
) -> VirtualUserPath:
    """Find a rough path in a loosened copy of ``scene`` and capture it with a person's hand.

    Raises:
        PassageError: when even the loosened scene has no path within the time limit.
    """
    params = params or VirtualUserParams()
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    # like a person who relaxes more when stuck: widen the loosening until a way is found
    plan = None
    lifted: list[np.ndarray] = []
    for attempt in range(params.escalations + 1):
        f = 2.0**attempt
        tried = replace(
            params, hole_margin=params.hole_margin * f, part_scale=params.part_scale ** (1 if attempt < 2 else 2)
        )
        loose = loosen(scene, tried)
        budget = params.plan_timeout / (params.escalations + 1)
        # like a person, first keep an SE(3) part flat and turn it about the vertical only
        flat = planar_slice(loose)
        if flat is not None:
            with World(flat.scene) as fw:
                plan = plan_baseline(fw, timeout=budget / 2, seed=seed, simplify_time=0.5)
            if plan.success:
                lifted = [flat.lift(q) for q in plan.path]
                break
        with World(loose) as lw:
            plan = plan_baseline(lw, timeout=budget, seed=seed, simplify_time=0.5)
        if plan.success:
            lifted = [np.asarray(q) for q in plan.path]
            break
    user_s = time.perf_counter() - t0
    if plan is None or not plan.success:
        raise ParameterError(
            f"the virtual user found no way through {scene.name} even loosened within {params.plan_timeout:g} s"
        )
    route = lifted
    samples: list[Sample] = []
    with World(scene) as world:
        k = len(scene.bounds_low)
        dims = len(route[0])
        freqs, phases, amps = _jitter_signal(rng, k + (1 if scene.space == "se2" else 3), params.jitter)
        lengths = [world.distance_bound(a, b) for a, b in zip(route[:-1], route[1:])]
        total = float(sum(lengths))
        t, s_done = 0.0, 0.0
        seg, seg_s = 0, 0.0
        max_pen = 0.0
        while True:
            # where along the route is the hand now
            while seg < len(lengths) and seg_s > lengths[seg]:
                seg_s -= lengths[seg]
                seg += 1
            end = seg >= len(lengths)
            q = (
                route[-1].copy()
                if end
                else interpolate(scene.space, route[seg], route[seg + 1], seg_s / max(lengths[seg], 1e-12))
            )
            if not end and s_done > 0:
                taper = min(1.0, s_done / 3.0, (total - s_done) / 3.0)
                wave = (amps * np.sin(2 * math.pi * freqs * t + phases)).sum(axis=0) * taper
                q = q.copy()
                q[:k] += wave[:k]
                if scene.space == "se2":
                    q[2] += wave[k] / max(world.part_radius, 1.0)
                else:
                    from sim.space import axis_angle_quaternion, quat_multiply

                    rot = wave[k:] / max(world.part_radius, 1.0)
                    q[3:] = quat_multiply(axis_angle_quaternion(rot, float(np.linalg.norm(rot))), q[3:])
                q[:k] = np.clip(q[:k], scene.bounds_low, scene.bounds_high)
            q = world.normalize(q)
            d = world.signed_distance(q)
            pen = max(0.0, -d)
            max_pen = max(max_pen, pen)
            samples.append(Sample(t=round(t, 6), q=tuple(float(v) for v in q[:dims]), penetration=pen))
            if end:
                break
            rate = params.contact_rate if d < params.contact_margin else params.free_rate
            dt = 1.0 / rate
            speed = params.speed * (0.6 + 0.8 * rng.random())  # uneven hand speed
            t += dt
            seg_s += speed * dt
            s_done += speed * dt
    header = RecordingHeader(
        scene=scene.describe(), space=scene.space, device=device, max_penetration=round(max_pen + 1e-6, 6)
    )
    return VirtualUserPath(header=header, samples=tuple(samples), user_s=user_s, loosened=loose)

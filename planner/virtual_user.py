"""The virtual user: finds a rough path as a person does with relaxed collisions.

Like a person, it never sees the real scene's exact geometry. It plans in a
loosened copy of the scene — for built-in hole scenes the hole widened (by
default by 1 unit), for any other scene (scene files, OMPL.app problems) the
part shrunk: every convex piece eroded by a margin, the smallest of
`VirtualUserParams.part_margins` whose plan is found within a short probe —
then moves along that path, at full size, with a person's hand: uneven speed, slow drifting jitter, and
capture that is denser in contact (60 Hz) than in free space (10 Hz). In the
real scene the path sinks into the obstacles, so the pipeline does real work.
Deterministic for a given seed, whatever ran before it in the process and
however loaded the machine: a capture restarts OMPL's seed generator at its
seed, and every search is counted in collision checks, not in time.

Why erosion and not a scale: scaling a part about its origin moves its far
ends by ``(1 - s)`` times its length, so a long part played back at full size
sinks deeper than the teleop proxy allows (lhole3d's L at 0.64: 4.2 deep, the
limit being 2.02). An eroded part touching an obstacle overlaps the full part
by about the margin wherever it is, so the margin is set in units of the
scene's penetration budget (0.9 x half its thinnest child, as the proxy's).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from planner.baseline import plan_baseline
from planner.budget import REFERENCE_PIECES, check_cost
from planner.ompl_setup import reseed_ompl
from planner.report import PlanReport
from sim import BoxShape, MeshShape, ParameterError, PartSpec, SceneSpec, World, load_scene
from sim.mesh import erode_convex, inradius_bound
from sim.planar import PlanarSlice, planar_slice, plane_slice
from sim.recording import RecordingHeader, Sample
from sim.scenes import BUILTIN_SCENES
from sim.space import POSITION_DIM, axis_angle_quaternion, interpolate, quat_multiply
from sim.spec import penetration_limit

#: The device a knowledge-free virtual user's recordings name.
DEVICE = "virtual_user"


class NoRoughPathError(ParameterError):
    """The virtual user found no way even through its loosened scene: a planning failure, not bad input."""


@dataclass(frozen=True)
class VirtualUserParams:
    """How the virtual user loosens the scene and moves.

    Attributes:
        part_margins: Scenes without a hole parameter get every convex piece of the part
            eroded by one of these fractions of `sim.spec.penetration_limit` (ascending; each in (0, 1)).
        hole_margin: Built-in hole scenes get their radius widened by this [scene units] (>= 1).
        speed: Mean part-point speed [scene units / s].
        jitter: Amplitude of the hand's drift [scene units].
        free_rate: Capture rate in free space [Hz].
        contact_rate: Capture rate near obstacles [Hz].
        contact_margin: "Near" means a signed distance below this [scene units].
        plan_timeout: Time the user may take to find its way, over all loosenings [s], counted
            in collision checks at `CHECKS_PER_S`, each weighed by the part's pieces (`check_cost`), so
            a loaded machine gives the same way, later: every search of the capture (slices and corridor
            too) spends from this `Purse`.
        probe_timeout: Time for each of `part_margins` but the last, which gets the rest [s], counted so too.
        escalations: Built-in hole scenes: when stuck, widen again this many times (by half the
            margin more each time).
    """

    part_margins: tuple[float, ...] = (0.3, 0.5, 0.7)
    hole_margin: float = 1.0
    speed: float = 12.0
    jitter: float = 0.25
    free_rate: float = 10.0
    contact_rate: float = 60.0
    contact_margin: float = 1.0
    plan_timeout: float = 30.0
    probe_timeout: float = 3.0
    escalations: int = 2

    def __post_init__(self) -> None:
        margins = self.part_margins
        if not (margins and all(0 < m < 1 for m in margins) and list(margins) == sorted(margins)):
            raise ParameterError(f"the virtual user needs part_margins ascending in (0, 1), got {margins}")
        if not self.hole_margin >= 1.0:
            raise ParameterError(f"the virtual user needs hole_margin >= 1 (a loosened scene), got {self.hole_margin}")
        if not (self.plan_timeout > 0 and 0 < self.probe_timeout <= self.plan_timeout and self.escalations >= 0):
            raise ParameterError(
                "virtual user plan_timeout and probe_timeout must be > 0, probe <= plan, escalations >= 0"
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


#: An eroded piece keeps at least this fraction of its inradius (thin slivers are not erased).
KEEP_FRACTION = 0.2


def _erode_shape(
    shape: BoxShape | MeshShape, depth: float, space: str, keep: float = KEEP_FRACTION
) -> BoxShape | MeshShape:
    """``shape`` with every face moved ``depth`` inwards (less for pieces thinner than that).

    A piece keeps at least ``keep`` of its inradius.
    """
    if isinstance(shape, BoxShape):
        h = np.asarray(shape.half_extents, dtype=np.float64)
        k = POSITION_DIM[space]  # se2 prisms stay tall: only the in-plane size matters there
        d = min(depth, (1.0 - keep) * float(h[:k].min()))
        h[:k] -= d
        return BoxShape((float(h[0]), float(h[1]), float(h[2])), shape.position, shape.orientation)
    verts = np.asarray(shape.vertices, dtype=np.float64)
    d = min(depth, (1.0 - keep) * inradius_bound(verts))
    piece = erode_convex(verts, d)
    return replace(
        shape,
        vertices=tuple((float(x), float(y), float(z)) for x, y, z in piece.vertices),
        faces=tuple((int(a), int(b), int(c)) for a, b, c in piece.faces),
    )


def shrink_part(scene: SceneSpec, depth: float, keep: float = KEEP_FRACTION) -> SceneSpec:
    """``scene`` with its part's convex pieces eroded by ``depth`` [scene units] (the user's loosened part).

    Each piece keeps at least ``keep`` of its inradius.
    """
    if not depth > 0:
        raise ParameterError(f"a part is shrunk by a margin > 0, got {depth:g}")
    shapes = tuple(_erode_shape(s, depth, scene.space, keep) for s in scene.part.shapes)
    part = PartSpec(scene.part.name, shapes, scene.part.color)
    extra = {**scene.extra, "loosening": {"part_erosion": depth}}
    return replace(scene, part=part, name=f"{scene.name}-loosened", extra=extra)


def _has_hole(scene: SceneSpec) -> bool:
    return scene.source == "builtin" and scene.name in BUILTIN_SCENES and "radius" in scene.params


def loosen(scene: SceneSpec, params: VirtualUserParams, level: int = 0) -> SceneSpec:
    """The loosened copy of ``scene`` the virtual user plans in, ``level`` steps looser than the first.

    Built-in hole scenes: the hole widened by ``hole_margin * (1 + level / 2)``.
    Any other scene: the part eroded by ``part_margins[level]`` (the last one
    past the end) times `sim.spec.penetration_limit`.
    """
    if _has_hole(scene):
        margin = params.hole_margin * (1.0 + 0.5 * level)
        wider = load_scene(scene.name, {**scene.params, "radius": scene.params["radius"] + margin})
        return replace(
            wider, name=f"{scene.name}-loosened", extra={**wider.extra, "loosening": {"hole_margin": margin}}
        )
    fraction = params.part_margins[min(level, len(params.part_margins) - 1)]
    return shrink_part(scene, fraction * penetration_limit(scene))


def _attempts(scene: SceneSpec, params: VirtualUserParams) -> list[tuple[int, float]]:
    """(loosening level, time budget [s]) in the order the user tries them.

    Hole scenes: the first widening gets half the time (a person's first
    way is usually there: each step wider sinks the real part deeper), the
    others share the rest. Other scenes: the
    smallest margins first with a short probe each, so the part stays as
    large as a quick plan allows, then the largest with the rest of the time.
    """
    if _has_hole(scene):
        n = params.escalations
        if n == 0:
            return [(0, params.plan_timeout)]
        return [(0, params.plan_timeout / 2), *((k, params.plan_timeout / (2 * n)) for k in range(1, n + 1))]
    n = len(params.part_margins)
    probes = [(k, params.probe_timeout) for k in range(n - 1)]
    return [*probes, (n - 1, max(params.probe_timeout, params.plan_timeout - params.probe_timeout * (n - 1)))]


#: Quarter turns about x and y (and none): the slice planes the user tries and the ways it holds the part.
QUARTER_TURNS: tuple[tuple[float, float, float, float], ...] = (
    (0.0, 0.0, 0.0, 1.0),
    (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)),
    (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5)),
)
#: The horizontal slice's share of an attempt's time (the rest goes to six dimensions).
FIRST_SLICE_SHARE = 0.8
#: Time [s] for each slice but the first (the horizontal one, holding the part as at the start).
SLICE_PROBE_S = 0.75


def _slices(scene: SceneSpec) -> list[PlanarSlice]:
    """The planar slices a person would try, the horizontal one with the start orientation first."""
    first = planar_slice(scene)
    out = [first] if first is not None else []
    if scene.space != "se3":
        return out
    q_start = tuple(float(v) for v in np.asarray(scene.start[3:]) / np.linalg.norm(scene.start[3:]))
    for frame in QUARTER_TURNS:
        for turn in QUARTER_TURNS:
            if frame == QUARTER_TURNS[0] and turn == QUARTER_TURNS[0]:
                continue  # planar_slice's
            hold = quat_multiply(turn, q_start)
            cut = plane_slice(scene, frame, (float(hold[0]), float(hold[1]), float(hold[2]), float(hold[3])))
            if cut is not None:
                out.append(cut)
    return out


#: A corridor's half-width beyond the start-goal box, as a fraction of the part's radius.
CORRIDOR_PAD = 0.5
#: A corridor try's time, as a fraction of the attempt's budget (the slices then get the budget again).
CORRIDOR_SHARE = 1.0


def corridor(scene: SceneSpec, pad: float) -> SceneSpec:
    """``scene`` with the part's position bounded to the box around its start and goal, ``pad`` wider.

    Where the way runs straight at the goal (a hole between start and goal),
    a person heads for it and wiggles through, never searching the room.
    """
    k = len(scene.bounds_low)
    start, goal = np.asarray(scene.start[:k]), np.asarray(scene.goal[:k])
    low = np.maximum(scene.bounds_low, np.minimum(start, goal) - pad)
    high = np.minimum(scene.bounds_high, np.maximum(start, goal) + pad)
    return replace(scene, bounds_low=tuple(float(v) for v in low), bounds_high=tuple(float(v) for v in high))


#: The search rate a budget in seconds stands for [collision checks / s] of a part of at most
#: `REFERENCE_PIECES` convex pieces, about what a mesh scene's loosened world makes on a quiet machine. Each
#: of the user's searches ends after its share of seconds in checks at this rate, and its path's
#: simplification after `SIMPLIFY_S` so counted: no wall-clock limit stops either, so the same seed finds the
#: same way on a loaded machine as on a quiet one, later. (A wall-clock guard, four times the share, stopped
#: them before: at a load of 5-10 it tripped before the count, and the way depended on the load.) No guard is
#: needed against a hang: a search ends at its count, and a guard could not stop a PyBullet query that never
#: returned. A part of more pieces gets fewer checks for the same seconds (`check_cost`), since each of its
#: checks tests every piece. A user waits for the work: over a capture at most ``plan_timeout`` times this
#: many checks of a small part (450,000 by default, `Purse`), times what one costs in the scene.
CHECKS_PER_S = 15000
#: The simplifier's share of a search [s], in checks at `CHECKS_PER_S` (its rounds are bounded besides).
SIMPLIFY_S = 0.5


class OutOfChecksError(Exception):
    """The capture's purse is spent: no search is left to try."""


@dataclass
class Purse:
    """The work a capture has left for its searches, in piece checks (`check_cost` per collision check).

    Every search of one capture (each loosening, slice and corridor) is
    given its checks by `checks_for` and pays with `pay`, so that all of
    them together spend about the purse, whatever the scene's part. The
    counts stay whole numbers: a part of up to `REFERENCE_PIECES` gets
    exactly ``int(CHECKS_PER_S * seconds)`` checks for ``seconds``.

    Attributes:
        left: Piece checks left (a search may overrun it by its simplification and verification).
    """

    left: int

    @classmethod
    def of(cls, seconds: float) -> Purse:
        """A purse of ``seconds`` of search: `CHECKS_PER_S` checks a second of a part of `REFERENCE_PIECES`."""
        return cls(_piece_checks(seconds, REFERENCE_PIECES))

    def checks_for(self, seconds: float, cost: int) -> int:
        """The collision checks a search of ``seconds`` may make at ``cost`` piece checks each, the purse permitting.

        Raises:
            OutOfChecksError: when the purse holds less than one check.
        """
        if self.left < cost:
            raise OutOfChecksError
        return max(1, min(_piece_checks(seconds, REFERENCE_PIECES), self.left) // cost)

    def pay(self, checks: int, cost: int) -> None:
        """Take ``checks`` collision checks at ``cost`` piece checks each out of the purse."""
        self.left -= checks * cost


def _piece_checks(seconds: float, cost: int) -> int:
    """``seconds`` of search in piece checks: `CHECKS_PER_S` checks a second at ``cost`` piece checks each."""
    return int(CHECKS_PER_S * seconds) * cost


def _search(world: World, seconds: float, seed: int | None, purse: Purse) -> PlanReport:
    """One of the user's searches: ``seconds`` of budget, counted in collision checks (`CHECKS_PER_S`) only.

    Never more than ``purse`` holds, each check taking `check_cost` from it;
    an empty purse raises `OutOfChecksError`.
    """
    cost = check_cost(world.scene)
    budget = purse.checks_for(seconds, cost)
    checks0 = world.collision_checks
    report = plan_baseline(
        world,
        timeout=math.inf,
        max_checks=budget,
        seed=seed,
        simplify_time=math.inf,
        simplify_checks=max(1, _piece_checks(SIMPLIFY_S, REFERENCE_PIECES) // cost),
    )
    purse.pay(world.collision_checks - checks0, cost)
    return report


def _find_way(scene: SceneSpec, budget: float, seed: int | None, purse: Purse) -> list[np.ndarray] | None:
    """A path through ``scene`` within about ``budget`` seconds (more when slices are tried), or None.

    Like a person, the user first keeps an SE(3) part in a plane: flat and
    turning about the vertical. If that fails in an SE(3) scene file or
    OMPL.app problem, it heads straight for the goal: six dimensions, but the
    position bounded to the box around start and goal (`corridor`;
    Twistycool's hole lies on that line). Then it holds the part a quarter
    turn otherwise or slides it in an upright plane (a short try each); only
    then all six dimensions in the whole scene. With the corridor an attempt
    can take up to about twice ``budget``. Every search spends from ``purse``.
    """
    for k, cut in enumerate(_slices(scene)):
        if k == 1:
            route = _straight_at_it(scene, budget, seed, purse)
            if route is not None:
                return route
        with World(cut.scene) as fw:
            if not (fw.is_valid(cut.scene.start) and fw.is_valid(cut.scene.goal)):
                continue
            timeout = FIRST_SLICE_SHARE * budget if k == 0 else SLICE_PROBE_S
            plan = _search(fw, timeout, seed, purse)
        if plan.success:
            # turn the part to the held orientation at the start, and to the goal's at the end
            lifted = [cut.lift(q) for q in plan.path]
            return [np.asarray(scene.start), *lifted, np.asarray(scene.goal)]
    flat = scene.space == "se3"
    with World(scene) as lw:
        timeout = (1.0 - FIRST_SLICE_SHARE) * budget if flat else budget
        plan = _search(lw, timeout, seed, purse)
    return [np.asarray(q) for q in plan.path] if plan.success else None


def _straight_at_it(scene: SceneSpec, budget: float, seed: int | None, purse: Purse) -> list[np.ndarray] | None:
    """A way in the `corridor` to the goal (SE(3) scene files and OMPL.app problems only), or None."""
    if scene.space != "se3" or scene.source == "builtin":
        return None
    lane = corridor(scene, CORRIDOR_PAD * scene.part.radius(scene.space))
    with World(lane) as cw:
        plan = _search(cw, CORRIDOR_SHARE * budget, seed, purse)
    return [np.asarray(q) for q in plan.path] if plan.success else None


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
    device: str = DEVICE,
) -> VirtualUserPath:
    """Find a rough path in a loosened copy of ``scene`` and capture it with a person's hand.

    Args:
        scene: The scene (at full size; the user plans in a loosened copy).
        seed: Seed of the user's hand and of its searches: OMPL's seed
            generator is restarted at it (`planner.ompl_setup.reseed_ompl`),
            so the take does not depend on what ran before in the process
            (None: the hand unseeded, OMPL's stream as it is).
        params: How the user loosens the scene and moves.
        device: The recording header's device name.

    Raises:
        NoRoughPathError: when even the loosened scene has no path within the time limit.
    """
    params = params or VirtualUserParams()
    scene = scene.for_feel()  # a person's view: the pieces the proxy moves, whatever the planner checks
    rng = np.random.default_rng(seed)
    if seed is not None:
        # OMPL seeds every RNG it makes from one process-wide generator, and each plan restarts it
        # from a stream of its own: without this, a sweep's take of seed N depended on how far the
        # plans before it drew (on their budgets, and where a plan's time cap cut it, on the load)
        reseed_ompl(seed)
    t0 = time.perf_counter()
    # like a person who relaxes more when stuck: loosen until a way is found
    route: list[np.ndarray] | None = None
    loose = scene
    # all its searches together spend at most plan_timeout in checks (the slices and the corridor too)
    purse = Purse.of(params.plan_timeout)
    try:
        for level, budget in _attempts(scene, params):
            loose = loosen(scene, params, level)
            route = _find_way(loose, budget, seed, purse)
            if route is not None:
                break
    except OutOfChecksError:
        route = None
    user_s = time.perf_counter() - t0
    if route is None:
        raise NoRoughPathError(
            f"the virtual user found no way through {scene.name} even loosened within {params.plan_timeout:g} s"
        )
    header, samples = follow_route(scene, route, rng=rng, params=params, device=device)
    return VirtualUserPath(header=header, samples=samples, user_s=user_s, loosened=loose)


def follow_route(
    scene: SceneSpec,
    route: Sequence[np.ndarray],
    *,
    rng: np.random.Generator,
    params: VirtualUserParams,
    device: str = DEVICE,
) -> tuple[RecordingHeader, tuple[Sample, ...]]:
    """A person's hand along ``route`` at full size: uneven speed, slow drifting jitter, denser capture in contact.

    Args:
        scene: The scene (full size): each sample's penetration is measured in it.
        route: The configurations to pass through, start first, goal last (at least two).
        rng: The hand's random stream (its drift and speed).
        params: The hand's speed, jitter and capture rates.
        device: The recording header's device name.

    Returns:
        The recording header (its max penetration the deepest sample's) and the samples.
    """
    samples: list[Sample] = []
    with World(scene) as world:
        k = len(scene.bounds_low)
        dims = len(route[0])
        # the hand's drift stays well inside the scene's penetration budget
        jitter = min(params.jitter, 0.15 * penetration_limit(scene))
        freqs, phases, amps = _jitter_signal(rng, k + (1 if scene.space == "se2" else 3), jitter)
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
    return header, tuple(samples)

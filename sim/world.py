"""The World: one PyBullet client holding one scene, and every geometric query on it."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import TracebackType

import numpy as np
import pybullet as p

from sim.bsp import open_edges
from sim.errors import SceneError
from sim.inside import InsideGrid
from sim.mesh import TriMesh
from sim.shapes import body_links, concave_mesh, create_body
from sim.space import (
    ConfigLike,
    Vec,
    config_to_pose,
    displacement_bound,
    interpolate,
    normalize_config,
    rotate_points,
    wrap_angle,
)
from sim.spec import BoxShape, SceneSpec
from sim.surface_check import SurfaceCheck, needs_surface_check

#: How far [scene units] `signed_distance` looks by default before it caps the answer.
DEFAULT_QUERY_DISTANCE = 4.0
#: `signed_distance` asks PyBullet out to these fractions of its cap in turn, and stops at the first
#: that finds a point. PyBullet returns every pair of a part piece and an obstacle triangle within
#: the cap: on escape (256 pieces, a wall of 15,744 triangles) a 4.0 cap meant tens of thousands
#: of points and 89 ms a query, and past some ten thousand PyBullet answers wrong (a box 2.3 above
#: a face of 3,200 triangles read 0.0 among 95,322 points) or crashes.
#: No reach is 0 for a cap above it: asked with a reach of 0, PyBullet reads a touching pair -0.0 where
#: any reach above reads it -1.1e-15, and a seed on the wall counted as free.
CAP_LADDER = (1.0 / 256.0, 1.0 / 64.0, 1.0 / 16.0, 1.0 / 4.0, 1.0)
#: An obstacle kept as a triangle mesh of more faces than this is asked by the ladder; any other by
#: one query at the cap, as the ladder's empty reaches cost a query each (alpha-1.5: 1,117 pieces
#: over 1,008 triangles, at most 667 pairs within 4.0, and 2.7-3.7 times the time by the ladder).
LADDER_FACES = 4000
#: A query that returns more points than this is asked again nearer (by halving the gap to the
#: last reach that found none), at most `NARROWINGS` times.
MAX_POINTS = 4000
NARROWINGS = 16
#: How many answered poses `World` remembers (about 25 MB at most); the memory is emptied when full.
MEMO_SIZE = 1 << 16


#: How an obstacle is asked (`nearest_pair`): by the ladder, narrowing above `MAX_POINTS`; or at the cap at once.
LADDER = (CAP_LADDER, MAX_POINTS)
AT_ONCE: tuple[tuple[float, ...], float] = ((1.0,), math.inf)


def nearest_pair(
    client: int, part: int, body: int, cap: float, how: tuple[tuple[float, ...], float] = LADDER
) -> tuple | None:
    """The nearest closest-point pair of two bodies within ``cap``, asking PyBullet for few points; None if none.

    ``how`` is a ladder of reaches (fractions of the cap) and a count of
    points. The nearest pair lies within the first reach that finds any pair,
    since PyBullet returns every pair within a reach; a reach that finds more
    than the count is narrowed towards the last that found none, and the
    nearest pair is still among those it returns.
    """
    ladder, most = how
    empty = 0.0
    for step in ladder:
        reach = cap * step
        found = p.getClosestPoints(part, body, reach, physicsClientId=client)
        for _ in range(NARROWINGS):
            if len(found) <= most or reach <= empty:
                break
            mid = 0.5 * (empty + reach)
            nearer = p.getClosestPoints(part, body, mid, physicsClientId=client)
            if nearer:
                found, reach = nearer, mid
            else:
                empty = mid
        if found:
            return min(found, key=lambda pt: pt[8])
        empty = reach
        if reach >= cap:
            break
    return None


@dataclass(frozen=True)
class Contact:
    """One closest-point pair between the part and an obstacle.

    Attributes:
        obstacle: Name of the obstacle.
        point: Point on the obstacle's surface, world frame [scene units].
        part_point: Point on the part's surface, world frame [scene units].
        normal: Unit direction, world frame, in which moving the part reduces
            the penetration (from the obstacle towards the part).
        depth: Penetration depth [scene units]; negative when separated.
    """

    obstacle: str
    point: tuple[float, float, float]
    part_point: tuple[float, float, float]
    normal: tuple[float, float, float]
    depth: float


@dataclass(frozen=True)
class MotionCheck:
    """The outcome of checking a straight motion between two configurations.

    Attributes:
        valid: True when every checked configuration was valid.
        min_distance: Smallest signed distance seen [scene units].
        checks: Number of configurations checked.
        last_valid: Fraction in [0, 1] of the motion known valid.
    """

    valid: bool
    min_distance: float
    checks: int
    last_valid: float


#: One logged query: the part's PyBullet pose (position, xyzw quaternion) and the distance cap.
Query = tuple[tuple[float, float, float], tuple[float, float, float, float], float]


class World:
    """One PyBullet client with one scene: the part and its obstacles.

    The world owns its client: use it as a context manager or call `close`.
    Every query is counted in `collision_checks`. Setting `query_log` to a
    list records every signed-distance query as ``(position, quaternion,
    cap)``, so a benchmark can replay exactly those queries on bare PyBullet;
    it is None (off) by default.

    The scene is static, so a signed distance is a function of the part's
    pose alone: the world remembers the poses it measured (`MEMO_SIZE` of
    them) and answers a pose asked again from memory where the answer is
    known, i.e. it was measured exactly (below its cap then) or the new cap
    is no larger. A motion check asks again for its ends, which the check
    before it measured; the smoothing tries many moves of one vertex, each
    with the motions from the same neighbours; the final dense check asks
    for the smoothing's own motions. The answer is the one PyBullet gives
    (its queries are deterministic), and such a query is counted in
    `collision_checks` as any, so every budget counted in checks spends as
    before and a plan is the same with the memory and without it;
    `memo_hits` counts those answered from memory.

    Each obstacle and the part is one PyBullet body, whatever its number of
    pieces: up to 16 one compound, more a multi-link body of 16 per link
    (`sim.shapes.create_body`). Queries on a body cover all its links, so
    `obstacle_names` maps one id per obstacle, and `part` stays one dynamic
    body for the physics proxy (which sets its dynamics on every link of
    `part_links`).

    An obstacle of one concave mesh is kept as its own triangles (a PyBullet
    concave triangle mesh, with no collision margin of its own, so a contact
    reads the part's margin deep as against convex pieces). PyBullet measures
    only its triangles, so where no triangle is crossed the world asks the
    mesh's `sim.inside.InsideGrid` (closed meshes only) whether it holds a
    point of the part: the centre of a piece. A piece that crosses no
    triangle is wholly inside or wholly outside, so a part that lies inside
    the solid, wholly or in part, is found; such a placement reads as deep as
    the part's radius.

    A part cut by an approximate method (`sim.spec.PartSpec.approximate`:
    the slicer's or CoACD's pieces, which bulge past its surface) is checked
    again on its own triangles wherever its pieces read deeper than the
    tolerance (`sim.surface_check`): where its original triangles meet no
    obstacle's and no solid nests in another, the pose reads 0.0, touching
    (its true distance is not known, only that it is not negative).
    `surface_checks` counts those second looks.

    Args:
        scene: The scene to build.
        gui: Open PyBullet's GUI instead of DIRECT (needs a display).
        query_distance: How far [scene units] signed-distance queries look.
    """

    def __init__(self, scene: SceneSpec, *, gui: bool = False, query_distance: float = DEFAULT_QUERY_DISTANCE) -> None:
        if query_distance <= 0:
            raise SceneError(f"query_distance must be > 0, got {query_distance}")
        self.scene = scene
        self.space = scene.space
        self.query_distance = float(query_distance)
        self.collision_checks = 0
        #: Queries of `collision_checks` answered from memory, not by PyBullet.
        self.memo_hits = 0
        self.query_log: list[Query] | None = None
        #: Measured poses: (position, quaternion) -> (signed distance, the cap it was measured with).
        self._memo: dict[tuple[tuple[float, ...], tuple[float, ...]], tuple[float, float]] = {}
        self._client = p.connect(p.GUI if gui else p.DIRECT)
        if self._client < 0:
            raise SceneError("could not start a PyBullet client")
        cid = self._client
        p.setGravity(0, 0, 0, physicsClientId=cid)
        self.part_radius = scene.part.radius(scene.space)
        self._obstacles: list[int] = []
        self.obstacle_names: dict[int, str] = {}
        #: Closed concave-mesh obstacles: body id -> their inside test.
        self._solids: dict[int, InsideGrid] = {}
        #: How each obstacle is asked for its nearest pair: `LADDER` for one of more than `LADDER_FACES` triangles.
        self._asked: dict[int, tuple[tuple[float, ...], float]] = {}
        for obs in scene.obstacles:
            # whether the obstacle is one concave mesh is decided once, here, for PyBullet and the inside test
            mesh = concave_mesh(obs.shapes)
            body = create_body(cid, obs.shapes, mass=0.0, concave_ok=mesh is not None, color=obs.color)
            self._obstacles.append(body)
            self.obstacle_names[body] = obs.name
            self._asked[body] = LADDER if mesh is not None and len(mesh.faces) > LADDER_FACES else AT_ONCE
            if mesh is not None:
                p.changeDynamics(body, -1, collisionMargin=0.0, physicsClientId=cid)
                solid = TriMesh(mesh.corners(), np.asarray(mesh.faces, dtype=np.int64))
                if not open_edges(solid.faces):
                    self._solids[body] = InsideGrid.cached(solid)
        #: The part's own triangles against the obstacles' where its pieces bulge (`sim.surface_check`), else None.
        self._surface = SurfaceCheck(scene) if needs_surface_check(scene) else None
        #: Queries in which the pieces read a collision and `_surface` was asked.
        self.surface_checks = 0
        #: The centre of each part piece in the part's frame, for the solids' inside test.
        self._centres = np.array(
            [s.position if isinstance(s, BoxShape) else s.corners().mean(axis=0) for s in scene.part.shapes],
            dtype=np.float64,
        ).reshape(-1, 3)
        #: How far a piece centre lies from the part's origin, in space: the part's radius is planar in se2.
        self._centre_reach = float(np.linalg.norm(self._centres, axis=1).max())
        pos, orn = config_to_pose(scene.space, scene.start)
        self.part = create_body(
            cid, scene.part.shapes, mass=1.0, concave_ok=False, color=scene.part.color, position=pos, orientation=orn
        )
        #: The part's link indices (``-1``, the base, then one per further 16 pieces) for per-link dynamics.
        self.part_links = body_links(cid, self.part)
        self._k = len(scene.bounds_low)
        self._low_t = tuple(float(v) for v in scene.bounds_low)
        self._high_t = tuple(float(v) for v in scene.bounds_high)

    # -- lifetime -----------------------------------------------------------------
    @property
    def client(self) -> int:
        """The PyBullet ``physicsClientId`` this world owns."""
        return self._client

    @property
    def connected(self) -> bool:
        """Whether the PyBullet client is still connected."""
        return self._client >= 0 and bool(p.isConnected(physicsClientId=self._client))

    @property
    def obstacle_ids(self) -> tuple[int, ...]:
        """PyBullet body ids of the obstacles, in scene order."""
        return tuple(self._obstacles)

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if self._client >= 0 and p.isConnected(physicsClientId=self._client):
            p.disconnect(physicsClientId=self._client)
        self._client = -1

    def __enter__(self) -> World:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    # -- configurations -----------------------------------------------------------
    def normalize(self, q: ConfigLike) -> Vec:
        """``q`` as a normalised configuration array of this world's space."""
        return normalize_config(self.space, q)

    def in_bounds(self, q: ConfigLike) -> bool:
        """Whether the part origin of ``q`` lies inside the scene bounds."""
        # plain floats: this runs for every state OMPL samples (numpy costs ~9 us here)
        for i in range(self._k):
            v = float(q[i])
            if not (self._low_t[i] <= v <= self._high_t[i]):
                return False
        return True

    def set_config(self, q: ConfigLike) -> None:
        """Place the part at configuration ``q`` (no physics step)."""
        pos, orn = config_to_pose(self.space, q)
        p.resetBasePositionAndOrientation(self.part, pos, orn, physicsClientId=self._client)

    def distance_bound(self, q_a: ConfigLike, q_b: ConfigLike) -> float:
        """Upper bound [scene units] on any part point's travel from q_a to q_b."""
        return displacement_bound(self.space, q_a, q_b, self.part_radius)

    # -- queries ------------------------------------------------------------------
    def _closest(self, max_distance: float, nearest_only: bool = False) -> list[tuple[int, tuple]]:
        out: list[tuple[int, tuple]] = []
        cid = self._client
        for body in self._obstacles:
            if not nearest_only or max_distance <= 0.0:
                out += [(body, pt) for pt in p.getClosestPoints(self.part, body, max_distance, physicsClientId=cid)]
                continue
            found = p.getClosestPoints(self.part, body, 0.0, physicsClientId=cid)  # every pair in collision
            if not found:  # else the nearest pair, found by the ladder without asking for every pair in reach
                pair = nearest_pair(cid, self.part, body, max_distance)
                found = [] if pair is None else [pair]
            out += [(body, pt) for pt in found]
        return out

    def signed_distance(self, q: ConfigLike, max_distance: float | None = None) -> float:
        """Smallest signed distance [scene units] between the part at ``q`` and any obstacle.

        Negative values are penetration depths. The minimum is over every pair
        of a part child and an obstacle child. Beyond ``max_distance`` (default
        the world's query distance) the answer is capped at ``max_distance``.
        """
        pos, orn = config_to_pose(self.space, q)
        return self._distance_at(pos, orn, self.query_distance if max_distance is None else float(max_distance))

    def _distance_at(
        self, pos: tuple[float, float, float], orn: tuple[float, float, float, float], cap: float
    ) -> float:
        """The counted query behind `signed_distance`, for a PyBullet pose (answered from memory where known)."""
        self.collision_checks += 1
        if self.query_log is not None:
            self.query_log.append((pos, orn, cap))
        key = (pos, orn)
        known = self._memo.get(key)
        # measured below its cap, the distance is exact; else it is at least that cap
        if known is not None and (known[0] < known[1] or cap <= known[1]):
            self.memo_hits += 1
            return min(known[0], cap)
        cid = self._client
        part = self.part
        p.resetBasePositionAndOrientation(part, pos, orn, physicsClientId=cid)
        best = cap
        solids = self._solids
        tol = self.scene.tolerance
        asked = self._asked
        for body in self._obstacles:
            pair = nearest_pair(cid, part, body, cap, asked[body])
            near = cap if pair is None else min(cap, pair[8])
            if near < best:
                best = near
            # a part touching the mesh within tolerance may still lie inside it: ask whenever it reads valid
            if near >= -tol and body in solids and self._inside(solids[body], pos, orn):
                best = min(best, -self.part_radius)
        if best < -tol and self._surface is not None:
            self.surface_checks += 1
            if self._surface.apart(pos, orn):
                best = 0.0  # the pieces bulge into an obstacle that the part's own triangles do not meet
        best = float(best)
        if len(self._memo) >= MEMO_SIZE:
            self._memo.clear()
        if known is None or cap > known[1]:
            self._memo[key] = (best, cap)
        return best

    def _inside(
        self, grid: InsideGrid, pos: tuple[float, float, float], orn: tuple[float, float, float, float]
    ) -> bool:
        """Whether a closed concave-mesh obstacle holds the centre of a part piece at this pose."""
        lo, hi = grid.box
        r = self._centre_reach
        if any(pos[k] + r < lo[k] or pos[k] - r > hi[k] for k in range(3)):
            return False
        pts = rotate_points(orn, self._centres) + np.asarray(pos)
        return bool(grid.holds(pts).any())

    def penetration(self, q: ConfigLike) -> float:
        """Penetration depth [scene units] at ``q``: ``max(0, -signed_distance(q))``."""
        return max(0.0, -self.signed_distance(q, 0.0))

    def is_valid(self, q: ConfigLike) -> bool:
        """Whether ``q`` is in bounds and no deeper than the scene tolerance in any obstacle."""
        if not self.in_bounds(q):
            self.collision_checks += 1
            return False
        return self.signed_distance(q, 0.0) >= -self.scene.tolerance

    def contacts(self, q: ConfigLike, max_distance: float = 0.0, *, nearest_only: bool = False) -> list[Contact]:
        """Every closest-point pair within ``max_distance`` at ``q``, deepest first.

        With ``nearest_only``, per obstacle only the pairs in collision, or if
        none its nearest pair within ``max_distance``: a long reach over a
        finely cut mesh holds tens of thousands of pairs (see `CAP_LADDER`;
        a failure report on escape asked for them and grew past 11 GB).

        For an approximate part whose own triangles meet nothing at ``q``
        (`sim.surface_check`), the pairs its pieces read deep are reported
        touching (depth 0), as `signed_distance` reads the pose.
        """
        self.collision_checks += 1
        self.set_config(q)
        found: list[Contact] = []
        pairs = self._closest(max_distance, nearest_only)
        # the pieces of an approximate part may read deep where its own triangles meet nothing (`signed_distance`)
        touching = (
            self._surface is not None
            and any(-pt[8] > self.scene.tolerance for _, pt in pairs)
            and self._surface.apart(*config_to_pose(self.space, q))
        )
        for body, pt in pairs:
            n = pt[7]  # contactNormalOnB: from the obstacle (B) towards the part (A)
            found.append(
                Contact(
                    obstacle=self.obstacle_names[body],
                    point=tuple(float(v) for v in pt[6]),  # type: ignore[arg-type]
                    part_point=tuple(float(v) for v in pt[5]),  # type: ignore[arg-type]
                    normal=tuple(float(v) for v in n),  # type: ignore[arg-type]
                    depth=min(0.0, -float(pt[8])) if touching else -float(pt[8]),
                )
            )
        found.sort(key=lambda c: -c.depth)
        return found

    def check_motion(
        self, q_a: ConfigLike, q_b: ConfigLike, *, resolution: float | None = None, clearance: bool = False
    ) -> MotionCheck:
        """Check the straight motion from ``q_a`` to ``q_b``.

        Steps by conservative advancement: where the part is at signed distance
        d, no point of it can reach an obstacle within a displacement of
        d + tolerance, so the next check goes that far; near contact it steps
        ``resolution`` (default the scene's). Nothing deeper than
        tolerance + resolution / 2 can slip between two checks.

        Each check looks only as far as the rest of the motion (plus one
        resolution): a distance beyond it cannot make the step longer, and a
        shorter look is a cheaper PyBullet query. ``min_distance`` is then at
        most the smallest signed distance along the motion; with
        ``clearance`` every check looks the world's full query distance, and
        ``min_distance`` is that smallest distance (capped at the query
        distance), as the dense verification of a final path reports it.
        """
        res = self.scene.resolution if resolution is None else float(resolution)
        tol = self.scene.tolerance
        length = self.distance_bound(q_a, q_b)
        if not (self.in_bounds(q_a) and self.in_bounds(q_b)):
            return MotionCheck(False, -math.inf, 1, 0.0)
        checks = 0
        min_d = math.inf
        t = 0.0
        last_ok = 0.0
        full = clearance or length <= 0.0
        if self.space == "se2":
            return self._check_motion_se2(q_a, q_b, res, tol, length, full)
        cap = self.query_distance
        while True:
            q = q_b if t >= 1.0 else interpolate(self.space, q_a, q_b, t)
            d = self.signed_distance(q, cap if full else min(cap, (1.0 - t) * length + res))
            checks += 1
            min_d = min(min_d, d)
            if d < -tol:
                return MotionCheck(False, min_d, checks, last_ok)
            last_ok = t
            if t >= 1.0 or length <= 0.0:
                return MotionCheck(True, min_d, checks, 1.0)
            step = max(d + tol, res)
            t = min(1.0, t + step / length)

    def _check_motion_se2(
        self, q_a: ConfigLike, q_b: ConfigLike, res: float, tol: float, length: float, full: bool
    ) -> MotionCheck:
        """`check_motion` for SE(2) in plain floats: the hot path of planning and verification."""
        ax, ay, ayaw = float(q_a[0]), float(q_a[1]), float(q_a[2])
        dx, dy = float(q_b[0]) - ax, float(q_b[1]) - ay
        dyaw = wrap_angle(float(q_b[2]) - ayaw)
        cap = self.query_distance
        checks = 0
        min_d = math.inf
        t = 0.0
        last_ok = 0.0
        while True:
            yaw = ayaw + t * dyaw
            look = cap if full else min(cap, (1.0 - t) * length + res)
            d = self._distance_at(
                (ax + t * dx, ay + t * dy, 0.0), (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)), look
            )
            checks += 1
            if d < min_d:
                min_d = d
            if d < -tol:
                return MotionCheck(False, min_d, checks, last_ok)
            last_ok = t
            if t >= 1.0 or length <= 0.0:
                return MotionCheck(True, min_d, checks, 1.0)
            t = min(1.0, t + max(d + tol, res) / length)

    def check_path(self, path: Sequence[ConfigLike], *, resolution: float | None = None) -> MotionCheck:
        """Check a piecewise-straight path densely (see `check_motion`)."""
        if len(path) == 0:
            return MotionCheck(False, -math.inf, 0, 0.0)
        if len(path) == 1:
            d = self.signed_distance(path[0])
            return MotionCheck(d >= -self.scene.tolerance and self.in_bounds(path[0]), d, 1, 1.0)
        checks = 0
        min_d = math.inf
        for i in range(len(path) - 1):
            m = self.check_motion(path[i], path[i + 1], resolution=resolution, clearance=True)
            checks += m.checks
            min_d = min(min_d, m.min_distance)
            if not m.valid:
                return MotionCheck(False, min_d, checks, (i + m.last_valid) / (len(path) - 1))
        return MotionCheck(True, min_d, checks, 1.0)

"""The physics proxy: the part as a dynamic body pulled toward the commanded pose, with soft contacts.

The device commands a twist; the ghost (commanded pose) integrates it.
Point-to-point constraints (`anchor_points`) pull the part toward the ghost
with at most ``max_force`` in all (``createConstraint`` once,
``changeConstraint(maxForce=...)`` every step),
and soft contacts (``contactStiffness`` / ``contactDamping``) let it sink into
obstacles. The stiffness is set from the user's max penetration so that a
full push sinks the part to ``design_fraction`` of it.

The paper's relaxed rules (§4.1) are enforced after every physics step: if
the part is deeper than the max, or penetrates more than one obstacle, it is
put back where it last obeyed them (velocity zeroed). One obstacle is one
whole (`sim.spec.ObstacleSpec.whole`): the boxes a wall with a hole is built
of are one wall, so a part in the hole may sink into its sides at once, as a
way planned with the hole loosened does. The max is capped
below half the thinnest obstacle or part child, so no part of the part can
get through an obstacle without first exceeding it: nothing passes through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from sim.errors import ParameterError
from sim.shapes import body_links
from sim.space import (
    POSITION_DIM,
    Vec,
    axis_angle_quaternion,
    config_to_pose,
    normalize_config,
    pose_to_config,
    quat_multiply,
    wrap_angle,
)
from sim.spec import penetration_limit
from sim.world import World


@dataclass(frozen=True)
class ProxyParams:
    """Physics settings of the proxy.

    Attributes:
        physics_hz: Physics rate [Hz] (>= 240).
        max_force: Largest force [scene force units] (and torque) the constraint
            pulls the part with.
        design_fraction: A full push sinks the part to this fraction of the max
            penetration; the guard catches the rest.
        stiffness_gain: Measured PyBullet sink depth per (force / stiffness)
            (about 0.3 for these soft contacts: 200 / 60 sank 1.0).
        damping_ratio: Contact damping as a multiple of sqrt(stiffness).
        linear_damping: PyBullet linear damping of the part.
        angular_damping: PyBullet angular damping of the part.
        leash_linear: Farthest the ghost may lead the part [scene units].
        leash_angular: Farthest the ghost may lead the part's rotation [rad].
        contact_margin: Signed distance [scene units] under which the part counts
            as in contact (for capture density).
    """

    physics_hz: float = 240.0
    max_force: float = 200.0
    design_fraction: float = 0.8
    stiffness_gain: float = 0.3
    damping_ratio: float = 1.0
    linear_damping: float = 0.5
    angular_damping: float = 0.5
    leash_linear: float = 1.5
    leash_angular: float = 0.3
    contact_margin: float = 0.1

    def __post_init__(self) -> None:
        if not self.physics_hz >= 240.0:
            raise ParameterError(f"physics_hz must be >= 240, got {self.physics_hz}")
        if not (self.max_force > 0 and 0 < self.design_fraction <= 1 and self.stiffness_gain > 0):
            raise ParameterError("max_force and stiffness_gain must be > 0, design_fraction in (0, 1]")
        if not (self.leash_linear > 0 and self.leash_angular > 0 and self.contact_margin >= 0):
            raise ParameterError("leashes must be > 0 and contact_margin >= 0")


@dataclass(frozen=True)
class ProxyState:
    """The proxy after one physics step.

    Attributes:
        q: The part's configuration.
        commanded: The ghost's configuration.
        penetration: Penetration depth of the part [scene units], >= 0.
        force: Contact force cue on the part, world frame [scene force units]:
            the contact stiffness times the penetration, along the deepest
            contact's normal (zero when not penetrating).
        contact_point: Deepest contact point on the obstacle (world), or None.
        obstacle: Name of the obstacle touched, or None.
        in_contact: Whether the part is within ``contact_margin`` of an obstacle.
        blocked: Whether the relaxed rules put the part back this step.
    """

    q: Vec
    commanded: Vec
    penetration: float
    force: tuple[float, float, float]
    contact_point: tuple[float, float, float] | None
    obstacle: str | None
    in_contact: bool
    blocked: bool

    @property
    def force_norm(self) -> float:
        """Magnitude of `force`."""
        return float(math.sqrt(sum(f * f for f in self.force)))


#: A dynamic contact point deeper than the part's penetration by more than this fraction of the
#: max penetration is stale (see `PhysicsProxy.step`).
STALE_SLACK = 0.25


def anchor_points(space: str, lever: float) -> tuple[tuple[float, float, float], ...]:
    """Part-frame points [scene units] the proxy's point-to-point constraints pull on.

    Two points ``lever`` either side of the origin along x in se2; four (along
    x and y) in se3. Each carries an equal share of ``max_force``, so the pull
    can exert ``max_force`` of force and about ``max_force * lever`` of torque.
    """
    if space == "se2":
        return ((lever, 0.0, 0.0), (-lever, 0.0, 0.0))
    return ((lever, 0.0, 0.0), (-lever, 0.0, 0.0), (0.0, lever, 0.0), (0.0, -lever, 0.0))


def world_point(pos: Vec | tuple[float, ...], orn: Vec | tuple[float, ...], local: tuple[float, float, float]) -> Vec:
    """``local`` (part frame) in the world frame for the part at ``pos``, ``orn`` (xyzw)."""
    m = np.asarray(p.getMatrixFromQuaternion(list(orn)), dtype=np.float64).reshape(3, 3)
    return np.asarray(pos, dtype=np.float64) + m @ np.asarray(local, dtype=np.float64)


def integrate(space: str, q: Vec, twist: Vec, h: float) -> Vec:
    """``q`` moved by the world-frame ``twist`` for ``h`` seconds."""
    out = np.asarray(q, dtype=np.float64).copy()
    if space == "se2":
        out += np.asarray(twist) * h
        return normalize_config(space, out)
    out[:3] += np.asarray(twist[:3]) * h
    w = np.asarray(twist[3:6], dtype=np.float64)
    angle = float(np.linalg.norm(w)) * h
    if angle > 0.0:
        out[3:7] = quat_multiply(axis_angle_quaternion(w, angle), out[3:7])
    return normalize_config(space, out)


class PhysicsProxy:
    """The part of ``world`` as a dynamic body driven toward a commanded pose.

    Args:
        world: The world; its part becomes the proxy (its client's time step,
            dynamics and a constraint are set here).
        max_penetration: The user's max penetration [scene units].
        params: Physics settings.
        start: Initial configuration (default the scene's start).
    """

    def __init__(
        self, world: World, *, max_penetration: float, params: ProxyParams | None = None, start: Vec | None = None
    ) -> None:
        self.world = world
        self.params = params or ProxyParams()
        self.space = world.space
        self.h = 1.0 / self.params.physics_hz
        self.limit = penetration_limit(world.scene)
        self._cid = world.client
        self._low = np.asarray(world.scene.bounds_low, dtype=np.float64)
        self._high = np.asarray(world.scene.bounds_high, dtype=np.float64)
        self._k = POSITION_DIM[self.space]
        self._whole = {o.name: o.whole for o in world.scene.obstacles}
        self._obstacle_links = [(b, link) for b in world.obstacle_ids for link in body_links(world.client, b)]
        cid = self._cid
        p.setTimeStep(self.h, physicsClientId=cid)
        p.setGravity(0, 0, 0, physicsClientId=cid)
        for link in world.part_links:  # a part of more than 16 pieces is a multi-link body (`sim.shapes`)
            p.changeDynamics(
                world.part,
                link,
                linearDamping=self.params.linear_damping,
                angularDamping=self.params.angular_damping,
                lateralFriction=0.0,
                physicsClientId=cid,
            )
        q0 = world.normalize(start if start is not None else world.scene.start)
        pos, orn = config_to_pose(self.space, q0)
        self._lever = max(float(world.part_radius), 1e-3)
        self._anchors = anchor_points(self.space, self._lever)
        share = self.params.max_force / len(self._anchors)
        self._share = share
        self._constraints = [
            p.createConstraint(
                world.part,
                -1,
                -1,
                -1,
                p.JOINT_POINT2POINT,
                [0, 0, 0],
                list(a),
                list(world_point(pos, orn, a)),
                physicsClientId=cid,
            )
            for a in self._anchors
        ]
        self.max_penetration = 0.0
        self.flushes = 0  # times stale contact points were dropped
        self.set_max_penetration(max_penetration)
        self.reset(q0)

    # -- settings ---------------------------------------------------------------------
    def set_max_penetration(self, depth: float) -> float:
        """Set the user's max penetration [scene units]; returns it.

        Raises:
            ParameterError: ``depth`` not in (0, `limit`].
        """
        if not (math.isfinite(depth) and 0.0 < depth <= self.limit + 1e-12):
            raise ParameterError(
                f"max penetration must be in (0, {self.limit:.3g}] for this scene "
                f"(0.9 x half its thinnest part or obstacle), got {depth:g}"
            )
        self.max_penetration = float(depth)
        k = self.params.stiffness_gain * self.params.max_force / (self.params.design_fraction * depth)
        c = self.params.damping_ratio * math.sqrt(k)
        self.stiffness = k
        for body in (self.world.part, *self.world.obstacle_ids):
            for link in body_links(self._cid, body):
                p.changeDynamics(body, link, contactStiffness=k, contactDamping=c, physicsClientId=self._cid)
        return self.max_penetration

    def adjust_max_penetration(self, factor: float) -> float:
        """Scale the max penetration by ``factor``, kept within (0, `limit`]; returns it."""
        return self.set_max_penetration(min(self.limit, max(1e-3, self.max_penetration * factor)))

    @property
    def cue_stiffness(self) -> float:
        """Force per unit depth of the cue [force units / scene unit]: full force at the design depth."""
        return self.params.max_force / (self.params.design_fraction * self.max_penetration)

    # -- motion -----------------------------------------------------------------------
    def reset(self, q: Vec) -> ProxyState:
        """Put part and ghost at ``q``, at rest."""
        q = self.world.normalize(q)
        self.commanded = q.copy()
        self.world.set_config(q)
        p.resetBaseVelocity(self.world.part, [0, 0, 0], [0, 0, 0], physicsClientId=self._cid)
        self._drive(q)
        self.state = self._measure(q, blocked=False)
        self._good = self.state
        self._good_touching = self._touching
        return self.state

    def _drive(self, q: Vec) -> None:
        pos, orn = config_to_pose(self.space, q)
        for cid_, a in zip(self._constraints, self._anchors, strict=True):
            p.changeConstraint(cid_, list(world_point(pos, orn, a)), maxForce=self._share, physicsClientId=self._cid)

    def _leash(self, q_cmd: Vec, q_part: Vec) -> Vec:
        """The ghost kept within the leash of the part and inside the bounds."""
        out = q_cmd.copy()
        k = self._k
        d = out[:k] - q_part[:k]
        n = float(np.linalg.norm(d))
        if n > self.params.leash_linear:
            out[:k] = q_part[:k] + d * (self.params.leash_linear / n)
        out[:k] = np.clip(out[:k], self._low, self._high)
        if self.space == "se2":
            dyaw = wrap_angle(float(out[2] - q_part[2]))
            lim = self.params.leash_angular
            if abs(dyaw) > lim:
                out[2] = q_part[2] + math.copysign(lim, dyaw)
            return normalize_config(self.space, out)
        from sim.space import interpolate, quat_angle

        ang = quat_angle(q_part[3:7], out[3:7])
        if ang > self.params.leash_angular:
            t = self.params.leash_angular / ang
            out[3:7] = interpolate(self.space, q_part, out, t)[3:7]
        return normalize_config(self.space, out)

    def _read(self) -> tuple[Vec, tuple[list[float], list[float]]]:
        """The part's configuration and velocity; in se2 the velocity is kept in the plane."""
        cid = self._cid
        pos, orn = p.getBasePositionAndOrientation(self.world.part, physicsClientId=cid)
        lin, ang = p.getBaseVelocity(self.world.part, physicsClientId=cid)
        q = pose_to_config(self.space, pos, orn)
        if self.space == "se2":
            return q, ([lin[0], lin[1], 0.0], [0.0, 0.0, ang[2]])
        return q, (list(lin), list(ang))

    def _measure(self, q: Vec, *, blocked: bool) -> ProxyState:
        contacts = self.world.contacts(q, self.params.contact_margin)
        tol = self.world.scene.tolerance
        deepest = contacts[0] if contacts else None
        pen = max(0.0, deepest.depth) if deepest is not None else 0.0
        force = (0.0, 0.0, 0.0)
        if deepest is not None and pen > 0.0:
            f = self.cue_stiffness * pen
            force = (f * deepest.normal[0], f * deepest.normal[1], f * deepest.normal[2])
        touching = {self._whole[c.obstacle] for c in contacts if c.depth > tol}
        self._touching = len(touching)
        self._contacts = contacts
        return ProxyState(
            q=q,
            commanded=self.commanded.copy(),
            penetration=pen,
            force=force,
            contact_point=deepest.point if deepest is not None and deepest.depth > -tol else None,
            obstacle=deepest.obstacle if deepest is not None and deepest.depth > -tol else None,
            in_contact=deepest is not None,
            blocked=blocked,
        )

    def _violation(self, state: ProxyState) -> bool:
        return state.penetration > self.max_penetration or self._touching > 1

    def _push_out(self, q: Vec) -> Vec:
        """``q`` translated out along contact normals: the deepest obstacle's whole to the max, any other to contact."""
        tol = self.world.scene.tolerance
        out = q.copy()
        k = self._k
        seen: set[str] = set()
        first = self._whole[self._contacts[0].obstacle] if self._contacts else None
        for c in self._contacts:  # deepest first
            if c.obstacle in seen:
                continue
            # the deepest obstacle (and the other pieces of its whole) to the max, the others to contact
            allowed = self.max_penetration if self._whole[c.obstacle] == first else 0.5 * tol
            seen.add(c.obstacle)
            if c.depth <= allowed:
                continue
            n = np.asarray(c.normal[:k], dtype=np.float64)
            norm = float(np.linalg.norm(n))
            if norm < 1e-9:
                continue
            # A little past the limit's surface, so the next query reads it as obeyed.
            out[:k] += n / norm * (c.depth - allowed + 1e-4)
        return out

    def _flush_stale_contacts(self, depth: float) -> bool:
        """Drop the part's contact manifolds if one holds a point deeper than ``depth`` allows; True if so.

        PyBullet keeps a contact point from step to step while the bodies move
        along its normal. A soft contact lets the part sink, so a point made as
        the part entered an obstacle's face keeps that face's normal while the
        part slides on under an adjacent one: it grows as deep as the slide is
        long (5.9 for a real sink of 0.8), pushes back with the whole pull, and
        the part stalls where the measured penetration is well under the max.
        Filtering the pairs out for one collision pass drops their manifolds;
        the next step finds the real contacts afresh.
        """
        cid, part = self._cid, self.world.part
        slack = depth + STALE_SLACK * self.max_penetration
        if not any(-pt[8] > slack for pt in p.getContactPoints(bodyA=part, physicsClientId=cid)):
            return False
        for enable in (0, 1):
            for body, link_b in self._obstacle_links:
                for link_a in self.world.part_links:
                    p.setCollisionFilterPair(part, body, link_a, link_b, enable, physicsClientId=cid)
            if not enable:
                p.performCollisionDetection(physicsClientId=cid)
        self.flushes += 1
        return True

    def step(self, twist: Vec) -> ProxyState:
        """Advance one physics step with the ghost moving at ``twist`` (world frame).

        A step that breaks the relaxed rules is first corrected by pushing the
        part out along the contact normals (it slides along the limit like a
        hard wall, normal velocity removed); if that does not satisfy them the
        step is undone. Contact points PyBullet kept deeper than the part
        really is are dropped (`_flush_stale_contacts`).
        """
        cid = self._cid
        self.commanded = self._leash(integrate(self.space, self.commanded, twist, self.h), self.state.q)
        self._drive(self.commanded)
        before = self.state.penetration  # the contacts of this step are found at the pose before it
        p.stepSimulation(physicsClientId=cid)
        q, (lin, ang) = self._read()
        good_touching = self._good_touching
        state = self._measure(q, blocked=False)
        self._flush_stale_contacts(max(before, state.penetration))
        for _ in range(3):
            if not self._violation(state):
                break
            normals = [np.asarray(c.normal, dtype=np.float64) for c in self._contacts[:2]]
            q = self._push_out(state.q)
            state = self._measure(q, blocked=True)
            for n in normals:  # an inelastic stop: no velocity into the surfaces
                vn = float(np.dot(lin, n))
                if vn < 0.0:
                    lin = list(np.asarray(lin) - vn * n)
        # Only a step that makes things worse is undone: after the max is lowered
        # live, the soft contacts push the part out through allowed steps.
        if self._violation(state) and (state.penetration > self._good.penetration or self._touching > good_touching):
            good = self._good.q
            self.world.set_config(good)
            p.resetBaseVelocity(self.world.part, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
            state = self._measure(good, blocked=True)
        else:
            # The queries reset the base pose (which zeroes PyBullet's velocity, and
            # in se2 puts the part back in the plane): give the velocity back.
            p.resetBaseVelocity(self.world.part, lin, ang, physicsClientId=cid)
            self._good = state
            self._good_touching = self._touching
        self.state = state
        return state

    def close(self) -> None:
        """Remove the constraints (the world stays open)."""
        if self.world.connected:
            for c in self._constraints:
                p.removeConstraint(c, physicsClientId=self._cid)
        self._constraints = []

"""A problem's start or goal found in collision: which geometry puts it there, and the nearest free pose.

OMPL.app's shipped problems are checked by OMPL.app with FCL on the meshes'
own triangles (``fcl::collide``, no tolerance), yet one of them, escape,
ships a goal 0.04 deep in its world: FCL rejects that goal too, and
OMPL.app's planners, asked to end within ``1e-6`` of it (its GUI's goal
threshold and its benchmark's default ``problem.threshold``), can only end
near it: the shipped ``escape.path`` is such an approximate solution and
stops 0.018 from the goal, turned 0.03 rad.

For an endpoint (start or goal) deeper than the scene's tolerance in
Passage's pieces, `settle_endpoints` asks two questions:

* whose geometry puts it there: coal on the original triangles
  (`sim.coal_scene`), the same check OMPL.app's FCL makes. Deep there
  too, the problem's own data is in collision; free there, only Passage's
  convex pieces are (a decomposition that bulges);
* where the nearest free pose is: the endpoint translated, along the
  contact normals PyBullet reports and the coordinate axes, by growing
  amounts from its depth, until both engines find it free (PyBullet on the
  pieces within the tolerance, coal on the triangles).

When the data is in collision and the free pose is at most the scene's
``resolution`` away (the part travel between two of the planner's motion
checks), the endpoint is moved there and the load says so; anything else is
an error of one line that names the endpoint, the obstacle and its mesh,
the depth, whose geometry it is, and a free pose to write in the problem.

A scene file (`.toml`) has its endpoints checked by the same two questions
(`check_endpoints`), but an endpoint in collision is always the error: a
file written for Passage is written against Passage's own geometry, so
nothing in it is moved.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from sim.errors import SceneError
from sim.space import POSITION_DIM
from sim.spec import SceneSpec

if TYPE_CHECKING:
    from sim.world import World

#: Each tried translation is this factor longer than the one before.
GROWTH = 1.15


@dataclass(frozen=True)
class EndpointShift:
    """An endpoint in collision and the nearest free translation of it found.

    Attributes:
        label: ``"start"`` or ``"goal"``.
        q: The endpoint as the problem gives it.
        obstacle: The obstacle of the deepest contact.
        others: Other obstacles it is in.
        depth: PyBullet's depth [scene units] on Passage's pieces.
        in_data: Whether coal finds it deeper than the tolerance on the original triangles too.
        moved: The nearest free configuration found (both engines), or None.
        distance: How far ``moved`` is translated from ``q`` [scene units] (NaN when none).
        direction: The unit direction of that translation.
    """

    label: str
    q: tuple[float, ...]
    obstacle: str
    others: tuple[str, ...]
    depth: float
    in_data: bool
    moved: tuple[float, ...] | None
    distance: float
    direction: tuple[float, ...]


def _directions(normals: list[np.ndarray], k: int) -> list[np.ndarray]:
    """Unit translations to try: the contact normals (from the obstacle to the part), then the axes both ways."""
    out: list[np.ndarray] = []
    for n in normals:
        v = np.asarray(n[:k], dtype=np.float64)
        if np.linalg.norm(v) > 1e-9:
            out.append(v / np.linalg.norm(v))
    for i in range(k):
        for s in (1.0, -1.0):
            e = np.zeros(k)
            e[i] = s
            out.append(e)
    unique: list[np.ndarray] = []
    for v in out:
        if all(float(np.dot(v, u)) < 1.0 - 1e-9 for u in unique):
            unique.append(v)
    return unique


def find_shift(world: World, label: str, q: tuple[float, ...]) -> EndpointShift | None:
    """None when ``q`` is valid in ``world``; else where it is and the nearest free translation found.

    The translations grow by `GROWTH` from the depth plus the tolerance up
    to the part's diameter; a candidate counts when PyBullet finds it in
    bounds and within the tolerance and coal finds it clear on the original
    triangles (`sim.coal_scene.CoalScene`, with the tolerance).
    """
    scene = world.scene
    hits = [c for c in world.contacts(q) if c.depth > scene.tolerance]
    if not hits:
        return None
    from sim.coal_scene import coal_scene  # the second engine, only for an endpoint in collision

    worst = hits[0]
    others = tuple(sorted({c.obstacle for c in hits} - {worst.obstacle}))
    coal: Any = coal_scene(scene)
    in_data = coal.check(q, scene.tolerance)[1] is not None
    k = POSITION_DIM[scene.space]
    dirs = _directions([np.asarray(c.normal) for c in hits[:4]], k)
    a = worst.depth + scene.tolerance
    while a <= 2.0 * world.part_radius + worst.depth:
        for d in dirs:
            cand = np.asarray(q, dtype=np.float64).copy()
            cand[:k] += a * d
            moved = tuple(float(v) for v in cand)
            if world.is_valid(moved) and coal.check(moved, scene.tolerance)[1] is None:
                return EndpointShift(
                    label, q, worst.obstacle, others, worst.depth, in_data, moved, a, tuple(map(float, d))
                )
        a *= GROWTH
    return EndpointShift(label, q, worst.obstacle, others, worst.depth, in_data, None, float("nan"), ())


def _where(shift: EndpointShift, meshes: dict[str, str]) -> str:
    also = f" (also {', '.join(repr(o) for o in shift.others)})" if shift.others else ""
    mesh = meshes.get(shift.obstacle)
    of = f" of {mesh}" if mesh else ""
    return (
        f"{shift.label}: the part at {[round(v, 6) for v in shift.q]} is in collision with obstacle "
        f"{shift.obstacle!r}{of}, {shift.depth:.4g} deep{also}"
    )


@dataclass(frozen=True)
class Wording:
    """How the messages of one kind of problem file name its geometry and the pose to write in it.

    Attributes:
        given: The geometry as the file gives it (what coal checks).
        checker: What coal stands for, after its name.
        keys: Whether a pose is written as keys (``goal.x = 1``, OMPL.app's ``.cfg``) or as the list
            ``goal = [...]`` of all its coordinates (a scene file).
    """

    given: str
    checker: str
    keys: bool


#: OMPL.app's problems (``.cfg``): their meshes, which OMPL.app checks with FCL.
OMPL_APP = Wording("the meshes' own triangles", "coal, as OMPL.app's FCL check", keys=True)
#: Passage's scene files (``.toml``): boxes and meshes as the file gives them.
SCENE_FILE = Wording("the shapes as the file gives them", "coal", keys=False)


def _whose(shift: EndpointShift, source: str, wording: Wording) -> str:
    if shift.in_data:
        return f"on {wording.given} too ({wording.checker}): {source}'s {shift.label} is in collision"
    return f"only in Passage's convex pieces (coal finds {wording.given} clear): the decomposition bulges there"


def _pose(shift: EndpointShift, wording: Wording) -> str:
    assert shift.moved is not None
    if not wording.keys:
        return f"{shift.label} = [{', '.join(f'{round(v, 6) + 0.0:g}' for v in shift.moved)}]"
    names = ("x", "y", "z")
    k = len(shift.direction)
    return ", ".join(
        f"{shift.label}.{c} = {v:.6g}" for c, v, w in zip(names, shift.moved[:k], shift.q[:k]) if abs(v - w) > 0
    )


def describe_error(shift: EndpointShift, source: str, meshes: dict[str, str], wording: Wording = OMPL_APP) -> str:
    """The one-line error: where, how deep, whose geometry, and what to do."""
    head = f"{_where(shift, meshes)}, {_whose(shift, source, wording)}"
    if shift.moved is None:
        return f"{head}; no translation up to the part's size frees it: give {source} another {shift.label}"
    return (
        f"{head}; to plan, move it in {source}: {_pose(shift, wording)} is free "
        f"({shift.distance:.4g} along {[round(v, 3) for v in shift.direction]})"
    )


def endpoint_shifts(scene: SceneSpec) -> list[EndpointShift]:
    """The start and the goal of ``scene`` that are in collision (in that order), each with its nearest free pose."""
    from sim.world import World

    with World(scene) as world:
        shifts = [find_shift(world, label, q) for label, q in (("start", scene.start), ("goal", scene.goal))]
    return [s for s in shifts if s is not None]


def check_endpoints(scene: SceneSpec, *, source: str, meshes: dict[str, str], wording: Wording = SCENE_FILE) -> None:
    """Raise `SceneError` (`describe_error`) for the first endpoint of ``scene`` in collision; nothing is moved."""
    for shift in endpoint_shifts(scene):
        raise SceneError(describe_error(shift, source, meshes, wording))


def settle_endpoints(
    scene: SceneSpec, *, source: str, meshes: dict[str, str], note: Callable[[str], None]
) -> SceneSpec:
    """``scene`` with an endpoint that its own data puts a hair inside an obstacle moved out, else checked.

    Args:
        scene: The loaded problem.
        source: The problem file's name, for messages.
        meshes: Per obstacle name, the mesh it comes from (``"world mesh 'X.dae'"``), for messages.
        note: Where the line saying that an endpoint was moved goes.

    Returns:
        ``scene``, or a copy with the start or goal moved (see the module doc);
        ``extra["moved_endpoints"]`` then says from where, to where, how far and why.

    Raises:
        SceneError: an endpoint in collision that cannot be moved within the scene's resolution, or
            whose original triangles are clear.
    """
    moves: dict[str, object] = {}
    new = {"start": scene.start, "goal": scene.goal}
    for shift in endpoint_shifts(scene):
        if shift.moved is None or not shift.in_data or shift.distance > scene.resolution:
            raise SceneError(describe_error(shift, source, meshes))
        label = shift.label
        note(
            f"{_where(shift, meshes)}, {_whose(shift, source, OMPL_APP)}; planning {'from' if label == 'start' else 'to'} "
            f"it moved {shift.distance:.4g} along {[round(v, 3) for v in shift.direction]} (within the "
            f"resolution {scene.resolution:.4g}): {[round(v, 6) for v in shift.moved]}"
        )
        new[label] = shift.moved
        moves[label] = {
            "given": list(shift.q),
            "moved": list(shift.moved),
            "distance": shift.distance,
            "direction": list(shift.direction),
            "obstacle": shift.obstacle,
            "depth": shift.depth,
        }
    if not moves:
        return scene
    return replace(scene, start=new["start"], goal=new["goal"], extra={**scene.extra, "moved_endpoints": moves})

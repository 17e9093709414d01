"""The guided virtual user: a person who knows the way through and follows it with a sloppy hand.

The paper's interactive method takes its rough path from a person who knows
roughly how to get the part through: on a puzzle like the Alpha puzzle, by
insight (back the part out along its axis while turning it), not by search.
The knowledge-free virtual user (`planner.virtual_user`) searches a loosened
scene instead, and finds no way through alpha-1.5's twist. This user is given
the way, a *route*: OMPL.app's shipped solution (``X.path`` beside the
``X.cfg``, `sim.ompl_app.shipped_solution`) or a file of states in the same
format (one state a line). So it knows what RRTConnect alone does not, which
is the paper's premise; a bench with it must say so (`Guide.label`).

The route is not the take. The user follows it as a person's hand does:

- a slow, large wander (`planner.rough_variants.sloppy_hand`: two slow waves
  per coordinate over the take, tapered to nothing at the start and goal),
  ``wander`` times the part's radius in position (2.5 %) and the same arc at
  the part's rim in rotation. This is a person's hand holding a line it knows
  only roughly: its error scales with the part it holds, not with the
  passage's clearance, which it cannot see; so in a tight passage it leans on
  the walls (the teleop proxy stops it at the penetration budget), where the
  route itself, with clearance, never touches them. Measured on alpha-1.5
  (budget 0.96, the part's radius 197): one to three budgets never touched
  its walls with seed 1's hand; five budgets (about 2.4 % of the radius)
  touched them in each of seeds 1-3.
- then the knowledge-free user's own hand on top (`follow_route`): the small
  fast jitter, the uneven speed, capture denser in contact.

The take then goes through the headless teleop loop as every virtual take
does (`passage.virtual_take.virtual_take`), whose proxy holds it to the
penetration budget; so the pipeline gets a take that is off the route and
partly in the obstacles, and has to retract, connect, smooth and certify.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planner.rough_variants import sloppy_hand
from planner.virtual_user import VirtualUserParams, VirtualUserPath, follow_route
from sim import ParameterError, SceneSpec, World
from sim.ompl_app import read_states, shipped_solution
from sim.recording import Sample
from sim.space import interpolate


class NoGuideError(ParameterError):
    """A guided user was asked for, but the scene ships no solution and no route file was given (bad input)."""


@dataclass(frozen=True)
class Guide:
    """The route a guided user knows.

    Attributes:
        path: The file it was read from (OMPL.app's shipped solution or a user's route).
        states: Its configurations, start first (normalised; the scene's start and goal are added
            at the ends by `route_of` if the file's ends differ from them).
        shipped: The file is the scene's shipped solution (not one the user gave).
    """

    path: Path
    states: tuple[tuple[float, ...], ...]
    shipped: bool

    @property
    def label(self) -> str:
        """How outputs name the user who made the take (`user_label`)."""
        return user_label(self.path, shipped=self.shipped)

    @property
    def device(self) -> str:
        """The device its takes' recordings name: ``guided_user:FILE``."""
        return f"guided_user:{self.path}"


#: How outputs name the knowledge-free user (`planner.virtual_user.capture`).
SEARCH_LABEL = "knowledge-free search"


def user_label(guide: str | Path | None, *, shipped: bool = False) -> str:
    """How outputs name a take's user: `SEARCH_LABEL` without a route, else ``guided by FILE (...)``."""
    if guide is None:
        return SEARCH_LABEL
    what = "OMPL.app's shipped solution" if shipped else "a route file"
    return f"guided by {guide} ({what})"


def load_guide(scene: SceneSpec, path: str | Path | None = None) -> Guide:
    """The route for ``scene``: the file at ``path``, else the scene's shipped solution.

    Raises:
        NoGuideError: ``path`` is None and ``scene`` ships no solution.
        SceneError: the file cannot be read or holds no state of the scene's space.
    """
    shipped = path is None
    file = shipped_solution(scene) if path is None else Path(path)
    if file is None:
        raise NoGuideError(
            f"scene {scene.extra.get('label', scene.name)!r} ships no solution (an OMPL.app X.path beside X.cfg); "
            "give the guided user a route with --guide FILE (one state a line)"
        )
    states = read_states(file, scene.space)
    if len(states) < 2:
        raise ParameterError(f"route {str(file)!r}: needs at least 2 states of {scene.space}, found {len(states)}")
    return Guide(path=file, states=tuple(states), shipped=shipped)


def route_of(world: World, guide: Guide) -> list[np.ndarray]:
    """The guide's states from the scene's start to its goal (either added where the file ends elsewhere)."""
    scene = world.scene
    route = [np.asarray(q, dtype=np.float64) for q in guide.states]
    tol = scene.tolerance
    if world.distance_bound(scene.start, route[0]) > tol:
        route.insert(0, np.asarray(scene.start, dtype=np.float64))
    if world.distance_bound(route[-1], scene.goal) > tol:
        route.append(np.asarray(scene.goal, dtype=np.float64))
    return route


def resample(world: World, route: list[np.ndarray], n: int) -> np.ndarray:
    """``n`` configurations evenly spaced along ``route`` by part-point travel (`World.distance_bound`)."""
    lengths = np.array([world.distance_bound(a, b) for a, b in zip(route[:-1], route[1:])])
    at = np.concatenate([[0.0], np.cumsum(lengths)])
    out = []
    for s in np.linspace(0.0, float(at[-1]), n):
        i = min(int(np.searchsorted(at, s, side="right")) - 1, len(lengths) - 1)
        u = (s - at[i]) / lengths[i] if lengths[i] > 0 else 0.0
        out.append(interpolate(world.space, route[i], route[i + 1], float(min(max(u, 0.0), 1.0))))
    return np.array(out)


@dataclass(frozen=True)
class GuidedUserParams:
    """How the guided user's hand strays from the route it knows.

    Attributes:
        wander: Amplitude of the slow wander, as a fraction of the part's radius (>= 0):
            position by that much, rotation by that arc at the part's rim.
        ramp: Share of the route at each end over which the wander fades in and out, in (0, 0.5]
            (the start and goal stay put; a short ramp, because the tight part of an assembly
            puzzle is often right at its start).
        samples: Points the route is resampled to before the wander (>= 2; the wander's waves
            are smooth on it, and `follow_route` interpolates between them).
        hand: The hand on top (speed, fast jitter, capture rates), as the knowledge-free user's.
    """

    wander: float = 0.025
    ramp: float = 0.02
    samples: int = 400
    hand: VirtualUserParams = field(default_factory=VirtualUserParams)

    def __post_init__(self) -> None:
        if not (self.wander >= 0 and 0 < self.ramp <= 0.5 and self.samples >= 2):
            raise ParameterError(
                "the guided user needs wander >= 0, ramp in (0, 0.5] and samples >= 2, "
                f"got {self.wander:g}, {self.ramp:g}, {self.samples}"
            )


def guided_capture(
    scene: SceneSpec, guide: Guide, *, seed: int | None = None, params: GuidedUserParams | None = None
) -> VirtualUserPath:
    """The guided user's script: ``guide``'s route with a person's wander and hand, measured at full size.

    ``user_s`` is the time to lay out the route (the person's knowledge costs nothing here, and
    no search is made); ``loosened`` is ``scene`` itself (nothing is loosened).
    """
    params = params or GuidedUserParams()
    scene = scene.for_feel()  # a person's view: the pieces the proxy moves, whatever the planner checks
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    with World(scene) as world:
        dense = resample(world, route_of(world, guide), max(params.samples, len(guide.states)))
        slack = params.wander * world.part_radius
        along = [Sample(t=float(i), q=tuple(float(v) for v in q), penetration=0.0) for i, q in enumerate(dense)]
        wandered = sloppy_hand(
            world,
            along,
            int(rng.integers(2**31)),
            amplitude=slack,
            turn=slack / max(world.part_radius, 1.0),
            ramp=params.ramp,
        )
    user_s = time.perf_counter() - t0
    route = [np.asarray(s.q, dtype=np.float64) for s in wandered]
    header, samples = follow_route(scene, route, rng=rng, params=params.hand, device=guide.device)
    return VirtualUserPath(header=header, samples=samples, user_s=user_s, loosened=scene)


#: The knowledge-free virtual user and the guided one (``passage bench --user``, ``passage demo --user``).
SEARCH, GUIDED = "search", "guided"
USERS = (SEARCH, GUIDED)


def check_user(scene: SceneSpec, user: str | None, guide: str | None) -> Guide | None:
    """The route of the guided user ``user`` and ``guide`` ask for in ``scene``, or None for the knowledge-free one.

    ``user`` None means ``guided`` with a ``guide``, else ``search``.

    Raises:
        ParameterError: an unknown user, a route for the knowledge-free user, or no route
            for the guided one (`planner.guided_user.NoGuideError`).
        SceneError: the route file cannot be read.
    """
    user = user or (GUIDED if guide is not None else SEARCH)
    if user not in USERS:
        raise ParameterError(f"unknown user {user!r}; valid: {', '.join(USERS)}")
    if user == SEARCH:
        if guide is not None:
            raise ParameterError("--guide is a route for the guided user; it does not go with --user search")
        return None
    return load_guide(scene, guide)

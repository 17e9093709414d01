"""OMPL bound to a World: the state space, validity checker, motion validator and planners.

The SE(2) and SE(3) spaces are weighted so that OMPL's distance equals
`World.distance_bound`: translation + part radius x rotation angle (OMPL's SO(3)
distance is half the rotation angle, hence weight 2 r there). One unit of OMPL
distance is then at most one scene unit of travel for any point of the part.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import ompl.base as ob
import ompl.geometric as og
import ompl.util as ou

from sim import ParameterError, World
from sim.space import ConfigLike, Vec

#: Planner names -> OMPL planner classes.
PLANNERS: dict[str, Callable[[Any], Any]] = {
    "rrtconnect": og.RRTConnect,
    "rrt": og.RRT,
    "rrtstar": og.RRTstar,
    "kpiece1": og.KPIECE1,
    "bkpiece1": og.BKPIECE1,
    "lbkpiece1": og.LBKPIECE1,
    "bitstar": og.BITstar,
    "prm": og.PRM,
    "prmstar": og.PRMstar,
    "fmt": og.FMT,
}

#: Human-readable names, as OMPL's benchmark logs and the paper name them.
PLANNER_LABELS: dict[str, str] = {
    "rrtconnect": "RRTConnect",
    "rrt": "RRT",
    "rrtstar": "RRTstar",
    "kpiece1": "KPIECE1",
    "bkpiece1": "BKPIECE1",
    "lbkpiece1": "LBKPIECE1",
    "bitstar": "BITstar",
    "prm": "PRM",
    "prmstar": "PRMstar",
    "fmt": "FMT",
}


def planner_class(name: str) -> Callable[[Any], Any]:
    """The OMPL class for a planner name; unknown names raise `ParameterError` listing the valid ones."""
    try:
        return PLANNERS[name.lower()]
    except KeyError:
        raise ParameterError(f"unknown planner {name!r}; valid: {', '.join(PLANNERS)}") from None


_seeded: list[int] = []


def quiet_ompl(verbose: bool = False) -> None:
    """OMPL's log level: warnings only, unless ``verbose``."""
    ou.setLogLevel(ou.LOG_INFO if verbose else ou.LOG_WARN)


def seed_ompl(seed: int | None) -> None:
    """Seed OMPL's global RNG, once per process.

    OMPL takes the seed only before its first random number; a later call
    would be ignored with an error line, so later seeds are skipped here.
    """
    if seed is not None and not _seeded:
        ou.RNG.setSeed(int(seed) & 0x7FFFFFFF or 1)
        _seeded.append(int(seed))


def reseed_ompl(seed: int) -> None:
    """Restart OMPL's seed generator at ``seed``, so the RNGs OMPL makes next draw from it.

    OMPL gives every RNG it makes (a planner's, its state sampler's, a path
    simplifier's) a seed from one process-wide generator, so without this a
    search's random stream depends on how many RNGs the process made before
    it: on which plans, or tests, ran first. ``RNG.setSeed`` restarts that
    generator at any time; once numbers were drawn it also logs an error line,
    which says only that the RNGs made before keep their own streams, and is
    not shown here. Seeds are taken into OMPL's range [1, 2^31).
    """
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) & 0x7FFFFFFF or 1)
    finally:
        ou.setLogLevel(level)


def _se2_tuple(s: Any) -> tuple[float, float, float]:
    """An SE(2) state's configuration as a plain tuple."""
    return (s.getX(), s.getY(), s.getYaw())


def in_tube(tube: tuple[np.ndarray, float] | None, position: Sequence[float] | np.ndarray) -> bool:
    """Whether ``position`` lies within ``tube = (centres, radius)`` of one of its centres (always, without a tube)."""
    if tube is None:
        return True
    centres, radius = tube
    d2 = ((centres - np.asarray(position)) ** 2).sum(axis=1)
    return float(d2.min()) <= radius * radius


class WorldMotionValidator(ob.MotionValidator):  # type: ignore[misc]
    """OMPL motion validator that checks motions with `World.check_motion` (conservative advancement).

    With a tube set (`OmplContext.set_tube`) a motion whose end leaves it is
    invalid too: RRTConnect grows its start tree through the motion validator
    alone (OMPL's ``growTree`` asks the validity checker only for the goal
    tree), so without this the start tree wandered up to 15 off a 3-wide tube.
    """

    def __init__(self, si: Any, world: World, to_config: Callable[[Any], ConfigLike]) -> None:
        super().__init__(si)
        self._world = world
        self._to_config = to_config
        self.motions = 0
        self.tube: tuple[np.ndarray, float] | None = None
        self._k = len(world.scene.bounds_low)

    def checkMotion(self, s1: Any, s2: Any, *args: Any) -> bool:  # noqa: N802 - OMPL's name
        self.motions += 1
        end = self._to_config(s2)
        if not in_tube(self.tube, end[: self._k]):
            return False  # leaves the tube: not searched in this attempt
        return self._world.check_motion(self._to_config(s1), end).valid


class OmplContext:
    """An OMPL SimpleSetup over a World's scene; owns every OMPL object it makes.

    Call `close` (or use it as a context manager) when done: OMPL objects still
    alive at interpreter exit make nanobind print leak warnings.

    Args:
        world: The world whose scene and queries OMPL uses.
    """

    def __init__(self, world: World) -> None:
        self.world = world
        scene = world.scene
        self.space_name = scene.space
        #: States OMPL's planners asked the validity checker about.
        self.states_checked = 0
        if scene.space == "se2":
            space = ob.SE2StateSpace()
            bounds = ob.RealVectorBounds(2)
            space.setSubspaceWeight(1, max(world.part_radius, 1e-6))
        else:
            space = ob.SE3StateSpace()
            bounds = ob.RealVectorBounds(3)
            space.setSubspaceWeight(1, 2.0 * max(world.part_radius, 1e-6))
        for i, (lo, hi) in enumerate(zip(scene.bounds_low, scene.bounds_high)):
            bounds.setLow(i, float(lo))
            bounds.setHigh(i, float(hi))
        space.setBounds(bounds)
        self._full_bounds = bounds
        self._k = len(scene.bounds_low)
        self._tube: tuple[np.ndarray, float] | None = None
        self.space = space
        self.setup = og.SimpleSetup(space)
        self.si = self.setup.getSpaceInformation()
        self.setup.setStateValidityChecker(self._is_valid)
        # OMPL's callbacks get plain tuples: no array per state on the hot path
        self._raw = _se2_tuple if scene.space == "se2" else self.to_config
        self.validator = WorldMotionValidator(self.si, world, self._raw)
        self.si.setMotionValidator(self.validator)
        self.si.setup()

    # -- conversions --------------------------------------------------------------
    def to_config(self, s: Any) -> Vec:
        """The configuration array of an OMPL state."""
        if self.space_name == "se2":
            return np.array([s.getX(), s.getY(), s.getYaw()])
        r = s.rotation()
        return np.array([s.getX(), s.getY(), s.getZ(), r.x, r.y, r.z, r.w])

    def to_state(self, q: ConfigLike, state: Any | None = None) -> Any:
        """An OMPL state (new, or ``state`` overwritten) at configuration ``q``."""
        s = self.space.allocState() if state is None else state
        if self.space_name == "se2":
            s.setX(float(q[0]))
            s.setY(float(q[1]))
            s.setYaw(float(q[2]))
        else:
            s.setXYZ(float(q[0]), float(q[1]), float(q[2]))
            r = s.rotation()
            r.x, r.y, r.z, r.w = (float(q[3]), float(q[4]), float(q[5]), float(q[6]))
        return s

    def _is_valid(self, s: Any) -> bool:
        self.states_checked += 1
        q = self._raw(s)
        if not in_tube(self._tube, q[: self._k]):
            return False  # outside the tube: not searched in this attempt
        return self.world.is_valid(q)

    def set_tube(self, centres: np.ndarray | None, radius: float = 0.0) -> None:
        """Restrict the search to a tube around a guide, or lift the restriction (``centres`` None).

        The part's origin must stay within ``radius`` [scene units] of one of
        ``centres`` (N x k positions, about a tube radius apart or closer); the
        space's bounds shrink to the tube's box (within the scene's), so the
        planners' uniform sampling draws mostly inside it. The tube is a search
        restriction only: a motion between two states in it is checked as any
        (the motion validator refuses only a motion that ends outside it).
        """
        if centres is None:
            self._tube = self.validator.tube = None
            self.space.setBounds(self._full_bounds)
            return
        c = np.asarray(centres, dtype=np.float64)[:, : self._k]
        lo = np.maximum(c.min(axis=0) - radius, self.world.scene.bounds_low)
        hi = np.minimum(c.max(axis=0) + radius, self.world.scene.bounds_high)
        bounds = ob.RealVectorBounds(self._k)
        for i in range(self._k):
            bounds.setLow(i, float(lo[i]))
            bounds.setHigh(i, float(max(hi[i], lo[i] + 1e-9)))
        self.space.setBounds(bounds)
        self._tube = self.validator.tube = (np.ascontiguousarray(c), float(radius))

    def path_configs(self, path: Any) -> list[Vec]:
        """The configurations of an OMPL geometric path."""
        return [self.to_config(path.getState(i)) for i in range(path.getStateCount())]

    def make_path(self, configs: Sequence[ConfigLike]) -> Any:
        """An OMPL PathGeometric through ``configs``."""
        path = og.PathGeometric(self.si)
        for q in configs:
            path.append(self.to_state(q))
        return path

    def make_planner(self, name: str, *, range_: float | None = None) -> Any:
        """A fresh planner of the given name on this context's space information."""
        planner = planner_class(name)(self.si)
        if range_ is not None and hasattr(planner, "setRange"):
            planner.setRange(float(range_))
        return planner

    def close(self) -> None:
        """Drop every OMPL object this context holds.

        The validator and the space information refer to each other, so they
        go at the next garbage collection; the CLI and the test fixtures
        collect before exit (a full collection per plan would cost ~7 ms).
        """
        for attr in ("validator", "setup", "si", "space", "_full_bounds"):
            if hasattr(self, attr):
                delattr(self, attr)

    def __enter__(self) -> OmplContext:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

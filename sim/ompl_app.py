"""OMPL.app problem files (`.cfg` beside COLLADA `.dae` meshes) as Passage scenes.

OMPL.app keeps its rigid-body benchmarks (Twistycool, the Alpha puzzle,
BugTrap, Maze, ...) as an INI file::

    [problem]
    name = Twistycool
    robot = Twistycool_robot.dae
    world = Twistycool_env.dae
    start.x = 270.0          start.y = 160.0         start.z = -200.0
    start.axis.x = 0.0       start.axis.y = 0.0      start.axis.z = 1.0
    start.theta = 0.0        # goal.* the same
    volume.min.x = ...       # ... volume.max.z
    [benchmark]
    time_limit = 60.0
    run_count = 10

OMPL.app's conventions, reproduced here:

* its mesh loader (Assimp) turns a ``Z_UP`` COLLADA file to Y-up:
  ``(x, y, z) -> (x, z, -y)``; ``Y_UP`` files (COLLADA's default) stay as they are;
* the robot is centred at the mean of its (distinct) vertices, and the cfg
  poses place that centred robot: position, then a rotation of ``theta``
  [rad] about ``axis``;
* a problem without ``start.z`` is planar: an SE(2) scene with
  ``q = [x, y, theta]``. Its meshes are stretched along z about their middle
  (obstacles to a half-height of 50, the robot to 40) so that penetration is
  measured in the plane (never from above or below), which keeps extruded outlines exact.

The environment is split into its connected bodies (obstacles ``world_0``,
``world_1``, ...) and every mesh is decomposed into convex pieces (cached;
see `sim.mesh`). ``[benchmark]`` goes to ``SceneSpec.extra["benchmark"]``.
"""

from __future__ import annotations

import configparser
import math
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from sim.errors import SceneError, finite_number
from sim.mesh import Decomposition, DecompositionSettings, TriMesh, decompose, load_mesh
from sim.scene_file import check_endpoints
from sim.scenes import FILE_LOADERS
from sim.space import SpaceName, axis_angle_quaternion
from sim.spec import MeshShape, ObstacleSpec, PartSpec, SceneSpec, Shape

#: Keys of [problem] that are read; the others OMPL.app knows are accepted and ignored.
PROBLEM_KEYS = (
    "name",
    "robot",
    "world",
    *(f"{w}.{c}" for w in ("start", "goal") for c in ("x", "y", "z", "theta", "axis.x", "axis.y", "axis.z")),
    *(f"volume.{m}.{c}" for m in ("min", "max") for c in ("x", "y", "z")),
)
#: [problem] keys OMPL.app files carry that do not change the geometry.
IGNORED_PROBLEM_KEYS = ("objective", "objective.threshold", "control", "dimensions")
BENCHMARK_KEYS = ("time_limit", "mem_limit", "run_count", "output", "save_paths", "simplify")
#: Half-heights [scene units] of planar problems' obstacles and robot along z.
PLANAR_OBSTACLE_HALF_HEIGHT = 50.0
PLANAR_ROBOT_HALF_HEIGHT = 40.0

_UP_AXIS = re.compile(rb"<up_axis>\s*([XYZ]_UP)\s*</up_axis>")


def up_axis(path: Path) -> str:
    """The COLLADA ``<up_axis>`` of a file (``Y_UP`` when absent or not COLLADA)."""
    if path.suffix.lower() != ".dae":
        return "Y_UP"
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    m = _UP_AXIS.search(head)
    return m.group(1).decode() if m else "Y_UP"


def to_y_up(vertices: np.ndarray, axis: str, *, field: str) -> np.ndarray:
    """Vertices in OMPL.app's frame: ``Z_UP`` files turned ``(x, y, z) -> (x, z, -y)``."""
    if axis == "Y_UP":
        return vertices
    if axis == "Z_UP":
        return np.stack([vertices[:, 0], vertices[:, 2], -vertices[:, 1]], axis=1)
    raise SceneError(f"{field}: COLLADA up axis {axis} is not supported; valid: Y_UP, Z_UP")


def _load(path: Path, field: str) -> TriMesh:
    mesh = load_mesh(path, field=field)
    return TriMesh(to_y_up(mesh.vertices, up_axis(path), field=field), mesh.faces)


def _bodies(mesh: TriMesh) -> list[TriMesh]:
    """The connected bodies of a mesh (by shared vertices), largest first."""
    import trimesh

    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
    parts = tm.split(only_watertight=False)
    out = [TriMesh(np.asarray(p.vertices, dtype=np.float64), np.asarray(p.faces, dtype=np.int64)) for p in parts]
    out = [b for b in out if len(b.faces) >= 4]
    return sorted(out, key=lambda b: -abs(b.volume)) or [mesh]


def _stretch_z(mesh: TriMesh, middle: float, factor: float) -> TriMesh:
    v = mesh.vertices.copy()
    v[:, 2] = (v[:, 2] - middle) * factor
    return TriMesh(v, mesh.faces)


def _number(section: Mapping[str, str], key: str, where: str, default: float | None = None) -> float:
    raw = section.get(key)
    if raw is None:
        if default is None:
            raise SceneError(f"{where}: missing {key!r}")
        return default
    return finite_number(raw, f"{where}: {key}", SceneError)


def _pose(problem: Mapping[str, str], which: str, planar: bool) -> tuple[float, ...]:
    x = _number(problem, f"{which}.x", "[problem]")
    y = _number(problem, f"{which}.y", "[problem]")
    theta = _number(problem, f"{which}.theta", "[problem]", 0.0)
    if planar:
        return (x, y, theta)
    z = _number(problem, f"{which}.z", "[problem]")
    axis = [_number(problem, f"{which}.axis.{c}", "[problem]", d) for c, d in (("x", 0.0), ("y", 0.0), ("z", 1.0))]
    if math.hypot(*axis) < 1e-12 and abs(theta) > 0:
        raise SceneError(f"[problem]: {which}.axis must not be zero when {which}.theta is not")
    q = axis_angle_quaternion(axis, theta)
    return (x, y, z, float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def _shapes(dec: Decomposition, path: Path) -> tuple[Shape, ...]:
    return tuple(
        MeshShape(
            path=str(path),
            vertices=tuple((float(a), float(b), float(c)) for a, b, c in pc.vertices),
            faces=tuple((int(a), int(b), int(c)) for a, b, c in pc.faces),
        )
        for pc in dec.pieces
    )


def load_ompl_app(
    path: Path, params: Mapping[str, float], *, settings: DecompositionSettings | None = None
) -> SceneSpec:
    """Load an OMPL.app problem (the `FILE_LOADERS` entry for `.cfg`).

    Raises:
        SceneError: unreadable file, a missing or unknown [problem] key, a
            missing mesh, or a start or goal in collision.
    """
    if params:
        raise SceneError(f"OMPL.app problem {str(path)!r} takes no parameters, got {', '.join(sorted(params))}")
    parser = configparser.ConfigParser(interpolation=None, inline_comment_prefixes=("#", ";"))
    try:
        parser.read_string(path.read_text(encoding="utf-8"), source=str(path))
    except (OSError, UnicodeDecodeError, configparser.Error) as e:
        raise SceneError(f"cannot read OMPL.app problem {str(path)!r}: {e}") from None
    if not parser.has_section("problem"):
        raise SceneError(f"{str(path)!r}: no [problem] section; an OMPL.app problem needs one")
    problem = dict(parser["problem"])
    for key in problem:
        if key not in PROBLEM_KEYS and key not in IGNORED_PROBLEM_KEYS:
            raise SceneError(f"[problem]: unknown key {key!r}; valid: {', '.join(PROBLEM_KEYS)}")
    for key in ("robot", "world"):
        if not problem.get(key, "").strip():
            raise SceneError(f"[problem]: missing {key!r} (a mesh file beside the .cfg)")
    planar = "start.z" not in problem
    space: SpaceName = "se2" if planar else "se3"
    dims = ("x", "y") if planar else ("x", "y", "z")
    low = tuple(_number(problem, f"volume.min.{c}", "[problem]") for c in dims)
    high = tuple(_number(problem, f"volume.max.{c}", "[problem]") for c in dims)
    for c, lo, hi in zip(dims, low, high):
        if not lo < hi:
            raise SceneError(f"[problem]: volume.min.{c} = {lo:g} must be below volume.max.{c} = {hi:g}")
    start = _pose(problem, "start", planar)
    goal = _pose(problem, "goal", planar)
    for label, q in (("start", start), ("goal", goal)):
        if any(not (lo <= v <= hi) for v, lo, hi in zip(q, low, high)):
            raise SceneError(f"[problem]: {label} position {list(q[: len(dims)])} is outside the volume")
    folder = path.resolve().parent
    robot_path = (folder / problem["robot"].strip()).resolve()
    world_path = (folder / problem["world"].strip()).resolve()
    robot = _load(robot_path, "[problem] robot")
    world = _load(world_path, "[problem] world")
    # OMPL.app centres the robot at the mean of its distinct vertices
    centre = np.unique(robot.vertices, axis=0).mean(axis=0)
    robot = TriMesh(robot.vertices - centre, robot.faces)
    bodies = _bodies(world)
    if planar:
        rz = robot.vertices[:, 2]
        half_r = max(float(rz.max() - rz.min()) / 2.0, 1e-9)
        robot = _stretch_z(robot, float(rz.min() + rz.max()) / 2.0, PLANAR_ROBOT_HALF_HEIGHT / half_r)
        wz = world.vertices[:, 2]
        half_w = max(float(wz.max() - wz.min()) / 2.0, 1e-9)
        mid_w = float(wz.min() + wz.max()) / 2.0
        bodies = [_stretch_z(b, mid_w, PLANAR_OBSTACLE_HALF_HEIGHT / half_w) for b in bodies]
    settings = settings or DecompositionSettings()
    robot_dec = decompose(robot, settings)
    decs: dict[str, Decomposition] = {"robot": robot_dec}
    obstacles = []
    for i, body in enumerate(bodies):
        name = f"world_{i}"
        dec = decompose(body, settings)
        decs[name] = dec
        whole = (MeshShape.from_arrays(str(world_path), body.vertices, body.faces),)
        obstacles.append(ObstacleSpec(name, _shapes(dec, world_path), original=whole))
    bench: dict[str, object] = {}
    if parser.has_section("benchmark"):
        b = parser["benchmark"]
        bench["time_limit"] = _number(b, "time_limit", "[benchmark]", 60.0)
        bench["run_count"] = int(_number(b, "run_count", "[benchmark]", 10.0))
    label = problem.get("name", path.stem)
    # tolerance and resolution in proportion to the problem's size (its units are the meshes')
    diag = float(np.linalg.norm(np.subtract(high, low)))
    scene = SceneSpec(
        name=str(path.resolve()),
        params={},
        space=space,
        bounds_low=low,
        bounds_high=high,
        start=start,
        goal=goal,
        part=PartSpec(
            Path(robot_path).stem,
            _shapes(robot_dec, robot_path),
            original=(MeshShape.from_arrays(str(robot_path), robot.vertices, robot.faces),),
        ),
        obstacles=tuple(obstacles),
        tolerance=max(1e-3, 1e-5 * diag),
        resolution=max(0.05, 5e-4 * diag),
        source=str(path),
        extra={
            "label": label,
            "benchmark": bench,
            "decomposition": {k: d.summary() for k, d in decs.items()},
            "ompl_app": {
                "robot": str(robot_path),
                "world": str(world_path),
                "robot_centre": [float(c) for c in centre],
            },
        },
    )
    check_endpoints(scene)
    return scene


FILE_LOADERS[".cfg"] = load_ompl_app

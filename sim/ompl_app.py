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
* the robot is centred at the mean of every vertex Assimp imports
  (``sceneCenter`` after ``JoinIdenticalVertices``): a corner once per normal
  it has, the file's edge lines too, each instance of a geometry
  (`sim.assimp_centre`; the mean of the triangle mesh's own vertices was
  0.63 off on Barriers' robot, 5.4 on Twistycooler's, 0.11 on alpha's, and
  put their shipped solutions in collision), and the cfg
  poses place that centred robot: position, then a rotation of ``theta``
  [rad] about ``axis``;
* a problem without ``start.z`` is planar: an SE(2) scene with
  ``q = [x, y, theta]``. Its meshes are stretched along z about their middle
  (obstacles to a half-height of 50, the robot to 40) so that penetration is
  measured in the plane (never from above or below), which keeps extruded outlines exact.

The environment is split into its connected bodies (obstacles ``world_0``,
``world_1``, ...). The robot's components are decomposed into convex pieces
(cached; see `sim.decompose`); the world's are cut exactly where they can
be, else kept as their own triangles (``DecompositionSettings.static``). ``[benchmark]`` goes to ``SceneSpec.extra["benchmark"]``.
"""

from __future__ import annotations

import configparser
import hashlib
import json
import math
import re
import sys
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from sim.assimp_centre import assimp_centre
from sim.decompose import (
    CACHE_VERSION,
    Decomposition,
    DecompositionSettings,
    decompose,
    default_cache_dir,
    feel_cut,
    pack_pieces,
    save_npz,
    unpack_pieces,
)
from sim.endpoint_shift import settle_endpoints
from sim.errors import SceneError, finite_number
from sim.footprint import footprint_prisms
from sim.mesh import TriMesh, load_mesh
from sim.mesh_repair import Repair, repair_components
from sim.scenes import FILE_LOADERS
from sim.space import SpaceName, axis_angle_quaternion, config_dim, normalize_config
from sim.spec import MeshShape, ObstacleSpec, PartSpec, SceneSpec, Shape

#: Parameters an OMPL.app problem takes (``--param K=V``), both `DecompositionSettings` fields:
#: ``exact_cells``, how far the robot may be cut exactly before it is sliced (alpha's tube needs
#: about 3,150 of the default 4000), and ``feel_pieces``, how many exact pieces the teleop proxy
#: moves before the robot also gets coarse pieces for it (`sim.spec.PartSpec.feel`).
PARAMS = ("exact_cells", "feel_pieces")
#: Keys of [problem] that are read.
PROBLEM_KEYS = (
    "name",
    "robot",
    "world",
    *(f"{w}.{c}" for w in ("start", "goal") for c in ("x", "y", "z", "theta", "axis.x", "axis.y", "axis.z")),
    *(f"volume.{m}.{c}" for m in ("min", "max") for c in ("x", "y", "z")),
)
#: [problem] keys OMPL.app knows that do not change the geometry: accepted, noted, not used.
IGNORED_PROBLEM_KEYS = (
    "objective",
    "objective.threshold",
    "control",
    "statespace",
    "turningradius",
    "threshold",
    "solution_length",
    "dimensions",
)
#: Prefixes of read keys: an unknown key under one is a typo and aborts; any other
#: unknown key is a planner setting (OMPL.app passes e.g. ``sampler`` to its planners) and is noted.
READ_PREFIXES = ("start.", "goal.", "volume.")
BENCHMARK_KEYS = ("time_limit", "mem_limit", "run_count", "output", "save_paths", "simplify")
#: Decomposition methods whose pieces are the geometry itself (no approximation, nothing else to re-check).
EXACT_METHODS = ("convex", "prism", "surface")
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


def progress(message: str) -> None:
    """One line of loading progress on stderr (which mesh, pieces done, cache hit or miss)."""
    print(f"passage: {message}", file=sys.stderr, flush=True)


@dataclass(frozen=True)
class MeshPieces:
    """One of a problem's meshes, repaired and cut into convex pieces per connected component.

    Attributes:
        repair: What the repair did (components, merged vertices, dropped faces).
        decompositions: One per component, largest first.
        feel: Per component, its coarse pieces for the teleop proxy (`sim.decompose.feel_cut`),
            or None where its decomposition serves.
    """

    repair: Repair
    decompositions: tuple[Decomposition, ...]
    feel: tuple[Decomposition | None, ...]

    def feel_decompositions(self) -> tuple[Decomposition, ...] | None:
        """Per component, the pieces the proxy moves; None when they are the decompositions themselves."""
        if not any(f is not None for f in self.feel):
            return None
        return tuple(f or d for f, d in zip(self.feel, self.decompositions))

    def summary(self) -> dict[str, object]:
        """Totals for `SceneSpec.extra`: pieces, volumes [scene units^3], excess and missed fractions."""
        vol = sum(d.mesh_volume for d in self.decompositions)
        excess = sum(d.excess * d.mesh_volume for d in self.decompositions)
        missed = sum(d.missed * d.mesh_volume for d in self.decompositions)
        methods: dict[str, int] = {}
        for d in self.decompositions:
            methods[d.method] = methods.get(d.method, 0) + 1
        return {
            **self.repair.summary(),
            "pieces": sum(len(d.pieces) for d in self.decompositions),
            "methods": methods,
            "mesh_volume": round(vol, 6),
            "excess": round(excess / vol, 6) if vol > 0 else 0.0,
            "missed": round(missed / vol, 6) if vol > 0 else 0.0,
            "cache_hits": sum(d.cached for d in self.decompositions),
            **({"feel_pieces": sum(len(d.pieces) for d in feel)} if (feel := self.feel_decompositions()) else {}),
        }


def _planar_piece(
    comp: TriMesh, half_height: float, settings: DecompositionSettings, label: str, static: bool
) -> Decomposition:
    """A planar problem's component: its footprint as exact prisms, else the decomposer on it stretched tall."""
    prisms = footprint_prisms(comp, -half_height, half_height)
    if prisms is not None:
        vol = float(sum(p.volume for p in prisms))
        return Decomposition(tuple(prisms), "prism", vol, vol, False, "")
    z = comp.vertices[:, 2]
    half = max(float(z.max() - z.min()) / 2.0, 1e-9)
    tall = _stretch_z(comp, float(z.min() + z.max()) / 2.0, half_height / half)
    return decompose(tall, settings, label=label, static=static)


def _originals(
    pieces: MeshPieces, which: Iterable[int], path: Path, planar_half_height: float | None
) -> tuple[Shape, ...]:
    """The repaired components behind the decompositions ``which``, or () when the pieces are exact.

    Convex components and planar footprint prisms are the geometry itself;
    decomposed components keep their triangles for a second engine's check.
    """
    idx = list(which)
    if all(pieces.decompositions[i].method in EXACT_METHODS for i in idx):
        return ()
    out: list[Shape] = []
    for i in idx:
        comp = pieces.repair.components[i]
        if planar_half_height is not None:
            z = comp.vertices[:, 2]
            half = max(float(z.max() - z.min()) / 2.0, 1e-9)
            comp = _stretch_z(comp, float(z.min() + z.max()) / 2.0, planar_half_height / half)
        out.append(MeshShape.from_arrays(str(path), comp.vertices, comp.faces))
    return tuple(out)


def mesh_pieces(
    mesh: TriMesh,
    settings: DecompositionSettings,
    *,
    label: str,
    planar_half_height: float | None = None,
    static: bool = False,
) -> MeshPieces:
    """Repair ``mesh`` (`repair_components`) and decompose each component, reporting progress.

    Convex components are kept exactly; with ``planar_half_height`` [scene
    units] (planar problems) every component becomes a tall prism of its
    footprint, cut exactly (`footprint_prisms`); only the others go to the
    decomposer, which keeps a ``static`` mesh's (the world's) as their own
    triangles when no exact cut splits them (`decompose`).

    Raises:
        SceneError: nothing closed is left after the repair; ``label`` names the mesh.
    """
    t0 = time.perf_counter()
    rep = repair_components(mesh)
    if not rep.components:
        raise SceneError(
            f"{label} encloses no volume (open, flat, or inside out) even after repair: "
            f"{rep.flat_components} flat component(s), {len(mesh.faces)} faces"
        )
    if rep.seam_edges:
        progress(
            f"{label}: stitched {rep.seam_edges} open edges at seams ({rep.stitched_vertices} vertices merged, "
            f"{rep.inserted_vertices} inserted), {rep.open_edges} left open"
        )
    decs: list[Decomposition] = []
    feel: list[Decomposition | None] = []
    n = len(rep.components)
    for i, comp in enumerate(rep.components):
        where = f"{label}, component {i}"
        if planar_half_height is None:
            dec = decompose(comp, settings, label=where, static=static)
        else:
            dec = _planar_piece(comp, planar_half_height, settings, where, static)
        decs.append(dec)
        coarse = None if static else feel_cut(comp, dec, settings, label=where)
        feel.append(coarse)
        if dec.method == "surface":
            progress(f"{label}: component {i + 1}/{n} ({len(comp.faces)} faces) kept as its own triangles")
        elif dec.method not in EXACT_METHODS:
            state = "cache hit" if dec.cached else "cache miss"
            progress(
                f"{label}: component {i + 1}/{n} ({len(comp.faces)} faces) {dec.method} {state}: "
                f"{len(dec.pieces)} pieces, excess {dec.excess:.1%}, missed {dec.missed:.1%}"
            )
        if coarse is not None:
            progress(
                f"{label}: component {i + 1}/{n}: {len(dec.pieces)} exact pieces for the planner, "
                f"{len(coarse.pieces)} {coarse.method} pieces for the teleop proxy "
                f"({'cache hit' if coarse.cached else 'cache miss'}, excess {coarse.excess:.1%})"
            )
    out = MeshPieces(rep, tuple(decs), tuple(feel))
    s = out.summary()
    progress(
        f"{label}: {n} components {s['methods']}, {s['pieces']} pieces, excess {s['excess']:.1%}, "
        f"missed {s['missed']:.1%} ({time.perf_counter() - t0:.1f} s)"
    )
    return out


#: Bumped when a whole mesh's cache entry changes meaning.
MESH_CACHE_VERSION = 12  # 11: a part kept as its own triangles, tried and taken out again


def _mesh_key(
    path: Path, settings: DecompositionSettings, planar_half_height: float | None, centred: bool, static: bool
) -> str:
    """A content hash of a mesh file's bytes and of everything that turns them into pieces."""
    h = hashlib.sha256()
    h.update(f"passage-mesh-v{MESH_CACHE_VERSION}-{CACHE_VERSION}:{planar_half_height!r}:{centred}:".encode())
    h.update(f"{settings.static if static else 'moving'}:".encode())
    h.update(f"{settings.method}:{settings.threshold!r}:{settings.depth!r}:{settings.resolution}:".encode())
    h.update(f"{settings.max_pieces}:".encode())
    h.update(f"{settings.exact}:{settings.exact_cells}:{settings.feel_pieces}:".encode())
    h.update(path.read_bytes())
    return h.hexdigest()[:32]


def _dec_meta(d: Decomposition) -> dict[str, object]:
    """A decomposition's figures (not its pieces) for a mesh cache entry's metadata."""
    return {
        "method": d.method,
        "mesh_volume": d.mesh_volume,
        "hull_volume": d.hull_volume,
        "key": d.key,
        "excess": d.excess,
        "missed": d.missed,
        "pieces": len(d.pieces),
    }


def _dec_of(d: Mapping[str, Any], pieces: tuple[TriMesh, ...]) -> Decomposition:
    """The cached decomposition `_dec_meta` described, with its ``pieces``."""
    vol, hull, excess, missed = (float(d[k]) for k in ("mesh_volume", "hull_volume", "excess", "missed"))
    return Decomposition(pieces, str(d["method"]), vol, hull, True, str(d["key"]), excess, missed)


def _store_mesh(file: Path, pieces: MeshPieces, centre: np.ndarray) -> None:
    rep = pieces.repair
    feel = pieces.feel
    meta = {
        "repair": {k: v for k, v in rep.summary().items() if k != "components"},
        "decompositions": [_dec_meta(d) for d in pieces.decompositions],
        "feel": [None if f is None else _dec_meta(f) for f in feel],
    }
    arrays: dict[str, np.ndarray] = {"meta": np.array(json.dumps(meta)), "centre": centre}
    for i, (comp, dec, coarse) in enumerate(zip(rep.components, pieces.decompositions, feel)):
        arrays[f"c{i}v"], arrays[f"c{i}f"] = comp.vertices, comp.faces
        arrays.update(pack_pieces(f"c{i}p", dec.pieces))
        if coarse is not None:
            arrays.update(pack_pieces(f"c{i}q", coarse.pieces))
    save_npz(file, arrays)


def _cached_mesh(file: Path) -> tuple[MeshPieces, np.ndarray] | None:
    try:
        with np.load(file) as data:
            meta = json.loads(str(data["meta"]))
            comps, decs, feel = [], [], []
            for i, (d, f) in enumerate(zip(meta["decompositions"], meta["feel"])):
                comps.append(TriMesh(data[f"c{i}v"], data[f"c{i}f"]))
                decs.append(_dec_of(d, tuple(unpack_pieces(data, f"c{i}p"))))
                feel.append(None if f is None else _dec_of(f, tuple(unpack_pieces(data, f"c{i}q"))))
            rep = Repair(tuple(comps), **{k: int(v) for k, v in meta["repair"].items()})
            return MeshPieces(rep, tuple(decs), tuple(feel)), np.asarray(data["centre"], dtype=np.float64)
    except Exception:  # a missing or broken entry is recomputed
        return None


def robot_centre(path: Path, mesh: TriMesh, field: str) -> np.ndarray:
    """Where OMPL.app puts a robot's origin, in Passage's frame: the mean of Assimp's vertices (`sim.assimp_centre`).

    A COLLADA file is read as Assimp reads it (its edge lines and every
    instance count); another format by the mean of ``mesh``'s vertices.
    """
    if path.suffix.lower() != ".dae":
        return np.asarray(mesh.vertices.mean(axis=0), dtype=np.float64)
    try:
        centre = assimp_centre(path)
    except SceneError as e:
        raise SceneError(f"{field}: {e}") from None
    return to_y_up(centre[None, :], up_axis(path), field=field)[0]


def load_mesh_pieces(
    path: Path,
    field: str,
    settings: DecompositionSettings,
    *,
    label: str,
    planar_half_height: float | None = None,
    centred: bool = False,
    static: bool = False,
) -> tuple[MeshPieces, np.ndarray]:
    """A problem's mesh file as `MeshPieces`, whole from the cache when its bytes were seen before.

    With ``centred`` (the robot) the mesh is moved so that OMPL.app's
    centre (`robot_centre`) is the origin; that centre is returned (zeros
    otherwise). A cached load reads one file: no COLLADA parse, no repair, no cut.
    """
    if not path.is_file():
        _load(path, field)  # raises the loader's own message (missing file, a folder, ...)
    try:
        key = _mesh_key(path, settings, planar_half_height, centred, static)
    except OSError as e:
        raise SceneError(f"{field}: cannot read mesh {str(path)!r}: {e.strerror or e}") from None
    file = (settings.cache_dir or default_cache_dir()) / f"mesh-{key}.npz"
    hit = _cached_mesh(file)
    if hit is not None:
        pieces, centre = hit
        s = pieces.summary()
        feel = f", {s['feel_pieces']} for the teleop proxy" if "feel_pieces" in s else ""
        progress(f"{label}: cache hit: {s['components']} components {s['methods']}, {s['pieces']} pieces{feel}")
        return hit
    mesh = _load(path, field)
    centre = np.zeros(3)
    if centred:
        centre = robot_centre(path, mesh, field)
        mesh = TriMesh(mesh.vertices - centre, mesh.faces)
    pieces = mesh_pieces(mesh, settings, label=label, planar_half_height=planar_half_height, static=static)
    _store_mesh(file, pieces, centre)
    return pieces, centre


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


def _shapes(decs: tuple[Decomposition, ...], path: Path) -> tuple[Shape, ...]:
    return tuple(
        MeshShape(
            path=str(path),
            vertices=tuple((float(a), float(b), float(c)) for a, b, c in pc.vertices),
            faces=tuple((int(a), int(b), int(c)) for a, b, c in pc.faces),
        )
        for dec in decs
        for pc in dec.pieces
    )


def load_ompl_app(
    path: Path, params: Mapping[str, float], *, settings: DecompositionSettings | None = None
) -> SceneSpec:
    """Load an OMPL.app problem (the `FILE_LOADERS` entry for `.cfg`).

    A start or goal a hair inside an obstacle in the problem's own data is
    moved out within the scene's resolution (`sim.endpoint_shift`).

    Raises:
        SceneError: unreadable file, a missing or unknown [problem] key, a
            missing mesh, or a start or goal in collision that cannot be so moved.
    """
    where = repr(str(path))
    unknown = sorted(set(params) - set(PARAMS))
    if unknown:
        raise SceneError(
            f"OMPL.app problem {str(path)!r} takes only {', '.join(PARAMS)} as parameters, got {', '.join(unknown)}"
        )
    settings = settings or DecompositionSettings()
    counts: dict[str, int] = {}
    for key in PARAMS:
        if key not in params:
            continue
        value = params[key]
        if not (math.isfinite(value) and value >= 1 and value == int(value)):
            raise SceneError(f"OMPL.app problem {str(path)!r}: {key} must be a whole number >= 1, got {value:g}")
        counts[key] = int(value)
    settings = replace(
        settings,
        exact_cells=counts.get("exact_cells", settings.exact_cells),
        feel_pieces=counts.get("feel_pieces", settings.feel_pieces),
    )
    # strict=False: OMPL.app's [planner] sections repeat keys (one entry per planner variant)
    parser = configparser.ConfigParser(interpolation=None, inline_comment_prefixes=("#", ";"), strict=False)
    try:
        parser.read_string(path.read_text(encoding="utf-8"), source=str(path))
    except (OSError, UnicodeDecodeError, configparser.Error) as e:
        raise SceneError(f"cannot read OMPL.app problem {str(path)!r}: {e}") from None
    if not parser.has_section("problem"):
        raise SceneError(f"{str(path)!r}: no [problem] section; an OMPL.app problem needs one")
    problem = dict(parser["problem"])
    ignored: list[str] = []
    for key in problem:
        if key in PROBLEM_KEYS:
            continue
        if key.startswith(READ_PREFIXES) and key not in IGNORED_PROBLEM_KEYS:
            raise SceneError(f"{where} [problem]: unknown key {key!r}; valid: {', '.join(PROBLEM_KEYS)}")
        ignored.append(f"[problem] {key}")
    ignored += [f"[{s}]" for s in parser.sections() if s not in ("problem", "benchmark")]
    if ignored:
        progress(f"{path.name}: not used by Passage (planner and control settings): {', '.join(ignored)}")
    for key in ("robot", "world"):
        if not problem.get(key, "").strip():
            raise SceneError(f"{where} [problem]: missing {key!r} (a mesh file beside the .cfg)")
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
    robot_label = f"robot mesh {robot_path.name!r} of {path.name!r}"
    world_label = f"world mesh {world_path.name!r} of {path.name!r}"
    robot_h, world_h = (PLANAR_ROBOT_HALF_HEIGHT, PLANAR_OBSTACLE_HALF_HEIGHT) if planar else (None, None)
    robot_pieces, centre = load_mesh_pieces(
        robot_path, f"{where} [problem] robot", settings, label=robot_label, planar_half_height=robot_h, centred=True
    )
    world_pieces, _ = load_mesh_pieces(
        world_path, f"{where} [problem] world", settings, label=world_label, planar_half_height=world_h, static=True
    )
    decs: dict[str, Decomposition] = {f"robot_{i}": d for i, d in enumerate(robot_pieces.decompositions)}
    obstacles = []
    for i, dec in enumerate(world_pieces.decompositions):
        name = f"world_{i}"
        decs[name] = dec
        whole = _originals(world_pieces, [i], world_path, world_h)
        obstacles.append(ObstacleSpec(name, _shapes((dec,), world_path), original=whole))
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
        params=dict(params),
        space=space,
        bounds_low=low,
        bounds_high=high,
        start=start,
        goal=goal,
        part=PartSpec(
            Path(robot_path).stem,
            _shapes(robot_pieces.decompositions, robot_path),
            original=_originals(robot_pieces, range(len(robot_pieces.decompositions)), robot_path, robot_h),
            feel=() if (coarse := robot_pieces.feel_decompositions()) is None else _shapes(coarse, robot_path),
            approximate=any(d.approximate for d in robot_pieces.decompositions),
        ),
        obstacles=tuple(obstacles),
        tolerance=max(1e-3, 1e-5 * diag),
        resolution=max(0.05, 5e-4 * diag),
        source=str(path),
        extra={
            "label": label,
            "benchmark": bench,
            "decomposition": {k: d.summary() for k, d in decs.items()},
            "geometry": {"robot": robot_pieces.summary(), "world": world_pieces.summary()},
            "ignored": ignored,
            "ompl_app": {
                "robot": str(robot_path),
                "world": str(world_path),
                "robot_centre": [float(c) for c in centre],
            },
        },
    )
    meshes = {o.name: f"world mesh {world_path.name!r}" for o in obstacles}
    return settle_endpoints(scene, source=path.name, meshes=meshes, note=progress)


def shipped_solution(scene: SceneSpec) -> Path | None:
    """OMPL.app's known solution of ``scene`` (``X.path`` beside its ``X.cfg``), or None when there is none."""
    source = Path(scene.source)
    if source.suffix.lower() != ".cfg":
        return None
    solution = source.with_suffix(".path")
    return solution if solution.is_file() else None


def read_states(path: Path, space: str) -> list[tuple[float, ...]]:
    """States in OMPL.app's solution format: one a line, SE(2) ``x y theta``, SE(3) ``x y z qx qy qz qw``.

    Lines with fewer numbers (blank ones, a trailing newline) are skipped; extra numbers are ignored.

    Raises:
        SceneError: the file cannot be read, or a line holds something other than numbers.
    """
    dim = config_dim(space)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(f"cannot read states {str(path)!r}: {e}") from None
    states = []
    for n, line in enumerate(text.splitlines(), 1):
        try:
            nums = [float(t) for t in line.split()]
        except ValueError:
            raise SceneError(
                f"{str(path)!r} line {n}: expected {dim} numbers a line, got {line.strip()[:60]!r}"
            ) from None
        if len(nums) >= dim:
            states.append(tuple(float(v) for v in normalize_config(space, nums[:dim])))
    return states


FILE_LOADERS[".cfg"] = load_ompl_app

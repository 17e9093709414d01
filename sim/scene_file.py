"""Scene files (`.toml`): any assembly as a planning problem, validated with errors that name the field.

The schema (docs/scenes.md has a full example)::

    name = "peg"                   # optional; default: the file's stem
    space = "se3"                  # "se2" or "se3"
    start = [x, y, z, qx, qy, qz, qw]   # se2: [x, y, yaw]
    goal = [...]
    tolerance = 0.001              # optional [scene units]
    resolution = 0.05              # optional [scene units]

    [bounds]                       # the part origin's position bounds
    low = [...]                    # 2 numbers for se2, 3 for se3
    high = [...]

    [decomposition]                # optional: how concave meshes become convex pieces
    exact = true                   # first cut exactly along the mesh's face planes
    exact_cells = 4000             # ... giving up beyond this many cells, then:
    method = "slice"               # plane slicing (sim.slicing), or "coacd", "vhacd"
    depth = 0.002                  # slicing: how far a piece may bulge (x the mesh's diagonal)
    threshold = 0.05               # CoACD's concavity threshold
    feel_pieces = 256              # a part cut exactly into more also gets a coarse cut for the proxy
    cache = "cache"                # optional folder, relative to this file

    [part]
    name = "peg"
    color = [r, g, b, a]           # optional
    [[part.shapes]]
    box = [hx, hy, hz]             # half extents, or:
    # mesh = "peg.obj"             # .obj / .stl / .dae, relative to this file
    # scale = 1.0                  # or [sx, sy, sz]
    position = [x, y, z]           # optional, in the owner's frame
    orientation = [qx, qy, qz, qw] # optional, xyzw

    [[obstacles]]
    name = "block"
    group = "frame"                # optional: obstacles of one group are one obstacle to the
                                   # teleop's relaxed rules (a wall with a hole, built of boxes)
    [[obstacles.shapes]]
    ...                            # as the part's; obstacles are in the world frame
    # concave = true               # keep this obstacle mesh as its own triangles
                                   # (exact; `sim.world.World` finds a part inside
                                   # it with an inside test, see `sim.inside`)

Every mesh is split into convex pieces (`sim.decompose.decompose`, cached by
content hash) unless it is convex already; the error of each decomposition is
kept in ``SceneSpec.extra["decomposition"]``. The scene's name is the file's
absolute path, so recordings made in it load it again. Start and goal must be
in bounds and out of collision: the error says which, and with which obstacle.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim.decompose import Decomposition, DecompositionSettings, decompose, feel_cut
from sim.endpoint_shift import check_endpoints
from sim.errors import SceneError
from sim.mesh import load_mesh
from sim.scenes import FILE_LOADERS
from sim.space import CONFIG_DIM, POSITION_DIM, SpaceName
from sim.spec import BoxShape, MeshShape, ObstacleSpec, PartSpec, Quat, SceneSpec, Shape, Vec3

TOP_KEYS = ("name", "space", "start", "goal", "tolerance", "resolution", "bounds", "decomposition", "part", "obstacles")
BOUNDS_KEYS = ("low", "high")
DECOMPOSITION_KEYS = (
    "method",
    "threshold",
    "depth",
    "resolution",
    "max_pieces",
    "cache",
    "exact",
    "exact_cells",
    "feel_pieces",
)
BODY_KEYS = ("name", "color", "shapes")
OBSTACLE_KEYS = (*BODY_KEYS, "group")
SHAPE_KEYS = ("box", "mesh", "scale", "position", "orientation", "concave")
REQUIRED_TOP = ("space", "start", "goal", "bounds", "part", "obstacles")


def _keys(table: Mapping[str, Any], valid: tuple[str, ...], where: str) -> None:
    for key in table:
        if key not in valid:
            raise SceneError(f"{where}: unknown key {key!r}; valid: {', '.join(valid)}")


def _table(value: object, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise SceneError(f"{where}: must be a table, got {type(value).__name__}")
    return value


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{where}: must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or abs(v) > 1e9:
        raise SceneError(f"{where}: must be a finite number of magnitude <= 1e9, got {value!r}")
    return v


def _vector(value: object, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise SceneError(f"{where}: must be a list of {n} numbers, got {value!r}")
    return tuple(_number(v, f"{where}[{i}]") for i, v in enumerate(value))


def _string(value: object, where: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise SceneError(f"{where}: must be a non-empty string, got {value!r}")
    return value


def _quaternion(value: object, where: str) -> Quat:
    q = _vector(value, 4, where)
    n = math.sqrt(sum(v * v for v in q))
    if n < 1e-9:
        raise SceneError(f"{where}: a quaternion [qx, qy, qz, qw] must not be zero")
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def _vec3(value: object, where: str) -> Vec3:
    v = _vector(value, 3, where)
    return (v[0], v[1], v[2])


@dataclass(frozen=True)
class _Context:
    """What shape parsing needs: the scene file's folder and the decomposition settings."""

    folder: Path
    settings: DecompositionSettings


def _mesh_shapes(
    table: Mapping[str, Any], where: str, ctx: _Context, *, allow_concave: bool, out: dict[str, Decomposition]
) -> tuple[list[Shape], Shape, list[Shape]]:
    rel = _string(table["mesh"], f"{where}.mesh")
    path = (ctx.folder / rel).resolve()
    raw_scale = table.get("scale", 1.0)
    if isinstance(raw_scale, list):
        scale = _vec3(raw_scale, f"{where}.scale")
    else:
        s = _number(raw_scale, f"{where}.scale")
        scale = (s, s, s)
    if any(abs(s) < 1e-9 for s in scale):
        raise SceneError(f"{where}.scale: must not be zero, got {raw_scale!r}")
    position = _vec3(table.get("position", [0.0, 0.0, 0.0]), f"{where}.position")
    orientation = _quaternion(table.get("orientation", [0.0, 0.0, 0.0, 1.0]), f"{where}.orientation")
    concave = table.get("concave", False)
    if not isinstance(concave, bool):
        raise SceneError(f"{where}.concave: must be true or false, got {concave!r}")
    if concave and not allow_concave:
        raise SceneError(f"{where}.concave: only obstacle meshes may stay concave (the part is decomposed)")
    mesh = load_mesh(path, scale, field=f"{where}.mesh")
    whole = MeshShape.from_arrays(str(path), mesh.vertices, mesh.faces, position, orientation)
    if concave:
        return [whole], whole, [whole]
    dec = decompose(mesh, ctx.settings)
    out[where] = dec
    # only a part (never concave) gets coarse pieces for the proxy
    coarse = None if allow_concave else feel_cut(mesh, dec, ctx.settings, label=f"{where}.mesh")
    if coarse is not None:
        out[f"{where} (feel)"] = coarse

    def shapes(d: Decomposition) -> list[Shape]:
        return [MeshShape.from_arrays(str(path), pc.vertices, pc.faces, position, orientation) for pc in d.pieces]

    pieces = shapes(dec)
    return pieces, whole, pieces if coarse is None else shapes(coarse)


def _shape(
    table: Mapping[str, Any], where: str, ctx: _Context, *, allow_concave: bool, out: dict[str, Decomposition]
) -> tuple[list[Shape], Shape, list[Shape]]:
    """A shape's convex children, the shape as given, and its coarse children for the proxy (`PartSpec.feel`)."""
    table = _table(table, where)
    _keys(table, SHAPE_KEYS, where)
    if ("box" in table) == ("mesh" in table):
        raise SceneError(f"{where}: give exactly one of 'box' (half extents) or 'mesh' (a file)")
    if "mesh" in table:
        return _mesh_shapes(table, where, ctx, allow_concave=allow_concave, out=out)
    for key in ("scale", "concave"):
        if key in table:
            raise SceneError(f"{where}.{key}: only meshes take {key!r}")
    half = _vec3(table["box"], f"{where}.box")
    if not all(h > 0 for h in half):
        raise SceneError(f"{where}.box: half extents must be > 0, got {list(half)}")
    position = _vec3(table.get("position", [0.0, 0.0, 0.0]), f"{where}.position")
    orientation = _quaternion(table.get("orientation", [0.0, 0.0, 0.0, 1.0]), f"{where}.orientation")
    box = BoxShape(half, position, orientation)
    return [box], box, [box]


def _color(value: object, where: str, default: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    if value is None:
        return default
    c = _vector(value, 4, where)
    if not all(0.0 <= v <= 1.0 for v in c):
        raise SceneError(f"{where}: RGBA values must be in [0, 1], got {list(c)}")
    return (c[0], c[1], c[2], c[3])


def _body(
    value: object,
    where: str,
    ctx: _Context,
    *,
    default_name: str,
    allow_concave: bool,
    out: dict[str, Decomposition],
    keys: tuple[str, ...] = BODY_KEYS,
) -> tuple[str, tuple[Shape, ...], object, tuple[Shape, ...], tuple[Shape, ...]]:
    """A body's name, convex children, colour, original shapes and coarse children (each empty when the children serve)."""
    table = _table(value, where)
    _keys(table, keys, where)
    name = _string(table.get("name", default_name), f"{where}.name")
    raw = table.get("shapes")
    if not isinstance(raw, list) or not raw:
        raise SceneError(f"{where}.shapes: needs at least one shape ([[{where}.shapes]] with box or mesh)")
    shapes: list[Shape] = []
    original: list[Shape] = []
    coarse: list[Shape] = []
    for i, s in enumerate(raw):
        pieces, whole, feel = _shape(s, f"{where}.shapes[{i}]", ctx, allow_concave=allow_concave, out=out)
        shapes.extend(pieces)
        original.append(whole)
        coarse.extend(feel)
    if len(raw) > 1 and any(isinstance(t, Mapping) and t.get("concave") is True for t in raw):
        raise SceneError(f"{where}: a concave mesh (concave = true) must be the obstacle's only shape")
    kept = () if original == shapes else tuple(original)
    return name, tuple(shapes), table.get("color"), kept, () if coarse == shapes else tuple(coarse)


def _settings(value: object, folder: Path) -> DecompositionSettings:
    table = _table(value, "decomposition")
    _keys(table, DECOMPOSITION_KEYS, "decomposition")
    method = _string(table.get("method", "slice"), "decomposition.method")
    depth = _number(table.get("depth", 0.002), "decomposition.depth")
    threshold = _number(table.get("threshold", 0.05), "decomposition.threshold")
    resolution = _number(table.get("resolution", 100_000), "decomposition.resolution")
    max_pieces = _number(table.get("max_pieces", -1), "decomposition.max_pieces")
    exact = table.get("exact", True)
    if not isinstance(exact, bool):
        raise SceneError(f"decomposition.exact must be true or false, got {exact!r}")
    exact_cells = _number(table.get("exact_cells", DecompositionSettings.exact_cells), "decomposition.exact_cells")
    feel = _number(table.get("feel_pieces", DecompositionSettings.feel_pieces), "decomposition.feel_pieces")
    cache = table.get("cache")
    cache_dir = None if cache is None else (folder / _string(cache, "decomposition.cache")).expanduser()
    return DecompositionSettings(
        method=method,
        threshold=threshold,
        depth=depth,
        resolution=int(resolution),
        max_pieces=int(max_pieces),
        cache_dir=cache_dir,
        exact=exact,
        exact_cells=int(exact_cells),
        feel_pieces=int(feel),
    )


def parse_scene(data: Mapping[str, Any], *, path: Path, check: bool = True) -> SceneSpec:
    """A scene from the parsed TOML ``data`` of the file at ``path``.

    Args:
        data: The file's top-level table.
        path: The scene file (its folder anchors relative mesh paths).
        check: Also check that start and goal are in bounds and collision-free
            (opens a PyBullet DIRECT client briefly).

    Raises:
        SceneError: the first problem found, naming its field.
    """
    where = str(path)
    _keys(data, TOP_KEYS, "scene file")
    for key in REQUIRED_TOP:
        if key not in data:
            raise SceneError(f"scene file: missing {key!r}; required: {', '.join(REQUIRED_TOP)}")
    raw_space = data["space"]
    if raw_space not in ("se2", "se3"):
        raise SceneError(f"space: must be one of {', '.join(CONFIG_DIM)}, got {raw_space!r}")
    space: SpaceName = "se2" if raw_space == "se2" else "se3"
    name = str(path.resolve())
    if "name" in data:
        _string(data["name"], "name")
    k = POSITION_DIM[space]
    dim = CONFIG_DIM[space]
    bounds = _table(data["bounds"], "bounds")
    _keys(bounds, BOUNDS_KEYS, "bounds")
    for key in BOUNDS_KEYS:
        if key not in bounds:
            raise SceneError(f"bounds: missing {key!r}")
    low = _vector(bounds["low"], k, "bounds.low")
    high = _vector(bounds["high"], k, "bounds.high")
    for i, (lo, hi) in enumerate(zip(low, high)):
        if not lo < hi:
            raise SceneError(f"bounds: low[{i}] = {lo:g} must be below high[{i}] = {hi:g}")
    start = _vector(data["start"], dim, "start")
    goal = _vector(data["goal"], dim, "goal")
    for label, q in (("start", start), ("goal", goal)):
        if space == "se3" and math.sqrt(sum(v * v for v in q[3:])) < 1e-9:
            raise SceneError(f"{label}: the quaternion [qx, qy, qz, qw] must not be zero")
        if any(not (lo <= v <= hi) for v, lo, hi in zip(q[:k], low, high)):
            raise SceneError(f"{label}: position {list(q[:k])} is outside the bounds {list(low)} .. {list(high)}")
    tolerance = _number(data.get("tolerance", 1e-3), "tolerance")
    resolution = _number(data.get("resolution", 0.05), "resolution")
    if tolerance < 0:
        raise SceneError(f"tolerance: must be >= 0, got {tolerance:g}")
    if resolution <= 0:
        raise SceneError(f"resolution: must be > 0, got {resolution:g}")
    folder = path.resolve().parent
    ctx = _Context(folder, _settings(data.get("decomposition", {}), folder))
    decompositions: dict[str, Decomposition] = {}
    part_name, part_shapes, part_color, part_original, part_feel = _body(
        data["part"], "part", ctx, default_name="part", allow_concave=False, out=decompositions
    )
    part_decompositions = [d for w, d in decompositions.items() if not w.endswith("(feel)")]
    raw_obs = data["obstacles"]
    if not isinstance(raw_obs, list) or not raw_obs:
        raise SceneError("obstacles: needs at least one obstacle ([[obstacles]] with shapes)")
    obstacles: list[ObstacleSpec] = []
    for i, o in enumerate(raw_obs):
        where_o = f"obstacles[{i}]"
        oname, oshapes, ocolor, oorig, _ = _body(
            o, where_o, ctx, default_name=f"obstacle_{i}", allow_concave=True, out=decompositions, keys=OBSTACLE_KEYS
        )
        color = _color(ocolor, f"{where_o}.color", (0.55, 0.57, 0.62, 1.0))
        group = o.get("group") if isinstance(o, Mapping) else None
        group = None if group is None else _string(group, f"{where_o}.group")
        obstacles.append(ObstacleSpec(oname, oshapes, color, original=oorig, group=group))
    names = [o.name for o in obstacles]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise SceneError(f"obstacles: names must be unique; {dupes[0]!r} is used twice")
    part = PartSpec(
        part_name,
        part_shapes,
        _color(part_color, "part.color", (0.95, 0.55, 0.15, 1.0)),
        original=part_original,
        feel=part_feel,
        approximate=any(d.approximate for d in part_decompositions),
    )
    extra: dict[str, object] = {"label": data.get("name", path.stem)}
    if decompositions:
        extra["decomposition"] = {w: d.summary() for w, d in decompositions.items()}
    scene = SceneSpec(
        name=name,
        params={},
        space=space,
        bounds_low=low,
        bounds_high=high,
        start=start,
        goal=goal,
        part=part,
        obstacles=tuple(obstacles),
        tolerance=tolerance,
        resolution=resolution,
        source=where,
        extra=extra,
    )
    if check:
        check_endpoints(scene, source=path.name, meshes={})
    return scene


def load_scene_file(path: Path, params: Mapping[str, float]) -> SceneSpec:
    """Load a `.toml` scene file (the `FILE_LOADERS` entry).

    Raises:
        SceneError: unreadable or invalid file, parameters given (scene files take none).
    """
    if params:
        raise SceneError(f"scene file {str(path)!r} takes no parameters, got {', '.join(sorted(params))}")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(f"cannot read scene file {str(path)!r}: {e}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{str(path)!r} is not valid TOML: {e}") from None
    return parse_scene(data, path=path)


FILE_LOADERS[".toml"] = load_scene_file

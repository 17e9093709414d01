"""Built-in scenes and the scene registry (names -> builders), plus scene loading."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path

from sim.errors import SceneError, finite_number
from sim.spec import BoxShape, ObstacleSpec, PartSpec, SceneSpec

#: Half-height [scene units] of 2D obstacles along z: tall, so penetration is in-plane.
OBSTACLE_HALF_HEIGHT = 50.0
#: Half-height [scene units] of a 2D part along z.
PART_HALF_HEIGHT = 40.0

#: L part dimensions [scene units], from the paper's Fig. 4 (docs/scenes.md).
ARM_THICKNESS = 4.5
LONG_ARM = 27.0
SHORT_ARM = 13.0
WALL_THICKNESS = 7.0
WALL_SPAN = 30.0


def l_part(*, depth_half: float, name: str = "L") -> PartSpec:
    """The L part: a long arm along x centred on the origin, a short arm up +y at its +x end.

    Args:
        depth_half: Half size along z [scene units] (tall for 2D, the arm's
            half thickness for 3D).
        name: Part name.
    """
    t = ARM_THICKNESS / 2.0
    long_arm = BoxShape(half_extents=(LONG_ARM / 2.0, t, depth_half))
    short_x = LONG_ARM / 2.0 - t
    short_y = -t + SHORT_ARM / 2.0
    short_arm = BoxShape(half_extents=(t, SHORT_ARM / 2.0, depth_half), position=(short_x, short_y, 0.0))
    return PartSpec(name=name, shapes=(long_arm, short_arm))


def _radius(params: Mapping[str, float], *, low: float, high: float) -> float:
    r = params.get("radius", 5.0)
    if not isinstance(r, (int, float)) or isinstance(r, bool) or not math.isfinite(r):
        raise SceneError(f"radius must be a number, got {r!r}")
    if not (low < r < high):
        raise SceneError(f"radius must be in ({low:g}, {high:g}) so the wall can hold the hole, got {r:g}")
    return float(r)


def _check_keys(name: str, params: Mapping[str, float], valid: tuple[str, ...]) -> None:
    bad = sorted(set(params) - set(valid))
    if bad:
        raise SceneError(f"scene {name!r} has no parameter {bad[0]!r}; valid: {', '.join(valid)}")


def lhole(params: Mapping[str, float]) -> SceneSpec:
    """The paper's 2D scene: an L part through a hole of half-width ``radius`` in a wall."""
    _check_keys("lhole", params, ("radius",))
    r = _radius(params, low=0.0, high=WALL_SPAN)
    h = OBSTACLE_HALF_HEIGHT
    half_w = WALL_THICKNESS / 2.0
    half_span = (WALL_SPAN - r) / 2.0
    top = ObstacleSpec("wall_top", (BoxShape((half_w, half_span, h), (0.0, r + half_span, 0.0)),), group="wall")
    bottom = ObstacleSpec("wall_bottom", (BoxShape((half_w, half_span, h), (0.0, -r - half_span, 0.0)),), group="wall")
    return SceneSpec(
        name="lhole",
        params={"radius": r},
        space="se2",
        bounds_low=(-45.0, -30.0),
        bounds_high=(45.0, 30.0),
        start=(-25.0, 0.0, 0.0),
        goal=(25.0, 0.0, 0.0),
        part=l_part(depth_half=PART_HALF_HEIGHT),
        obstacles=(top, bottom),
    )


def lhole3d(params: Mapping[str, float]) -> SceneSpec:
    """The 3D scene: the L part (4.5 x 4.5 arms) through a square hole of half-width ``radius``."""
    _check_keys("lhole3d", params, ("radius",))
    r = _radius(params, low=0.0, high=WALL_SPAN)
    half_w = WALL_THICKNESS / 2.0
    s = WALL_SPAN
    band = (s - r) / 2.0
    obstacles = (
        ObstacleSpec("plate_top", (BoxShape((half_w, s, band), (0.0, 0.0, r + band)),), group="plate"),
        ObstacleSpec("plate_bottom", (BoxShape((half_w, s, band), (0.0, 0.0, -r - band)),), group="plate"),
        ObstacleSpec("plate_left", (BoxShape((half_w, band, r), (0.0, r + band, 0.0)),), group="plate"),
        ObstacleSpec("plate_right", (BoxShape((half_w, band, r), (0.0, -r - band, 0.0)),), group="plate"),
    )
    return SceneSpec(
        name="lhole3d",
        params={"radius": r},
        space="se3",
        bounds_low=(-45.0, -30.0, -30.0),
        bounds_high=(45.0, 30.0, 30.0),
        start=(-25.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        goal=(25.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        part=l_part(depth_half=ARM_THICKNESS / 2.0),
        obstacles=obstacles,
    )


#: Built-in scene names -> builders.
BUILTIN_SCENES: dict[str, Callable[[Mapping[str, float]], SceneSpec]] = {
    "lhole": lhole,
    "lhole3d": lhole3d,
}

#: Scene-file suffixes -> loaders (filled by `sim.scene_file` to keep imports light).
FILE_LOADERS: dict[str, Callable[[Path, Mapping[str, float]], SceneSpec]] = {}


def parse_params(items: list[str] | tuple[str, ...]) -> dict[str, float]:
    """``["radius=5", ...]`` as ``{"radius": 5.0}``; a bad item raises `SceneError`."""
    out: dict[str, float] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SceneError(f"a parameter is key=value, got {item!r}")
        out[key.strip()] = finite_number(value, f"parameter {key!r}", SceneError)
    return out


def load_scene(name_or_path: str, params: Mapping[str, float] | None = None) -> SceneSpec:
    """A built-in scene by name, or a scene file (`.toml`, `.cfg`) by path.

    Raises:
        SceneError: unknown name, unreadable file, or bad parameters.
    """
    params = dict(params or {})
    builder = BUILTIN_SCENES.get(name_or_path)
    if builder is not None:
        return builder(params)
    path = Path(name_or_path)
    loader = FILE_LOADERS.get(path.suffix.lower())
    if loader is None:
        raise SceneError(
            f"unknown scene {name_or_path!r}; valid: {', '.join(BUILTIN_SCENES)}, or a scene file "
            f"({', '.join(FILE_LOADERS) or 'none registered'})"
        )
    if not path.is_file():
        raise SceneError(f"scene file {name_or_path!r} does not exist")
    return loader(path, params)

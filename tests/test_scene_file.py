"""Scene files (.toml): boxes and decomposed meshes in real PyBullet worlds, errors that name the field, fuzzing."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim import MeshShape, SceneError, World, load_scene
from sim.decompose import coverage_error, decompose
from sim.mesh import TriMesh, convex_inside, is_convex
from sim.scene_file import REQUIRED_TOP, TOP_KEYS, parse_scene
from sim.scenes import lhole3d
from sim.spec import SceneSpec
from tests import geometry_model as gm


def triangulate(poly: np.ndarray) -> list[tuple[int, int, int]]:
    """Ear clipping of a simple counter-clockwise polygon."""
    idx = list(range(len(poly)))
    tris: list[tuple[int, int, int]] = []

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    while len(idx) > 3:
        for k in range(len(idx)):
            i, j, m = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            if cross(poly[i], poly[j], poly[m]) <= 0:
                continue
            inside = any(
                cross(poly[i], poly[j], poly[t]) > 0
                and cross(poly[j], poly[m], poly[t]) > 0
                and cross(poly[m], poly[i], poly[t]) > 0
                for t in idx
                if t not in (i, j, m)
            )
            if not inside:
                tris.append((i, j, m))
                idx.pop(k)
                break
    tris.append((idx[0], idx[1], idx[2]))
    return tris


def prism(poly: list[tuple[float, float]], z0: float, z1: float) -> TriMesh:
    """A closed, outward-oriented prism over a counter-clockwise polygon, z from z0 to z1."""
    p = np.asarray(poly, dtype=np.float64)
    n = len(p)
    verts = np.vstack([np.c_[p, np.full(n, z0)], np.c_[p, np.full(n, z1)]])
    faces: list[tuple[int, int, int]] = []
    for a, b, c in triangulate(p):
        faces.append((a, c, b))
        faces.append((a + n, b + n, c + n))
    for i in range(n):
        j = (i + 1) % n
        faces.append((i, j, j + n))
        faces.append((i, j + n, i + n))
    return TriMesh(verts, np.asarray(faces, dtype=np.int64))


def l_outline() -> list[tuple[float, float]]:
    """The lhole L part's outline (docs/scenes.md): long arm 27 along x, short arm 13 up +y at +x."""
    return [(-13.5, -2.25), (13.5, -2.25), (13.5, 10.75), (9.0, 10.75), (9.0, 2.25), (-13.5, 2.25)]


def write_obj(path: Path, mesh: TriMesh) -> Path:
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def lhole3d_file(tmp_path: Path, *, radius: float = 5.0, **overrides: object) -> Path:
    """lhole3d as a scene file: box plates, the L part as a concave .obj mesh."""
    write_obj(tmp_path / "l.obj", prism(l_outline(), -2.25, 2.25))
    spec = lhole3d({"radius": radius})
    obstacles = [
        {"name": o.name, "shapes": [{"box": list(s.half_extents), "position": list(s.position)} for s in o.shapes]}
        for o in spec.obstacles
    ]
    data: dict[str, object] = {
        "name": "lhole3d-mesh",
        "space": "se3",
        "start": list(spec.start),
        "goal": list(spec.goal),
        "bounds": {"low": list(spec.bounds_low), "high": list(spec.bounds_high)},
        "decomposition": {"cache": "cache"},
        "part": {"name": "L", "shapes": [{"mesh": "l.obj"}]},
        "obstacles": obstacles,
    }
    data.update(overrides)
    path = tmp_path / "scene.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def test_mesh_part_gives_the_depths_of_its_boxes(tmp_path: Path) -> None:
    scene = load_scene(str(lhole3d_file(tmp_path)))
    dec = scene.extra["decomposition"]["part.shapes[0]"]  # type: ignore[index]
    assert dec["pieces"] >= 2 and abs(dec["volume_error"]) < 0.02
    rng = np.random.default_rng(3)
    with World(scene) as mesh_world, World(lhole3d({"radius": 5.0})) as box_world:
        near = 0
        for _ in range(120):
            axis = rng.standard_normal(3)
            angle = rng.uniform(-0.6, 0.6)
            s = math.sin(angle / 2) / np.linalg.norm(axis)
            q = [rng.uniform(-8, 8), rng.uniform(-6, 6), rng.uniform(-6, 6), *(axis * s), math.cos(angle / 2)]
            a = mesh_world.signed_distance(q, 3.0)
            b = box_world.signed_distance(q, 3.0)
            if abs(b) > 0.05:  # colliding exactly where the boxes collide
                assert (a < 0) == (b < 0), (q, a, b)
            if b > -1.0:  # deep inside, the depth depends on where the L is cut into pieces
                assert abs(a - b) < 0.05, (q, a, b)
                near += 1
    assert near > 20


def test_a_part_cut_by_the_slicer_is_marked_approximate_and_an_exact_cut_is_not(tmp_path: Path) -> None:
    exact = load_scene(str(lhole3d_file(tmp_path)))
    sliced = load_scene(str(lhole3d_file(tmp_path, decomposition={"cache": "cache", "exact": False})))
    methods = [s.extra["decomposition"]["part.shapes[0]"]["method"] for s in (exact, sliced)]  # type: ignore[index]
    assert methods == ["bsp", "slice"]
    assert [s.part.approximate for s in (exact, sliced)] == [False, True]
    assert all(isinstance(o, MeshShape) for o in sliced.part.original)  # the triangles its world checks again


def test_decomposition_is_cached_by_content(tmp_path: Path) -> None:
    mesh = prism(l_outline(), -2.25, 2.25)
    from sim.decompose import DecompositionSettings

    settings = DecompositionSettings(cache_dir=tmp_path / "c")
    first = decompose(mesh, settings)
    second = decompose(mesh, settings)
    assert not first.cached and second.cached
    assert len(list((tmp_path / "c").glob("*.npz"))) == 1
    assert all(is_convex(p) for p in second.pieces)
    err = coverage_error(mesh, second.pieces, samples=4000)
    assert err["excess"] < 0.03 and err["missed"] < 0.03


def test_convex_mesh_is_kept_whole(tmp_path: Path) -> None:
    box = prism([(0, 0), (2, 0), (2, 1), (0, 1)], 0, 3)
    dec = decompose(box)
    assert dec.method == "convex" and len(dec.pieces) == 1
    assert convex_inside(dec.pieces[0], np.array([[1.0, 0.5, 1.5], [3.0, 0.5, 1.5]])).tolist() == [True, False]


def test_concave_obstacle_mesh_is_decomposed_and_penetrable(tmp_path: Path) -> None:
    # a U-shaped obstacle (concave) and a box part pushed 0.5 into its left prong
    write_obj(tmp_path / "u.obj", prism([(0, 0), (9, 0), (9, 9), (6, 9), (6, 3), (3, 3), (3, 9), (0, 9)], -2, 2))
    data = {
        "space": "se3",
        "start": [-10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        "goal": [4.5, 6.5, 0.0, 0.0, 0.0, 0.0, 1.0],
        "bounds": {"low": [-20, -20, -20], "high": [20, 20, 20]},
        "decomposition": {"cache": "cache"},
        "part": {"shapes": [{"box": [1.0, 1.0, 1.0]}]},
        "obstacles": [{"name": "u", "shapes": [{"mesh": "u.obj"}]}],
    }
    (tmp_path / "u.toml").write_text(tomli_w.dumps(data))
    scene = load_scene(str(tmp_path / "u.toml"))
    assert len(scene.obstacles[0].shapes) >= 3
    with World(scene) as world:
        assert world.is_valid(scene.goal)  # inside the U, between the prongs
        d = world.signed_distance([2.0 + 1.0 - 0.5 + 1.0, 6.5, 0.0, 0, 0, 0, 1], 1.0)  # x-face 0.5 into x = 3
        assert d == pytest.approx(-0.5, abs=0.02)
        # fully inside the base: a concave trimesh would give nothing; the pieces give the depth
        assert world.signed_distance([4.5, 1.5, 0.0, 0, 0, 0, 1], 1.0) < -0.9


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ({"colour": 1}, "'colour'"),
        ({"space": "se4"}, "space"),
        ({"start": [0.0, 0.0]}, "start"),
        ({"goal": [100.0, 0.0, 0.0, 0, 0, 0, 1]}, "goal"),
        ({"bounds": {"low": [0, 0, 0], "high": [1, 1, 1], "mid": 2}}, "'mid'"),
        ({"part": {"shapes": [{"mesh": "missing.obj"}]}}, "part.shapes[0].mesh"),
        ({"part": {"shapes": [{"box": [1, 1, 1], "scale": 2}]}}, "part.shapes[0].scale"),
        ({"part": {"shapes": [{"box": [1, -1, 1]}]}}, "part.shapes[0].box"),
        ({"part": {"shapes": [{"mesh": "l.obj", "concave": True}]}}, "part.shapes[0].concave"),
        ({"obstacles": []}, "obstacles"),
        ({"decomposition": {"method": "magic"}}, "magic"),
        ({"decomposition": {"exact": "yes"}}, "decomposition.exact"),
        ({"decomposition": {"exact_cells": 0}}, "exact_cells"),
    ],
)
def test_errors_name_the_bad_field(tmp_path: Path, override: dict[str, object], field: str) -> None:
    path = lhole3d_file(tmp_path, **override)
    with pytest.raises(SceneError) as e:
        load_scene(str(path))
    assert field in str(e.value)


def test_unknown_key_lists_the_valid_ones(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"unknown key 'colour'; valid: name, space, start, goal"):
        load_scene(str(lhole3d_file(tmp_path, colour=[1, 0, 0, 1])))


@pytest.mark.parametrize(
    ("label", "q", "obstacle"),
    [("start", (0.0, 12.0, 0.0), "plate_left"), ("goal", (0.0, 0.0, -12.0), "plate_bottom")],
)
def test_an_endpoint_in_collision_names_the_obstacle_and_a_free_pose_to_write(
    tmp_path: Path, label: str, q: tuple[float, float, float], obstacle: str
) -> None:
    config = [*q, 0.0, 0.0, 0.0, 1.0]
    path = lhole3d_file(tmp_path, **{label: config})
    depth = gm.penetration(config, 5.0)
    with pytest.raises(SceneError) as info:
        load_scene(str(path))
    message = str(info.value)
    assert "\n" not in message
    found = re.match(rf"{label}: .* in collision with obstacle '{obstacle}', ([\d.]+) deep", message)
    assert found and float(found.group(1)) == pytest.approx(depth, abs=0.01), message
    assert f"the file gives them too (coal): scene.toml's {label} is in collision" in message
    # the pose it names is written as the file writes it, and is free by the analytic plates
    listed = re.search(rf"move it in scene.toml: {label} = \[([^\]]*)\] is free", message)
    assert listed, message
    free = [float(v) for v in listed.group(1).split(",")]
    assert len(free) == 7 and free[3:] == config[3:]
    assert gm.penetration(free, 5.0) <= 1e-3


def test_parameters_are_refused(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="takes no parameters"):
        load_scene(str(lhole3d_file(tmp_path)), {"radius": 6.0})


def test_shipped_example_scene_loads_and_its_start_is_valid() -> None:
    path = Path(__file__).resolve().parent.parent / "scenes" / "lhole3d_mesh.toml"
    scene = load_scene(str(path))
    assert scene.space == "se3" and scene.extra["label"] == "lhole3d-mesh"
    with World(scene) as world:
        assert world.is_valid(scene.start) and world.is_valid(scene.goal)


_values = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 5) | st.floats(allow_nan=True) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=8) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=12,
)
_keys_st = st.sampled_from(["space", "start", "goal", "bounds", "part", "obstacles", "tolerance", "name", "zzz"])


def _assert_names_a_field_or_the_file(e: SceneError, path: Path) -> None:
    """A scene error is one line that says where: a field of the file (or a key it lacks), or the file."""
    msg = str(e)
    assert "\n" not in msg.strip()
    assert str(path) in msg or any(k in msg for k in (*TOP_KEYS, "scene file")), msg


def _assert_well_formed(scene: SceneSpec) -> None:
    """What an accepted scene promises: a known space, start and goal in bounds, at least one obstacle."""
    assert scene.space in ("se2", "se3") and scene.obstacles
    k = len(scene.bounds_low)
    for q in (scene.start, scene.goal):
        assert all(lo <= v <= hi for v, lo, hi in zip(q[:k], scene.bounds_low, scene.bounds_high))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.text(max_size=200))
def test_any_text_is_a_scene_or_a_scene_error(tmp_path: Path, text: str) -> None:
    path = tmp_path / "fuzz.toml"
    path.write_text(text, encoding="utf-8")
    try:
        scene = load_scene(str(path))
    except SceneError as e:
        _assert_names_a_field_or_the_file(e, path)
    else:
        _assert_well_formed(scene)


@settings(max_examples=150, deadline=None)
@given(st.dictionaries(_keys_st, _values, max_size=7))
def test_any_table_is_a_scene_or_a_scene_error_naming_the_field(data: dict[str, object]) -> None:
    clean = {k: v for k, v in data.items() if v is not None}
    path = Path("/nonexistent/fuzz.toml")
    try:
        scene = parse_scene(clean, path=path)
    except SceneError as e:
        msg = str(e)
        _assert_names_a_field_or_the_file(e, path)
        # keys are checked first: an unknown one is what is named; else a missing required one
        if "zzz" in clean:
            assert "unknown key 'zzz'" in msg, msg
        elif not set(REQUIRED_TOP) <= set(clean):
            assert "missing" in msg and msg.split("'")[1] in REQUIRED_TOP and msg.split("'")[1] not in clean, msg
    else:
        _assert_well_formed(scene)


def test_a_good_table_with_one_field_broken_names_that_field(tmp_path: Path) -> None:
    import tomllib

    good = tomllib.loads(lhole3d_file(tmp_path).read_text())
    _assert_well_formed(parse_scene(good, path=tmp_path / "good.toml"))
    for key, bad in (("start", [1, 2]), ("tolerance", -1.0), ("space", "se4"), ("bounds", {"low": [0, 0, 0]})):
        with pytest.raises(SceneError, match=key):
            parse_scene({**good, key: bad}, path=tmp_path / "bad.toml")

"""A start or goal a hair inside an obstacle: moved out when the problem's own data puts it there, else named.

The problems are built here in OMPL.app's format (a box robot, two box
obstacles); the oracle is the boxes' overlap, computed analytically.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
import trimesh

from sim import BoxShape, MeshShape, ObstacleSpec, PartSpec, SceneError, SceneSpec, load_scene
from sim.endpoint_shift import settle_endpoints
from tests.test_ompl_app import WORLD_BOXES, box_mesh, problem_text, write_dae

#: The robot: a box of these half extents, modelled off the origin (the loader centres it).
ROBOT_HALF = (1.0, 0.5, 0.5)


def overlap_depth(centre: np.ndarray, half: np.ndarray, box_centre: np.ndarray, box_half: np.ndarray) -> float:
    """How deep two axis-aligned boxes overlap: the least overlap over the axes (<= 0: apart or touching)."""
    over = np.minimum(centre + half, box_centre + box_half) - np.maximum(centre - half, box_centre - box_half)
    return float(over.min())


def deepest(position: Sequence[float]) -> float:
    """The unturned robot's deepest overlap with the world's boxes at ``position``."""
    return max(
        overlap_depth(np.asarray(position), np.asarray(ROBOT_HALF), np.asarray(c), np.asarray(h))
        for c, h in WORLD_BOXES
    )


def box_problem(folder: Path, goal_x: float) -> Path:
    """OMPL.app's format: a box robot from (-8, 0, 0) to (goal_x, 0, 0), unturned, beside world box 0 (x <= 2)."""
    write_dae(folder / "robot.dae", box_mesh((3.0, -4.0, 6.0), ROBOT_HALF), z_up=True)
    world = trimesh.util.concatenate([box_mesh(c, h) for c, h in WORLD_BOXES])
    assert isinstance(world, trimesh.Trimesh)
    write_dae(folder / "world.dae", world, z_up=True)
    path = folder / "box.cfg"
    path.write_text(problem_text("box", start=(-8.0, 0.0, 0.0), goal=(goal_x, 0.0, 0.0)))
    return path


def test_a_goal_a_hair_inside_the_data_loads_moved_out_and_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("PASSAGE_CACHE", str(tmp_path / "cache"))
    goal_x = 2.0 + ROBOT_HALF[0] - 0.02  # 0.02 into world box 0, below the resolution (0.05)
    assert deepest((goal_x, 0.0, 0.0)) == pytest.approx(0.02)
    scene = load_scene(str(box_problem(tmp_path, goal_x)))
    assert scene.start == (-8.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    moved = scene.goal
    shift = float(np.linalg.norm(np.subtract(moved[:3], (goal_x, 0.0, 0.0))))
    assert moved[3:] == (0.0, 0.0, 0.0, 1.0)
    # free by the analytic boxes, within the tolerance; moved about the depth (PyBullet's margins add 0.002)
    assert deepest(moved[:3]) <= scene.tolerance
    assert 0.02 - scene.tolerance <= shift <= 0.02 + 5 * scene.tolerance < scene.resolution
    err = capsys.readouterr().err
    line = next(s for s in err.splitlines() if "goal:" in s)
    assert re.search(r"goal: .* obstacle 'world_\d' of world mesh 'world.dae', 0\.02\d* deep", line)
    assert "own triangles too" in line and "box.cfg's goal is in collision" in line
    assert scene.extra["moved_endpoints"]["goal"]["given"][:3] == [goal_x, 0.0, 0.0]  # type: ignore[index]


def test_a_goal_deeper_than_the_resolution_is_refused_with_a_free_pose_to_write(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PASSAGE_CACHE", str(tmp_path / "cache"))
    goal_x = 2.0 + ROBOT_HALF[0] - 0.5
    with pytest.raises(SceneError) as info:
        load_scene(str(box_problem(tmp_path, goal_x)))
    message = str(info.value)
    assert "\n" not in message
    assert re.match(
        r"goal: the part at .* in collision with obstacle 'world_\d' of world mesh 'world.dae', 0\.50\d* deep", message
    )
    assert "on the meshes' own triangles too" in message
    # the pose it names is free by the analytic boxes
    got = dict(re.findall(r"goal\.([xyz]) = (-?[\d.e+-]+)", message))
    assert got, message
    pos = [float(got.get(c, v)) for c, v in zip("xyz", (goal_x, 0.0, 0.0))]
    assert deepest(pos) <= 1e-3


#: The wall of the piece scenes: its centre and half extents (x from 1 to 3).
WALL = (np.array([2.0, 0.0, 0.0]), np.array([1.0, 5.0, 5.0]))


def piece_scene(name: str, piece_half_x: float, original_x: float, goal_x: float, **extra: float) -> SceneSpec:
    """A part whose one box piece is ``piece_half_x`` long each way, given as a box ``original_x`` long; one wall."""
    original = trimesh.creation.box(extents=[original_x, 2.0, 2.0])
    part = PartSpec(
        name,
        (BoxShape((piece_half_x, 1.0, 1.0)),),
        original=(MeshShape.from_arrays("box", np.asarray(original.vertices), np.asarray(original.faces)),),
    )
    return SceneSpec(
        name=name,
        params={},
        space="se3",
        bounds_low=(-20.0, -20.0, -20.0),
        bounds_high=(20.0, 20.0, 20.0),
        start=(-10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        goal=(goal_x, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        part=part,
        obstacles=(ObstacleSpec("wall", (BoxShape(tuple(WALL[1]), tuple(WALL[0])),)),),
        **extra,  # type: ignore[arg-type]
    )


def test_an_endpoint_only_the_pieces_put_in_collision_is_not_moved_but_blamed_on_them() -> None:
    # the part's piece bulges 0.05 past its original box: only the piece reaches into the obstacle
    scene = piece_scene("bulge", 1.05, 2.0, 3.0 + 1.0 + 0.02)  # the box 0.02 clear, the piece 0.03 in
    # 0.03 deep is within the resolution (0.05): a goal the data put there would be moved; this one is not
    with pytest.raises(SceneError, match=r"goal: .* 'wall', 0\.03\d* deep, only in Passage's convex pieces"):
        settle_endpoints(scene, source="bulge.cfg", meshes={}, note=lambda _: None)


def test_a_moved_endpoint_is_free_on_the_original_triangles_too_not_only_in_the_pieces() -> None:
    # the part's piece misses 0.05 of its original box: PyBullet frees the goal 0.02 out, the triangles need 0.07
    scene = piece_scene("missing", 1.0, 2.1, 3.0 + 1.0 - 0.02, resolution=0.2)
    lines: list[str] = []
    moved = settle_endpoints(scene, source="missing.cfg", meshes={}, note=lines.append).goal
    assert len(lines) == 1 and "own triangles too" in lines[0]
    # the original box, by the analytic overlap, is clear of the wall within the tolerance
    assert overlap_depth(np.asarray(moved[:3]), np.array([1.05, 1.0, 1.0]), *WALL) <= scene.tolerance

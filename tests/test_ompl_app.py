"""OMPL.app problems (.cfg + COLLADA) built here: Z-up to Y-up, robot centring, axis-angle poses, planar problems."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from sim import BoxShape, MeshShape, ObstacleSpec, PartSpec, SceneError, SceneSpec, World, load_scene
from sim.space import axis_angle_quaternion


def box_mesh(centre: tuple[float, float, float], half: tuple[float, float, float]) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=[2 * h for h in half])
    m.apply_translation(centre)
    return m


def wedge() -> np.ndarray:
    """A triangular prism (convex) whose vertex mean is not its box centre, in OMPL's frame, off-centre."""
    tri = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 2.0]])
    v = np.vstack([np.c_[tri, np.zeros(3)], np.c_[tri, np.ones(3)]])
    return v + np.array([5.0, -3.0, 7.0])


def write_dae(path: Path, mesh: trimesh.Trimesh, *, z_up: bool) -> None:
    """Write ``mesh`` (given in OMPL's Y-up frame) as COLLADA; a Z-up file holds (X, -Z, Y) so the loader maps it back."""
    if z_up:
        v = mesh.vertices
        mesh = trimesh.Trimesh(np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1), mesh.faces, process=False)
    data = mesh.export(file_type="dae")
    text = data.decode() if isinstance(data, bytes) else str(data)
    if z_up:
        assert "<up_axis>Y_UP</up_axis>" in text
        text = text.replace("<up_axis>Y_UP</up_axis>", "<up_axis>Z_UP</up_axis>")
    path.write_text(text)


WORLD_BOXES = (((0.0, 0.0, 0.0), (2.0, 2.0, 2.0)), ((10.0, 0.0, 0.0), (1.0, 3.0, 1.0)))


def problem_3d(folder: Path, *, start: str = "-8 0 0", extra: str = "") -> Path:
    robot = trimesh.convex.convex_hull(wedge())
    write_dae(folder / "robot.dae", robot, z_up=True)
    world = trimesh.util.concatenate([box_mesh(c, h) for c, h in WORLD_BOXES])
    write_dae(folder / "world.dae", world, z_up=True)
    sx, sy, sz = start.split()
    cfg = f"""[problem]
name = wedge
robot = robot.dae
world = world.dae
start.x = {sx}
start.y = {sy}
start.z = {sz}
start.theta = 0.0
start.axis.x = 0.0
start.axis.y = 0.0
start.axis.z = 1.0
goal.x = 5.0
goal.y = 0.0
goal.z = 0.0
goal.axis.x = 1.0
goal.axis.y = 0.0
goal.axis.z = 0.0
goal.theta = {math.pi / 2!r}
volume.min.x = -20
volume.min.y = -20
volume.min.z = -20
volume.max.x = 20
volume.max.y = 20
volume.max.z = 20
{extra}
[benchmark]
time_limit = 30.0
run_count = 10
"""
    path = folder / "wedge.cfg"
    path.write_text(cfg)
    return path


def expected_3d() -> SceneSpec:
    """The same problem built directly: the wedge centred at the mean of its vertices, the boxes as boxes."""
    v = wedge()
    v = v - np.unique(v, axis=0).mean(axis=0)
    part = PartSpec("robot", (MeshShape(path="wedge", vertices=tuple(map(tuple, v.tolist()))),))
    obstacles = tuple(ObstacleSpec(f"box{i}", (BoxShape(h, c),)) for i, (c, h) in enumerate(WORLD_BOXES))
    q = axis_angle_quaternion([1.0, 0.0, 0.0], math.pi / 2)
    return SceneSpec(
        name="expected",
        params={},
        space="se3",
        bounds_low=(-20.0, -20.0, -20.0),
        bounds_high=(20.0, 20.0, 20.0),
        start=(-8.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        goal=(5.0, 0.0, 0.0, *map(float, q)),
        part=part,
        obstacles=obstacles,
    )


def test_poses_collide_exactly_as_constructed(tmp_path: Path) -> None:
    scene = load_scene(str(problem_3d(tmp_path)))
    truth = expected_3d()
    assert scene.space == "se3" and scene.extra["benchmark"] == {"time_limit": 30.0, "run_count": 10}
    assert len(scene.obstacles) == 2
    assert np.allclose(scene.goal, truth.goal)
    rng = np.random.default_rng(0)
    poses = [truth.start, truth.goal, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), (7.5, 0.0, 0.0, *truth.goal[3:])]
    for _ in range(40):
        axis = rng.standard_normal(3)
        poses.append((*rng.uniform(-6, 14, 1), *rng.uniform(-4, 4, 2), *axis_angle_quaternion(axis, rng.uniform(0, 3))))
    with World(scene) as got, World(truth) as want:
        assert got.is_valid(scene.start) and got.is_valid(scene.goal)
        assert not got.is_valid((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
        for q in poses:
            a, b = got.signed_distance(q, 2.0), want.signed_distance(q, 2.0)
            assert abs(a - b) < 0.02, (q, a, b)


def test_planar_problem_is_se2(tmp_path: Path) -> None:
    robot = box_mesh((3.0, 2.0, 0.5), (1.0, 0.5, 0.5))
    write_dae(tmp_path / "car.dae", robot, z_up=False)
    write_dae(tmp_path / "maze.dae", box_mesh((5.0, 0.0, 0.5), (1.0, 5.0, 0.5)), z_up=False)
    cfg = """[problem]
robot = car.dae
world = maze.dae
start.x = 0.0
start.y = 0.0
start.theta = 0.0
goal.x = 9.0
goal.y = 0.0
goal.theta = 1.5707963267948966
volume.min.x = -10
volume.min.y = -10
volume.max.x = 10
volume.max.y = 10
"""
    (tmp_path / "maze.cfg").write_text(cfg)
    scene = load_scene(str(tmp_path / "maze.cfg"))
    assert scene.space == "se2" and scene.start == (0.0, 0.0, 0.0) and len(scene.goal) == 3
    with World(scene) as world:
        assert world.signed_distance((3.5, 0.0, 0.0), 1.0) == pytest.approx(-0.5, abs=0.02)  # x in [2.5, 4.5]
        assert world.signed_distance((3.2, 0.0, math.pi / 2), 1.0) == pytest.approx(0.3, abs=0.02)  # turned: 0.5 wide
        assert world.is_valid(scene.goal)


def test_unknown_problem_key_is_named(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"unknown key 'start.w'"):
        load_scene(str(problem_3d(tmp_path, extra="start.w = 1.0")))


def test_missing_mesh_is_named(tmp_path: Path) -> None:
    path = problem_3d(tmp_path)
    (tmp_path / "world.dae").unlink()
    with pytest.raises(SceneError, match=r"\[problem\] world: mesh file .*world.dae' does not exist"):
        load_scene(str(path))


def test_start_in_collision_names_the_obstacle(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"start: .* in collision with obstacle 'world_\d'"):
        load_scene(str(problem_3d(tmp_path, start="0.5 0 0")))

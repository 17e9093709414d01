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


def problem_text(
    name: str,
    *,
    start: tuple[float, ...],
    goal: tuple[float, ...],
    goal_axis: tuple[float, float, float] = (0.0, 0.0, 1.0),
    goal_theta: float = 0.0,
    low: float = -20.0,
    high: float = 20.0,
    extra: str = "",
) -> str:
    """An OMPL.app ``[problem]`` of ``robot.dae`` in ``world.dae``: start unturned, goal turned about ``goal_axis``."""
    lines = ["[problem]", f"name = {name}", "robot = robot.dae", "world = world.dae"]
    for which, q, axis, theta in (("start", start, (0.0, 0.0, 1.0), 0.0), ("goal", goal, goal_axis, goal_theta)):
        lines += [f"{which}.{c} = {v!r}" for c, v in zip("xyz", q)]
        lines += [f"{which}.axis.{c} = {v!r}" for c, v in zip("xyz", axis)] + [f"{which}.theta = {theta!r}"]
    lines += [f"volume.min.{c} = {low!r}" for c in "xyz"] + [f"volume.max.{c} = {high!r}" for c in "xyz"]
    return "\n".join(lines) + "\n" + extra


def problem_3d(folder: Path, *, start: str = "-8 0 0", extra: str = "") -> Path:
    robot = trimesh.convex.convex_hull(wedge())
    write_dae(folder / "robot.dae", robot, z_up=True)
    world = trimesh.util.concatenate([box_mesh(c, h) for c, h in WORLD_BOXES])
    write_dae(folder / "world.dae", world, z_up=True)
    cfg = problem_text(
        "wedge",
        start=tuple(float(v) for v in start.split()),
        goal=(5.0, 0.0, 0.0),
        goal_axis=(1.0, 0.0, 0.0),
        goal_theta=math.pi / 2,
        extra=extra + "\n[benchmark]\ntime_limit = 30.0\nrun_count = 10\n",
    )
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


# --- OMPL.app's shipped conventions: double-sided SketchUp meshes, planner keys, many pieces ---


def double_sided(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """As SketchUp exports it: every face twice (both windings), every corner its own vertex."""
    tri = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    soup = np.concatenate([tri, tri[:, ::-1]]).reshape(-1, 3)
    return trimesh.Trimesh(soup, np.arange(len(soup)).reshape(-1, 3), process=False)


def l_prism() -> trimesh.Trimesh:
    """A non-convex L (arms 6 x 2 and 2 x 6, 2 thick in z), at x in [20, 26]: volume 2 x (12 + 8) = 40."""
    outline = np.array([(0, 0), (6, 0), (6, 2), (2, 2), (2, 6), (0, 6)], dtype=np.float64)
    tris = np.array([(0, 1, 2), (0, 2, 3), (0, 3, 4), (0, 4, 5)], dtype=np.int64)
    m = trimesh.creation.extrude_triangulation(outline, tris, 2.0)
    m.apply_translation([20.0, -3.0, -1.0])
    return m


#: 20 unit cubes in a row (more than a PyBullet compound holds), far from the path.
CUBES = tuple(((-15.0 + 1.5 * k, 12.0, 0.0), (0.5, 0.5, 0.5)) for k in range(20))

SHIPPED_STYLE = """[problem]
name = shipped
robot = robot.dae
world = world.dae
start.x = -8.0
start.y = 0.0
start.z = 0.0
start.theta = 0
start.axis.x = 1
start.axis.y = 0
start.axis.z = 0
goal.x = 5.0
goal.y = -10.0
goal.z = 0.0
goal.theta = 0
goal.axis.x = 1
goal.axis.y = 0
goal.axis.z = 0
volume.min.x = -20
volume.min.y = -20
volume.min.z = -20
volume.max.x = 30
volume.max.y = 20
volume.max.z = 20
sampler=obstacle_based
control = kinematic_car

[benchmark]
time_limit=20.0
run_count=30

[planner]
aps=
aps.name=APS1
aps=
aps.name=APS4
"""


def shipped_style(folder: Path) -> Path:
    robot = trimesh.convex.convex_hull(wedge())
    write_dae(folder / "robot.dae", double_sided(robot), z_up=True)
    world = trimesh.util.concatenate([*(box_mesh(c, h) for c, h in (*WORLD_BOXES, *CUBES)), l_prism()])
    write_dae(folder / "world.dae", double_sided(world), z_up=True)
    (folder / "shipped.cfg").write_text(SHIPPED_STYLE)
    # a solution as OMPL.app writes one: x y z qx qy qz qw, below the boxes then right to the goal
    path = [(-8.0, 0.0, 0.0), (-8.0, -10.0, 0.0), (5.0, -10.0, 0.0)]
    (folder / "shipped.path").write_text("".join(f"{x} {y} {z} 0 0 0 1\n" for x, y, z in path))
    return folder / "shipped.cfg"


def test_double_sided_box_repairs_to_its_volume() -> None:
    from sim.mesh import TriMesh
    from sim.mesh_repair import repair_components

    soup = double_sided(box_mesh((1.0, 2.0, 3.0), (1.0, 2.0, 3.0)))
    raw = TriMesh(np.asarray(soup.vertices), np.asarray(soup.faces))
    assert abs(raw.volume) < 1e-9  # what made such meshes "enclose no volume"
    rep = repair_components(raw)
    assert len(rep.components) == 1 and rep.duplicate_faces == 12
    assert rep.components[0].volume == pytest.approx(48.0, rel=1e-9)


def test_shipped_style_problem_loads_with_exact_convex_pieces(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PASSAGE_CACHE", str(tmp_path / "cache"))
    scene = load_scene(str(shipped_style(tmp_path)))
    geom = scene.extra["geometry"]
    assert isinstance(geom, dict)
    world = geom["world"]
    # 2 boxes + 20 cubes convex and kept whole, the L cut exactly along its own faces
    assert world["components"] == 23 and world["methods"]["convex"] == 22
    assert set(world["methods"]) == {"convex", "bsp"}
    assert world["excess"] == 0.0 and world["missed"] == 0.0
    assert {"[problem] sampler", "[problem] control", "[planner]"} <= set(scene.extra["ignored"])
    decs = scene.extra["decomposition"]
    assert isinstance(decs, dict)
    # each cube one piece whose volume is the cube's (1.0), analytically
    cubes = [d for d in decs.values() if d["method"] == "convex" and d["mesh_volume"] == pytest.approx(1.0)]
    assert len(cubes) == 20 and all(d["pieces"] == 1 and d["hull_volume"] == pytest.approx(1.0) for d in cubes)
    # the L is one obstacle of two convex pieces (no fewer can make an L) covering its 40 units of volume
    l_obstacle = [o for o in scene.obstacles if min(v[0] for s in o.shapes for v in s.corners()) > 19.0]
    assert len(l_obstacle) == 1
    l_dec = [d for d in decs.values() if d["method"] == "bsp"]
    assert len(l_dec) == 1 and l_dec[0]["pieces"] == 2
    assert l_dec[0]["hull_volume"] == pytest.approx(40.0, rel=1e-9) and l_dec[0]["mesh_volume"] == pytest.approx(40.0)
    # the shipped-style solution is collision-free in Passage's world (re-checked densely)
    states = [tuple(map(float, line.split())) for line in (tmp_path / "shipped.path").read_text().splitlines()]
    from sim.space import interpolate

    with World(scene) as w:
        for a, b in zip(states, states[1:]):
            for t in np.linspace(0.0, 1.0, 25):
                assert w.is_valid(interpolate("se3", a, b, float(t)))
        # and a state inside a cube is not: the 20 cubes are all there
        for c, _ in CUBES:
            assert not w.is_valid((*c, 0.0, 0.0, 0.0, 1.0))


def test_flat_world_error_names_mesh_and_file(tmp_path: Path) -> None:
    path = problem_3d(tmp_path)
    sheet = trimesh.Trimesh([[0, 0, 0], [5, 0, 0], [5, 5, 0], [0, 5, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
    write_dae(tmp_path / "world.dae", double_sided(sheet), z_up=True)
    with pytest.raises(SceneError, match=r"world mesh 'world.dae' of 'wedge.cfg' encloses no volume"):
        load_scene(str(path))


def test_typo_in_a_read_key_still_aborts_but_planner_settings_do_not(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"wedge.cfg.*unknown key 'goal.thet'"):
        load_scene(str(problem_3d(tmp_path, extra="goal.thet = 1.0")))


def test_footprint_of_an_open_bottomed_slab_is_exact() -> None:
    from sim.footprint import footprint_prisms
    from sim.mesh import TriMesh, is_convex

    m = l_prism()
    keep = ~np.isclose(m.triangles_center[:, 2], -1.0)  # the export left the bottom cap out
    slab = TriMesh(np.asarray(m.vertices), np.asarray(m.faces)[keep])
    pieces = footprint_prisms(slab, -50.0, 50.0)
    assert pieces is not None and len(pieces) == 2  # an L is two convex polygons, no fewer
    assert all(is_convex(p) for p in pieces)
    assert sum(p.volume for p in pieces) == pytest.approx(20.0 * 100.0, rel=1e-9)  # L area 20 x height 100


def test_picture_projects_on_the_plane_the_path_moves_in() -> None:
    from review.picture import projection_axes

    truth = expected_3d()
    down = [(270.0, 160.0, -200.0 - 10.0 * k, 0.0, 0.0, 0.0, 1.0) for k in range(20)]
    wiggle = [(q[0] + (k % 2), *q[1:]) for k, q in enumerate(down)]
    assert projection_axes(truth, wiggle) == (0, 2)
    assert projection_axes(truth, [(0.0, 0.0, 0.0, 0, 0, 0, 1), (3.0, 5.0, 0.0, 0, 0, 0, 1)]) == (0, 1)


def test_demo_without_rough_path_exits_1_with_report(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import json

    import passage.virtual_take as take
    import planner.virtual_user as vu
    from passage.cli import main

    def no_way(scene: SceneSpec, **_: object) -> None:
        raise vu.NoRoughPathError(f"the virtual user found no way through {scene.name}")

    monkeypatch.setattr(take, "capture", no_way)
    status = main(["demo", "--scene", "lhole", "--out", str(tmp_path / "out")])
    assert status == 1
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["success"] is False and "found no way" in report["failure"]["suggestion"]


def test_the_3d_picture_cuts_the_obstacles_where_the_part_goes_so_the_hole_shows(tmp_path: Path) -> None:
    from PIL import Image

    from review.picture import save_picture

    # a plate at z = 0 with a 4 x 4 hole at the centre (four bars), and a back wall at y = -9 behind it all
    bars = [((-6.0, 0.0, 0.0), (4.0, 10.0, 0.5)), ((6.0, 0.0, 0.0), (4.0, 10.0, 0.5))]
    bars += [((0.0, -6.0, 0.0), (2.0, 4.0, 0.5)), ((0.0, 6.0, 0.0), (2.0, 4.0, 0.5))]
    plate = ObstacleSpec("plate", tuple(BoxShape(h, c) for c, h in bars))
    wall = ObstacleSpec("back", (BoxShape((10.0, 0.5, 10.0), (0.0, -9.5, 0.0)),))
    part = PartSpec("peg", (BoxShape((0.5, 0.5, 0.5)),))
    scene = SceneSpec(
        name="drop",
        params={},
        space="se3",
        bounds_low=(-10.0, -10.0, -10.0),
        bounds_high=(10.0, 10.0, 10.0),
        start=(0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 1.0),
        goal=(0.0, 0.0, -5.0, 0.0, 0.0, 0.0, 1.0),
        part=part,
        obstacles=(plate, wall),
    )
    path = [(0.3 * (k % 2), 0.0, 5.0 - k, 0.0, 0.0, 0.0, 1.0) for k in range(11)]
    out = tmp_path / "drop.png"
    save_picture(out, scene, rough=path, seeds=[], path_configs=path)
    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    colour = np.array([int(255 * c) for c in plate.color[:3]])
    is_obstacle = np.all(np.abs(img - colour) <= 3, axis=2)
    # the view is x-z (the path moves along z, wiggles in x); the plate is a band of obstacle colour ...
    rows = np.flatnonzero(is_obstacle.sum(axis=1) > 0.3 * img.shape[1] * 0.5)
    assert len(rows) > 0, "the plate is not drawn"
    band = is_obstacle[rows]
    # ... with a gap in the middle of it: the hole, not hidden by the back wall
    middle = band[:, band.shape[1] // 2 - 3 : band.shape[1] // 2 + 3]
    assert not middle.any(), "the hole is filled (the back wall or the hole's side bars are drawn over it)"


def test_the_robot_is_centred_as_assimp_joins_its_vertices_position_and_normal(tmp_path: Path) -> None:
    import collada

    from sim.decompose import DecompositionSettings
    from sim.ompl_app import load_mesh_pieces

    # a double-sided square pyramid: a corner appears once per normal it has (the apex 4 x 2, the
    # base corners 3 x 2), so that mean is not the distinct one
    pyramid = trimesh.convex.convex_hull(np.array([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0), (0, 0, 2.0)]))
    soup = double_sided(pyramid)
    write_dae(tmp_path / "robot.dae", soup, z_up=False)
    rows = [
        np.hstack([p.vertex[p.vertex_index].reshape(-1, 3), p.normal[p.normal_index].reshape(-1, 3)])
        for g in collada.Collada(str(tmp_path / "robot.dae")).geometries
        for p in g.primitives
    ]
    joined = np.unique(np.round(np.concatenate(rows), 6), axis=0)  # Assimp's JoinIdenticalVertices
    listed = joined[:, :3].mean(axis=0)
    distinct = np.unique(np.asarray(soup.vertices), axis=0).mean(axis=0)
    assert np.linalg.norm(listed - distinct) > 0.05  # the two conventions differ here
    settings = DecompositionSettings(cache_dir=tmp_path / "cache")
    pieces, centre = load_mesh_pieces(tmp_path / "robot.dae", "robot", settings, label="robot", centred=True)
    assert np.allclose(centre, listed, atol=1e-5)
    # the pieces are the pyramid moved by that centre: its box shifted
    lo = np.min([p.vertices.min(axis=0) for d in pieces.decompositions for p in d.pieces], axis=0)
    assert np.allclose(lo, np.asarray(soup.vertices).min(axis=0) - listed, atol=1e-5)
    again, centre2 = load_mesh_pieces(tmp_path / "robot.dae", "robot", settings, label="robot", centred=True)
    assert all(d.cached for d in again.decompositions) and np.allclose(centre2, listed)
    fresh = [p for d in pieces.decompositions for p in d.pieces]
    read = [p for d in again.decompositions for p in d.pieces]  # read back from the packed arrays
    assert len(read) == len(fresh) and all(
        np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces) for a, b in zip(fresh, read)
    )


def test_a_curved_world_is_kept_as_its_own_triangles_and_agrees_with_the_analytic_torus(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a torus (no exact cut splits it) as the whole world, a small cube as the robot, double-sided and Z-up
    monkeypatch.setenv("PASSAGE_CACHE", str(tmp_path / "cache"))
    major, minor, n_major, n_minor = 8.0, 2.5, 48, 24
    torus = trimesh.creation.torus(major, minor, major_sections=n_major, minor_sections=n_minor)
    cfg = problem_3d(tmp_path, start="-15 0 0").read_text()
    write_dae(tmp_path / "world.dae", double_sided(torus), z_up=True)
    write_dae(tmp_path / "robot.dae", double_sided(box_mesh((0.0, 0.0, 0.0), (0.5, 0.5, 0.5))), z_up=True)
    (tmp_path / "torus.cfg").write_text(cfg.replace("goal.x = 5.0", "goal.x = 0.0"))  # the goal in the hole
    scene = load_scene(str(tmp_path / "torus.cfg"))
    geom = scene.extra["geometry"]
    assert isinstance(geom, dict)
    assert geom["world"]["methods"] == {"surface": 1} and geom["world"]["pieces"] == 1
    assert geom["world"]["excess"] == 0.0 and geom["world"]["missed"] == 0.0
    (world,) = scene.obstacles
    assert len(world.shapes) == 1 and len(world.shapes[0].faces) == len(torus.faces)
    assert world.original == ()  # the triangles are the original: the certificate checks the same ones

    # the analytic torus decides where the cube's ball (radius sqrt(3)/2) is clear of the surface by more
    # than the facets' sagitta: free outside, or wholly inside the tube
    rng = np.random.default_rng(5)
    phi, a, b = rng.uniform(0, 2 * math.pi, 150), rng.uniform(-1.2, 1.2, 150), rng.uniform(-1.2, 1.2, 150)
    in_tube = np.c_[(major + a) * np.cos(phi), (major + a) * np.sin(phi), b]  # some of them deep in the tube
    centres = np.vstack([rng.uniform(-12.0, 12.0, (500, 3)), in_tube])
    quats = rng.normal(size=(len(centres), 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    x, y, z = centres.T  # the torus lies around OMPL's z axis (the Z-up file holds it turned)
    signed = np.hypot(np.hypot(x, y) - major, z) - minor
    sagitta = (major + minor) * (1 - math.cos(math.pi / n_major)) + minor * (1 - math.cos(math.pi / n_minor))
    ball = math.sqrt(3.0) / 2
    free, inside = signed > ball + 0.01, signed < -(ball + sagitta + 0.01)
    with World(scene) as w:
        valid = np.array([w.is_valid((*c, *q)) for c, q in zip(centres, quats)])
    assert free.sum() > 300 and inside.sum() > 60
    assert valid[free].all() and not valid[inside].any()


def test_a_concave_mesh_is_cut_exactly_in_the_3d_picture() -> None:
    from review.picture import mesh_section
    from sim.mesh import load_mesh

    l_mesh = load_mesh(Path(__file__).resolve().parent.parent / "scenes" / "l_part.obj")
    mesh = MeshShape.from_arrays("l_part.obj", l_mesh.vertices, l_mesh.faces)
    low, high = (-15.0, -4.0), (15.0, 12.0)
    segs, inside = mesh_section(mesh, 2, 0.3, (0, 1), low, high, cells=120)
    # the plane z = 0.3 cuts the L's side walls: every end lies on its outline, and the outline is all there
    ends = segs.reshape(-1, 2)
    on_x = np.isclose(ends[:, :1], [[-13.5, 9.0, 13.5]], atol=1e-9).any(axis=1)
    on_y = np.isclose(ends[:, 1:], [[-2.25, 2.25, 10.75]], atol=1e-9).any(axis=1)
    assert len(segs) >= 6 and np.all(on_x | on_y)
    length = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1).sum()
    assert length == pytest.approx(2 * (27.0 + 13.0), rel=1e-9)  # the L's perimeter
    # the filled section is the L's two boxes, grid point by grid point
    assert inside is not None
    u, v = np.meshgrid(np.linspace(low[0], high[0], 120), np.linspace(low[1], high[1], 120))
    truth = ((np.abs(u) < 13.5) & (np.abs(v) < 2.25)) | ((u > 9.0) & (u < 13.5) & (v > -2.25) & (v < 10.75))
    assert np.array_equal(inside, truth)


def test_an_open_static_mesh_keeps_its_faces_and_a_closed_one_is_cut_exactly(tmp_path: Path) -> None:
    from sim.decompose import DecompositionSettings, decompose
    from sim.mesh import TriMesh

    l_solid = l_prism()
    closed = TriMesh(np.asarray(l_solid.vertices), np.asarray(l_solid.faces))
    top = np.asarray(l_solid.vertices)[np.asarray(l_solid.faces)][:, :, 2].min(axis=1) > 0.99  # the top cap
    opened = TriMesh(closed.vertices, closed.faces[~top])
    settings = DecompositionSettings(cache_dir=tmp_path)
    # closed: the exact cut, static or not (two pieces make an L)
    assert decompose(closed, settings, static=True).method == "bsp"
    assert len(decompose(closed, settings, static=True).pieces) == 2
    # open: its faces as they are, not a solid the exact cut would close with walls that are not there
    dec = decompose(opened, settings, static=True)
    assert dec.method == "surface" and dec.pieces[0] is opened
    assert decompose(opened, settings).method == "bsp"  # a part is still cut, its gaps closed
    assert decompose(opened, DecompositionSettings(cache_dir=tmp_path, static="pieces"), static=True).method == "bsp"


def test_exact_cells_reaches_the_robots_cut_and_is_kept_with_the_scene(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--param exact_cells=N``: the one parameter an OMPL.app problem takes, and the scene remembers it."""
    monkeypatch.setenv("PASSAGE_CACHE", str(tmp_path / "cache"))
    cfg = problem_3d(tmp_path)
    write_dae(tmp_path / "robot.dae", double_sided(l_prism()), z_up=True)  # concave: cut, not kept whole
    default = load_scene(str(cfg))
    few = load_scene(str(cfg), {"exact_cells": 2.0})  # too few for the L's 3 cells: it is sliced
    geometry = [s.extra["geometry"] for s in (default, few)]
    assert all(isinstance(g, dict) for g in geometry)
    assert [g["robot"]["methods"] for g in geometry] == [{"bsp": 1}, {"slice": 1}]  # type: ignore[index]
    # the sliced robot's pieces bulge: its world checks its own triangles where they collide (sim.surface_check)
    assert [s.part.approximate for s in (default, few)] == [False, True]
    assert default.params == {} and few.params == {"exact_cells": 2.0}
    again = load_scene(few.name, few.params)  # as a recording reloads its scene
    assert again.part.shapes == few.part.shapes
    with pytest.raises(SceneError, match="takes only exact_cells, feel_pieces as parameters, got radius"):
        load_scene(str(cfg), {"radius": 5.0})
    with pytest.raises(SceneError, match="exact_cells must be a whole number"):
        load_scene(str(cfg), {"exact_cells": 2.5})

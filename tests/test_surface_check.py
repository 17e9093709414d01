"""A part whose pieces bulge is checked again on its own triangles (sim.surface_check), against an analytic model.

The part is the L of the lhole3d scene, given as its own 12 triangles and
cut, on purpose, into one bulging piece: its convex hull, which fills the
L's notch. An obstacle box in the notch is inside the hull and clear of the
L. The verdicts are checked against the separating-axis model of the L's two
arms (`tests.geometry_model`), which shares no code with `sim`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from sim import BoxShape, MeshShape, ObstacleSpec, PartSpec, SceneSpec, World
from sim.mesh import load_mesh
from sim.space import axis_angle_quaternion
from sim.surface_check import SurfaceCheck
from tests.geometry_model import PART_BOXES_3D, obb_depths, rotation_matrices
from tests.grid_meshes import grid_box

ROOT = Path(__file__).resolve().parents[1]
L_MESH = ROOT / "scenes" / "l_part.obj"
#: The obstacle: a box of half extent 1.5 at the world's origin.
HALF = 1.5


def _l_scene(obstacles: tuple[ObstacleSpec, ...], *, approximate: bool = True) -> SceneSpec:
    mesh = load_mesh(L_MESH)
    original = MeshShape.from_arrays(str(L_MESH), mesh.vertices, mesh.faces)
    hull = ConvexHull(mesh.vertices)
    piece = MeshShape.from_arrays(str(L_MESH), mesh.vertices, hull.simplices)  # fills the notch: bulges 8.5
    part = PartSpec("l", (piece,), original=(original,), approximate=approximate)
    return SceneSpec(
        name="l-notch",
        params={},
        space="se3",
        bounds_low=(-60.0, -60.0, -60.0),
        bounds_high=(60.0, 60.0, 60.0),
        start=(40.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        goal=(-40.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        part=part,
        obstacles=obstacles,
    )


def _box_obstacle(half: float = HALF, at: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> ObstacleSpec:
    return ObstacleSpec("box", (BoxShape((half, half, half), at),))


def _model_depth(q: np.ndarray, half: float = HALF) -> float:
    """The deepest overlap of the L's two arms, placed at ``q``, with the obstacle box (> 0: collision)."""
    rot = rotation_matrices(q[None, 3:])
    worst = -np.inf
    for centre, arm in PART_BOXES_3D:
        ca = q[None, :3] + rot @ np.asarray(centre)
        worst = max(worst, float(obb_depths(ca, rot, arm, (0.0, 0.0, 0.0), (half, half, half))[0]))
    return worst


def _poses(count: int, seed: int) -> list[np.ndarray]:
    """Placements of the L that put the obstacle box near its notch, turned by up to about 0.3 rad."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        turn = axis_angle_quaternion(rng.normal(size=3), rng.normal(0.0, 0.15))
        rot = rotation_matrices(np.asarray([turn]))[0]
        notch = np.array([rng.uniform(-6.0, 9.5), rng.uniform(1.0, 9.0), rng.uniform(-3.5, 3.5)])  # in the L's frame
        out.append(np.concatenate([-rot @ notch, turn]))
    return out


def test_a_box_in_the_notch_of_a_bulging_piece_is_free_as_the_l_is_and_one_on_an_arm_is_not() -> None:
    scene = _l_scene((_box_obstacle(),))
    verdicts = {True: 0, False: 0}
    wrong: list[tuple[float, bool]] = []
    bulge_only = 0
    with World(scene) as world, World(_l_scene(scene.obstacles, approximate=False)) as pieces:
        for q in _poses(300, seed=3):
            depth = _model_depth(q)
            if abs(depth) < 0.02:  # within the model's and the engines' margins: no verdict
                continue
            free = world.is_valid(q)
            verdicts[free] += 1
            if free != (depth < 0.0):
                wrong.append((depth, free))
            bulge_only += depth < 0.0 and not pieces.is_valid(q)
        assert world.surface_checks > 0
    assert not wrong, wrong
    assert verdicts[True] >= 50 and verdicts[False] >= 50, verdicts
    # the pieces alone (no second look) put many of the free placements in collision: the check is what frees them
    assert bulge_only >= 30


def test_a_box_wholly_inside_an_arm_crosses_no_triangle_and_is_still_a_collision() -> None:
    # a box of half extent 0.5 at the long arm's middle: no triangle of either meets the other's
    scene = _l_scene((_box_obstacle(0.5),))
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    assert _model_depth(q, 0.5) > 1.0
    check = SurfaceCheck(scene)
    assert not check.crossing((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    assert check.nested((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    with World(scene) as world:
        assert not world.is_valid(q)
        assert world.surface_checks == 1


def test_the_part_wholly_inside_a_closed_concave_obstacle_is_a_collision() -> None:
    # the obstacle: a hollow-free concave solid, two gridded boxes side by side kept as one concave mesh
    # (an L of boxes 40 x 10 x 10 and 10 x 30 x 10); the part lies wholly inside its long arm
    va, fa = grid_box((-20.0, -5.0, -5.0), (20.0, 5.0, 5.0), 4)
    vb, fb = grid_box((20.0, -5.0, -5.0), (30.0, 25.0, 5.0), 4)
    # the two boxes touch at x = 20 but stay two closed components of one mesh: concave as a whole
    verts = np.vstack([va, vb])
    faces = np.vstack([fa, fb + len(va)])
    wall = ObstacleSpec("solid", (MeshShape.from_arrays("l_solid", verts, faces),))
    scene = _l_scene((wall,))
    small = replace(scene, part=_small_part())
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    with World(small) as world:
        assert not world.is_valid(q)  # PyBullet's triangles see nothing; the inside test and the nesting do
        assert world.surface_checks == 1
        assert world.is_valid(np.array([0.0, 0.0, 20.0, 0.0, 0.0, 0.0, 1.0]))  # above the solid: free


def test_the_part_wholly_inside_a_convex_mesh_obstacle_is_a_collision() -> None:
    # a gridded box of edge 20 (its own triangles, convex): the cube of edge 2 inside it crosses none of them
    v, f = grid_box((-10.0, -10.0, -10.0), (10.0, 10.0, 10.0), 4)
    scene = replace(_l_scene((ObstacleSpec("block", (MeshShape.from_arrays("block", v, f),)),)), part=_small_part())
    check = SurfaceCheck(scene)
    inside, outside = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)), ((0.0, 0.0, 12.0), (0.0, 0.0, 0.0, 1.0))
    assert not check.crossing(*inside) and check.nested(*inside)
    assert not check.crossing(*outside) and not check.nested(*outside)
    with World(scene) as world:
        assert not world.is_valid(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]))


def _small_part() -> PartSpec:
    """A gridded cube of edge 2, its one piece its hull, marked approximate so the world looks again."""
    v, f = grid_box((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), 3)
    original = MeshShape.from_arrays("cube", v, f)
    hull = ConvexHull(v)
    return PartSpec("cube", (MeshShape.from_arrays("cube", v, hull.simplices),), original=(original,), approximate=True)


#: Obstacles against the gridded cube of edge 2 at the origin, and whether their surfaces cross it:
#: a slab 0.01 above or into its top face; a needle through its middle (only the needle's edges meet
#: the cube's triangles); a coarse plate through its middle whose edges all pass it by (only the cube's
#: edges meet the plate's triangles).
CASES = {
    "slab above": (((-3.0, -3.0, 1.01), (3.0, 3.0, 4.0), 5), True),
    "slab into": (((-3.0, -3.0, 0.99), (3.0, 3.0, 4.0), 5), False),
    "needle": (((0.75, 0.45, -3.0), (0.85, 0.55, 3.0), 1), False),  # within one of the cube's grid triangles
    "plate": (((-1.5, -8.0, -0.2), (8.0, 1.5, 0.2), 1), False),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_edge_rays_find_a_crossing_from_either_side(case: str) -> None:
    (lo, hi, k), apart = CASES[case]
    vs, fs = grid_box(lo, hi, k)
    scene = replace(_l_scene((ObstacleSpec("o", (MeshShape.from_arrays("o", vs, fs),)),)), part=_small_part())
    check = SurfaceCheck(scene)
    assert check.crossing((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)) == (not apart)
    # moved clear of the cube, none crosses
    assert not check.crossing((10.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))


def test_the_felt_scene_is_the_pieces_alone_and_the_planners_contacts_are_the_triangles() -> None:
    # a pose of the notch test that the hull piece reads deep and the L itself does not touch
    scene = _l_scene((_box_obstacle(),))
    q = next(q for q in _poses(300, seed=3) if _model_depth(q) < -0.5)
    felt = scene.for_feel()
    assert not felt.part.approximate and felt.part.shapes == scene.part.shapes and felt.name == scene.name
    with World(scene) as planner_world, World(felt) as proxy_world:
        assert planner_world.is_valid(q) and not proxy_world.is_valid(q)
        assert proxy_world.surface_checks == 0  # a person feels the pieces: no second look
        deep = proxy_world.contacts(q)
        assert deep and max(c.depth for c in deep) > 0.5  # the pieces' depth, as the proxy's forces read it
        touching = planner_world.contacts(q)
        assert touching and max(c.depth for c in touching) == 0.0  # the part itself: touching at most
        assert [c.obstacle for c in touching] == [c.obstacle for c in deep]

"""The second engine's certificate (coal on the original geometry) against PyBullet, analytic boxes and lost pieces."""

from __future__ import annotations

import dataclasses
import gc
import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from planner import plan_baseline
from planner.certificate import Certificate, certify, sample_path
from planner.report import PlanReport, Times
from sim import BoxShape, MeshShape, ObstacleSpec, PartSpec, SceneSpec, World, load_scene
from sim import coal_scene as coal_module
from sim.coal_scene import CAP, Violation, coal_scene
from sim.mesh import PointParity
from sim.space import displacement_bound
from tests import geometry_model as gm
from tests.geometry_model import path_penetration
from tests.test_scene_file import l_outline, prism, write_obj

IDENTITY = (0.0, 0.0, 0.0, 1.0)
#: Side half-size [scene units] of the unit cubes below.
HALF = 0.5


def cubes_mesh(centres: list[tuple[float, float, float]], half: float | tuple[float, float, float]) -> MeshShape:
    """Axis-aligned boxes as ONE triangle mesh of disjoint closed components (12 outward triangles each)."""
    h = np.broadcast_to(np.asarray(half, dtype=np.float64), (3,))
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64) * h
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    verts: list[np.ndarray] = []
    faces: list[tuple[int, int, int]] = []
    for i, c in enumerate(centres):
        verts.append(corners + np.asarray(c))
        o = 8 * i
        for a, b, cc, d in quads:
            faces += [(o + a, o + b, o + cc), (o + a, o + cc, o + d)]
    return MeshShape.from_arrays("cubes.obj", np.vstack(verts), np.asarray(faces))


def se3_scene(part: PartSpec, obstacles: tuple[ObstacleSpec, ...], *, high_x: float = 200.0) -> SceneSpec:
    return SceneSpec(
        name="probe",
        params={},
        space="se3",
        bounds_low=(-20.0, -20.0, -20.0),
        bounds_high=(high_x, 20.0, 20.0),
        start=(-10.0, 0.0, 0.0, *IDENTITY),
        goal=(-10.0, 5.0, 0.0, *IDENTITY),
        part=part,
        obstacles=obstacles,
    )


def at(x: float, y: float, z: float) -> tuple[float, ...]:
    return (x, y, z, *IDENTITY)


PROBE = PartSpec("probe", (BoxShape((0.25, 0.25, 0.25)),))
PROBE_MESH = PartSpec("probe", (BoxShape((0.25, 0.25, 0.25)),), original=(cubes_mesh([(0.0, 0.0, 0.0)], 0.25),))


def test_the_samples_include_every_vertex_and_step_at_most_the_resolution() -> None:
    path = [(-25.0, 0.0, 0.0), (-10.0, 2.0, 0.7), (-10.0, 2.0, 0.7), (25.0, 0.0, -0.2)]
    samples = sample_path("se2", path, 17.3, 0.05)
    assert samples[0] == (0, 0.0) and samples[-1] == (2, 1.0)
    assert [(i, 0.0) in samples for i in range(3)] == [True, True, True]
    for i in range(3):
        ts = [t for s, t in samples if s == i] + [1.0]
        step = (max(np.diff(ts)) if len(ts) > 1 else 1.0) * displacement_bound("se2", path[i], path[i + 1], 17.3)
        assert step <= 0.05 + 1e-12


def test_a_planned_lhole_path_is_certified_and_the_analytic_model_agrees() -> None:
    scene = load_scene("lhole", {"radius": 8.0})
    with World(scene) as world:
        report = plan_baseline(world, timeout=20.0, seed=3)
    assert report.success and report.certificate is not None
    cert = report.certificate
    assert cert.valid and cert.where is None and cert.engine == "coal"
    assert cert.min_distance >= -scene.verified_depth
    # independent of both engines: the separating-axis model of the L and the wall
    assert path_penetration([list(q) for q in report.path], 8.0, step=scene.resolution) <= scene.verified_depth
    data = report.to_dict()["certificate"]
    assert set(data) == {"engine", "valid", "min_distance", "samples", "seconds"}
    assert data["samples"] == cert.samples > len(report.path)
    json.dumps(report.to_dict())


def test_a_path_through_the_wall_is_rejected_at_the_first_deep_sample_with_the_obstacle_and_depth(
    lhole5: World,
) -> None:
    path = [(-25.0, 0.0, 0.0), (25.0, 14.0, 0.0)]
    cert = certify(lhole5.scene, path)
    assert not cert.valid and cert.where is not None
    w = cert.where
    assert w.obstacle == "wall_top" and w.segment == 0 and cert.samples == w.sample + 1
    # PyBullet measures the same box-box depth at that configuration, and the sample before is within tolerance
    assert -lhole5.signed_distance(w.q, 0.0) == pytest.approx(w.depth, abs=1e-6)
    assert w.depth > lhole5.scene.verified_depth
    samples = sample_path("se2", path, lhole5.part_radius, lhole5.scene.resolution)
    _, t_before = samples[w.sample - 1]
    before = [-25.0 + 50.0 * t_before, 14.0 * t_before, 0.0]
    assert lhole5.signed_distance(before, 0.0) >= -lhole5.scene.verified_depth
    assert cert.to_dict()["where"]["obstacle"] == "wall_top"
    # where: between the two engines' nearest points, at the wall's left face (x = -3.5), pushed out along x
    assert -3.5 - 1e-9 <= w.point[0] <= -3.5 + w.depth + 1e-9 and w.point[1] >= 5.0
    assert w.normal == pytest.approx((1.0, 0.0, 0.0), abs=1e-9)


def test_a_rejection_is_reported_in_the_reports_words_and_fields(lhole5: World) -> None:
    cert = certify(lhole5.scene, [(-25.0, 0.0, 0.0), (25.0, 14.0, 0.0)])
    w = cert.where
    assert w is not None
    assert w.describe() == (
        f"coal finds the part in obstacle 'wall_top', {w.depth:.4g} deep, at sample {w.sample} "
        f"(segment 0, t = {w.t:.3f}, q = [{w.q[0]:.4f}, {w.q[1]:.4f}, 0.0])"
    )
    assert cert.to_dict()["where"] == {
        "sample": w.sample, "segment": 0, "t": w.t, "q": list(w.q), "obstacle": "wall_top", "depth": w.depth,
        "point": list(w.point), "normal": list(w.normal),
    }  # fmt: skip
    # a depth no tried move could bound, and an empty path's distance: no number in the report
    deep = Violation(3, 1, 0.5, (1.0, 2.0, 0.0), "wall_top", math.inf)
    assert "in obstacle 'wall_top', more than the tolerance deep, at sample 3 (segment 1, t = 0.500" in deep.describe()
    assert Certificate(False, -1.0, 4, where=deep).to_dict()["where"]["depth"] is None
    before = time.perf_counter()
    empty = certify(lhole5.scene, [])
    assert not empty.valid and empty.samples == 0 and empty.to_dict()["min_distance"] is None
    assert math.isnan(empty.min_distance) and empty.where is None
    # the time is the check's own: within the call's
    for path in ([], [(-25.0, 0.0, 0.0), (25.0, 14.0, 0.0)], [(-25.0, 0.0, 0.0), (-20.0, 0.0, 0.0)]):
        before = time.perf_counter()
        cert = certify(lhole5.scene, path)
        assert 0.0 <= cert.seconds <= time.perf_counter() - before and (cert.seconds > 0.0 or not path)
        if path:
            assert cert.to_dict()["min_distance"] == cert.min_distance


@pytest.mark.parametrize("mesh", [False, True], ids=["far box", "mesh beside"])
def test_an_obstacle_first_in_the_list_does_not_hide_the_one_the_path_goes_through(mesh: bool) -> None:
    # first in the list: a box far away (skipped along the path while it cannot come within CAP), or a mesh
    # 2.25 beside the path (measured at every sample, apart)
    cube = ObstacleSpec("cube", (BoxShape((HALF, HALF, HALF)),))
    at_ = (0.0, 3.0, 0.0) if mesh else (150.0, 0.0, 0.0)
    original = (cubes_mesh([at_], HALF),) if mesh else ()
    first = ObstacleSpec("first", (BoxShape((HALF, HALF, HALF), at_),), original=original)
    cert = certify(se3_scene(PROBE, (first, cube)), [at(-3.0, 0.0, 0.0), at(3.0, 0.0, 0.0)])
    assert not cert.valid and cert.where is not None and cert.where.obstacle == "cube"
    assert cert.where.q[0] == pytest.approx(-(HALF + 0.25) + cert.where.depth, abs=1e-9)


def test_a_path_that_ends_in_an_obstacle_is_rejected_at_its_last_vertex() -> None:
    scene = se3_scene(PROBE, (ObstacleSpec("cube", (BoxShape((HALF, HALF, HALF)),)),))
    touch = HALF + 0.25
    end = touch - (scene.verified_depth + 0.004)  # just deeper than allowed: only the end is
    cert = certify(scene, [at(touch + 2.0, 0.0, 0.0), at(touch + 1.0, 0.0, 0.0), at(end, 0.0, 0.0)])
    assert not cert.valid and cert.where is not None and cert.where.q == at(end, 0.0, 0.0)
    assert cert.samples == len(
        sample_path(
            "se3",
            [at(touch + 2.0, 0.0, 0.0), at(touch + 1.0, 0.0, 0.0), at(end, 0.0, 0.0)],
            coal_scene(scene).radius,
            scene.resolution,
        )
    )


def test_a_far_piece_of_many_is_measured_up_to_the_cap() -> None:
    boxes = tuple(BoxShape((HALF, HALF, HALF), c) for c in row(40))  # culled by their boxes
    scene = se3_scene(PROBE, (ObstacleSpec("row", boxes),))
    for gap in (2.0, 3.8):
        assert certify(scene, [at(90.0, -(HALF + 0.25 + gap), 0.0)]).min_distance == pytest.approx(gap, abs=1e-6)
    assert certify(scene, [at(90.0, -(HALF + 0.25 + CAP + 1.0), 0.0)]).min_distance == CAP


def test_a_mesh_given_by_its_vertices_alone_is_checked_as_their_hull() -> None:
    corners = [(x, y, z) for x in (-HALF, HALF) for y in (-HALF, HALF) for z in (-HALF, HALF)]
    points = MeshShape("points.obj", vertices=tuple(corners))
    scene = se3_scene(PROBE, (ObstacleSpec("cube", (BoxShape((HALF, HALF, HALF)),), original=(points,)),))
    assert not certify(scene, [at(HALF + 0.25 - 0.05, 0.1, 0.05)]).valid
    assert certify(scene, [at(HALF + 0.25 + 0.3, 0.1, 0.05)]).min_distance == pytest.approx(0.3, abs=1e-6)


def test_the_coal_geometry_is_built_once_per_scene_and_goes_with_it() -> None:
    scene = load_scene("lhole", {"radius": 6.0})
    n = len(coal_module._CACHE)
    geo = coal_scene(scene)
    assert coal_scene(scene) is geo and len(coal_module._CACHE) == n + 1
    assert coal_scene(load_scene("lhole", {"radius": 6.0})) is not geo  # an equal scene is another scene
    del scene, geo
    gc.collect()
    assert len(coal_module._CACHE) == n


def test_the_sampling_radius_is_the_parts_in_the_plane_and_in_space() -> None:
    planar = max(float(np.linalg.norm(c)) for arm in gm.l_part(0.0, 0.0, 0.0) for c in arm)
    assert coal_scene(load_scene("lhole", {"radius": 5.0})).radius == pytest.approx(planar)
    assert coal_scene(load_scene("lhole3d", {"radius": 5.0})).radius == pytest.approx(gm.part_radius_3d())


#: A quarter turn's half about z: a cube turned 45 degrees, its corner HALF x sqrt(2) out along x.
TURNED = (0.0, 0.0, math.sin(math.pi / 8), math.cos(math.pi / 8))


@pytest.mark.parametrize("turned", ["obstacle", "part"])
def test_a_turned_box_is_checked_turned(turned: str) -> None:
    cube, probe = BoxShape((HALF, HALF, HALF), orientation=TURNED), BoxShape((0.25, 0.25, 0.25))
    if turned == "part":
        cube, probe = BoxShape((0.25, 0.25, 0.25)), BoxShape((HALF, HALF, HALF), orientation=TURNED)
    scene = se3_scene(PartSpec("probe", (probe,)), (ObstacleSpec("cube", (cube,)),))
    corner = HALF * math.sqrt(2.0)  # the turned cube's corner; the other's face is 0.25 from its centre
    for x, valid in ((corner + 0.25 - 0.05, False), (corner + 0.25 + 0.04, True)):
        cert = certify(scene, [at(x, 0.0, 0.0)])
        assert cert.valid == valid and cert.min_distance == pytest.approx(x - 0.25 - corner, abs=1e-6)


@pytest.mark.parametrize(
    ("obstacle", "part"),
    [
        (BoxShape((HALF, HALF, HALF)), PROBE),
        (cubes_mesh([(0.0, 0.0, 0.0)], HALF), PROBE),
        (cubes_mesh([(0.0, 0.0, 0.0)], HALF), PROBE_MESH),
    ],
    ids=["box-box", "mesh-box", "mesh-mesh"],
)
def test_contact_within_the_tolerance_is_valid_and_beyond_it_is_not(
    obstacle: BoxShape | MeshShape, part: PartSpec
) -> None:
    original = (obstacle,)
    scene = se3_scene(part, (ObstacleSpec("cube", (BoxShape((HALF, HALF, HALF)),), original=original),))
    touch = HALF + 0.25  # the probe's centre on the cube's +x face
    v = scene.verified_depth
    for depth, valid in ((-0.01, True), (0.0005, True), (0.9 * v, True), (1.2 * v, False), (0.05, False)):
        cert = certify(scene, [at(touch - depth, 0.1, 0.05)])
        assert cert.valid == valid, (depth, cert)
        assert cert.samples == 1
        if valid:
            assert cert.min_distance >= -scene.verified_depth
        else:
            assert cert.where is not None and cert.where.obstacle == "cube"
            # the depth is exact for boxes, an upper bound within a factor 2 for meshes
            assert depth - 1e-9 <= cert.where.depth <= 2.0 * depth + 1e-9
            assert cert.min_distance == -cert.where.depth
        if depth > 0:
            assert cert.min_distance < 0  # touching: a negative distance, if only a lower bound for meshes
    # deeper, a mesh pair's depth is the shortest of the doubling moves that frees it: within a factor 2
    for depth in (0.07, 0.17):
        cert = certify(scene, [at(touch - depth, 0.1, 0.05)])
        assert cert.where is not None and depth - 1e-9 <= cert.where.depth <= 2.0 * depth, (depth, cert.where)
        assert HALF - depth - 1e-6 <= cert.where.point[0] <= HALF + 1e-6  # where the faces cross
        if part is PROBE:  # coal gives no normal between two meshes
            assert abs(cert.where.normal[0]) == pytest.approx(1.0, abs=1e-6)
    # apart, the distance is the analytic gap
    assert certify(scene, [at(touch + 0.3, 0.1, 0.05)]).min_distance == pytest.approx(0.3, abs=1e-6)


@pytest.mark.parametrize(
    "q",
    [
        # the L's long arm on wall_bottom's corner (a smoothed path's sample): by the analytic model 5.6e-7
        # apart, and within 1e-7 of it coal's box pair answers -DBL_MAX
        (-8.140302735669977, 6.394945038905277, -0.8186105670118802),
        # on wall_top (sample 1084 of `passage play recordings/lhole_r5.jsonl --seed 121`): 9.4e-7 apart, and
        # the box pair answers 23.2 deep, so the certificate rejected a valid path
        (-7.452948328749889, 5.090188143847049, -0.6281585749449441),
    ],
    ids=["-DBL_MAX", "23.2-deep"],
)
def test_a_box_pair_touching_within_a_hair_is_valid_and_its_distance_finite(q: tuple[float, float, float]) -> None:
    # lhole r5: the certificate must read a touch within the tolerance, not the part inside the wall
    scene = load_scene("lhole", {"radius": 5.0})
    for dy in (0.0, 1e-9, 1e-7):
        at_q = (q[0], q[1] + dy, q[2])
        gap = gm.signed_distance_2d(at_q, 5.0)
        assert 0.0 <= gap < 1e-6
        cert = certify(scene, [at_q])
        assert cert.valid and cert.where is None, (dy, cert)
        assert -scene.verified_depth <= cert.min_distance <= gap + 1e-6  # a freeing shift bounds it from below


BIG_MESH = PartSpec("block", (BoxShape((HALF, HALF, HALF)),), original=(cubes_mesh([(0.0, 0.0, 0.0)], HALF),))


@pytest.mark.parametrize(
    ("obstacle", "part"),
    [
        (cubes_mesh([(0.0, 0.0, 0.0)], HALF), PROBE),
        (cubes_mesh([(0.0, 0.0, 0.0)], HALF), PROBE_MESH),
        (BoxShape((HALF, HALF, HALF)), PROBE_MESH),
        (cubes_mesh([(0.0, 0.0, 0.0)], 0.25), BIG_MESH),
        (BoxShape((0.25, 0.25, 0.25)), BIG_MESH),
    ],
    ids=["probe-in-mesh", "mesh-probe-in-mesh", "mesh-probe-in-box", "mesh-in-mesh-part", "box-in-mesh-part"],
)
@pytest.mark.parametrize("off", [(0.0, 0.0, 0.0), (3.0, -2.0, 1.0)], ids=["at-origin", "moved"])
def test_a_deep_mesh_contact_reports_at_least_its_true_depth(
    obstacle: BoxShape | MeshShape, part: PartSpec, off: tuple[float, float, float]
) -> None:
    """A cube of half 0.25 d deep in one of half 0.5 through its +x face: the true depth is d (x is the way out).

    No move may count as freeing that takes the smaller cube wholly inside
    the larger one (the surfaces then do not meet): the reported depth is an
    upper bound, within the doubling's factor 2 (0.3 was reported 0.208 deep).
    From 0.48 the cube pokes out by less than the tolerance, so a move within
    it took the cube inside and the sample was accepted as a contact.
    """
    box = BoxShape((0.25, 0.25, 0.25) if part is BIG_MESH else (HALF, HALF, HALF), position=off)
    cube = ObstacleSpec("cube", (box,), original=(dataclasses.replace(obstacle, position=off),))
    scene = se3_scene(part, (cube,))
    touch = HALF + 0.25  # the centres' gap when the faces touch
    assert HALF - 0.48 < scene.verified_depth < 0.05  # poking out less than the tolerance from 0.48 on
    for depth in (0.3, 0.4, 0.45, 0.48, 0.49, 0.495):  # from 0.5 it is wholly inside: no surface test sees it
        # the other ways out are longer: +y by 0.75 - 0.1, +z by 0.75 - 0.05
        cert = certify(scene, [at(off[0] + touch - depth, off[1] + 0.1, off[2] + 0.05)])
        assert not cert.valid and cert.where is not None, depth
        assert depth - 1e-9 <= cert.where.depth <= 2.0 * depth, (depth, cert.where)
        assert cert.min_distance == -cert.where.depth


def test_each_component_of_a_mesh_part_is_asked_whether_the_obstacle_holds_it() -> None:
    """A part of two cubes in one mesh (half 0.25, at x = 0 and 2): the second d deep in a mesh cube, the first clear."""
    pair = cubes_mesh([(0.0, 0.0, 0.0), (2.0, 0.0, 0.0)], 0.25)
    boxes = (BoxShape((0.25, 0.25, 0.25)), BoxShape((0.25, 0.25, 0.25), position=(2.0, 0.0, 0.0)))
    # the obstacle's mesh frame 5 off its cube: no point of it at the frame's origin is inside the part either
    off = dataclasses.replace(cubes_mesh([(5.0, 0.0, 0.0)], HALF), position=(-5.0, 0.0, 0.0))
    cube = ObstacleSpec("cube", (BoxShape((HALF, HALF, HALF)),), original=(off,))
    scene = se3_scene(PartSpec("pair", boxes, original=(pair,)), (cube,))
    for depth in (0.3, 0.45):
        cert = certify(scene, [at(HALF + 0.25 - depth - 2.0, 0.1, 0.05)])
        assert not cert.valid and cert.where is not None
        assert depth - 1e-9 <= cert.where.depth <= 2.0 * depth, (depth, cert.where)


def test_a_turned_part_is_moved_turned_when_freed_from_a_mesh() -> None:
    """A cube turned 45 degrees about z, its corner first into a mesh cube of half 0.25: the trial moves keep the turn."""
    part = PartSpec("probe", (BoxShape((HALF, HALF, HALF), orientation=TURNED),))
    cube = ObstacleSpec("cube", (BoxShape((0.25, 0.25, 0.25)),), original=(cubes_mesh([(0.0, 0.0, 0.0)], 0.25),))
    scene = se3_scene(part, (cube,))
    corner = HALF * math.sqrt(2.0)  # the turned cube's corner, out along -x from its centre
    v = scene.verified_depth
    assert certify(scene, [at(corner + 0.25 - 0.3 * v, 0.0, 0.0)]).valid  # within the tolerance
    deep = certify(scene, [at(corner + 0.25 - 0.05, 0.0, 0.0)])  # the corner 0.05 in: freed by 0.05 along +x
    assert not deep.valid and deep.where is not None and 0.05 - 1e-9 <= deep.where.depth <= 0.1


def test_the_point_parity_of_a_concave_mesh_is_the_ls_analytic_inside() -> None:
    """`PointParity` (the freeing moves' inside test) against the L prism's two boxes, a few points at a time."""
    mesh = prism(l_outline(), -2.25, 2.25)
    solid = PointParity(mesh.vertices[mesh.faces])
    pts = np.random.default_rng(3).uniform((-16.0, -5.0, -4.0), (16.0, 13.0, 4.0), (3000, 3))
    x, y, z = pts.T
    inside = (np.abs(z) < 2.25) & (
        ((np.abs(x) < 13.5) & (np.abs(y) < 2.25)) | ((x > 9.0) & (x < 13.5) & (y > -2.25) & (y < 10.75))
    )
    got = np.concatenate([solid.inside(pts[i : i + 3]) for i in range(0, len(pts), 3)])
    assert 300 < inside.sum() < 2700  # both answers seen
    np.testing.assert_array_equal(got, inside)
    assert not solid.inside(np.zeros((0, 3))).any()


def test_a_sliding_contact_within_the_tolerance_along_a_mesh_prism_is_valid() -> None:
    """SE(2): the part slides along a wall mesh 0.0005 deep (as planned paths touch); 0.03 deep it is rejected."""
    wall = cubes_mesh([(0.0, 0.0, 0.0)], (10.0, 1.0, 50.0))
    part = PartSpec("block", (BoxShape((1.0, 1.0, 40.0)),))
    scene = SceneSpec(
        name="slide",
        params={},
        space="se2",
        bounds_low=(-30.0, -30.0),
        bounds_high=(30.0, 30.0),
        start=(-5.0, 5.0, 0.0),
        goal=(5.0, 5.0, 0.0),
        part=part,
        obstacles=(ObstacleSpec("wall", (BoxShape((10.0, 1.0, 50.0)),), original=(wall,)),),
    )
    ok = certify(scene, [(-5.0, 2.0 - 0.0005, 0.0), (5.0, 2.0 - 0.0005, 0.0)])
    assert ok.valid and ok.samples >= 200 and ok.min_distance >= -scene.verified_depth
    bad = certify(scene, [(-5.0, 2.0 - 0.03, 0.0), (5.0, 2.0 - 0.03, 0.0)])
    assert not bad.valid and bad.where is not None and bad.where.sample == 0


def row(n: int) -> list[tuple[float, float, float]]:
    return [(3.0 * i, 0.0, 0.0) for i in range(n)]


def test_a_40_piece_obstacle_blocks_a_path_through_piece_30_in_both_engines() -> None:
    boxes = tuple(BoxShape((HALF, HALF, HALF), c) for c in row(40))
    scene = se3_scene(PROBE, (ObstacleSpec("row", boxes),))
    through = [at(90.0, -3.0, 0.0), at(90.0, 3.0, 0.0)]  # across piece 30 (centre x = 90)
    between = [at(88.5, -3.0, 0.0), at(88.5, 3.0, 0.0)]  # across the gap between pieces 29 and 30
    cert = certify(scene, through)
    assert not cert.valid and cert.where is not None and cert.where.obstacle == "row"
    first_deep = -(HALF + 0.25) + scene.verified_depth  # the probe's y where it is first deeper than the tolerance
    assert first_deep < cert.where.q[1] <= first_deep + scene.resolution + 1e-9
    assert certify(scene, between).valid
    with World(scene) as world:
        assert not world.check_path(through).valid
        assert world.check_path(between).valid


def lost_pieces_wall(kept: int) -> SceneSpec:
    """A closed wall of 40 slabs whose PyBullet shapes keep only ``kept`` (as a 16-child compound did);
    its original geometry is the whole wall as one mesh."""
    n = 40
    h = 60.0 / n / 2.0
    centres = [(0.0, -30.0 + h * (2 * i + 1), 0.0) for i in range(n)]
    slabs = tuple(BoxShape((1.0, h, 50.0), c) for c in centres)
    return SceneSpec(
        name="lost",
        params={},
        space="se2",
        bounds_low=(-30.0, -30.0),
        bounds_high=(30.0, 30.0),
        start=(-20.0, 20.0, 0.0),
        goal=(20.0, 20.0, 0.0),
        part=PartSpec("block", (BoxShape((1.0, 1.0, 40.0)),)),
        obstacles=(ObstacleSpec("wall", slabs[:kept], original=(cubes_mesh(centres, (1.0, h, 50.0)),)),),
    )


def test_a_path_pybullet_accepts_through_lost_pieces_is_rejected_by_coal_and_is_no_success() -> None:
    scene = lost_pieces_wall(16)
    with World(scene) as world:
        straight = [scene.start, scene.goal]  # y = 20: through slab 33, which PyBullet lacks here
        assert world.check_path(straight).valid
        cert = certify(scene, straight)
        assert not cert.valid and cert.where is not None and cert.where.obstacle == "wall"
        assert abs(cert.where.q[0]) <= 2.0 + scene.resolution  # at the wall (x in [-1, 1], part half 1)
        report = plan_baseline(world, timeout=5.0, seed=1)
    assert report.path_verified and report.path, "PyBullet should find a way through the lost pieces"
    assert not report.success
    assert report.certificate is not None and not report.certificate.valid
    assert report.failure is not None and "coal" in report.failure.suggestion
    assert report.failure.interference[0].obstacle == "wall"
    data = report.to_dict()
    assert data["success"] is False and data["certificate"]["where"]["obstacle"] == "wall"


def test_a_report_claiming_success_without_a_valid_certificate_is_refused() -> None:
    bad = Certificate(valid=False, min_distance=-1.0, samples=3)
    fields = dict(scene={}, times_s=Times(), num_nodes=0, num_retractions=0, num_seeds=2, collision_checks=0)
    with pytest.raises(ValueError, match="certificate"):
        PlanReport(success=True, path=(), path_verified=True, path_min_distance=0.0, certificate=bad, **fields)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="certificate"):
        PlanReport(success=True, path=(), path_verified=True, path_min_distance=0.0, **fields)  # type: ignore[arg-type]


def test_a_scene_file_keeps_the_original_mesh_beside_its_convex_pieces(tmp_path: Path) -> None:
    l_mesh = prism(l_outline(), -2.25, 2.25)
    write_obj(tmp_path / "l.obj", l_mesh)
    data = {
        "space": "se3",
        "start": [-25.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        "goal": [25.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        "bounds": {"low": [-45.0, -30.0, -30.0], "high": [45.0, 30.0, 30.0]},
        "decomposition": {"cache": "cache"},
        "part": {"name": "L", "shapes": [{"mesh": "l.obj"}]},
        "obstacles": [
            {"name": "plate", "shapes": [{"box": [3.5, 30.0, 10.0], "position": [0.0, 0.0, 20.0]}]},
            {"name": "l_block", "shapes": [{"mesh": "l.obj", "position": [0.0, 0.0, -20.0]}]},
        ],
    }
    scene_path = tmp_path / "scene.toml"
    scene_path.write_text(tomli_w.dumps(data))
    scene = load_scene(str(scene_path))
    assert len(scene.part.shapes) >= 2  # the concave L is decomposed for PyBullet ...
    (whole,) = scene.part.original  # ... and kept whole for the certificate
    assert isinstance(whole, MeshShape) and len(whole.faces) == len(l_mesh.faces)
    plate, block = scene.obstacles
    assert plate.original == () and plate.original_shapes() == plate.shapes
    (block_whole,) = block.original
    assert isinstance(block_whole, MeshShape) and block_whole.position == (0.0, 0.0, -20.0)
    # certified on the original meshes (BVHs of the file's triangles)
    assert certify(scene, [scene.start]).valid
    assert math.isfinite(certify(scene, [scene.start]).min_distance)

"""OMPL.app's robot centre: the mean of every vertex Assimp imports (edge lines and instances too).

The COLLADA files here are written by hand from known arrays, so the
expected vertex list is counted from the construction, not by a reader.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from sim import World, load_scene
from sim.assimp_centre import assimp_vertices
from tests.test_ompl_app import box_mesh, problem_text, write_dae

Tri = list[tuple[int, int]]


def _floats(a: np.ndarray) -> str:
    return " ".join(f"{x:.9g}" for x in np.asarray(a, dtype=np.float64).reshape(-1))


def _source(name: str, a: np.ndarray) -> str:
    xyz = "".join(f'<param name="{c}" type="float"/>' for c in "XYZ")
    return (
        f'<source id="{name}"><float_array id="{name}-a" count="{a.size}">{_floats(a)}</float_array>'
        f'<technique_common><accessor source="#{name}-a" count="{len(a)}" stride="3">{xyz}</accessor>'
        "</technique_common></source>"
    )


def collada(
    positions: np.ndarray,
    normals: np.ndarray,
    triangles: list[Tri],
    lines: list[tuple[int, int]],
    instances: list[np.ndarray],
) -> str:
    """One geometry (triangles indexing positions and normals apart, plus edge lines) under one node per instance."""
    tri = _floats(np.asarray(triangles, dtype=np.float64))
    body = [
        '<?xml version="1.0" encoding="utf-8"?>',
        '<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">',
        "<asset><up_axis>Y_UP</up_axis></asset><library_geometries>",
        '<geometry id="g"><mesh>',
        _source("p", positions),
        _source("n", normals),
        '<vertices id="v"><input semantic="POSITION" source="#p"/></vertices>',
        f'<triangles count="{len(triangles)}"><input semantic="VERTEX" source="#v" offset="0"/>'
        f'<input semantic="NORMAL" source="#n" offset="1"/><p>{tri}</p></triangles>',
    ]
    if lines:
        body.append(
            f'<lines count="{len(lines)}"><input semantic="VERTEX" source="#v" offset="0"/>'
            f"<p>{_floats(np.asarray(lines, dtype=np.float64))}</p></lines>"
        )
    body.append('</mesh></geometry></library_geometries><library_visual_scenes><visual_scene id="s">')
    for k, m in enumerate(instances):
        body.append(f'<node id="n{k}"><matrix>{_floats(m)}</matrix><instance_geometry url="#g"/></node>')
    body.append('</visual_scene></library_visual_scenes><scene><instance_visual_scene url="#s"/></scene></COLLADA>')
    return "\n".join(body)


def box_faces(half: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray, list[Tri]]:
    """A box's 8 corners, its 6 face normals, and 12 triangles whose corners index both."""
    box = trimesh.creation.box(extents=[2 * h for h in half])
    normals = np.asarray(box.face_normals)
    six, which = np.unique(np.round(normals, 9), axis=0, return_inverse=True)
    faces = [[(int(v), int(which[f])) for v in face] for f, face in enumerate(box.faces)]
    return np.asarray(box.vertices), six, faces


def test_every_corner_normal_pair_every_edge_line_and_every_instance_counts(tmp_path: Path) -> None:
    corners, normals, faces = box_faces((2.0, 1.0, 1.0))
    at_x = np.flatnonzero(corners[:, 0] > 0)  # the four corners of the +x face
    lines = [(int(at_x[0]), int(at_x[1])), (int(at_x[2]), int(at_x[3]))]
    shift = np.eye(4)
    shift[:3, 3] = (10.0, -4.0, 2.0)
    path = tmp_path / "robot.dae"
    path.write_text(collada(corners, normals, faces, lines, [np.eye(4), shift]))
    got = assimp_vertices(path)
    # by construction: each corner once per face normal it has (3), and the four +x corners once more as
    # the lines' vertices; all of it twice, the second time moved by the shift
    once = np.vstack([np.repeat(corners, 3, axis=0), corners[at_x]])
    want = np.vstack([once, once + shift[:3, 3]])
    assert len(got) == len(want) == 2 * (24 + 4)
    assert np.allclose(got.mean(axis=0), want.mean(axis=0), atol=1e-9)
    # not the mean of the box's distinct positions, which is its centre
    assert np.linalg.norm(want.mean(axis=0) - np.array([5.0, -2.0, 1.0])) > 0.1


def test_a_robot_with_edge_lines_is_placed_where_ompl_app_places_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PASSAGE_CACHE", str(tmp_path / "cache"))  # the centre as computed, not as once cached
    # a 4 x 2 x 2 box whose +x face's edges are also written as lines, as SketchUp writes them: its
    # origin is 2/7 towards +x of the box's centre, so at the start its +x face lies at 2 - 2/7
    corners, normals, faces = box_faces((2.0, 1.0, 1.0))
    at_x = np.flatnonzero(corners[:, 0] > 0)
    lines = [(int(at_x[a]), int(at_x[b])) for a, b in ((0, 1), (1, 3), (3, 2), (2, 0))]
    (tmp_path / "robot.dae").write_text(collada(corners, normals, faces, lines, [np.eye(4)]))
    centre_x = 4 * 2.0 / (24 + 4)
    face = 2.0 - centre_x
    gap = 0.1
    wall = box_mesh((face + gap + 1.0, 0.0, 0.0), (1.0, 3.0, 3.0))  # its -x face 0.1 beyond the robot's +x face
    write_dae(tmp_path / "world.dae", wall, z_up=False)
    (tmp_path / "edged.cfg").write_text(problem_text("edged", start=(0.0, 0.0, 0.0), goal=(-10.0, 0.0, 0.0)))
    scene = load_scene(str(tmp_path / "edged.cfg"))  # the triangles' own mean would put the start 0.19 deep
    ompl_app = scene.extra["ompl_app"]
    assert isinstance(ompl_app, dict)
    assert np.allclose(ompl_app["robot_centre"], (centre_x, 0.0, 0.0), atol=1e-9)
    with World(scene) as world:
        assert abs(world.signed_distance(scene.start, 1.0) - gap) < 5e-3  # PyBullet keeps a 0.001 margin a shape
        # moved by the gap towards the wall, the box touches it
        touch = (gap, *scene.start[1:])
        assert abs(world.signed_distance(touch, 1.0)) < 5e-3

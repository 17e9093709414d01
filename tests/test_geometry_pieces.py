"""Bodies of more than 16 pieces: nothing is lost, nothing crashes (PyBullet compounds hold at most 16)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
import tomli_w

from haptics.proxy import PhysicsProxy
from sim import BoxShape, ObstacleSpec, PartSpec, SceneSpec, World
from sim.shapes import MAX_COMPOUND_CHILDREN

ROOT = Path(__file__).resolve().parents[1]
#: Slab half-size along the wall [scene units] in the 100-piece row below.
HALF = 0.5


def slab_wall_toml(path: Path, slabs: int) -> Path:
    """An SE(2) scene file: one obstacle of ``slabs`` boxes closing the whole bounds' height at x = 0."""
    span = 60.0
    h = span / slabs / 2.0
    shapes = [{"box": [1.0, h, 50.0], "position": [0.0, -30.0 + h * (2 * i + 1), 0.0]} for i in range(slabs)]
    data = {
        "space": "se2",
        "start": [-20.0, 0.0, 0.0],
        "goal": [20.0, 0.0, 0.0],
        "bounds": {"low": [-30.0, -30.0], "high": [30.0, 30.0]},
        "part": {"name": "block", "shapes": [{"box": [1.0, 1.0, 40.0]}]},
        "obstacles": [{"name": "wall", "shapes": shapes}],
    }
    path.write_text(tomli_w.dumps(data))
    return path


@pytest.mark.parametrize("slabs", [17, 40, 120])
def test_a_closed_wall_of_many_slabs_in_one_obstacle_gives_no_path(tmp_path: Path, slabs: int) -> None:
    scene = slab_wall_toml(tmp_path / f"wall{slabs}.toml", slabs)
    report = tmp_path / "report.json"
    env = {**os.environ, "RERUN_ANALYTICS": "off", "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    run = subprocess.run(
        [sys.executable, "-m", "passage", "plan", "--scene", str(scene), "--timeout", "2", "--report", str(report)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 1, (run.returncode, run.stdout[-2000:], run.stderr[-2000:])
    data = json.loads(report.read_text())
    # PyBullet itself found no way (not merely a path the second engine rejected)
    assert data["success"] is False and data["path"] == [] and data["certificate"] is None


def row_scene(n: int) -> SceneSpec:
    """One obstacle of ``n`` unit boxes in a row along x (centres 3 apart), a small box part."""
    boxes = tuple(BoxShape((HALF, HALF, HALF), (3.0 * i, 0.0, 0.0)) for i in range(n))
    return SceneSpec(
        name="row",
        params={},
        space="se3",
        bounds_low=(-10.0, -10.0, -10.0),
        bounds_high=(3.0 * n + 10.0, 10.0, 10.0),
        start=(-5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        goal=(-5.0, 5.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        part=PartSpec("probe", (BoxShape((0.25, 0.25, 0.25)),)),
        obstacles=(ObstacleSpec("row", boxes),),
    )


def box_gap(c_a: np.ndarray, h_a: float, c_b: np.ndarray, h_b: float) -> float:
    """Exact distance between two axis-aligned cubes (> 0 apart; only used where they are apart)."""
    d = np.maximum(np.abs(c_a - c_b) - (h_a + h_b), 0.0)
    return float(np.linalg.norm(d))


def test_signed_distance_sees_every_piece_of_a_100_piece_obstacle() -> None:
    n = 100
    with World(row_scene(n)) as world:
        assert world.obstacle_names == {world.obstacle_ids[0]: "row"}
        for i in range(n):
            centre = np.array([3.0 * i, 0.0, 0.0])
            # above piece i, 0.4 clear: the nearest piece is i (its neighbours are 3 away)
            probe = centre + np.array([0.0, 0.0, HALF + 0.25 + 0.4])
            d = world.signed_distance([*probe, 0.0, 0.0, 0.0, 1.0], 1.0)
            assert d == pytest.approx(box_gap(probe, 0.25, centre, HALF), abs=1e-6), i
            # inside piece i, 0.3 deep along z: the exact box-box depth
            sunk = centre + np.array([0.0, 0.0, HALF + 0.25 - 0.3])
            assert world.signed_distance([*sunk, 0.0, 0.0, 0.0, 1.0], 0.0) == pytest.approx(-0.3, abs=1e-6), i
            hits = world.contacts([*sunk, 0.0, 0.0, 0.0, 1.0])
            assert hits and hits[0].obstacle == "row" and hits[0].depth == pytest.approx(0.3, abs=1e-6)


def test_a_part_of_many_pieces_is_whole_in_every_query_and_one_body() -> None:
    """A 40-piece part (a row of cubes): each piece, in turn over one obstacle box, is seen."""
    n = 40
    pieces = tuple(BoxShape((HALF, HALF, HALF), (3.0 * i, 0.0, 0.0)) for i in range(n))
    scene = SceneSpec(
        name="long-part",
        params={},
        space="se3",
        bounds_low=(-200.0, -10.0, -10.0),
        bounds_high=(200.0, 10.0, 10.0),
        start=(0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        goal=(0.0, -5.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        part=PartSpec("rake", pieces),
        obstacles=(ObstacleSpec("post", (BoxShape((HALF, HALF, HALF)),)),),
    )
    with World(scene) as world:
        assert len(world.part_links) == math.ceil(n / MAX_COMPOUND_CHILDREN)
        shapes = sum(
            len(p.getCollisionShapeData(world.part, k, physicsClientId=world.client)) for k in world.part_links
        )
        assert shapes == n
        for i in range(n):
            # the part shifted so that its piece i sits 0.2 deep on the post, along y
            q = [-3.0 * i, 2 * HALF - 0.2, 0.0, 0.0, 0.0, 0.0, 1.0]
            assert world.signed_distance(q, 0.0) == pytest.approx(-0.2, abs=1e-6), i
            # and rotated by 90 degrees about z: the same piece lands at (0, -3 i) + (x, y) of q
            s = math.sqrt(0.5)
            q_rot = [0.0, -3.0 * i + 2 * HALF + 0.5, 0.0, 0.0, 0.0, s, s]
            assert world.signed_distance(q_rot, 1.0) == pytest.approx(0.5, abs=1e-6), i


def test_the_physics_proxy_drives_a_multi_link_part() -> None:
    """The proxy's part of more than 16 pieces follows the ghost in free space and stops at the obstacle."""
    n = 20
    pieces = tuple(BoxShape((0.5, 0.5, 40.0), (1.0 * i - 10.0, 0.0, 0.0)) for i in range(n))
    scene = SceneSpec(
        name="bar",
        params={},
        space="se2",
        bounds_low=(-40.0, -40.0),
        bounds_high=(40.0, 40.0),
        start=(0.0, -10.0, 0.0),
        goal=(0.0, 10.0, 0.0),
        part=PartSpec("bar", pieces),
        obstacles=(ObstacleSpec("post", (BoxShape((0.4, 1.0, 50.0), (9.0, 0.0, 0.0)),)),),
    )
    with World(scene) as world:
        proxy = PhysicsProxy(world, max_penetration=0.3)
        # the post stands under the bar's last piece only: a link's piece, not the base's
        # (pushed at its middle, the bar turns about the post and slides past it)
        state = proxy.reset(np.array([0.0, -10.0, 0.0]))
        deepest, touched = 0.0, False
        for _ in range(1500):
            state = proxy.step(np.array([0.0, 5.0, 0.0]))
            deepest = max(deepest, state.penetration)  # (a query of our own would stop the body)
            touched = touched or state.obstacle == "post"
        assert touched, "the bar never met the post"
        assert deepest <= 0.3 + 1e-3, "the bar sank deeper than the max penetration"
        assert state.q[1] > 1.5, "the bar did not get past the post"

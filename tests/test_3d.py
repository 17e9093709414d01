"""SE(3) end to end: lhole3d through the virtual user and the pipeline, the planar slice, the 3D retraction."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from planner.pipeline import InteractivePlanner, PipelineParams
from planner.retraction import RetractionParams, retract
from planner.seeds import Seed
from planner.stage_log import NullLogger
from planner.virtual_user import capture
from sim import MeshShape, ParameterError, World, load_scene
from sim.planar import planar_slice
from sim.recording import load_recording
from sim.space import axis_angle_quaternion, quat_multiply
from tests.geometry_model import path_penetration
from tests.geometry_model import penetration as model_penetration


class _Seeds(NullLogger):
    """A logger that keeps the last seeds the plan showed."""

    def __init__(self) -> None:
        self.seeds: list[Seed] = []

    def log_seeds(self, seeds: Sequence[Seed]) -> None:
        self.seeds = list(seeds)


def test_lhole3d_radius5_pipeline_from_a_virtual_user_path_is_verified() -> None:
    scene = load_scene("lhole3d", {"radius": 5.0})
    with World(scene) as world:
        # one capture and one plan; the rate over captures is measured by bench/pipeline_seeds.py
        vu = capture(scene, seed=1)
        assert vu.header.space == "se3" and len(vu.samples[0].q) == 7
        # the loosened path sinks into the real plate: the model says so too
        assert max(model_penetration(s.q, 5.0) for s in vu.samples) > 0.1
        # a wall-clock cap far beyond what the check budgets need (17,000-43,000 checks here), so that a loaded
        # machine does not cut the search: with its OMPL stream its own, the plan's outcome rests on the counts.
        # Plan seed 2 on this take (capture seed 1, the same take in any process) once met a seed 0.0011 deep that
        # the retraction called valid and OMPL skipped as an invalid goal, until the segment's budget was spent
        params = PipelineParams(time_budget=120.0)
        seen = _Seeds()
        planner = InteractivePlanner(world, params, seed=2, logger=seen)
        result = planner.plan(vu.samples, max_penetration=vu.header.max_penetration)
        # every seed the plan calls valid is valid to the checker OMPL asks (no margin, the scene's tolerance)
        assert seen.seeds and all(world.is_valid(s.q) for s in seen.seeds if s.valid)
        report = result.report
        assert report.success and report.path_verified
        assert np.allclose(report.path[0], scene.start) and np.allclose(report.path[-1], scene.goal, atol=1e-6)
        # re-checked by the independent box model: tolerance + resolution / 2 is what can hide between checks
        slip = scene.tolerance + scene.resolution / 2 + 1e-3
        assert path_penetration(report.path, 5.0, step=0.02) <= slip


def test_planar_slice_lifts_back_to_the_same_geometry() -> None:
    scene = load_scene("lhole3d", {"radius": 6.0})
    base = axis_angle_quaternion([1, 0, 0], 0.3)
    goal = quat_multiply(axis_angle_quaternion([0, 0, 1], 0.7), base)
    tilted = replace(scene, start=(-25.0, 0.0, 1.0, *base), goal=(25.0, 0.0, 1.0, *goal))
    flat = planar_slice(tilted)
    assert flat is not None and flat.scene.space == "se2"
    assert math.isclose(flat.scene.goal[2], 0.7, abs_tol=1e-9)
    assert np.allclose(flat.lift(flat.scene.goal), tilted.goal)
    rng = np.random.default_rng(2)
    with World(flat.scene) as w2, World(tilted) as w3:
        for _ in range(50):
            q = (rng.uniform(-12, 12), rng.uniform(-10, 10), rng.uniform(-math.pi, math.pi))
            assert math.isclose(w2.signed_distance(q), w3.signed_distance(flat.lift(q)), abs_tol=1e-6)
    off = replace(tilted, goal=(25.0, 0.0, 2.0, *tilted.goal[3:]))
    assert planar_slice(off) is None  # goal not in the start's plane


def test_se3_retraction_pushes_a_tilted_part_out_of_the_plate() -> None:
    scene = load_scene("lhole3d", {"radius": 5.0})
    with World(scene) as world:
        q0 = np.array([0.0, 3.0, 1.0, *axis_angle_quaternion([0.3, 1.0, 0.2], 0.25)])
        before = world.penetration(q0)
        assert before > 0.5
        assert model_penetration(q0, 5.0) == pytest.approx(before, rel=0.05)  # pybullet and the boxes agree
        r = retract(world, q0, RetractionParams(), np.random.default_rng(0))
        assert r.success and world.is_valid(r.q)
        assert r.penetration == pytest.approx(world.penetration(r.q), abs=scene.tolerance)
        # out of the plate by the model too, and landed next to its surface
        assert -2.0 * scene.resolution - 1e-2 <= model_penetration(r.q, 5.0) <= scene.tolerance + 1e-6


def test_a_held_retraction_keeps_the_origins_progress_along_the_held_direction() -> None:
    # the L's long arm 1.5 into the hole and tilted, its tip in the plate: held along x, the part is turned
    # and moved across x only, so it is freed where the user was, not backed out of the hole
    scene = load_scene("lhole3d", {"radius": 5.0})
    with World(scene) as world:
        q0 = np.array([-15.0, 3.0, 1.0, *axis_angle_quaternion([0.3, 1.0, 0.2], 0.25)])
        assert model_penetration(q0, 5.0) > 0.5
        r = retract(world, q0, RetractionParams(), np.random.default_rng(0), hold=(2.0, 0.0, 0.0))
        assert r.success and world.is_valid(r.q)
        assert r.q[0] == pytest.approx(q0[0], abs=1e-9)
        assert model_penetration(r.q, 5.0) <= scene.tolerance + 1e-6  # free by the model too
        with pytest.raises(ParameterError, match="held direction"):
            retract(world, q0, RetractionParams(), np.random.default_rng(0), hold=(0.0, 0.0))


def test_rrd_of_a_mesh_scene_holds_the_part_as_given_as_mesh3d_and_its_pose_in_3d(tmp_path: Path) -> None:
    from review.logger import RerunLogger
    from sim.recording import Sample
    from tests.test_rerun_log import read_rrd

    scene = load_scene(str(Path(__file__).resolve().parent.parent / "scenes" / "lhole3d_mesh.toml"), {})
    pieces = [s for s in scene.part.shapes if isinstance(s, MeshShape)]
    given = [s for s in scene.part.original_shapes() if isinstance(s, MeshShape)]
    assert len(pieces) >= 2 and len(given) == 1  # the concave L, decomposed for the checks
    path = tmp_path / "mesh.rrd"
    tilted = (-10.0, 1.0, 2.0, *axis_angle_quaternion([0.3, 1.0, 0.2], 0.4))
    with RerunLogger(path) as log:
        log.log_scene(scene)
        log.log_capture_sample(Sample(t=0.0, q=scene.start, penetration=0.0))
        log.log_capture_sample(Sample(t=0.1, q=tilted, penetration=0.0))
    rrd = read_rrd(path)
    # the viewer shows the L as given, not its convex pieces
    assert [e for e in rrd.columns if e.startswith("/scene/part/mesh_")] == ["/scene/part/mesh_0"]
    assert {"Mesh3D:vertex_positions", "Mesh3D:triangle_indices"} <= rrd.columns["/scene/part/mesh_0"]
    assert "Transform3D:quaternion" in rrd.columns["/scene/part"]
    assert "Transform3D:quaternion" in rrd.columns["/user/part"] and "capture_time" in rrd.timelines["/user/part"]
    assert rrd.rows["/user/part"] >= 1


class _Texts(NullLogger):
    """A logger that keeps the plan's text lines."""

    def __init__(self) -> None:
        self.texts: list[str] = []

    def log_text(self, text: str, level: str = "INFO") -> None:
        self.texts.append(text)


def test_a_take_whose_seeds_straddle_the_holes_entry_is_joined_at_the_users_progress() -> None:
    # lhole3d_mesh's take of seed 9 (recorded): at the entry the user's turn does not fit the real L for
    # samples 0.7-1.3 deep; their seeds are backed out in front of the plate (x = -13.2 to -13.8, the
    # user at -10.5) and the next one pushed into the hole (-7.8). No search joined that pair within its
    # budget (47,299 checks, a deficit of 0.083 per side). Made again at the user's progress along the way,
    # turned to fit there, the run of contact seeds joins. Counts only: the wall-clock cap is far beyond them
    root = Path(__file__).resolve().parent.parent
    scene = load_scene(str(root / "scenes" / "lhole3d_mesh.toml"), {})
    take = load_recording(root / "recordings" / "lhole3d_mesh_entry.jsonl", scene=scene)
    texts = _Texts()
    with World(scene) as world:
        planner = InteractivePlanner(world, PipelineParams(time_budget=600.0), seed=9, logger=texts)
        report = planner.plan(take.samples, max_penetration=take.header.max_penetration).report
    assert report.success and report.certificate is not None and report.certificate.valid
    assert any("held at the user's progress" in t for t in texts.texts)
    assert np.allclose(report.path[0], scene.start) and np.allclose(report.path[-1], scene.goal, atol=1e-6)
    # the mesh scene is lhole3d at radius 5: the independent box model re-checks the path
    slip = scene.tolerance + scene.resolution / 2 + 1e-3
    assert path_penetration(report.path, 5.0, step=0.02) <= slip

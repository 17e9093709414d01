"""The Rerun stage logger, read back from the .rrd with the rerun CLI; the picture; `passage review`."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from collections import defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pytest

from planner.connect import ConnectParams
from planner.pipeline import InteractivePlanner, PipelineParams, PipelineResult
from planner.retraction import RetractionParams
from planner.virtual_user import VirtualUserParams, capture
from review.logger import RerunLogger
from review.picture import save_picture
from review.scene_log import animation_frames
from sim import BoxShape, MeshShape, ObstacleSpec, PartSpec, SceneSpec, World, load_scene
from sim.recording import Sample, load_recording
from tests.rrd_values import rrd_columns

RERUN = Path(sys.prefix) / "bin" / "rerun"
REPO = Path(__file__).resolve().parent.parent
BLOCKED_RECORDING = REPO / "recordings" / "lhole_r2.2.jsonl"
ROOTS = ("scene", "user", "retraction", "seeds", "connection", "result")


@dataclass
class Rrd:
    """What `rerun rrd print -vv` says about a file: rows and timelines per entity."""

    rows: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    timelines: dict[str, set[str]] = field(default_factory=lambda: defaultdict(set))
    columns: dict[str, set[str]] = field(default_factory=lambda: defaultdict(set))

    def entities(self, pattern: str) -> set[str]:
        """Entity paths fully matching the regular expression."""
        return {e for e in self.rows if re.fullmatch(pattern, e)}

    def roots(self) -> set[str]:
        """Top-level entity names."""
        return {e.strip("/").split("/")[0] for e in self.rows}


_CHUNK = re.compile(r"^Chunk\(\S+\) with (\d+) rows \([^)]*\) - (\S+) - (?:data columns: \[(.*)\])?")


def read_rrd(path: Path) -> Rrd:
    """Parse the chunk headers of ``rerun rrd print -vv`` (data stays hidden at this level)."""
    env = {**os.environ, "RERUN_ANALYTICS": "off"}
    out = subprocess.run(
        [str(RERUN), "rrd", "print", "-vv", str(path)], capture_output=True, text=True, env=env, check=True
    ).stdout
    rrd = Rrd()
    entity: str | None = None
    for line in out.splitlines():
        m = _CHUNK.match(line)
        if m:
            entity = m.group(2)
            if entity.startswith(("/view", "/container", "/viewport", "/__properties")):
                entity = None  # blueprint and recording properties
                continue
            rrd.rows[entity] += int(m.group(1))
            continue
        if entity is not None:
            rrd.timelines[entity].update(t for t in re.findall(r"index_name: (\w+)", line) if t)
            rrd.columns[entity].update(re.findall(r"component: (\S+)", line))
    return rrd


def _verify(path: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "RERUN_ANALYTICS": "off"}
    return subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, text=True, env=env)


@dataclass
class Run:
    rrd_path: Path
    rrd: Rrd
    result: PipelineResult
    samples: tuple[Sample, ...]
    scene: SceneSpec


def _run(tmp: Path, scene: SceneSpec, samples: tuple[Sample, ...], max_pen: float, params: PipelineParams) -> Run:
    path = tmp / "run.rrd"
    with World(scene) as world, RerunLogger(path) as log:
        result = InteractivePlanner(world, params, logger=log, seed=1).plan(samples, max_penetration=max_pen)
    return Run(path, read_rrd(path), result, samples, scene)


@pytest.fixture(scope="module")
def success_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    scene = load_scene("lhole", {"radius": 8})
    vu = capture(scene, seed=1)
    return _run(
        tmp_path_factory.mktemp("ok"), scene, vu.samples, vu.header.max_penetration, PipelineParams(time_budget=20.0)
    )


@pytest.fixture(scope="module")
def blocked_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    scene = load_scene("lhole", {"radius": 2.2})
    if BLOCKED_RECORDING.exists():
        rec = load_recording(BLOCKED_RECORDING)
        samples, max_pen = rec.samples, rec.header.max_penetration
    else:  # the virtual user needs a hole wider than the part's arms to find its way
        vu = capture(scene, seed=1, params=VirtualUserParams(hole_margin=6.0))
        samples, max_pen = vu.samples, vu.header.max_penetration
    # short connection attempts: the hole is blocked, so no time spent on it buys a path
    params = PipelineParams(
        retraction=RetractionParams(max_iterations=300, max_restarts=1),
        connect=ConnectParams(time_limit=0.3, retries=0),
        time_budget=4.0,
    )
    return _run(tmp_path_factory.mktemp("blocked"), scene, samples, max_pen, params)


def test_rrd_verifies_and_has_every_stage_root(success_run: Run) -> None:
    assert _verify(success_run.rrd_path).returncode == 0
    assert success_run.result.report.success
    assert set(ROOTS) <= success_run.rrd.roots()


def test_failure_root_absent_on_success(success_run: Run) -> None:
    assert "failure" not in success_run.rrd.roots()


def test_scene_is_static_boxes(success_run: Run) -> None:
    rrd = success_run.rrd
    walls = rrd.entities(r"/scene/obstacles/[^/]+")
    assert {w.rsplit("/", 1)[1] for w in walls} == {o.name for o in success_run.scene.obstacles}
    for w in walls:
        assert "Boxes3D:half_sizes" in rrd.columns[w]
        assert rrd.timelines[w] == set()  # static
    assert "Boxes3D:half_sizes" in rrd.columns["/scene/part"]


def test_user_series_are_on_capture_time(success_run: Run) -> None:
    rrd, n = success_run.rrd, len(success_run.samples)
    for e in ("/user/penetration", "/user/force"):
        assert rrd.timelines[e] == {"capture_time"}
        assert rrd.rows[e] == n
    assert rrd.rows["/user/part"] == n + 1  # a pose per sample, plus the static geometry
    assert "LineStrips3D:strips" in rrd.columns["/user/rough_path"]


def test_one_retraction_trace_per_retracted_seed(success_run: Run) -> None:
    rrd, result = success_run.rrd, success_run.result
    traces = rrd.entities(r"/retraction/\d+/visited")
    assert len(traces) == result.report.num_retractions > 0
    contact = [s for s in result.seeds if s.kind == "contact"]
    assert contact
    for seed in contact:
        assert seed.retraction is not None
        root = f"/retraction/{seed.sample_index}"
        assert f"{root}/visited" in traces
        for series in ("pd", "step_translation", "step_rotation"):
            assert rrd.rows[f"{root}/{series}"] == len(seed.retraction.trace)
            assert rrd.timelines[f"{root}/{series}"] == {"stage"}


def test_one_tree_pair_per_connected_segment(success_run: Run) -> None:
    rrd, conns = success_run.rrd, success_run.result.connections
    grown = {c.segment for c in conns if not c.straight}
    assert grown, "this run should need RRTConnect somewhere"
    starts = {int(e.split("/")[2]) for e in rrd.entities(r"/connection/\d+/start_tree")}
    goals = {int(e.split("/")[2]) for e in rrd.entities(r"/connection/\d+/goal_tree")}
    assert starts == goals == grown
    assert {int(e.split("/")[2]) for e in rrd.entities(r"/connection/\d+/outcome")} == {c.segment for c in conns}
    for k in grown:
        assert rrd.timelines[f"/connection/{k}/start_tree"] == {"stage"}


def test_result_part_is_animated_on_stage(success_run: Run) -> None:
    rrd, report = success_run.rrd, success_run.result.report
    frames = animation_frames(success_run.scene, report.path)
    assert len(frames) > len(report.path)
    assert rrd.rows["/result/part"] == len(frames) + 1  # poses, plus the static geometry
    assert "stage" in rrd.timelines["/result/part"]
    assert "LineStrips3D:strips" in rrd.columns["/result/path"]
    assert rrd.rows["/seeds/free/points"] == 1 and rrd.rows["/seeds/contact/points"] == 1


def test_failure_root_present_on_blocked_case(blocked_run: Run) -> None:
    rrd, report = blocked_run.rrd, blocked_run.result.report
    assert _verify(blocked_run.rrd_path).returncode == 0
    assert not report.success and report.failure is not None
    assert {*ROOTS, "failure"} - {"result"} <= rrd.roots()
    for e in ("/failure/nearest_pair/a", "/failure/nearest_pair/b"):
        assert "Boxes3D:half_sizes" in rrd.columns[e]
    assert "TextLog:text" in rrd.columns["/failure/suggestion"]
    if report.failure.interference:
        assert "Arrows3D:vectors" in rrd.columns["/failure/interference"]
    last = blocked_run.result.connections[-1]
    if last.attempts > 0:  # not the pipeline's out-of-time placeholder, which is never logged
        assert f"/connection/{last.segment}/start_tree" in rrd.rows
        assert f"/connection/{last.segment}/goal_tree" in rrd.rows


class _CrashError(RuntimeError):
    pass


class _CrashingLogger(RerunLogger):
    def log_seeds(self, seeds: object) -> None:  # type: ignore[override]
        raise _CrashError("boom")


def test_existing_rrd_is_not_clobbered_when_the_run_raises(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    scene = load_scene("lhole", {"radius": 8})
    with RerunLogger(path) as log:
        log.log_scene(scene)
    before = path.read_bytes()
    rec = (
        load_recording(REPO / "recordings" / "lhole_r8.jsonl")
        if (REPO / "recordings/lhole_r8.jsonl").exists()
        else None
    )
    samples = rec.samples if rec else capture(scene, seed=2).samples
    with pytest.raises(_CrashError), World(scene) as world, _CrashingLogger(path) as log:
        InteractivePlanner(world, logger=log, seed=1).plan(samples)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.rrd"]  # no temporary file left behind


def test_file_appears_only_on_close_and_close_is_idempotent(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "x.rrd"
    log = RerunLogger(path)
    log.log_scene(load_scene("lhole", {"radius": 5}))
    assert not path.exists()
    log.close()
    log.close()
    assert log.closed and path.exists()
    assert _verify(path).returncode == 0
    assert oct(path.stat().st_mode & 0o777) != oct(0o600)  # an ordinary file, not mkstemp's private one


def test_live_capture_samples_are_not_doubled_by_the_rough_path(tmp_path: Path) -> None:
    path = tmp_path / "live.rrd"
    scene = load_scene("lhole", {"radius": 8})
    samples = [
        Sample(t=0.1 * i, q=(-25.0 + i, 0.0, 0.0), penetration=0.01 * i, force=(0.0, 1.0, 0.0)) for i in range(5)
    ]
    with RerunLogger(path) as log:
        log.log_scene(scene)
        for s in samples:
            log.log_capture_sample(s, commanded=(s.q[0] + 0.5, 0.0, 0.0))
        log.log_rough_path(samples)
    rrd = read_rrd(path)
    assert rrd.rows["/user/penetration"] == len(samples)
    assert rrd.timelines["/user/penetration"] == {"capture_time"}
    assert rrd.rows["/user/commanded"] == len(samples) + 1
    assert rrd.rows["/user/rough_path"] == 1


def _mesh_scene() -> SceneSpec:
    verts = ((0.0, 0.0, 0.0), (4.0, 0.0, 0.0), (0.0, 4.0, 0.0), (0.0, 0.0, 4.0))
    faces = ((0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3))
    tetra = MeshShape(path="/nonexistent/tetra.obj", position=(5.0, 5.0, 0.0), vertices=verts, faces=faces)
    part = PartSpec("cube", (BoxShape((1.0, 1.0, 1.0)),))
    return SceneSpec(
        name="meshy",
        params={},
        space="se3",
        bounds_low=(-10.0, -10.0, -10.0),
        bounds_high=(10.0, 10.0, 10.0),
        start=(-5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        goal=(5.0, -5.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        part=part,
        obstacles=(ObstacleSpec("tetra", (tetra,)),),
    )


def test_mesh_obstacles_are_logged_as_mesh3d(tmp_path: Path) -> None:
    path = tmp_path / "mesh.rrd"
    with RerunLogger(path) as log:
        log.log_scene(_mesh_scene())
    rrd = read_rrd(path)
    assert "Mesh3D:triangle_indices" in rrd.columns["/scene/obstacles/tetra/mesh_0"]


def _png_stats(path: Path) -> tuple[int, int]:
    import matplotlib.image as mpimg

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(path)
    colors = np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    ink = int(np.sum(np.any(img[..., :3] < 0.9, axis=2)))
    return len(colors), ink


def test_save_picture_writes_a_png_with_the_plan(success_run: Run, blocked_run: Run, tmp_path: Path) -> None:
    for run, name in ((success_run, "ok.png"), (blocked_run, "blocked.png")):
        out = tmp_path / name
        save_picture(
            out,
            run.scene,
            rough=[s.q for s in run.samples],
            seeds=run.result.seeds,
            path_configs=run.result.report.path,
            failure=run.result.report.failure,
        )
        colors, ink = _png_stats(out)
        assert out.stat().st_size > 20_000
        assert colors > 50 and ink > 20_000  # obstacles, paths, seeds and outlines, not a blank canvas
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocked.png", "ok.png"]


def test_save_picture_projects_se3_scenes(tmp_path: Path) -> None:
    for scene in (load_scene("lhole3d", {"radius": 6}),):
        out = tmp_path / f"{scene.name}.png"
        save_picture(out, scene, rough=[scene.start, scene.goal], seeds=[], path_configs=[scene.start, scene.goal])
        colors, ink = _png_stats(out)
        assert colors > 20 and ink > 5_000


def test_the_picture_draws_the_part_as_given_not_its_convex_pieces(tmp_path: Path) -> None:
    """The start's fill covers the L's area (its two arms, analytic), not the box of its one convex piece.

    The part's one piece is the L's bounding box (what a coarse cut gives); the
    part as given is the L itself, a concave prism. A box obstacle of known
    area in another colour is the picture's own scale.
    """
    from PIL import Image

    from tests.test_scene_file import l_outline, prism

    outline = np.asarray(l_outline())
    low, high = outline.min(axis=0), outline.max(axis=0)
    box = BoxShape((*((high - low) / 2.0), 2.25), (*((high + low) / 2.0), 0.0))
    mesh = prism(l_outline(), -2.25, 2.25)
    l_shape = MeshShape.from_arrays("l", mesh.vertices, mesh.faces)
    part = PartSpec("L", (box,), color=(0.95, 0.55, 0.15, 1.0), original=(l_shape,))
    block = ObstacleSpec("block", (BoxShape((10.0, 10.0, 1.0), (40.0, 40.0, 0.0)),), color=(0.2, 0.3, 0.9, 1.0))
    scene = SceneSpec(
        name="lpicture", params={}, space="se2", bounds_low=(-60.0, -60.0), bounds_high=(60.0, 60.0),
        start=(0.0, 0.0, 0.0), goal=(0.0, -40.0, 0.0), part=part, obstacles=(block,),
    )  # fmt: skip
    out = tmp_path / "l.png"
    save_picture(out, scene, rough=[], seeds=[], path_configs=[])
    img = np.asarray(Image.open(out).convert("RGB")).astype(int)

    def pixels(rgb: np.ndarray) -> int:
        return int(np.sum(np.all(np.abs(img - rgb) <= 3, axis=2)))

    start_fill = 255 * (0.9 * np.asarray(part.color[:3]) + 0.1)  # drawn at alpha 0.9 over white
    l_area = 27.0 * 4.5 + 4.5 * 8.5  # the long arm and the short arm above it
    ratio = pixels(start_fill) / pixels(255 * np.asarray(block.color[:3])) * 400.0
    assert ratio == pytest.approx(l_area, rel=0.08)  # the piece's box would be 27 x 13 = 351


def test_a_mesh_parts_outline_is_its_projections_edges_not_its_triangles() -> None:
    """The L prism seen from above is outlined by its six sides (top and bottom), none of its faces' diagonals."""
    from review.picture import _outline_edges
    from tests.test_scene_file import l_outline, prism

    mesh = prism(l_outline(), -2.25, 2.25)
    edges = _outline_edges(mesh.vertices[:, :2], np.asarray(mesh.faces))
    drawn = {tuple(sorted(map(tuple, np.round(e, 9).tolist()))) for e in edges}
    ring = l_outline()
    sides = {tuple(sorted((ring[i], ring[(i + 1) % len(ring)]))) for i in range(len(ring))}
    assert len(edges) == 2 * len(ring) and drawn == sides


def test_review_rejects_missing_or_foreign_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from passage.cli import main

    assert main(["review", str(tmp_path / "nope.rrd")]) == 2
    assert "no such file" in capsys.readouterr().err
    bogus = tmp_path / "bogus.rrd"
    bogus.write_text("not a recording")
    assert main(["review", str(bogus)]) == 2
    assert "not a Rerun recording" in capsys.readouterr().err
    assert main(["review", str(tmp_path)]) == 2


def test_review_runs_the_venv_viewer(success_run: Run, monkeypatch: pytest.MonkeyPatch) -> None:
    import passage.review as review
    from passage.cli import main

    calls: list[list[str]] = []
    monkeypatch.setattr(review, "run_viewer", lambda cmd, env, **kw: calls.append(cmd) or 0)
    assert main(["review", str(success_run.rrd_path)]) == 0
    assert main(["review", "--web", "--port", "9123", str(success_run.rrd_path)]) == 0
    native, web = calls
    assert native == [str(RERUN), str(success_run.rrd_path.resolve())]
    assert web[:2] == native and "--serve-web" in web
    assert web[web.index("--bind") + 1] == "127.0.0.1" and web[web.index("--web-viewer-port") + 1] == "9123"


def test_a_logger_dropped_unclosed_leaves_no_temporary_file(tmp_path: Path) -> None:
    import gc

    log = RerunLogger(tmp_path / "x.rrd")
    log.log_scene(load_scene("lhole", {"radius": 5}))
    assert len(list(tmp_path.iterdir())) == 1  # the temporary file, beside the target
    del log
    gc.collect()
    assert list(tmp_path.iterdir()) == []


def test_a_decomposed_part_is_logged_as_given_not_as_its_pieces(tmp_path: Path) -> None:
    """The viewer shows the part's own mesh: its convex pieces (here two halves of it) are for the checks."""
    verts = ((0.0, 0.0, 0.0), (4.0, 0.0, 0.0), (0.0, 4.0, 0.0), (0.0, 0.0, 4.0))
    faces = ((0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3))
    whole = MeshShape(path="/nonexistent/tetra.obj", vertices=verts, faces=faces)
    halves = tuple(
        MeshShape(path="/nonexistent/tetra.obj", vertices=v)
        for v in (
            ((0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (0.0, 4.0, 0.0), (0.0, 0.0, 4.0), (2.0, 0.0, 2.0), (2.0, 2.0, 0.0)),
            ((2.0, 0.0, 0.0), (4.0, 0.0, 0.0), (2.0, 0.0, 2.0), (2.0, 2.0, 0.0)),
        )
    )
    scene = replace(_mesh_scene(), part=PartSpec("tetra", halves, original=(whole,)))
    path = tmp_path / "part.rrd"
    with RerunLogger(path) as log:
        log.log_scene(scene)
    columns = rrd_columns(path)
    # the part in its own frame (one entity per shape) and its ghost at the goal (every shape merged)
    assert [e for e in columns if e.startswith("/scene/part/mesh_")] == ["/scene/part/mesh_0"]
    for entity in ("/scene/part/mesh_0", "/scene/goal/mesh"):
        (positions,) = [v for v in columns[entity]["Mesh3D:vertex_positions"] if v]
        (triangles,) = [v for v in columns[entity]["Mesh3D:triangle_indices"] if v]
        assert len(positions) == len(verts) and len(triangles) == len(faces)

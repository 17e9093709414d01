"""`passage bench`: a tiny sweep writes every output, OMPL's own tool reads the log, bad input writes nothing."""

from __future__ import annotations

import csv
import json
import os
import sqlite3
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import ompl
import pytest

import bench.harness as bench_module
from bench.harness import BASIC, CSV_COLUMNS, INTERACTIVE, BenchRow, make_spec, make_tasks, run_local, run_task
from bench.ompl_log import log_name, log_planner_name, ompl_log
from bench.results import load_results
from bench.tables import table_md
from sim import ParameterError, SceneError
from tests.cli_in_process import passage_main

PASSAGE = [sys.executable, "-m", "passage"]
ENV = {**os.environ, "RERUN_ANALYTICS": "off"}
STATS_SCRIPT = Path(ompl.__file__).parent / "ompl_benchmark_statistics.py"


def run_passage(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*PASSAGE, *args], capture_output=True, text=True, env=ENV, timeout=timeout)


def parse_log_into_sqlite(log: Path, db: Path) -> list[tuple[str, int, int]]:
    """Run the ompl wheel's own statistics script; (planner, run, solved) of every run in the DB."""
    proc = subprocess.run(
        [sys.executable, str(STATS_SCRIPT), "-d", str(db), str(log)], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    with sqlite3.connect(db) as conn:
        return conn.execute(
            "SELECT p.name, r.run, r.solved FROM runs r JOIN plannerConfigs p ON p.id = r.plannerid ORDER BY p.name, r.run"
        ).fetchall()


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bench") / "out"
    proc = run_passage(
        "bench", "--radii", "8", "--runs", "1", "--baseline-timeout", "5", "--planners", "rrtconnect",
        "--seed", "2", "--out", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "leaked" not in proc.stderr
    return out


def test_tiny_sweep_writes_every_output(tiny_sweep: Path) -> None:
    names = {p.name for p in tiny_sweep.iterdir()}
    assert {"results.csv", "table.md", "plot.png", "results.json", "lhole_r8.log"} <= names
    assert (tiny_sweep / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_results_csv_has_exactly_the_contract_columns_and_one_row_per_task(tiny_sweep: Path) -> None:
    with open(tiny_sweep / "results.csv", newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames or ()) == CSV_COLUMNS
        rows = list(reader)
    assert sorted(r["method"] for r in rows) == [BASIC, INTERACTIVE]
    for r in rows:
        assert float(r["radius"]) == 8.0 and r["run"] == "1"
        assert r["success"] == "True", r
        assert float(r["total_s"]) > 0 and int(r["collision_checks"]) > 0 and int(r["num_nodes"]) >= 1
    inter = next(r for r in rows if r["method"] == INTERACTIVE)
    basic = next(r for r in rows if r["method"] == BASIC)
    assert float(inter["user_s"]) > 0 and int(inter["num_retractions"]) >= 0
    assert float(basic["user_s"]) == 0 and float(basic["retraction_s"]) == 0
    # who made the take: the knowledge-free user by default; nobody for the planner alone
    assert (inter["user"], basic["user"]) == ("knowledge-free search", "")
    # T_all excludes the capture but contains its own stages
    parts = sum(float(inter[k]) for k in ("retraction_s", "connection_s", "smoothing_s"))
    assert parts <= float(inter["total_s"]) + 1e-6


def test_table_md_has_table_2_success_ratio_and_table_1(tiny_sweep: Path) -> None:
    text = (tiny_sweep / "table.md").read_text()
    for needle in ("Table 2", "| Hole radius | 8 |", "Basic BiRRT: T(s)", "M-interactive: T(s)", "Success rate",
                   "basic / interactive", "Table 1", "T_all(s)", "Num_R", "Collision queries",
                   "bare PyBullet, the same queries", "M-interactive / bare",
                   "M-interactive's takes: knowledge-free search"):  # fmt: skip
        assert needle in text, needle


def test_results_json_has_the_ratio_and_check_rates(tiny_sweep: Path) -> None:
    doc = json.loads((tiny_sweep / "results.json").read_text())
    ratio = doc["ratios"]["8"]
    assert ratio["ratio"] > 0 and isinstance(ratio["lower_bound"], bool)
    raw = doc["check_rate"]["raw"]
    assert raw["raw_per_s"] > 0 and raw["raw_near_per_s"] > 0 and doc["check_rate"]["pipeline_per_s"] > 0
    # how fast is what the sweep measures and reports; it is not asserted here
    cr = doc["check_rate"]
    assert cr["pipeline_over_raw_near"] > 0
    # each interactive run replayed its own queries on bare PyBullet
    inter = [r for r in doc["rows"] if r["method"] == INTERACTIVE]
    assert inter and all(r["raw_same_per_s"] > 0 for r in inter)
    assert all(r["raw_same_per_s"] is None for r in doc["rows"] if r["method"] == BASIC)
    assert cr["pipeline_over_raw_same_queries"] > 0
    assert {r["seed"] for r in doc["rows"]} == {3}  # base seed 2, run 1


def test_results_json_reads_back_into_the_same_rows(tiny_sweep: Path) -> None:
    spec, rows, _ = load_results(tiny_sweep / "results.json")
    assert spec.radii == (8.0,) and spec.runs == 1 and spec.methods == (BASIC, INTERACTIVE)
    with open(tiny_sweep / "results.csv", newline="") as f:
        assert [r["method"] for r in csv.DictReader(f)] == [row.method for row in rows]


def test_ompl_statistics_script_finds_every_planner_and_run_of_the_sweep(tiny_sweep: Path, tmp_path: Path) -> None:
    runs = parse_log_into_sqlite(tiny_sweep / "lhole_r8.log", tmp_path / "bench.db")
    assert runs == [("geometric_RRTConnect", 1, 1), ("passage_Interactive", 1, 1)]


def _row(method: str, run: int, success: bool) -> BenchRow:
    return BenchRow(5.0, method, run, success, 1.5 * run, 0.1, 1.0, 0.2, 40, 3, 900, 0.4, 10 + run, capped=not success)


def test_ompl_log_of_many_planners_and_runs_parses_completely(tmp_path: Path) -> None:
    spec = make_spec(radii=[5], runs=3, timeout=60, planners=["rrtconnect", "kpiece1", "bitstar", "prm"])
    rows = [_row(m, k, k != 2) for m in spec.methods for k in (1, 2, 3)]
    log = tmp_path / log_name(spec, 5.0)
    log.write_text(ompl_log(spec, 5.0, rows, total_s=12.0, date=datetime(2024, 1, 2, 3, 4, 5)))
    runs = parse_log_into_sqlite(log, tmp_path / "many.db")
    expected = sorted((log_planner_name(m), k, int(k != 2)) for m in spec.methods for k in (1, 2, 3))
    assert sorted(runs) == expected
    with sqlite3.connect(tmp_path / "many.db") as conn:
        assert conn.execute("SELECT name, timelimit, runcount FROM experiments").fetchall() == [("lhole_r5", 60.0, 3)]


def test_tasks_alternate_methods_and_seed_each_run() -> None:
    spec = make_spec(radii=[7], runs=3, planners=["rrtconnect", "prm"])
    tasks = make_tasks(spec)
    assert [t.method for t in tasks] == [
        BASIC, INTERACTIVE, "prm", INTERACTIVE, "prm", BASIC, "prm", BASIC, INTERACTIVE,
    ]  # fmt: skip
    assert {(t.run, t.seed) for t in tasks} == {(1, 1), (2, 2), (3, 3)}


def test_the_interactive_tasks_get_their_own_time_cap_and_the_planners_alone_the_baselines() -> None:
    spec = make_spec(radii=[7], runs=2, timeout=0.5, interactive_timeout=45.0, planners=["rrtconnect", "prm"])
    caps = {(t.method, t.timeout) for t in make_tasks(spec)}
    assert caps == {(BASIC, 0.5), (INTERACTIVE, 45.0), ("prm", 0.5)}
    assert make_spec(radii=[7]).interactive_timeout == 60.0  # as the planners' default cap


def test_a_virtual_user_who_finds_no_way_gives_a_failed_row_with_the_time_it_searched(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The table's "virtual user's own time" counts a user who gave up, as it counts one who found its way."""
    import passage.virtual_take as take_module
    from planner.virtual_user import NoRoughPathError

    searched = []

    def gives_up(scene: object, **_: object) -> None:
        searched.append(time.perf_counter())
        raise NoRoughPathError("the virtual user found no way through lhole even loosened within 30 s")

    monkeypatch.setattr(take_module, "virtual_take", gives_up)
    task = next(t for t in make_tasks(make_spec(radii=[8], runs=1, planners=["rrtconnect"])) if t.method == INTERACTIVE)
    t0 = time.perf_counter()
    row = run_task(task)
    assert searched and not row.success and "found no way" in row.error
    assert 0.0 < row.user_s <= time.perf_counter() - t0


def test_a_short_baseline_timeout_caps_the_planners_alone_not_the_interactive_plan(tmp_path: Path) -> None:
    """``--baseline-timeout 0.001`` makes RRTConnect give up at once; the interactive plan keeps its own 60 s.

    (Before bench had ``--interactive-timeout``, the pipeline's time budget
    was the planners' cap, and a millisecond cut its seeding.)
    """
    out = tmp_path / "out"
    proc = run_passage(
        "bench", "--radii", "8", "--runs", "1", "--baseline-timeout", "0.001", "--planners", "rrtconnect",
        "--seed", "2", "--out", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    spec, rows, doc = load_results(out / "results.json")
    assert (spec.timeout, spec.interactive_timeout) == (0.001, 60.0)
    inter = next(r for r in rows if r.method == INTERACTIVE)
    assert inter.success and not inter.capped
    assert {r.method for r in rows} == {BASIC, INTERACTIVE}
    assert "time cap 0.001 s (the interactive plan 60 s)" in (out / "table.md").read_text()
    # OMPL's log gives each method its own time limit
    log = (out / "lhole_r8.log").read_text()
    assert "time_limit REAL = 0.001" in log and "time_limit REAL = 60" in log
    # a results.json written before the option existed: its one cap was the interactive plan's too
    del doc["spec"]["interactive_timeout"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(doc))
    assert load_results(old)[0].interactive_timeout == 0.001


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("--radii", "0"), "radius"),
        (("--radii", "45"), "radius"),
        (("--runs", "0"), "--runs"),
        (("--baseline-timeout", "0"), "--baseline-timeout"),
        (("--baseline-timeout", "-3"), "--baseline-timeout"),
        (("--interactive-timeout", "0"), "--interactive-timeout"),
        (("--interactive-timeout", "nan"), "--interactive-timeout"),
        (("--planners", "rrtconnect,nosuch"), "nosuch"),
        (("--backend", "cloud"), "backend"),
        (("--workers", "0"), "--workers"),
        (("--baseline-checks", "0"), "--baseline-checks"),
        (("--scene", "nosuchscene"), "nosuchscene"),
        (("--user", "guided"), "ships no solution"),
        (("--guide", "nosuch.path"), "nosuch.path"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path: Path, args: tuple[str, ...], needle: str) -> None:
    out = tmp_path / "out"
    # in process (the same `main` the command runs); the first case also as the process a user starts
    proc = passage_main("bench", "--radii", "8", "--runs", "1", "--out", str(out), *args)
    assert proc.returncode == 2, proc.stderr
    if args == ("--radii", "0"):
        run = run_passage("bench", "--radii", "8", "--runs", "1", "--out", str(out), *args, timeout=30)
        assert (run.returncode, run.stderr.strip()) == (2, proc.stderr.strip())
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert not out.exists()


def test_make_spec_raises_typed_errors_naming_the_field() -> None:
    with pytest.raises(SceneError, match="radius"):
        make_spec(radii=[-1])
    with pytest.raises(ParameterError, match="valid: rrtconnect"):
        make_spec(planners=["astar"])
    with pytest.raises(ParameterError, match="--runs"):
        make_spec(runs=0)


def die_once_initializer() -> None:
    """A worker start that kills the first worker (marker file absent), as a bad import would."""
    marker = Path(os.environ["PASSAGE_TEST_DIE_ONCE"])
    if not marker.exists():
        marker.write_text("died")
        os._exit(3)


def die_always_initializer() -> None:
    """A worker start that always kills the worker."""
    os._exit(3)


def test_a_worker_that_dies_is_retried_in_a_new_pool(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(bench_module, "RETRY_PAUSES_S", (0.1, 0.1))
    monkeypatch.setenv("PASSAGE_TEST_DIE_ONCE", str(tmp_path / "marker"))
    spec = make_spec(radii=[10], runs=1, timeout=5, planners=["rrtconnect"])
    tasks = [t for t in make_tasks(spec) if t.method == BASIC]
    rows = run_local(tasks, 1, lambda row: None, die_once_initializer)
    assert (tmp_path / "marker").exists()
    assert [r.success for r in rows] == [True] and rows[0].error == ""


def test_a_worker_that_always_dies_gives_a_failed_row_not_a_crash(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(bench_module, "RETRY_PAUSES_S", (0.1,))
    spec = make_spec(radii=[10], runs=1, timeout=5, planners=["rrtconnect"])
    tasks = [t for t in make_tasks(spec) if t.method == BASIC]
    seen: list[BenchRow] = []
    rows = run_local(tasks, 1, seen.append, die_always_initializer)
    assert seen == rows and not rows[0].success and "died 2 times" in rows[0].error


def test_the_check_rate_samples_near_obstacles_that_are_far_from_the_origin(tmp_path: Path) -> None:
    from bench.rates import measure_check_rate

    # a room like OMPL.app's: bounds x in [50, 150], a wall at x = 100, nothing near x = 0
    (tmp_path / "far.toml").write_text(
        """space = "se3"
start = [60.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
goal = [140.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
[bounds]
low = [50.0, -20.0, -20.0]
high = [150.0, 20.0, 20.0]
[part]
name = "cube"
[[part.shapes]]
box = [1.0, 1.0, 1.0]
[[obstacles]]
name = "wall"
[[obstacles.shapes]]
box = [1.0, 5.0, 5.0]
position = [100.0, 0.0, 0.0]
"""
    )
    rate = measure_check_rate(str(tmp_path / "far.toml"), (), samples=50)
    assert rate.samples == 50 and rate.raw_near_per_s > 0 and rate.world_near_per_s > 0


def test_a_cap_in_checks_stops_the_planner_alone_and_marks_its_row_capped() -> None:
    """RRTConnect alone cannot pass the radius-5 hole in 3,000 checks: it stops there, long before its time cap.

    With a cap in checks the search is the same on a loaded machine as on a
    quiet one, so the printed ratio compares the methods, not the load.
    """
    spec = make_spec(radii=[5], runs=1, timeout=60.0, planners=["rrtconnect"], max_checks=3000)
    task = next(t for t in make_tasks(spec) if t.method == "basic_birrt")
    assert task.max_checks == 3000
    row = run_task(task)
    assert not row.success and row.capped
    assert 3000 <= row.collision_checks < 3600  # stopped at the cap, give or take one tree extension
    table = table_md(spec, [row])
    assert "planners alone capped at 3,000 checks" in table

"""`passage bench --backend ray`: a local Ray instance gives the local backend's rows and leaves nothing running."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import ray  # requirements.txt installs the passage[ray] extra, so the backend is always tested

from bench.harness import BASIC, CSV_COLUMNS, INTERACTIVE, BenchRow, make_spec, make_tasks
from bench.ray_backend import import_ray, run_ray
from sim import ParameterError
from tests.cli_in_process import passage_main

PASSAGE = [sys.executable, "-m", "passage"]
ENV = {**os.environ, "RERUN_ANALYTICS": "off", "RAY_USAGE_STATS_ENABLED": "0"}
ENV.pop("RAY_ADDRESS", None)
TINY = ("--radii", "8", "--runs", "2", "--baseline-timeout", "5", "--planners", "rrtconnect", "--seed", "4")
#: Command-line fragments of the processes a Ray instance runs.
RAY_PROCESS_MARKS = ("raylet", "gcs_server", "ray::", "site-packages/ray/")


def ray_processes() -> set[int]:
    """Pids of running processes that belong to a Ray instance."""
    pids: set[int] = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if any(mark in cmd for mark in RAY_PROCESS_MARKS):
            pids.add(int(entry.name))
    return pids


def wait_for_no_new_ray_processes(before: set[int], timeout: float = 15.0) -> set[int]:
    """The Ray processes not in ``before`` still alive after up to ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while (left := ray_processes() - before) and time.monotonic() < deadline:
        time.sleep(0.2)
    return left


def bench(backend: str, out: Path) -> subprocess.CompletedProcess[str]:
    cmd = [*PASSAGE, "bench", *TINY, "--backend", backend, "--workers", "2", "--out", str(out)]
    # a guard against a hung sweep, not a speed limit: at load 6 the local sweep alone took 47 s
    return subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=300)


def csv_rows(out: Path) -> tuple[tuple[str, ...], list[dict[str, str]]]:
    with open(out / "results.csv", newline="") as f:
        reader = csv.DictReader(f)
        return tuple(reader.fieldnames or ()), list(reader)


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same tiny sweep on both backends; the ray one must leave no Ray process behind."""
    root = tmp_path_factory.mktemp("bench_ray")
    before = ray_processes()
    outs = {}
    for backend in ("local", "ray"):
        outs[backend] = root / backend
        proc = bench(backend, outs[backend])
        assert proc.returncode == 0, proc.stderr
        (root / f"{backend}.stderr").write_text(proc.stderr)
    assert not wait_for_no_new_ray_processes(before), "Ray processes left running after passage bench"
    return {**outs, "root": root}


def test_ray_backend_rows_match_the_local_backend_in_shape_seeds_and_success(sweeps: dict[str, Path]) -> None:
    local_cols, local = csv_rows(sweeps["local"])
    ray_cols, remote = csv_rows(sweeps["ray"])
    assert local_cols == ray_cols == CSV_COLUMNS
    key = ("radius", "method", "run", "success")
    assert [tuple(r[k] for k in key) for r in remote] == [tuple(r[k] for k in key) for r in local]
    assert sorted((r["method"], r["run"]) for r in remote) == [
        (BASIC, "1"),
        (BASIC, "2"),
        (INTERACTIVE, "1"),
        (INTERACTIVE, "2"),
    ]
    assert all(r["success"] == "True" and float(r["total_s"]) > 0 for r in remote), remote
    seeds = {
        b: [(r["method"], r["run"], r["seed"]) for r in json.loads((sweeps[b] / "results.json").read_text())["rows"]]
        for b in ("local", "ray")
    }
    assert seeds["ray"] == seeds["local"] and {s for _, _, s in seeds["ray"]} == {5, 6}  # base seed 4


def test_ray_backend_writes_the_same_outputs(sweeps: dict[str, Path]) -> None:
    assert {p.name for p in sweeps["ray"].iterdir()} == {p.name for p in sweeps["local"].iterdir()}
    doc = json.loads((sweeps["ray"] / "results.json").read_text())
    assert doc["spec"]["backend"] == "ray" and doc["spec"]["workers"] == 2
    assert "backend ray, 2 worker(s)" in (sweeps["ray"] / "table.md").read_text()


def test_ray_backend_streams_every_row_into_the_progress_bar(sweeps: dict[str, Path]) -> None:
    lines = (sweeps["root"] / "ray.stderr").read_text().splitlines()
    assert [n for n in range(1, 5) if any(f"] {n}/4 " in line for line in lines)] == [1, 2, 3, 4]


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    """A 2-CPU local Ray instance of the test's own, shut down (and checked gone) after it."""
    before = ray_processes()
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    assert ray_processes() - before, "RAY_PROCESS_MARKS no longer find a Ray instance's processes"
    try:
        yield
    finally:
        ray.shutdown()
        assert not ray.is_initialized()
        assert not wait_for_no_new_ray_processes(before), "Ray processes left running after ray.shutdown()"


def test_run_ray_on_a_running_instance_leaves_it_running_and_gives_rows_in_task_order(local_ray: None) -> None:
    spec = make_spec(radii=[10], runs=2, timeout=5, planners=["rrtconnect"], backend="ray", workers=2)
    tasks = [t for t in make_tasks(spec) if t.method == BASIC]
    seen: list[BenchRow] = []
    rows = run_ray(tasks, 2, seen.append)
    assert ray.is_initialized()  # the caller's instance is the caller's to shut down
    assert [(r.method, r.run, r.seed) for r in rows] == [(t.method, t.run, t.seed) for t in tasks]
    assert sorted(seen, key=lambda r: r.run) == rows and all(r.success for r in rows)


def test_a_task_whose_worker_always_dies_gives_a_failed_row_not_a_crash(local_ray: None) -> None:
    def die() -> None:  # nested, so Ray ships it by value to a worker that cannot import this test module
        os._exit(3)

    spec = make_spec(radii=[10], runs=1, timeout=5, planners=["rrtconnect"], backend="ray")
    tasks = [t for t in make_tasks(spec) if t.method == BASIC]
    seen: list[BenchRow] = []
    rows = run_ray(tasks, 1, seen.append, die)
    assert seen == rows and not rows[0].success and rows[0].seed == tasks[0].seed
    assert "ray task failed" in rows[0].error and "WorkerCrashedError" in rows[0].error, rows[0].error


def test_missing_ray_is_a_parameter_error_naming_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    with pytest.raises(ParameterError, match=r"pip install 'passage\[ray\]'"):
        import_ray()
    with pytest.raises(ParameterError, match="ray is not installed"):
        make_spec(radii=[8], runs=1, planners=["rrtconnect"], backend="ray")


def test_ray_address_without_the_ray_backend_exits_2_with_one_line(tmp_path: Path) -> None:
    out = tmp_path / "out"
    # in process: the same `main` the command runs (a real process's status: tests/test_bench.py)
    proc = passage_main("bench", "--radii", "8", "--runs", "1", "--ray-address", "auto", "--out", str(out))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--ray-address" in lines[0], proc.stderr
    assert not out.exists()

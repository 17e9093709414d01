"""Benchmarks: the paper's Table 1, Table 2 and Fig. 6 side by side, in one run.

Pure functions, no CLI: `make_spec` checks a sweep, `make_tasks` lists one
task per (scene, radius, method, run), `run_task` runs one task in the calling
process (a fresh one per task, so OMPL's once-per-process seed takes), a
backend of `BACKENDS` runs the tasks, and the writers turn the rows into
``results.csv``, ``table.md``, ``plot.png``, ``results.json`` and one OMPL
benchmark log per radius (the format Planner Arena and OMPL's
``ompl_benchmark_statistics.py`` read).

Methods: ``basic_birrt`` (RRTConnect from start to goal, the paper's basic
BiRRT), ``interactive`` (a virtual user's rough path, then the pipeline;
its time excludes the capture, as the paper's T_all does) and any other
OMPL planner of `PLANNERS` by name, each stopped at its first exact solution.
"""

from __future__ import annotations

import csv
import gc
import io
import json
import math
import multiprocessing
import os
import platform
import socket
import statistics
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, fields, replace
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from planner.baseline import plan_baseline
from planner.ompl_setup import PLANNER_LABELS, PLANNERS, planner_class, quiet_ompl
from planner.report import PlanReport, atomic_write_text
from sim import ParameterError, PassageError, SceneSpec, World, load_scene
from sim.world import Query

#: The columns of ``results.csv``, in order (DESIGN.md / issue 6).
CSV_COLUMNS: tuple[str, ...] = (
    "radius",
    "method",
    "run",
    "success",
    "total_s",
    "retraction_s",
    "connection_s",
    "smoothing_s",
    "num_nodes",
    "num_retractions",
    "collision_checks",
    "user_s",
)

BASIC = "basic_birrt"
INTERACTIVE = "interactive"

#: Method names -> how the paper's tables and the plot label them.
METHOD_LABELS: dict[str, str] = {BASIC: "Basic BiRRT", INTERACTIVE: "M-interactive"}

#: OMPL's ``PlannerStatus`` values, as its benchmark logs enumerate them.
OMPL_STATUS: tuple[str, ...] = (
    "Unknown status",
    "Invalid start",
    "Invalid goal",
    "Unrecognized goal type",
    "Timeout",
    "Approximate solution",
    "Exact solution",
    "Crash",
    "Abort",
    "Infeasible",
)
_TIMEOUT, _EXACT, _ABORT = 4, 6, 8


@dataclass(frozen=True)
class BenchSpec:
    """A checked benchmark sweep.

    Attributes:
        scene: Built-in scene name or scene file path; it must take a ``radius`` parameter.
        scene_params: Other scene parameters, applied at every radius.
        radii: Hole half-widths to sweep [scene units].
        runs: Runs per (radius, method), >= 1.
        timeout: Time cap of every planner and of the pipeline's connection budget [s].
        seed: Base seed; run ``k`` (1-based) of every method uses ``seed + k``.
        planners: Extra OMPL planners run besides the two methods (``rrtconnect`` is basic_birrt).
        backend: Name of the backend of `BACKENDS` that runs the tasks.
        workers: Worker processes running at once, >= 1.
        sweeps_radius: The scene takes a ``radius``; False for a scene file or OMPL.app
            problem without one, which runs as it is (``radii`` is then ``(0.0,)``, a placeholder).
    """

    scene: str
    scene_params: tuple[tuple[str, float], ...]
    radii: tuple[float, ...]
    runs: int
    timeout: float
    seed: int
    planners: tuple[str, ...]
    backend: str = "local"
    workers: int = 1
    sweeps_radius: bool = True

    @property
    def methods(self) -> tuple[str, ...]:
        """Every method of the sweep, in table order."""
        extra = tuple(p for p in self.planners if p != "rrtconnect")
        return (BASIC, INTERACTIVE, *extra)


@dataclass(frozen=True)
class BenchTask:
    """One run of one method at one radius, executed in a process of its own.

    Attributes:
        scene: Scene name or path.
        scene_params: Scene parameters, the radius included.
        radius: Hole half-width [scene units].
        method: ``basic_birrt``, ``interactive`` or an OMPL planner name.
        run: Run number, 1-based.
        seed: Seed of OMPL's RNG, the retraction and the virtual user.
        timeout: Time cap [s].
    """

    scene: str
    scene_params: tuple[tuple[str, float], ...]
    radius: float
    method: str
    run: int
    seed: int
    timeout: float


@dataclass(frozen=True)
class BenchRow:
    """The outcome of one task: a row of ``results.csv`` plus what the OMPL log needs.

    Attributes:
        radius: Hole half-width [scene units].
        method: ``basic_birrt``, ``interactive`` or an OMPL planner name.
        run: Run number, 1-based.
        success: An exact, verified path was found.
        total_s: T_all [s] (the interactive one excludes the user's capture).
        retraction_s: T_R [s].
        connection_s: T_C [s].
        smoothing_s: T_S [s].
        num_nodes: Configurations added to all trees or roadmaps.
        num_retractions: In-collision configurations retracted.
        collision_checks: Signed-distance queries made.
        user_s: The virtual user's own time [s] (0 for plain planners).
        seed: Seed of the run.
        path_length: Length of the final path in OMPL's metric, NaN without a path.
        capped: The run ended at the time cap.
        error: Why the run could not plan at all (empty when it could).
        raw_same_per_s: Bare PyBullet queries per second (``resetBasePositionAndOrientation`` +
            ``getClosestPoints`` per obstacle, with the same distance caps) replaying this run's own
            queries in its process right after it (at most `REPLAY_QUERIES` of them, evenly
            spread); NaN where not measured (plain planners).
    """

    radius: float
    method: str
    run: int
    success: bool
    total_s: float
    retraction_s: float
    connection_s: float
    smoothing_s: float
    num_nodes: int
    num_retractions: int
    collision_checks: int
    user_s: float
    seed: int
    path_length: float = math.nan
    capped: bool = False
    error: str = ""
    raw_same_per_s: float = math.nan

    def csv_row(self) -> dict[str, Any]:
        """The ``results.csv`` fields of this row."""
        d = asdict(self)
        return {k: d[k] for k in CSV_COLUMNS}


@dataclass(frozen=True)
class CheckRate:
    """Raw collision-query rate in one scene, measured in a process of its own.

    Attributes:
        radius: Hole half-width of the scene measured [scene units].
        raw_per_s: ``resetBasePositionAndOrientation`` + ``getClosestPoints`` per obstacle, per second,
            at configurations uniform over the bounds (mostly free space: the broad phase culls them).
        world_per_s: `World.is_valid` calls per second at the same configurations.
        samples: Configurations queried.
        raw_near_per_s: The raw rate at configurations within one part radius of the obstacles'
            x range (where the pipeline works: contacts, deep overlaps); NaN if not measured.
        world_near_per_s: `World.is_valid` at those near configurations; NaN if not measured.
    """

    radius: float
    raw_per_s: float
    world_per_s: float
    samples: int
    raw_near_per_s: float = math.nan
    world_near_per_s: float = math.nan


# -- the spec -----------------------------------------------------------------------


def make_spec(
    *,
    scene: str = "lhole",
    scene_params: Mapping[str, float] | None = None,
    radii: Sequence[float] = (5, 6, 7, 8, 9, 10),
    runs: int = 5,
    timeout: float = 60.0,
    seed: int = 0,
    planners: Sequence[str] = ("rrtconnect", "kpiece1", "bitstar", "prm"),
    backend: str = "local",
    workers: int = 1,
) -> BenchSpec:
    """A checked sweep; every bad input raises before anything runs.

    Raises:
        SceneError: unknown scene, a scene without a radius, or a radius it rejects.
        ParameterError: runs < 1, timeout <= 0, workers < 1, unknown planner or backend.
    """
    if not radii:
        raise ParameterError("--radii needs at least one radius")
    if runs < 1:
        raise ParameterError(f"--runs must be >= 1, got {runs}")
    if not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout > 0):
        raise ParameterError(f"--baseline-timeout must be > 0 seconds, got {timeout}")
    if workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {workers}")
    if backend not in BACKENDS:
        raise ParameterError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if backend == "ray":
        from planner.bench_ray import import_ray

        import_ray()  # missing ray is bad input: fail before anything runs
    names: list[str] = []
    for name in planners:
        planner_class(name)  # raises, listing the valid names
        if name.lower() not in names:
            names.append(name.lower())
    if not names:
        raise ParameterError(f"--planners needs at least one planner; valid: {', '.join(PLANNERS)}")
    params = dict(scene_params or {})
    params.pop("radius", None)
    sweeps = "radius" in load_scene(scene, params).params  # else a fixed problem (a file without a radius)
    rs: list[float] = []
    for r in radii if sweeps else ():
        load_scene(scene, {**params, "radius": float(r)})  # the scene validates its radius
        if float(r) not in rs:
            rs.append(float(r))
    return BenchSpec(
        scene=scene,
        scene_params=tuple(sorted(params.items())),
        radii=tuple(rs) if sweeps else (0.0,),
        runs=int(runs),
        timeout=float(timeout),
        seed=int(seed),
        planners=tuple(names),
        backend=backend,
        workers=int(workers),
        sweeps_radius=sweeps,
    )


def make_tasks(spec: BenchSpec) -> list[BenchTask]:
    """One task per (radius, run, method), methods alternating within a radius.

    Run ``k`` starts with method ``k - 1`` (mod the number of methods), so no
    method always runs first after a radius change or a cold cache.
    """
    methods = spec.methods
    tasks: list[BenchTask] = []
    for r in spec.radii:
        params = (*spec.scene_params, ("radius", r)) if spec.sweeps_radius else spec.scene_params
        for run in range(1, spec.runs + 1):
            k = (run - 1) % len(methods)
            for method in methods[k:] + methods[:k]:
                tasks.append(BenchTask(spec.scene, params, r, method, run, spec.seed + run, spec.timeout))
    return tasks


# -- one task -------------------------------------------------------------------------


def plan_first_solution(world: World, *, planner: str, timeout: float, seed: int | None) -> PlanReport:
    """Like `plan_baseline`, but asymptotically optimal planners stop at their first exact solution.

    BIT*, RRT* and PRM* otherwise spend the whole time limit improving a path;
    the benchmark compares time to a verified path.
    """
    report = plan_baseline(world, planner=planner, timeout=timeout, seed=seed, first_solution=True)
    return replace(report, method=planner)


def _path_length(world: World, path: Sequence[Sequence[float]]) -> float:
    if len(path) < 2:
        return math.nan
    return float(sum(world.distance_bound(a, b) for a, b in zip(path[:-1], path[1:])))


def _row(task: BenchTask, report: PlanReport, world: World, user_s: float = 0.0) -> BenchRow:
    t = report.times_s
    return BenchRow(
        radius=task.radius,
        method=task.method,
        run=task.run,
        success=bool(report.success),
        total_s=t.total,
        retraction_s=t.retraction,
        connection_s=t.connection,
        smoothing_s=t.smoothing,
        num_nodes=report.num_nodes,
        num_retractions=report.num_retractions,
        collision_checks=report.collision_checks,
        user_s=user_s,
        seed=task.seed,
        path_length=_path_length(world, report.path),
        capped=not report.success and t.connection >= 0.98 * task.timeout,
    )


def _run_interactive(task: BenchTask, scene: SceneSpec) -> BenchRow:
    from planner.pipeline import InteractivePlanner, PipelineParams
    from planner.virtual_user import capture

    try:
        user = capture(scene, seed=task.seed)
    except PassageError as e:  # the virtual user found no way: a failed run, not a crash
        return _failed_row(task, str(e))
    with World(scene) as world:
        planner = InteractivePlanner(world, PipelineParams(time_budget=task.timeout), seed=task.seed)
        world.query_log = []
        result = planner.plan(user.samples, max_penetration=user.header.max_penetration)
        queries, world.query_log = world.query_log, None
        row = replace(_row(task, result.report, world, user.user_s), raw_same_per_s=replay_rate(world, queries))
        del planner, result
    return row


#: At most this many of a run's queries are replayed for `BenchRow.raw_same_per_s`.
REPLAY_QUERIES = 20000


def replay_rate(world: World, queries: Sequence[Query]) -> float:
    """Bare PyBullet queries per second on ``queries`` (a `World.query_log`), NaN if there are none.

    Each query is what `World` asks PyBullet for one check: place the part,
    then closest points to every obstacle within the query's cap. At most
    `REPLAY_QUERIES` of them are replayed, evenly spread over the run.
    """
    if not queries:
        return math.nan
    return _bare_rate(world, queries[:: max(1, math.ceil(len(queries) / REPLAY_QUERIES))])


def _bare_rate(world: World, queries: Sequence[Query]) -> float:
    """Queries per second of bare PyBullet: place the part, closest points to every obstacle within the cap."""
    import pybullet as p

    cid, part, obstacles = world.client, world.part, world.obstacle_ids
    t0 = time.perf_counter()
    for pos, orn, cap in queries:
        p.resetBasePositionAndOrientation(part, pos, orn, physicsClientId=cid)
        for body in obstacles:
            p.getClosestPoints(part, body, cap, physicsClientId=cid)
    return len(queries) / (time.perf_counter() - t0)


def run_task(task: BenchTask) -> BenchRow:
    """Run one task here; call it in a fresh process so the seed reaches OMPL.

    A method that raises gives a failed row carrying the error, so one broken
    run does not cost the rest of a long sweep.
    """
    quiet_ompl()
    scene = load_scene(task.scene, dict(task.scene_params))
    try:
        if task.method == INTERACTIVE:
            return _run_interactive(task, scene)
        with World(scene) as world:
            if task.method == BASIC:
                report = plan_baseline(world, planner="rrtconnect", timeout=task.timeout, seed=task.seed)
            else:
                report = plan_first_solution(world, planner=task.method, timeout=task.timeout, seed=task.seed)
            return _row(task, report, world)
    except Exception as e:  # noqa: BLE001 - recorded in the row, the sweep goes on
        return _failed_row(task, f"{type(e).__name__}: {e}")
    finally:
        gc.collect()


def _failed_row(task: BenchTask, error: str, user_s: float = 0.0) -> BenchRow:
    return BenchRow(
        task.radius, task.method, task.run, False, 0.0, 0.0, 0.0, 0.0, 0, 0, 0, user_s, task.seed, error=error
    )


def measure_check_rate(scene: str, scene_params: tuple[tuple[str, float], ...], samples: int = 20000) -> CheckRate:
    """The raw PyBullet query rate and `World.is_valid`'s rate, in free space and near the obstacles."""
    spec = load_scene(scene, dict(scene_params))
    rng = np.random.default_rng(0)
    low = np.asarray(spec.bounds_low, dtype=np.float64)
    high = np.asarray(spec.bounds_high, dtype=np.float64)
    with World(spec) as world:
        raw, wrapped = _rates(world, list(_random_configs(rng, spec, low, high, samples)))
        # near: the part origin within one part radius of the obstacles along x (the wall for lhole)
        near_low, near_high = low.copy(), high.copy()
        near_low[0] = max(low[0], -world.part_radius)
        near_high[0] = min(high[0], world.part_radius)
        raw_near, wrapped_near = _rates(world, list(_random_configs(rng, spec, near_low, near_high, samples)))
    radius = float(dict(scene_params).get("radius", math.nan))
    return CheckRate(radius, raw, wrapped, samples, raw_near, wrapped_near)


def _rates(world: World, configs: Sequence[np.ndarray]) -> tuple[float, float]:
    """(raw PyBullet queries per second, `World.is_valid` calls per second) over ``configs``."""

    from sim.space import config_to_pose

    qs = [world.normalize(q) for q in configs]
    raw = _bare_rate(world, [(*config_to_pose(world.space, q), 0.0) for q in qs])
    t0 = time.perf_counter()
    for q in qs:
        world.is_valid(q)
    return raw, len(qs) / (time.perf_counter() - t0)


def _random_configs(
    rng: np.random.Generator, spec: SceneSpec, low: np.ndarray, high: np.ndarray, n: int
) -> Iterable[np.ndarray]:
    for _ in range(n):
        pos = rng.uniform(low, high)
        if spec.space == "se2":
            yield np.array([pos[0], pos[1], rng.uniform(-math.pi, math.pi)])
        else:
            quat = rng.normal(size=4)
            yield np.concatenate([pos, quat / np.linalg.norm(quat)])


# -- backends ---------------------------------------------------------------------------


#: How often a task whose worker process died is started again, and the pauses between [s].
RETRY_PAUSES_S: tuple[float, ...] = (2.0, 10.0)


def run_local(
    tasks: Sequence[BenchTask],
    workers: int,
    on_row: Callable[[BenchRow], None],
    initializer: Callable[[], None] | None = None,
) -> list[BenchRow]:
    """Run every task in a spawned process of its own (``max_tasks_per_child=1``), ``workers`` at a time.

    Each worker builds its own World (its own PyBullet client) and seeds
    OMPL once. Rows come back in task order whatever order they finish in.
    A worker that dies (a crash, or a source file that did not import while
    someone was editing it) breaks the pool: the pool is made anew and the
    task retried after each pause of `RETRY_PAUSES_S`; after the last, the
    task becomes a failed row with the error, and the sweep goes on.
    """
    ctx = multiprocessing.get_context("spawn")
    rows: dict[int, BenchRow] = {}
    attempts: dict[int, int] = {}
    queue = list(enumerate(tasks))

    def pool() -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, max_tasks_per_child=1, initializer=initializer)

    ex = pool()
    try:
        # submit lazily, so a task's clock starts when it starts, not while it queues
        pending: dict[Future[BenchRow], int] = {}
        while queue or pending:
            while queue and len(pending) < workers:
                i, task = queue.pop(0)
                pending[ex.submit(run_task, task)] = i
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            broken: list[int] = []
            for fut in done:
                i = pending.pop(fut)
                try:
                    rows[i] = fut.result()
                except BrokenProcessPool as e:
                    n = attempts.get(i, 0)
                    if n < len(RETRY_PAUSES_S):
                        attempts[i] = n + 1
                        broken.append(i)
                        continue
                    rows[i] = _failed_row(tasks[i], f"worker process died {n + 1} times: {e}")
                on_row(rows[i])
            if broken:
                # every future of a broken pool fails: run those tasks again too
                broken += list(pending.values())
                pending.clear()
                ex.shutdown(wait=True, cancel_futures=True)
                time.sleep(RETRY_PAUSES_S[max(attempts.get(i, 1) for i in broken) - 1])
                queue = [(i, tasks[i]) for i in sorted(set(broken))] + queue
                ex = pool()
    finally:
        ex.shutdown(wait=True, cancel_futures=True)
    return [rows[i] for i in range(len(tasks))]


def measure_check_rate_in_process(
    scene: str, scene_params: tuple[tuple[str, float], ...], initializer: Callable[[], None] | None = None
) -> CheckRate:
    """`measure_check_rate` in a spawned process of its own (like every task)."""
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=initializer) as ex:
        return ex.submit(measure_check_rate, scene, scene_params).result()


def run_ray(
    tasks: Sequence[BenchTask],
    workers: int,
    on_row: Callable[[BenchRow], None],
    initializer: Callable[[], None] | None = None,
    **options: Any,
) -> list[BenchRow]:
    """`planner.bench_ray.run_ray`, imported only when used (ray is an optional extra)."""
    from planner.bench_ray import run_ray as run

    return run(tasks, workers, on_row, initializer, **options)


#: Backend names -> runners ``(tasks, workers, on_row, initializer, **options) -> rows in task order``.
BACKENDS: dict[str, Callable[..., list[BenchRow]]] = {"local": run_local, "ray": run_ray}


# -- statistics -----------------------------------------------------------------------------


@dataclass(frozen=True)
class CellStats:
    """Statistics of one (method, radius) cell over its runs.

    Attributes:
        mean: Mean T_all over all runs, a capped run counting its time [s].
        median: Median T_all [s].
        low: Fastest run [s].
        high: Slowest run [s].
        successes: Runs that found a verified path.
        runs: Runs made.
        capped: Some run hit the time cap (or failed): the mean is a lower bound.
        mean_checks_per_s: Collision checks per second of planning, over all runs.
    """

    mean: float
    median: float
    low: float
    high: float
    successes: int
    runs: int
    capped: bool
    mean_checks_per_s: float


def cell_stats(rows: Sequence[BenchRow]) -> CellStats:
    """The statistics of one cell's rows (at least one)."""
    ts = [r.total_s for r in rows]
    busy = sum(ts)
    return CellStats(
        mean=statistics.fmean(ts),
        median=statistics.median(ts),
        low=min(ts),
        high=max(ts),
        successes=sum(r.success for r in rows),
        runs=len(rows),
        capped=any(not r.success for r in rows),
        mean_checks_per_s=sum(r.collision_checks for r in rows) / busy if busy > 0 else 0.0,
    )


def summarize(spec: BenchSpec, rows: Sequence[BenchRow]) -> dict[str, dict[float, CellStats]]:
    """Method -> radius -> statistics, for every cell that has rows."""
    out: dict[str, dict[float, CellStats]] = {}
    for method in spec.methods:
        for r in spec.radii:
            cell = [row for row in rows if row.method == method and row.radius == r]
            if cell:
                out.setdefault(method, {})[r] = cell_stats(cell)
    return out


@dataclass(frozen=True)
class Ratio:
    """basic_birrt / interactive at one radius.

    Attributes:
        radius: Hole half-width [scene units].
        ratio: Mean basic T over mean interactive T.
        lower_bound: The basic BiRRT hit its cap in some run, so the true ratio is larger.
        interactive_all_succeeded: Every interactive run found a path.
    """

    radius: float
    ratio: float
    lower_bound: bool
    interactive_all_succeeded: bool


def ratios(stats: Mapping[str, Mapping[float, CellStats]]) -> list[Ratio]:
    """The ratio basic_birrt / interactive at every radius both were run."""
    out: list[Ratio] = []
    for r, b in stats.get(BASIC, {}).items():
        i = stats.get(INTERACTIVE, {}).get(r)
        if i is None:
            continue
        ratio = b.mean / i.mean if i.mean > 0 else math.inf
        out.append(Ratio(r, ratio, b.capped, i.successes == i.runs))
    return out


# -- writers ----------------------------------------------------------------------------------


def label(method: str) -> str:
    """A method's name in tables and the plot."""
    return METHOD_LABELS.get(method, PLANNER_LABELS.get(method, method))


def _fmt_r(r: float) -> str:
    return f"{r:g}"


def results_csv(rows: Sequence[BenchRow]) -> str:
    """``results.csv``: exactly `CSV_COLUMNS`, one line per task."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(CSV_COLUMNS), lineterminator="\n")
    w.writeheader()
    for row in rows:
        d = row.csv_row()
        for k in ("total_s", "retraction_s", "connection_s", "smoothing_s", "user_s"):
            d[k] = f"{d[k]:.6f}"
        d["radius"] = _fmt_r(row.radius)
        w.writerow(d)
    return buf.getvalue()


def table_md(spec: BenchSpec, rows: Sequence[BenchRow], command: str = "", check_rate: CheckRate | None = None) -> str:
    """``table.md``: Table 2 (mean T per radius), success rates, the ratio, medians, Table 1, query rates."""
    stats = summarize(spec, rows)
    radii = spec.radii
    head = "| Hole radius | " + " | ".join(_fmt_r(r) for r in radii) + " |\n|---|" + "---:|" * len(radii) + "\n"
    lines: list[str] = []
    if command:
        lines += [f"Command: `{command}`", ""]
    lines += [
        f"Scene `{spec.scene}`, {spec.runs} run(s) per cell, time cap {spec.timeout:g} s, "
        f"seeds {spec.seed + 1}..{spec.seed + spec.runs}, backend {spec.backend}, {spec.workers} worker(s).",
        "",
        "### Table 2: mean T (s) per hole radius",
        "",
        "`>T`: the method failed in some run (hit the cap), so the mean is a lower bound.",
        "",
        head.rstrip("\n"),
    ]

    def row_of(method: str, cell: Callable[[CellStats], str], unit: str = "") -> str:
        vals = [cell(stats[method][r]) if r in stats.get(method, {}) else "–" for r in radii]
        return f"| {label(method)}{unit} | " + " | ".join(vals) + " |"

    for m in spec.methods:
        lines.append(row_of(m, lambda c: f"{'>' if c.capped else ''}{c.mean:.3f}", ": T(s)"))
    rat = {x.radius: x for x in ratios(stats)}
    if rat:
        vals = [
            (
                f"{'>' if rat[r].lower_bound else ''}{rat[r].ratio:.1f}×"
                + ("" if rat[r].interactive_all_succeeded else " (!)")
            )
            if r in rat
            else "–"
            for r in radii
        ]
        lines.append("| **basic / interactive** | " + " | ".join(vals) + " |")
    lines += ["", "### Success rate", "", head.rstrip("\n")]
    for m in spec.methods:
        lines.append(row_of(m, lambda c: f"{c.successes}/{c.runs}"))
    lines += ["", "### Median T (s), [fastest, slowest]", "", head.rstrip("\n")]
    for m in spec.methods:
        lines.append(row_of(m, lambda c: f"{c.median:.3f} [{c.low:.3f}, {c.high:.3f}]"))
    lines += ["", "### Collision checks per second of planning", "", head.rstrip("\n")]
    for m in spec.methods:
        lines.append(row_of(m, lambda c: f"{c.mean_checks_per_s:,.0f}"))
    same = [same_query_rate([row for row in rows if row.method == INTERACTIVE and row.radius == r]) for r in radii]
    if any(v is not None for v in same):
        bare = ["–" if v is None else f"{v[1]:,.0f}" for v in same]
        share = ["–" if v is None else f"{v[0] / v[1]:.0%}" for v in same]
        lines.append("| bare PyBullet, the same queries | " + " | ".join(bare) + " |")
        lines.append("| **M-interactive / bare** | " + " | ".join(share) + " |")
        lines += [
            "",
            "*bare PyBullet, the same queries*: each interactive run's own queries (placement + closest points "
            "per obstacle, same caps) replayed without the pipeline around them, in its process, right after it.",
        ]

    r1 = 5.0 if 5.0 in radii else min(radii)
    lines += [
        "",
        f"### Table 1: radius {_fmt_r(r1)}, means over runs",
        "",
        "| | T_all(s) | T_C(s) | T_R(s) | T_S(s) | Num_node | Num_R | checks | success |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for m in spec.methods:
        cell = [row for row in rows if row.method == m and row.radius == r1]
        if not cell:
            continue
        mean = statistics.fmean
        inter = m == INTERACTIVE
        lines.append(
            f"| {label(m)} | {'>' if any(not c.success for c in cell) else ''}{mean(c.total_s for c in cell):.3f}"
            f" | {mean(c.connection_s for c in cell):.3f}"
            f" | {f'{mean(c.retraction_s for c in cell):.3f}' if inter else 'N/A'}"
            f" | {mean(c.smoothing_s for c in cell):.3f}"
            f" | {mean(c.num_nodes for c in cell):.0f}"
            f" | {f'{mean(c.num_retractions for c in cell):.0f}' if inter else 'N/A'}"
            f" | {mean(c.collision_checks for c in cell):,.0f}"
            f" | {sum(c.success for c in cell)}/{len(cell)} |"
        )
    user = [row.user_s for row in rows if row.method == INTERACTIVE and row.radius == r1]
    if user:
        lines += ["", f"The virtual user's own time (not in T_all): mean {statistics.fmean(user):.3f} s."]
    inter_rows = [row for row in rows if row.method == INTERACTIVE]
    busy = sum(row.total_s for row in inter_rows)
    if check_rate is not None and busy > 0:
        rate = sum(row.collision_checks for row in inter_rows) / busy
        lines += [
            "",
            f"Collision queries (radius {_fmt_r(check_rate.radius)}, one process): raw PyBullet "
            f"{check_rate.raw_per_s:,.0f}/s uniform over the bounds, {check_rate.raw_near_per_s:,.0f}/s near the wall; "
            f"`World.is_valid` {check_rate.world_per_s:,.0f}/s and {check_rate.world_near_per_s:,.0f}/s. "
            f"The pipeline made {rate:,.0f} checks per second of T_all over all its runs "
            f"({rate / check_rate.raw_per_s:.0%} of the raw rate, {rate / check_rate.raw_near_per_s:.0%} of the raw rate near the wall).",
        ]
    overall = same_query_rate(inter_rows)
    if overall is not None:
        lines += [
            "",
            f"The same queries replayed on bare PyBullet ran at {overall[1]:,.0f}/s; the pipeline, at "
            f"{overall[0]:,.0f} checks per second of T_all on those runs, is at {overall[0] / overall[1]:.0%} of that.",
        ]
    errors = [row for row in rows if row.error]
    if errors:
        lines += ["", "Runs that could not plan at all (counted as failures):", ""]
        lines += [f"- r={_fmt_r(e.radius)} {label(e.method)} run {e.run}: {e.error}" for e in errors]
    return "\n".join(lines) + "\n"


def write_plot(path: str | os.PathLike[str], spec: BenchSpec, rows: Sequence[BenchRow]) -> None:
    """``plot.png`` like the paper's Fig. 6: T against radius, log scale, every method, min–max band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stats = summarize(spec, rows)
    fig, ax = plt.subplots(figsize=(7.0, 4.5), dpi=120)
    markers = "os^vDPX*"
    for k, m in enumerate(spec.methods):
        cells = stats.get(m, {})
        rs = [r for r in spec.radii if r in cells]
        if not rs:
            continue
        mean = [max(cells[r].mean, 1e-4) for r in rs]
        lo = [max(cells[r].low, 1e-4) for r in rs]
        hi = [max(cells[r].high, 1e-4) for r in rs]
        (line,) = ax.plot(rs, mean, marker=markers[k % len(markers)], label=label(m), lw=2 if m == INTERACTIVE else 1.3)
        ax.fill_between(rs, lo, hi, color=line.get_color(), alpha=0.15)
        capped = [(r, max(cells[r].mean, 1e-4)) for r in rs if cells[r].capped]
        if capped:  # a ring: some run failed, the mean is a lower bound
            ax.scatter(
                [x for x, _ in capped], [y for _, y in capped], s=160, facecolors="none", edgecolors=line.get_color()
            )
        pts = [(row.radius, max(row.total_s, 1e-4)) for row in rows if row.method == m]
        ax.scatter([x for x, _ in pts], [y for _, y in pts], s=8, color=line.get_color(), alpha=0.5)
    ax.axhline(spec.timeout, color="grey", ls="--", lw=1)
    ax.annotate(
        f"cap {spec.timeout:g} s",
        (min(spec.radii), spec.timeout),
        textcoords="offset points",
        xytext=(2, 3),
        fontsize=8,
    )
    ax.set_yscale("log")
    ax.set_xlabel("hole radius [scene units]")
    ax.set_ylabel("planning time T [s] (mean, min–max band)")
    ax.text(0.99, 0.01, "ring: a run failed (mean is a lower bound)", transform=ax.transAxes, ha="right", fontsize=7)
    ax.set_title(f"{spec.scene}: basic BiRRT vs interactive vs OMPL peers ({spec.runs} runs)")
    ax.set_xticks(list(spec.radii))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    target = Path(path)
    tmp = target.with_name(f".{target.name}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, target)


def _ompl_version() -> str:
    try:
        from importlib.metadata import version

        return version("ompl")
    except Exception:  # pragma: no cover - metadata missing in odd installs
        return "0.0.0"


def _cpuinfo() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip() + f" x {os.cpu_count()}"
    except OSError:
        pass
    return platform.processor() or platform.machine()


#: The per-run properties of the OMPL log: (name, type, value of a row).
_LOG_PROPERTIES: tuple[tuple[str, str, Callable[[BenchRow], Any]], ...] = (
    ("time", "REAL", lambda r: r.total_s),
    ("solved", "BOOLEAN", lambda r: int(r.success)),
    ("approximate solution", "BOOLEAN", lambda r: 0),
    ("correct solution", "BOOLEAN", lambda r: int(r.success)),
    ("status", "ENUM", lambda r: _EXACT if r.success else (_TIMEOUT if r.capped else _ABORT)),
    ("solution length", "REAL", lambda r: r.path_length),
    ("graph states", "INTEGER", lambda r: r.num_nodes),
    ("collision checks", "INTEGER", lambda r: r.collision_checks),
    ("retraction time", "REAL", lambda r: r.retraction_s),
    ("connection time", "REAL", lambda r: r.connection_s),
    ("simplification time", "REAL", lambda r: r.smoothing_s),
    ("retractions", "INTEGER", lambda r: r.num_retractions),
    ("user time", "REAL", lambda r: r.user_s),
    ("seed", "INTEGER", lambda r: r.seed),
    ("run", "INTEGER", lambda r: r.run),
)


def log_planner_name(method: str) -> str:
    """A method's planner name in the OMPL log (OMPL's ``geometric_<Class>`` style)."""
    if method == BASIC:
        return "geometric_RRTConnect"
    if method == INTERACTIVE:
        return "passage_Interactive"
    return f"geometric_{PLANNER_LABELS.get(method, method)}"


def _log_value(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else repr(v)
    return str(v)


def ompl_log(spec: BenchSpec, radius: float, rows: Sequence[BenchRow], *, total_s: float, date: datetime) -> str:
    """One experiment (one radius) in the text format of OMPL's ``Benchmark::saveResultsToStream``.

    ``ompl_benchmark_statistics.py`` parses it into SQLite (Planner Arena's input).
    """
    params = ", ".join(f"{k}={v:g}" for k, v in (*spec.scene_params, ("radius", radius)))
    out = [
        f"OMPL version {_ompl_version()}",
        f"Experiment {spec.scene}_r{_fmt_r(radius)}",
        "0 experiment properties",
        f"Running on {socket.gethostname() or 'localhost'}",
        f"Starting at {date:%Y-%m-%d %H:%M:%S}",
        "<<<|",
        f"Passage benchmark: scene {spec.scene} ({params}), start -> goal; the interactive method plans from a",
        "virtual user's rough path; optimizing planners stop at their first exact solution.",
        "|>>>",
        "<<<|",
        _cpuinfo(),
        "|>>>",
        f"{spec.seed} is the random seed",
        f"{spec.timeout:g} seconds per run",
        "0 MB per run",
        f"{spec.runs} runs per planner",
        f"{total_s:.3f} seconds spent to collect the data",
        "1 enum type",
        "status|" + "|".join(OMPL_STATUS),
    ]
    methods = [m for m in spec.methods if any(r.method == m and r.radius == radius for r in rows)]
    out.append(f"{len(methods)} planners")
    for m in methods:
        cell = sorted((r for r in rows if r.method == m and r.radius == radius), key=lambda r: r.run)
        out.append(log_planner_name(m))
        out.append("1 common properties")
        out.append(f"time_limit REAL = {spec.timeout:g}")
        out.append(f"{len(_LOG_PROPERTIES)} properties for each run")
        out += [f"{name} {typ}" for name, typ, _ in _LOG_PROPERTIES]
        out.append(f"{len(cell)} runs")
        out += ["".join(f"{_log_value(get(r))}; " for _, _, get in _LOG_PROPERTIES) for r in cell]
        out.append(".")
    return "\n".join(out) + "\n"


def log_name(spec: BenchSpec, radius: float) -> str:
    """File name of the OMPL log of one radius: ``<scene>_r<radius>.log``."""
    return f"{Path(spec.scene).stem}_r{_fmt_r(radius)}.log"


def same_query_rate(rows: Sequence[BenchRow]) -> tuple[float, float] | None:
    """(pipeline checks per second of T_all, bare PyBullet rate on the same queries) over ``rows``.

    Both are totals over the runs that measured the replay: checks over
    T_all, and checks over the time bare PyBullet would take for them.
    None if no row measured it.
    """
    measured = [r for r in rows if r.total_s > 0 and r.collision_checks > 0 and math.isfinite(r.raw_same_per_s)]
    if not measured:
        return None
    checks = sum(r.collision_checks for r in measured)
    busy = sum(r.total_s for r in measured)
    bare = sum(r.collision_checks / r.raw_same_per_s for r in measured)
    return checks / busy, checks / bare


def results_json(
    spec: BenchSpec,
    rows: Sequence[BenchRow],
    *,
    command: str,
    wall_s: float,
    check_rate: CheckRate | None,
) -> dict[str, Any]:
    """``results.json``: the spec, per-cell statistics, the ratios and the check rates, for scripts."""
    stats = summarize(spec, rows)
    inter = [r for r in rows if r.method == INTERACTIVE and r.total_s > 0]
    busy = sum(r.total_s for r in inter)
    pipeline_rate = sum(r.collision_checks for r in inter) / busy if busy > 0 else None
    return {
        "command": command,
        "spec": {**asdict(spec), "methods": list(spec.methods)},
        "wall_s": wall_s,
        "ratios": {_fmt_r(x.radius): asdict(x) for x in ratios(stats)},
        "stats": {m: {_fmt_r(r): asdict(c) for r, c in cells.items()} for m, cells in stats.items()},
        "check_rate": {
            "raw": asdict(check_rate) if check_rate else None,
            "pipeline_per_s": pipeline_rate,
            "pipeline_over_raw": (pipeline_rate / check_rate.raw_per_s) if (check_rate and pipeline_rate) else None,
            "pipeline_over_raw_near": (pipeline_rate / check_rate.raw_near_per_s)
            if (check_rate and pipeline_rate)
            else None,
            "pipeline_over_raw_same_queries": (lambda v: v[0] / v[1] if v else None)(same_query_rate(inter)),
        },
        "rows": [asdict(r) for r in rows],
    }


def write_outputs(
    out_dir: str | os.PathLike[str],
    spec: BenchSpec,
    rows: Sequence[BenchRow],
    *,
    command: str = "",
    wall_s: float = 0.0,
    started: datetime | None = None,
    check_rate: CheckRate | None = None,
) -> list[Path]:
    """Write every output of a sweep into ``out_dir``; returns the paths written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def put(name: str, text: str) -> None:
        atomic_write_text(out / name, text)
        written.append(out / name)

    put("results.csv", results_csv(rows))
    put("table.md", table_md(spec, rows, command, check_rate))
    date = started or datetime.now()
    for r in spec.radii:
        cell_time = sum(row.total_s + row.user_s for row in rows if row.radius == r)
        put(log_name(spec, r), ompl_log(spec, r, rows, total_s=cell_time, date=date))
    doc = results_json(spec, rows, command=command, wall_s=wall_s, check_rate=check_rate)
    put("results.json", json.dumps(_finite(doc), indent=2, default=_json_default, allow_nan=False) + "\n")
    write_plot(out / "plot.png", spec, rows)
    written.append(out / "plot.png")
    return written


def _finite(o: Any) -> Any:
    """``o`` with every NaN or infinite float replaced by None (strict JSON)."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    return o


def _json_default(o: object) -> object:  # pragma: no cover - only odd numpy types
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")


def load_results(path: str | os.PathLike[str]) -> tuple[BenchSpec, list[BenchRow], dict[str, Any]]:
    """The spec, the rows and the whole document of a ``results.json`` (to re-make the other outputs)."""
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    sp = dict(doc["spec"])
    sp.pop("methods", None)
    spec = BenchSpec(
        **{
            **sp,
            "scene_params": tuple((k, float(v)) for k, v in sp["scene_params"]),
            "radii": tuple(float(r) for r in sp["radii"]),
            "planners": tuple(sp["planners"]),
        }
    )
    rows = []
    for d in doc["rows"]:
        d = dict(d)
        for k in ("path_length", "raw_same_per_s"):  # NaN is stored as null; older files lack the latter
            d[k] = math.nan if d.get(k) is None else d[k]
        rows.append(BenchRow(**d))
    return spec, rows, doc


def check_rate_of(doc: Mapping[str, Any]) -> CheckRate | None:
    """The raw check rate stored in a ``results.json`` document, if any."""
    raw = (doc.get("check_rate") or {}).get("raw")
    if not raw:
        return None
    values: dict[str, Any] = {k: (math.nan if v is None else v) for k, v in raw.items()}
    return CheckRate(**values)


def row_fields() -> tuple[str, ...]:
    """Every field of `BenchRow` (``results.json``'s rows)."""
    return tuple(f.name for f in fields(BenchRow))

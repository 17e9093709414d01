"""The benchmark sweep: a checked spec, its tasks, one task run, and the backends that run them.

Pure functions, no CLI: `make_spec` checks a sweep, `make_tasks` lists one
task per (scene, radius, method, run), `run_task` runs one task in the calling
process (a fresh one per task, so OMPL's once-per-process seed takes), and a
backend of `BACKENDS` runs the tasks. The outputs are written by
`bench.results` (``results.csv``, ``table.md``, ``plot.png``, ``results.json``
and one OMPL benchmark log per radius).

Methods: ``basic_birrt`` (RRTConnect from start to goal, the paper's basic
BiRRT), ``interactive`` (the main job, as ``passage demo`` runs it: a
virtual user's take, the knowledge-free user's or a guided one's
(`BenchSpec.guide`), through the headless teleop loop,
`passage.virtual_take.virtual_take`, then the pipeline; its time excludes the
take, as the paper's T_all does, and ``user_s`` is the take's: the virtual
user's planning plus the loop's wall time) and any other
OMPL planner of `PLANNERS` by name, each stopped at its first exact solution.
"""

from __future__ import annotations

import gc
import math
import multiprocessing
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, replace
from typing import Any

from bench.rates import replay_rate
from planner.baseline import plan_baseline
from planner.guided_user import check_user, load_guide, user_label
from planner.ompl_setup import PLANNERS, planner_class, quiet_ompl
from planner.report import PlanReport
from sim import ParameterError, PassageError, SceneSpec, World, load_scene

#: The columns of ``results.csv``, in order.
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
    "user_dev_mean",
    "user_dev_max",
    "user_dev_origin_mean",
    "user_dev_origin_max",
    "user",
)

BASIC = "basic_birrt"
INTERACTIVE = "interactive"


@dataclass(frozen=True)
class BenchSpec:
    """A checked benchmark sweep.

    Attributes:
        scene: Built-in scene name or scene file path; it must take a ``radius`` parameter.
        scene_params: Other scene parameters, applied at every radius.
        radii: Hole half-widths to sweep [scene units].
        runs: Runs per (radius, method), >= 1.
        timeout: Time cap of every planner run alone [s].
        max_checks: Cap in collision checks of every OMPL planner run alone (None: the time cap
            only). A machine loaded by others then does the same search, only slower, so the
            ratio of the methods describes the methods, not the load; the time cap still guards.
        seed: Base seed; run ``k`` (1-based) of every method uses ``seed + k``.
        planners: Extra OMPL planners run besides the two methods (``rrtconnect`` is basic_birrt).
        backend: Name of the backend of `BACKENDS` that runs the tasks.
        workers: Worker processes running at once, >= 1.
        sweeps_radius: The scene takes a ``radius``; False for a scene file or OMPL.app
            problem without one, which runs as it is (``radii`` is then ``(0.0,)``, a placeholder).
        guide: The route file a guided virtual user follows for the interactive takes
            (`planner.guided_user`); None: the knowledge-free user searches its own way.
        guide_shipped: ``guide`` is the scene's shipped solution (OMPL.app's ``X.path``).
        interactive_timeout: Time cap of the interactive plan [s]: the pipeline's time budget
            (`planner.pipeline.PipelineParams.time_budget`, ``passage demo --time-budget``).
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
    max_checks: int | None = None
    guide: str | None = None
    guide_shipped: bool = False
    interactive_timeout: float = 60.0

    @property
    def user(self) -> str:
        """Which user makes the interactive takes (`planner.guided_user.user_label`)."""
        return user_label(self.guide, shipped=self.guide_shipped)

    def time_cap(self, method: str) -> float:
        """The time cap of ``method``'s runs [s]: the interactive plan's, or that of a planner run alone."""
        return self.interactive_timeout if method == INTERACTIVE else self.timeout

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
        timeout: Time cap of this task's method [s]: the interactive plan's or the planner's.
        max_checks: Cap in collision checks of an OMPL planner run alone (None: none).
        guide: The guided user's route file for an interactive take (None: the knowledge-free user).
        guide_shipped: ``guide`` is the scene's shipped solution.
    """

    scene: str
    scene_params: tuple[tuple[str, float], ...]
    radius: float
    method: str
    run: int
    seed: int
    timeout: float
    max_checks: int | None = None
    guide: str | None = None
    guide_shipped: bool = False

    @property
    def user(self) -> str:
        """Which user makes this task's take: a label for interactive tasks, empty for plain planners."""
        return user_label(self.guide, shipped=self.guide_shipped) if self.method == INTERACTIVE else ""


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
        user_s: The virtual user's own time [s]: its planning plus the headless
            teleop loop's wall time, or until it gave up (0 for plain planners).
        seed: Seed of the run.
        path_length: Length of the final path in OMPL's metric, NaN without a path.
        capped: The run ended at the time cap, or at the cap in checks.
        error: Why the run could not plan at all (empty when it could).
        user_dev_mean: Mean distance of the final path from the user's rough
            path by the corner measure (the report's ``user_deviation``) [scene
            units]; NaN for plain planners and failed runs.
        user_dev_max: Its largest value [scene units].
        user_dev_origin_mean: Mean distance of the part's origin from the
            rough path's origins [scene units]; NaN likewise.
        user_dev_origin_max: Its largest value [scene units].
        user: Which virtual user made the interactive take: ``knowledge-free search`` or
            ``guided by FILE (...)`` (`planner.guided_user.user_label`); empty for plain planners.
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
    user_dev_mean: float = math.nan
    user_dev_max: float = math.nan
    user_dev_origin_mean: float = math.nan
    user_dev_origin_max: float = math.nan
    user: str = ""

    def csv_row(self) -> dict[str, Any]:
        """The ``results.csv`` fields of this row."""
        d = asdict(self)
        return {k: d[k] for k in CSV_COLUMNS}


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
    max_checks: int | None = None,
    user: str | None = None,
    guide: str | None = None,
    interactive_timeout: float = 60.0,
) -> BenchSpec:
    """A checked sweep; every bad input raises before anything runs.

    Args:
        user: Who makes the interactive takes: ``search`` (the knowledge-free virtual
            user) or ``guided`` (it follows ``guide``, or the scene's shipped solution);
            None: ``guided`` with a ``guide``, else ``search``.
        guide: A route file for the guided user (one state a line); it implies ``guided``.
        timeout: The time cap of every planner run alone [s].
        interactive_timeout: The time cap of the interactive plan [s] (not ``timeout``: a short
            cap that makes the planners quick does not cut the method they are compared with).

    Raises:
        SceneError: unknown scene, a scene without a radius, or a radius it rejects; an unreadable route.
        ParameterError: runs < 1, timeout or interactive_timeout <= 0, workers < 1, max_checks < 1, unknown planner or backend,
            an unknown user, a route for the knowledge-free user, or a guided user without a route
            (`planner.guided_user.NoGuideError`).
    """
    if not radii:
        raise ParameterError("--radii needs at least one radius")
    if runs < 1:
        raise ParameterError(f"--runs must be >= 1, got {runs}")
    for flag, cap in (("--baseline-timeout", timeout), ("--interactive-timeout", interactive_timeout)):
        if not (isinstance(cap, (int, float)) and math.isfinite(cap) and cap > 0):
            raise ParameterError(f"{flag} must be > 0 seconds, got {cap}")
    if workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {workers}")
    if max_checks is not None and max_checks < 1:
        raise ParameterError(f"--baseline-checks must be >= 1, got {max_checks}")
    if backend not in BACKENDS:
        raise ParameterError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if backend == "ray":
        from bench.ray_backend import import_ray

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
    first = load_scene(scene, params)
    sweeps = "radius" in first.params  # else a fixed problem (a file without a radius)
    route = check_user(first, user, guide)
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
        max_checks=None if max_checks is None else int(max_checks),
        guide=None if route is None else str(route.path),
        guide_shipped=route is not None and route.shipped,
        interactive_timeout=float(interactive_timeout),
    )


def make_tasks(spec: BenchSpec) -> list[BenchTask]:
    """One task per (radius, run, method), methods alternating within a radius.

    Run ``k`` starts with method ``k - 1`` (mod the number of methods), so no
    method always runs first after a radius change or a cold cache. An
    interactive task is capped at ``spec.interactive_timeout``, every other
    at ``spec.timeout``.
    """
    methods = spec.methods
    tasks: list[BenchTask] = []
    for r in spec.radii:
        params = (*spec.scene_params, ("radius", r)) if spec.sweeps_radius else spec.scene_params
        for run in range(1, spec.runs + 1):
            k = (run - 1) % len(methods)
            for method in methods[k:] + methods[:k]:
                tasks.append(
                    BenchTask(
                        spec.scene,
                        params,
                        r,
                        method,
                        run,
                        spec.seed + run,
                        spec.time_cap(method),
                        spec.max_checks,
                        spec.guide,
                        spec.guide_shipped,
                    )
                )
    return tasks


# -- one task -------------------------------------------------------------------------


def plan_first_solution(
    world: World, *, planner: str, timeout: float, seed: int | None, max_checks: int | None = None
) -> PlanReport:
    """Like `plan_baseline`, but asymptotically optimal planners stop at their first exact solution.

    BIT*, RRT* and PRM* otherwise spend the whole time limit improving a path;
    the benchmark compares time to a verified path.
    """
    report = plan_baseline(
        world, planner=planner, timeout=timeout, seed=seed, first_solution=True, max_checks=max_checks
    )
    return replace(report, method=planner)


def _path_length(world: World, path: Sequence[Sequence[float]]) -> float:
    if len(path) < 2:
        return math.nan
    return float(sum(world.distance_bound(a, b) for a, b in zip(path[:-1], path[1:])))


def _row(task: BenchTask, report: PlanReport, world: World, user_s: float = 0.0) -> BenchRow:
    t = report.times_s
    dev = report.user_deviation if report.success and task.method == INTERACTIVE else {}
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
        capped=not report.success
        and (
            t.connection >= 0.98 * task.timeout
            or (task.max_checks is not None and report.collision_checks >= task.max_checks)
        ),
        user_dev_mean=dev.get("mean", math.nan),
        user_dev_max=dev.get("max", math.nan),
        user_dev_origin_mean=dev.get("origin_mean", math.nan),
        user_dev_origin_max=dev.get("origin_max", math.nan),
        user=task.user,
    )


def _run_interactive(task: BenchTask, scene: SceneSpec) -> BenchRow:
    """The main job's run: the virtual user's take through the headless teleop loop, then the pipeline."""
    from passage.virtual_take import virtual_take
    from planner.pipeline import InteractivePlanner, PipelineParams

    t0 = time.perf_counter()
    try:
        guide = None if task.guide is None else load_guide(scene, None if task.guide_shipped else task.guide)
        take = virtual_take(scene, seed=task.seed, guide=guide)
    except PassageError as e:  # the virtual user found no way: a failed run, not a crash, after the user's time
        return failed_row(task, str(e), user_s=time.perf_counter() - t0)
    rough = take.recording
    with World(scene) as world:
        planner = InteractivePlanner(world, PipelineParams(time_budget=task.timeout), seed=task.seed)
        world.query_log = []
        result = planner.plan(rough.samples, max_penetration=rough.header.max_penetration)
        queries, world.query_log = world.query_log, None
        row = replace(_row(task, result.report, world, take.user_s), raw_same_per_s=replay_rate(world, queries))
        del planner, result
    return row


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
                report = plan_baseline(
                    world, planner="rrtconnect", timeout=task.timeout, seed=task.seed, max_checks=task.max_checks
                )
            else:
                report = plan_first_solution(
                    world, planner=task.method, timeout=task.timeout, seed=task.seed, max_checks=task.max_checks
                )
            return _row(task, report, world)
    except Exception as e:  # noqa: BLE001 - recorded in the row, the sweep goes on
        return failed_row(task, f"{type(e).__name__}: {e}")
    finally:
        gc.collect()


def failed_row(task: BenchTask, error: str, user_s: float = 0.0) -> BenchRow:
    return BenchRow(
        task.radius,
        task.method,
        task.run,
        False,
        0.0,
        0.0,
        0.0,
        0.0,
        0,
        0,
        0,
        user_s,
        task.seed,
        error=error,
        user=task.user,
    )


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
                    rows[i] = failed_row(tasks[i], f"worker process died {n + 1} times: {e}")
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


def run_ray(
    tasks: Sequence[BenchTask],
    workers: int,
    on_row: Callable[[BenchRow], None],
    initializer: Callable[[], None] | None = None,
    **options: Any,
) -> list[BenchRow]:
    """`bench.ray_backend.run_ray`, imported only when used (ray is an optional extra)."""
    from bench.ray_backend import run_ray as run

    return run(tasks, workers, on_row, initializer, **options)


#: Backend names -> runners ``(tasks, workers, on_row, initializer, **options) -> rows in task order``.
BACKENDS: dict[str, Callable[..., list[BenchRow]]] = {"local": run_local, "ray": run_ray}

"""The ``ray`` backend of `bench.harness`: every benchmark task a Ray task.

Ray is optional (``pip install 'passage[ray]'``) and imported only here,
inside the functions, so the rest of Passage runs without it. With no
address, a local Ray instance with ``workers`` CPUs is started for the sweep
and shut down after it; with one (``ray start --head`` on a node, then
``--ray-address HOST:6379`` or ``auto``), the sweep runs on that cluster,
which is left running.

Each task runs in a fresh worker process (``max_calls=1``): OMPL's RNG can
be seeded only once per process, and every task builds its own World (its
own PyBullet client), exactly as in the local process pool. Rows stream back
as they finish (``ray.wait``) and are returned in task order.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

from bench.harness import RETRY_PAUSES_S, BenchRow, BenchTask, failed_row, run_task
from sim import ParameterError

#: CPUs one task reserves on the cluster (a task is single-threaded).
TASK_CPUS = 1


def import_ray() -> ModuleType:
    """The ``ray`` module.

    Raises:
        ParameterError: ray is not installed (the ``passage[ray]`` extra).
    """
    try:
        import ray
    except ImportError:
        raise ParameterError("ray is not installed: pip install 'passage[ray]'") from None
    return ray


def _ray_task(task: BenchTask, initializer: Callable[[], None] | None) -> BenchRow:
    """One task inside a Ray worker (the worker exits after it: ``max_calls=1``)."""
    if initializer is not None:
        initializer()
    return run_task(task)


def _init(ray: ModuleType, workers: int, address: str | None) -> None:
    """Connect to the cluster at ``address``, or start a local instance with ``workers`` CPUs."""
    # the driver's own output stays the progress bar: no usage-stats prompt, no forwarded worker logs
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    common: dict[str, Any] = {"log_to_driver": False, "logging_level": logging.WARNING}
    if address:
        ray.init(address=address, **common)
    else:
        # "local" starts a new instance even if RAY_ADDRESS or a running cluster is around
        ray.init(address="local", num_cpus=workers, include_dashboard=False, **common)


def run_ray(
    tasks: Sequence[BenchTask],
    workers: int,
    on_row: Callable[[BenchRow], None],
    initializer: Callable[[], None] | None = None,
    *,
    address: str | None = None,
) -> list[BenchRow]:
    """Run every task as a Ray task in a fresh worker process, ``workers`` at a time.

    Same contract as `bench.harness.run_local`: ``on_row`` sees each row as it
    finishes, rows come back in task order, and a task whose worker died (Ray
    retries it ``len(RETRY_PAUSES_S)`` times) becomes a failed row carrying the
    error, so the sweep goes on.

    Args:
        tasks: The sweep's tasks.
        workers: Tasks running at once, >= 1; also the CPUs of a local instance.
        on_row: Called with each row as its task finishes (the progress bar).
        initializer: Run in each worker before its task (e.g. silence PyBullet's banner).
        address: A running cluster (``HOST:PORT``, ``auto`` or ``ray://HOST:10001``);
            None starts a local instance for this sweep and shuts it down after.

    Raises:
        ParameterError: ray is not installed, or ``workers`` < 1.
    """
    ray = import_ray()
    if workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {workers}")
    started_here = not ray.is_initialized()
    if started_here:
        _init(ray, workers, address)
    remote = ray.remote(num_cpus=TASK_CPUS, max_calls=1, max_retries=len(RETRY_PAUSES_S))(_ray_task)
    rows: dict[int, BenchRow] = {}
    queue = list(enumerate(tasks))
    pending: dict[Any, int] = {}
    try:
        while queue or pending:
            # submit lazily, so --workers bounds the tasks at once on a cluster too
            while queue and len(pending) < workers:
                i, task = queue.pop(0)
                pending[remote.remote(task, initializer)] = i
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                i = pending.pop(ref)
                try:
                    rows[i] = ray.get(ref)
                except ray.exceptions.RayError as e:  # the worker died, or the task could not run there
                    first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                    rows[i] = failed_row(tasks[i], f"ray task failed ({type(e).__name__}): {first}")
                on_row(rows[i])
    finally:
        for ref in pending:  # interrupted: stop what still runs on a shared cluster
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()
    return [rows[i] for i in range(len(tasks))]

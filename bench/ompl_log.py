"""The OMPL benchmark log of one radius, in the format Planner Arena and ``ompl_benchmark_statistics.py`` read."""

from __future__ import annotations

import math
import os
import platform
import socket
from collections.abc import Callable, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

from bench.harness import BASIC, INTERACTIVE, BenchRow, BenchSpec
from bench.tables import fmt_radius
from planner.ompl_setup import PLANNER_LABELS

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
        f"Experiment {spec.scene}_r{fmt_radius(radius)}",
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
        out.append(f"time_limit REAL = {spec.time_cap(m):g}")
        out.append(f"{len(_LOG_PROPERTIES)} properties for each run")
        out += [f"{name} {typ}" for name, typ, _ in _LOG_PROPERTIES]
        out.append(f"{len(cell)} runs")
        out += ["".join(f"{_log_value(get(r))}; " for _, _, get in _LOG_PROPERTIES) for r in cell]
        out.append(".")
    return "\n".join(out) + "\n"


def log_name(spec: BenchSpec, radius: float) -> str:
    """File name of the OMPL log of one radius: ``<scene>_r<radius>.log``."""
    return f"{Path(spec.scene).stem}_r{fmt_radius(radius)}.log"

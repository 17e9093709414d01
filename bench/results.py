"""Every output of a sweep written at once, and ``results.json`` read back (to re-make the others)."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, fields
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from bench.harness import INTERACTIVE, BenchRow, BenchSpec
from bench.ompl_log import log_name, ompl_log
from bench.rates import CheckRate
from bench.stats import ratios, same_query_rate, summarize
from bench.tables import fmt_radius, results_csv, table_md, write_plot
from planner.report import atomic_write_text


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
        "ratios": {fmt_radius(x.radius): asdict(x) for x in ratios(stats)},
        "stats": {m: {fmt_radius(r): asdict(c) for r, c in cells.items()} for m, cells in stats.items()},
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
    sp.setdefault("interactive_timeout", sp["timeout"])  # older files: the planners' cap was the pipeline's too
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
        # NaN is stored as null; older files lack the later columns
        for k in (
            "path_length",
            "raw_same_per_s",
            "user_dev_mean",
            "user_dev_max",
            "user_dev_origin_mean",
            "user_dev_origin_max",
        ):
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

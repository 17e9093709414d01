"""Statistics of a sweep's rows: per (method, radius) cell, the basic / interactive ratio, the replay rate."""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from bench.harness import BASIC, INTERACTIVE, BenchRow, BenchSpec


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

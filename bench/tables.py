"""The human-readable outputs of a sweep: ``results.csv``, ``table.md`` (the paper's Tables 1 and 2) and ``plot.png`` (Fig. 6)."""

from __future__ import annotations

import csv
import io
import math
import os
import statistics
from collections.abc import Callable, Sequence
from pathlib import Path

from bench.harness import BASIC, CSV_COLUMNS, INTERACTIVE, BenchRow, BenchSpec
from bench.rates import CheckRate
from bench.stats import CellStats, ratios, same_query_rate, summarize
from planner.ompl_setup import PLANNER_LABELS

#: Method names -> how the paper's tables and the plot label them.
METHOD_LABELS: dict[str, str] = {BASIC: "Basic BiRRT", INTERACTIVE: "M-interactive"}


def label(method: str) -> str:
    """A method's name in tables and the plot."""
    return METHOD_LABELS.get(method, PLANNER_LABELS.get(method, method))


def fmt_radius(r: float) -> str:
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
        for k in ("user_dev_mean", "user_dev_max", "user_dev_origin_mean", "user_dev_origin_max"):
            d[k] = "" if math.isnan(d[k]) else f"{d[k]:.4f}"
        d["radius"] = fmt_radius(row.radius)
        w.writerow(d)
    return buf.getvalue()


def faithfulness_md(rows: Sequence[BenchRow], radii: Sequence[float]) -> list[str]:
    """Lines of ``table.md``'s faithfulness table: how far the interactive paths stay from their users'."""
    lines: list[str] = []
    cells = []
    for r in radii:
        ok = [
            row for row in rows if row.method == INTERACTIVE and row.radius == r and not math.isnan(row.user_dev_mean)
        ]
        if ok:
            cells.append((r, ok))
    if not cells:
        return lines
    lines += [
        "",
        "### Faithfulness: distance from the user's rough path (M-interactive, successful runs)",
        "",
        "Origin: the part's origin from the rough path's origins; corner: the largest displacement of any "
        "part corner from the closest rough-path placement. Mean over runs of each run's mean; max over runs.",
        "",
        "| Hole radius | origin mean | origin max | corner mean | corner max | runs |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r, ok in cells:
        lines.append(
            f"| {fmt_radius(r)} | {statistics.fmean(x.user_dev_origin_mean for x in ok):.2f}"
            f" | {max(x.user_dev_origin_max for x in ok):.2f}"
            f" | {statistics.fmean(x.user_dev_mean for x in ok):.2f}"
            f" | {max(x.user_dev_max for x in ok):.2f} | {len(ok)} |"
        )
    return lines


def user_line(spec: BenchSpec) -> str:
    """``table.md``'s line on who made M-interactive's takes."""
    if spec.guide is None:
        return (
            f"M-interactive's takes: {spec.user}. The virtual user knows nothing of the way; it searched "
            "its own through a loosened copy of the scene."
        )
    return (
        f"M-interactive's takes: {spec.user}. This virtual user **knows the way**: it follows that route "
        "with a sloppy hand, where the planners alone know nothing. That is the paper's premise (a person "
        "who knows roughly how to get through), not a like-for-like search."
    )


def table_md(spec: BenchSpec, rows: Sequence[BenchRow], command: str = "", check_rate: CheckRate | None = None) -> str:
    """``table.md``: Table 2 (mean T per radius), success rates, the ratio, medians, Table 1, query rates."""
    stats = summarize(spec, rows)
    radii = spec.radii
    head = "| Hole radius | " + " | ".join(fmt_radius(r) for r in radii) + " |\n|---|" + "---:|" * len(radii) + "\n"
    lines: list[str] = []
    if command:
        lines += [f"Command: `{command}`", ""]
    lines += [
        f"Scene `{spec.scene}`, {spec.runs} run(s) per cell, time cap {spec.timeout:g} s "
        f"(the interactive plan {spec.interactive_timeout:g} s), "
        + (f"planners alone capped at {spec.max_checks:,} checks, " if spec.max_checks is not None else "")
        + f"seeds {spec.seed + 1}..{spec.seed + spec.runs}, backend {spec.backend}, {spec.workers} worker(s).",
        "",
        user_line(spec),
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
        f"### Table 1: radius {fmt_radius(r1)}, means over runs",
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
    lines += faithfulness_md(rows, radii)
    user = [row.user_s for row in rows if row.method == INTERACTIVE and row.radius == r1]
    if user:
        lines += ["", f"The virtual user's own time (not in T_all): mean {statistics.fmean(user):.3f} s."]
    inter_rows = [row for row in rows if row.method == INTERACTIVE]
    busy = sum(row.total_s for row in inter_rows)
    if check_rate is not None and busy > 0:
        rate = sum(row.collision_checks for row in inter_rows) / busy
        lines += [
            "",
            f"Collision queries (radius {fmt_radius(check_rate.radius)}, one process): raw PyBullet "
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
        lines += [f"- r={fmt_radius(e.radius)} {label(e.method)} run {e.run}: {e.error}" for e in errors]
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

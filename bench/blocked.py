"""A blocked take planned as `passage play` plans it, with the checks of every deficit probe.

Usage: .venv/bin/python bench/blocked.py [RECORDING] [--seed 1]

Plans the recording (default the r2.2 take, whose crossing is too narrow for
the part) with the default parameters, then prints T_all, the failure's
nearest pair and deficits, and one row per probe of the deficit searches:
the scene's hole radius (the erosion search keeps it), the probe's budget,
the checks its plan made and whether it connected. The probes are counted by
wrapping `planner.failure._probe`; nothing else is changed.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

if not __package__:  # run as a file (`python bench/X.py`): the repository root, not bench/, heads the import path
    sys.path[0] = str(Path(__file__).resolve().parents[1])

from passage.quiet import import_pybullet_quietly  # noqa: E402

import_pybullet_quietly()

import planner.failure as failure  # noqa: E402
from planner import quiet_ompl  # noqa: E402
from planner.failure import DeficitParams  # noqa: E402
from planner.pipeline import plan_recording  # noqa: E402
from sim.recording import Sample, load_recording  # noqa: E402
from sim.spec import SceneSpec  # noqa: E402

R22 = Path(__file__).resolve().parents[1] / "recordings" / "lhole_r2.2.jsonl"


def main() -> int:
    """Plan once and print the rows; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recording", nargs="?", default=str(R22))
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    quiet_ompl()
    rows: list[tuple[float, int, int, bool]] = []
    real = failure._probe

    def probe(
        scene: SceneSpec, samples: Sequence[Sample], seed: int, params: DeficitParams, end: float, checks: int
    ) -> tuple[list[Sample] | None, int]:
        found, spent = real(scene, samples, seed, params, end, checks)
        rows.append((float(scene.params.get("radius", math.nan)), checks, spent, found is not None))
        return found, spent

    failure._probe = probe
    rep = plan_recording(load_recording(args.recording), seed=args.seed)
    t = rep.times_s
    print(
        f"T_all {t.total:.2f} s (T_R {t.retraction:.2f}, T_C {t.connection:.2f}, T_S {t.smoothing:.2f}), "
        f"{rep.collision_checks} checks before the deficit searches, load {os.getloadavg()[0]:.1f}"
    )
    f = rep.failure
    if f is not None:
        pair = [tuple(round(v, 2) for v in q) for q in f.nearest_pair]
        print(f"segment {f.segment}: pair {pair}, deficit {f.clearance_deficit}, opening {f.opening_deficit}")
    print("| hole radius | budget | checks | connected |\n|---|---:|---:|---|")
    for radius, budget, spent, found in rows:
        print(f"| {radius:.3f} | {budget:,} | {spent:,} | {'yes' if found else 'no'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

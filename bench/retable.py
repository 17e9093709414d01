"""Re-make table.md, plot.png, the OMPL logs and results.json of a finished sweep from its results.json.

Usage: .venv/bin/python bench/retable.py [DIR]   (default runs/bench)

No planning is run: the rows are read back, so a change to the table or
plot layout needs no new sweep. ``--remeasure`` times the raw collision
queries again (in a fresh process) for the rate comparison.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

if not __package__:  # run as a file (`python bench/X.py`): the repository root, not bench/, heads the import path
    sys.path[0] = str(Path(__file__).resolve().parents[1])

from passage.quiet import import_pybullet_quietly  # noqa: E402

import_pybullet_quietly()

from bench.rates import measure_check_rate_in_process  # noqa: E402
from bench.results import check_rate_of, load_results, write_outputs  # noqa: E402
from passage.bench import worker_init  # noqa: E402


def main() -> int:
    """Read DIR/results.json and write every other output of the sweep again."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", nargs="?", default="runs/bench")
    ap.add_argument("--remeasure", action="store_true", help="measure the raw collision-query rate again")
    args = ap.parse_args()
    spec, rows, doc = load_results(Path(args.dir) / "results.json")
    rate = check_rate_of(doc)
    if args.remeasure or rate is None:
        rate = measure_check_rate_in_process(spec.scene, (*spec.scene_params, ("radius", spec.radii[0])), worker_init)
    written = write_outputs(
        args.dir, spec, rows, command=doc.get("command", ""), wall_s=doc.get("wall_s", 0.0), check_rate=rate
    )
    print("wrote " + ", ".join(p.name for p in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())

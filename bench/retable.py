"""Re-make table.md, plot.png, the OMPL logs and results.json of a finished sweep from its results.json.

Usage: .venv/bin/python bench/retable.py [DIR]   (default runs/bench)

No planning is run: the rows are read back, so a change to the table or
plot layout needs no new sweep.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from passage.quiet import import_pybullet_quietly

import_pybullet_quietly()

from planner.bench import check_rate_of, load_results, write_outputs  # noqa: E402


def main() -> int:
    """Read DIR/results.json and write every other output of the sweep again."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", nargs="?", default="runs/bench")
    args = ap.parse_args()
    spec, rows, doc = load_results(Path(args.dir) / "results.json")
    written = write_outputs(
        args.dir,
        spec,
        rows,
        command=doc.get("command", ""),
        wall_s=doc.get("wall_s", 0.0),
        check_rate=check_rate_of(doc),
    )
    print("wrote " + ", ".join(p.name for p in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())

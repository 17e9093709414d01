"""Baseline RRTConnect time per lhole radius: median of N seeds, each in its own process.

Usage: .venv/bin/python bench/baseline.py [--radii 5 6 7 8 9 10] [--seeds 3] [--timeout 60]

Each run is a fresh `passage plan` process so `--seed` seeds OMPL for real.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radii", type=float, nargs="+", default=[5, 6, 7, 8, 9, 10])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=60.0)
    args = ap.parse_args()
    print("| radius | median T (s) | found | runs (s) |\n|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for r in args.radii:
            times, found = [], 0
            for seed in range(1, args.seeds + 1):
                out = Path(tmp) / f"r{r}_{seed}.json"
                cmd = [
                    sys.executable,
                    "-m",
                    "passage",
                    "plan",
                    "--param",
                    f"radius={r}",
                    "--timeout",
                    str(args.timeout),
                ]
                subprocess.run([*cmd, "--seed", str(seed), "--report", str(out)], capture_output=True, check=False)
                rep = json.loads(out.read_text())
                times.append(rep["times_s"]["total"])
                found += bool(rep["success"])
            med = statistics.median(times)
            cap = ">" if found * 2 <= args.seeds else ""
            runs = ", ".join(f"{t:.2f}" for t in times)
            print(f"| {r:g} | {cap}{med:.3f} | {found}/{args.seeds} | {runs} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

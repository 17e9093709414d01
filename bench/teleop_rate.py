"""Teleop loop rates headless: physics steps and frames per wall-clock second.

Usage: .venv/bin/python bench/teleop_rate.py [--script recordings/lhole_r5.jsonl] [--runs 3]
       [--physics-hz 240] [--max-penetration 1.0]

A scripted virtual user drives the full loop (events, device, proxy with the
relaxed rules, capture, window drawn on SDL's dummy driver) as fast as it
can; the physics proxy alone is timed as well, without the window.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

if not __package__:  # run as a file (`python bench/X.py`): the repository root, not bench/, heads the import path
    sys.path[0] = str(Path(__file__).resolve().parents[1])

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np  # noqa: E402

from haptics import PhysicsProxy, ProxyParams, ScriptedDevice, run_session  # noqa: E402
from passage.quiet import import_pybullet_quietly  # noqa: E402
from sim import World  # noqa: E402
from sim.recording import load_recording  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--script", default=str(REPO / "recordings" / "lhole_r5.jsonl"))
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--physics-hz", type=float, default=240.0)
    ap.add_argument("--max-penetration", type=float, default=1.0)
    args = ap.parse_args()
    import_pybullet_quietly()
    rec = load_recording(args.script)
    scene = rec.scene_spec()
    params = ProxyParams(physics_hz=args.physics_hz)
    loops, fps, sim_s = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            with World(scene) as world:
                vu = ScriptedDevice.from_file(args.script, scene)
                r = run_session(
                    world,
                    vu,
                    max_penetration=args.max_penetration,
                    out=Path(tmp) / f"run{k}.jsonl",
                    proxy_params=params,
                    max_seconds=120.0,
                )
            loops.append(r.physics_hz)
            fps.append(r.fps)
            sim_s.append(r.sim_seconds)
        with World(scene) as world:  # the proxy alone: a push into the wall and back
            proxy = PhysicsProxy(world, max_penetration=args.max_penetration, params=params)
            n = 20000
            t0 = time.perf_counter()
            for i in range(n):
                proxy.step(np.array([8.0 if (i // 2000) % 2 == 0 else -8.0, 0.0, 0.0]))
            proxy_hz = n / (time.perf_counter() - t0)
    ratio = statistics.median(loops) / args.physics_hz
    print(f"script {args.script}: {statistics.median(sim_s):.2f} s of session time, physics at {args.physics_hz:g} Hz")
    print("| measure | median | runs |\n|---|---|---|")
    print(f"| loop physics steps / s | {statistics.median(loops):.0f} | {', '.join(f'{v:.0f}' for v in loops)} |")
    print(f"| loop frames / s | {statistics.median(fps):.0f} | {', '.join(f'{v:.0f}' for v in fps)} |")
    print(f"| proxy alone steps / s | {proxy_hz:.0f} | 1 |")
    print(f"| faster than real time | x{ratio:.1f} | |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""OMPL.app's shipped problems loaded by Passage: load times, pieces, decomposition error, solution check.

Usage: .venv/bin/python bench/ompl_app_problems.py RESOURCES_DIR [--only NAME ...] [--dense 8] [--exact-cells N]

``RESOURCES_DIR`` is a copy of OMPL.app's ``resources`` folder (its ``2D`` and
``3D`` subfolders hold ``X.cfg``, the COLLADA meshes and most often a known
solution ``X.path``, one state a line). Nothing of it is kept: each problem is
loaded once with an empty decomposition cache (cold) and once more from it
(cached).

Per problem it prints: both load times [s], the pieces of robot and world,
the robot's pieces for the teleop proxy (``feel``: its coarse cut, where the
exact one has more pieces than the proxy takes; else the same pieces),
the decomposition's excess and missed volume (fractions of the mesh volume),
and how many of the shipped solution's states, and of the states between
them (``--dense`` per segment), are in collision in Passage's world; and
whether coal, the second engine, finds the solution collision-free on the
original triangles (``coal``: "ok", or "bad@i" for the first segment it rejects);
and whether Passage's world and coal agree on states near the solution
(``agree``: of `AGREE_STATES` shipped states moved by N(0, 2.5 x the scene's
resolution) and turned by N(0, 0.02) rad, "m/f": m that the world calls
free and coal finds in collision, the misses that matter; f the other way,
false collisions of bulging pieces). A world that reads the solution free
but misses real contacts (a part kept as its own triangles against thin
wedges missed 18 of 400 on escape) shows here and nowhere else.

``states`` and ``dense`` are the planner's world's verdicts (`sim.World` of
the scene as loaded: for a part cut approximately, its pieces checked again
on its own triangles, `sim.surface_check`). ``pieces`` counts the shipped
states the convex pieces alone put in collision: every world piece in a
body of its own and the robot's pieces in groups of at most 16 (a PyBullet
compound holds no more), so it depends neither on how the world packs pieces
into bodies nor on the second look at the triangles.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from passage.quiet import import_pybullet_quietly

import_pybullet_quietly()

from planner.certificate import certify  # noqa: E402
from sim import ObstacleSpec, PartSpec, PassageError, SceneSpec, World, load_scene  # noqa: E402
from sim.coal_scene import coal_scene  # noqa: E402
from sim.ompl_app import read_states, shipped_solution  # noqa: E402
from sim.space import axis_angle_quaternion, interpolate, quat_multiply  # noqa: E402

#: A PyBullet compound holds at most this many children.
MAX_CHILDREN = 16
#: Perturbed shipped states each problem's agreement check asks both engines about.
AGREE_STATES = 400
#: Their move [x the scene's resolution] and turn [rad], standard deviations.
AGREE_MOVE = 2.5
AGREE_TURN = 0.02


def dense(space: str, states: list[tuple[float, ...]], per_segment: int) -> list[tuple[float, ...]]:
    """The states and ``per_segment - 1`` interpolated states between each two."""
    out = [states[0]]
    for a, b in zip(states, states[1:]):
        for k in range(1, per_segment + 1):
            out.append(tuple(float(v) for v in interpolate(space, a, b, k / per_segment)))
    return out


def split_scenes(scene: SceneSpec) -> list[SceneSpec]:
    """The scene with one obstacle per world piece, once per group of at most 16 robot pieces."""
    obstacles = tuple(ObstacleSpec(f"{o.name}_{i}", (s,)) for o in scene.obstacles for i, s in enumerate(o.shapes))
    shapes = scene.part.shapes
    return [
        replace(scene, obstacles=obstacles, part=PartSpec(scene.part.name, shapes[i : i + MAX_CHILDREN]))
        for i in range(0, len(shapes), MAX_CHILDREN)
    ]


def collisions(scene: SceneSpec, states: list[tuple[float, ...]], *, pieces: bool = False) -> tuple[int, float]:
    """How many ``states`` are in collision (deeper than the scene tolerance), and the deepest [scene units].

    In the planner's world, or with ``pieces`` in the convex pieces alone (`split_scenes`).
    """
    depth = np.zeros(len(states))
    for sub in split_scenes(scene) if pieces else [scene]:
        with World(sub) as world:
            for i, q in enumerate(states):
                depth[i] = max(depth[i], -world.signed_distance(q, 0.0))
    return int(np.sum(depth > scene.tolerance)), float(depth.max(initial=0.0))


def agreement(scene: SceneSpec, states: list[tuple[float, ...]], count: int = AGREE_STATES, seed: int = 0) -> str:
    """``"m/f"``: of ``count`` shipped states moved and turned a little, m free in the world but not in coal, f the other way.

    The world is the planner's (`sim.World` of the scene as loaded); coal
    reads the original triangles (`sim.coal_scene`).
    """
    rng = np.random.default_rng(seed)
    geo = coal_scene(scene)
    k = 2 if scene.space == "se2" else 3
    missed = false = 0
    with World(scene) as world:
        for _ in range(count):
            q = np.asarray(states[int(rng.integers(len(states)))], dtype=np.float64).copy()
            q[:k] += rng.normal(0.0, AGREE_MOVE * scene.resolution, k)
            if scene.space == "se2":
                q[2] += rng.normal(0.0, AGREE_TURN)
            else:
                q[3:] = quat_multiply(axis_angle_quaternion(rng.normal(size=3), rng.normal(0.0, AGREE_TURN)), q[3:])
            ours = world.is_valid(q)
            theirs = geo.check(q, scene.tolerance)[1] is None
            missed += ours and not theirs
            false += theirs and not ours
    return f"{missed}/{false}"


def measure(cfg: Path, per_segment: int, params: dict[str, float] | None = None) -> dict[str, object]:
    """One problem's row."""
    row: dict[str, object] = {"problem": cfg.stem}
    with tempfile.TemporaryDirectory(prefix="passage-bench-cache-") as cache:
        os.environ["PASSAGE_CACHE"] = cache
        t0 = time.perf_counter()
        try:
            scene = load_scene(str(cfg), params)
        except PassageError as e:
            row["error"] = str(e)
            return row
        row["cold_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        load_scene(str(cfg), params)
        row["cached_s"] = time.perf_counter() - t0
    geom = scene.extra["geometry"]
    assert isinstance(geom, dict)
    for who in ("robot", "world"):
        g = geom[who]
        row[f"{who}_components"] = g["components"]
        row[f"{who}_pieces"] = g["pieces"]
        row[f"{who}_excess"] = g["excess"]
        row[f"{who}_missed"] = g["missed"]
        row[f"{who}_methods"] = g["methods"]
    # the robot's coarse pieces for the teleop proxy, where its exact cut has too many (sim.spec.PartSpec.feel)
    row["robot_feel_pieces"] = len(scene.part.feel_shapes())
    solution = shipped_solution(scene)
    if solution is not None:
        states = read_states(solution, scene.space)
        n, deepest = collisions(scene, states)
        row["states"] = f"{n}/{len(states)}"
        n, _ = collisions(scene, states, pieces=True)
        row["pieces"] = f"{n}/{len(states)}"
        both = dense(scene.space, states, per_segment)
        n, deepest = collisions(scene, both)
        row["dense"] = f"{n}/{len(both)}"
        row["deepest"] = deepest
        cert = certify(scene, states)
        row["coal"] = "ok" if cert.valid else f"bad@{cert.where.segment if cert.where else '?'}"
        row["coal_samples"] = cert.samples
        row["agree"] = agreement(scene, states)
    return row


def main() -> int:
    """Measure every problem; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("resources", type=Path, help="OMPL.app's resources folder (with 2D/ and 3D/)")
    ap.add_argument("--only", nargs="*", help="problem names (cfg stems) to measure")
    ap.add_argument("--dense", type=int, default=8, help="states per segment in the dense check")
    ap.add_argument("--exact-cells", type=int, default=None, help="the problems' exact_cells parameter (sim.ompl_app)")
    args = ap.parse_args()
    cfgs = sorted(args.resources.glob("*/*.cfg"))
    if args.only:
        cfgs = [c for c in cfgs if c.stem in args.only]
    if not cfgs:
        print(f"no .cfg under {args.resources}/*/", file=sys.stderr)
        return 2
    head = (
        f"{'problem':22}{'cold s':>8}{'cached':>8}{'pieces r/w':>12}{'feel':>6}{'excess r/w':>14}{'missed r/w':>14}"
        f"{'states':>10}{'pieces':>10}{'dense':>10}{'deepest':>9}{'coal':>9}{'agree':>8}"
    )
    rows = []
    for cfg in cfgs:
        row = measure(cfg, args.dense, None if args.exact_cells is None else {"exact_cells": args.exact_cells})
        rows.append(row)
        print(row, file=sys.stderr, flush=True)
    print(head)
    for r in rows:
        if "error" in r:
            print(f"{r['problem']:22}  error: {r['error']}")
            continue
        print(
            f"{r['problem']:22}{r['cold_s']:>8.1f}{r['cached_s']:>8.2f}"
            f"{str(r['robot_pieces']) + '/' + str(r['world_pieces']):>12}{r['robot_feel_pieces']:>6}"
            f"{r['robot_excess']:>7.1%}/{r['world_excess']:<6.1%}{r['robot_missed']:>7.1%}/{r['world_missed']:<6.1%}"
            f"{r.get('states', '-'):>10}{r.get('pieces', '-'):>10}{r.get('dense', '-'):>10}{r.get('deepest', 0.0):>9.3g}"
            f"{r.get('coal', '-'):>9}{r.get('agree', '-'):>8}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

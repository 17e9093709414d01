"""Passage's robot centres (`sim.assimp_centre`) against Assimp's own, on every robot of OMPL.app's problems.

Usage::

    python bench/assimp_centres.py /path/to/omplapp/resources

Assimp is not a dependency of Passage; this measurement needs its library
and Python binding, installed outside the project, e.g. on Debian::

    apt-get install libassimp5 && pip install --target /tmp/pa pyassimp
    ln -s /usr/lib/x86_64-linux-gnu/libassimp.so.5 /tmp/pa/libassimp.so
    PYTHONPATH=/tmp/pa LD_LIBRARY_PATH=/tmp/pa python bench/assimp_centres.py ...

It imports each robot with OMPL.app's flags and walks the scene as
``ompl::app::scene::extractVertices`` does (every mesh of every node, in the
node's frame), and prints both centres and their largest difference.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from sim.assimp_centre import assimp_vertices  # noqa: E402


def assimp_own(path: Path) -> tuple[int, np.ndarray]:
    """The vertex count and centre Assimp gives (OMPL.app's import flags), in the file's own frame."""
    import pyassimp  # type: ignore[import-not-found]
    from pyassimp import postprocess as pp  # type: ignore[import-not-found]

    flags = (
        pp.aiProcess_GenNormals
        | pp.aiProcess_Triangulate
        | pp.aiProcess_JoinIdenticalVertices
        | pp.aiProcess_SortByPType
        | pp.aiProcess_OptimizeGraph
    )
    found: list[np.ndarray] = []
    with pyassimp.load(str(path), processing=flags) as scene:

        def walk(node: object, frame: np.ndarray) -> None:
            frame = frame @ np.asarray(node.transformation)  # type: ignore[attr-defined]
            for mesh in node.meshes:  # type: ignore[attr-defined]
                v = np.asarray(mesh.vertices, dtype=np.float64)
                found.append((np.c_[v, np.ones(len(v))] @ frame.T)[:, :3])
            for child in node.children:  # type: ignore[attr-defined]
                walk(child, frame)

        walk(scene.rootnode, np.eye(4))
    v = np.vstack(found)
    # Assimp's COLLADA reader turns a Z_UP file to Y-up in its root node; Passage's frame is the file's
    return len(v), v.mean(axis=0)


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    root = Path(sys.argv[1])
    robots = sorted(
        {
            (cfg.parent / m.group(1)).resolve()
            for cfg in root.glob("*/*.cfg")
            if (m := re.search(r"^robot\s*=\s*(\S+)", cfg.read_text(), re.M))
        }
    )
    print(f"{'robot':32} {'vertices':>9} {'assimp':>9} {'largest difference':>20}")
    for path in robots:
        if not path.is_file():
            continue
        ours = assimp_vertices(path)
        n, theirs = assimp_own(path)
        # compare in Assimp's frame: its root node has turned a Z_UP file already
        mine = ours.mean(axis=0)
        if b"Z_UP" in path.read_bytes()[:65536]:
            mine = np.array([mine[0], mine[2], -mine[1]])
        print(f"{path.name:32} {len(ours):9d} {n:9d} {float(np.abs(mine - theirs).max()):20.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

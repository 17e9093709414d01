"""Build the ``zslot`` OMPL.app-style problem: a plate with a narrow vertical slot and a Z part that must twist through.

Run ``python scenes/zslot/build.py`` to write ``zslot.cfg``, ``zslot_robot.dae`` and
``zslot_env.dae`` beside this file (COLLADA, Y_UP, so OMPL.app's loader keeps the
coordinates as written; Passage's frame is the same).

The geometry, in scene units:

* the plate: x in [-1, 1], y and z in [-15, 15], with a slot |y| < `SLOT_HALF_WIDTH`, |z| < `SLOT_HALF_HEIGHT`;
* the Z part: a stem 12 long (x) with a 2 x 2 cross-section and two flanges 2 x 6 at its
  ends, one along +y at the +x end, one along -y at the -x end; it lies flat (2 thick in z).

Start (-12, 0, 0) and goal (12, 0, 0), both flat (identity). Flat, the flanges cannot pass
the slot: the part must roll a quarter turn about x (the flanges then point along z, the
2-thick stem fits the slot with `SLOT_HALF_WIDTH` - 1 to spare each side), push the leading
flange through low in the slot, rise while the stem is in it, push the trailing flange
through high, and roll back.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

#: Half-width of the slot along y [scene units]; the stem is 1 half-thick.
SLOT_HALF_WIDTH = 1.5
#: Half-height of the slot along z [scene units].
SLOT_HALF_HEIGHT = 6.0
#: The Z's outline in the x-y plane (counter-clockwise) and a triangulation of it.
Z_OUTLINE = np.array([(-6, -7), (-4, -7), (-4, -1), (6, -1), (6, 7), (4, 7), (4, 1), (-6, 1)], dtype=np.float64)
Z_TRIANGLES = np.array([(0, 1, 2), (0, 2, 7), (7, 2, 3), (7, 3, 6), (6, 3, 4), (6, 4, 5)], dtype=np.int64)

CFG = """# zslot: a Z part twists through a narrow vertical slot in a plate (OMPL.app problem format).
# Built by scenes/zslot/build.py.  passage demo --scene scenes/zslot/zslot.cfg
[problem]
name = zslot
robot = zslot_robot.dae
world = zslot_env.dae
start.x = -12.0
start.y = 0.0
start.z = 0.0
start.axis.x = 0.0
start.axis.y = 0.0
start.axis.z = 1.0
start.theta = 0.0
goal.x = 12.0
goal.y = 0.0
goal.z = 0.0
goal.axis.x = 0.0
goal.axis.y = 0.0
goal.axis.z = 1.0
goal.theta = 0.0
volume.min.x = -20.0
volume.min.y = -15.0
volume.min.z = -15.0
volume.max.x = 20.0
volume.max.y = 15.0
volume.max.z = 15.0

[benchmark]
time_limit = 60.0
run_count = 10
"""


def z_part() -> trimesh.Trimesh:
    """The Z, 2 thick along z and centred on its vertex mean (the origin)."""
    m = trimesh.creation.extrude_triangulation(Z_OUTLINE, Z_TRIANGLES, 2.0)
    m.apply_translation([0.0, 0.0, -1.0])
    return m


def box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> trimesh.Trimesh:
    """An axis-aligned box from its corners."""
    m = trimesh.creation.box(extents=np.subtract(hi, lo))
    m.apply_translation(np.add(lo, hi) / 2.0)
    return m


def plate() -> trimesh.Trimesh:
    """The plate with its slot, as four boxes."""
    w, h = SLOT_HALF_WIDTH, SLOT_HALF_HEIGHT
    out = trimesh.util.concatenate(
        [
            box((-1, -15, h), (1, 15, 15)),
            box((-1, -15, -15), (1, 15, -h)),
            box((-1, w, -h), (1, 15, h)),
            box((-1, -15, -h), (1, -w, h)),
        ]
    )
    assert isinstance(out, trimesh.Trimesh)
    return out


def write(folder: Path) -> Path:
    """Write the problem's three files into ``folder``; returns the ``.cfg``."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, mesh in (("zslot_robot.dae", z_part()), ("zslot_env.dae", plate())):
        data = mesh.export(file_type="dae")
        (folder / name).write_bytes(data if isinstance(data, bytes) else str(data).encode())
    cfg = folder / "zslot.cfg"
    cfg.write_text(CFG)
    return cfg


if __name__ == "__main__":
    print(write(Path(__file__).resolve().parent))

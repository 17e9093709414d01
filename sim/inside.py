"""Whether points lie inside a closed triangle mesh, answered in about a microsecond from a voxel grid.

A static obstacle kept as its own triangles (a concave triangle mesh in
PyBullet, see `sim.shapes`) is exact at its surface, but PyBullet measures
only triangles: a part that lies wholly inside the solid, touching no
triangle, reads as free. `InsideGrid` tells the `sim.world.World` which
points of the part are inside, so that such a placement reads deep.

The grid covers the mesh's box. Every cell that the surface may cross is
marked (each triangle is sampled at a spacing of at most one cell, and the
marks are grown by one cell all round, so no crossed cell is missed). The
other cells fall into connected regions that no surface crosses, so each
region is wholly inside or wholly outside: one ray-parity test
(`sim.mesh.ParityVote`) of one cell's centre decides it. A point in a
region cell is answered from the grid; a point in a surface cell by ray
parity itself (`sim.mesh.PointParity`), and a point outside the box is
outside.

Building a grid takes seconds on a large mesh (2.0 s on escape's world,
15,744 faces), and every `sim.world.World` of the scene builds it again:
`InsideGrid.cached` keeps it in the decomposition cache, keyed by the
triangles' bytes.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from sim.mesh import ParityVote, PointParity, TriMesh

#: At most this many grid cells (one byte each).
MAX_CELLS = 2_000_000
#: Cell states.
OUTSIDE, INSIDE, SURFACE = 0, 1, 2
#: Bumped when a cached grid changes meaning.
CACHE_VERSION = 1


def _surface_samples(tri: NDArray[np.float64], size: float) -> NDArray[np.float64]:
    """Points on every triangle (F x 3 x 3), no two neighbours more than ``size`` apart (a barycentric lattice)."""
    edges = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=2).max(axis=1)
    steps = np.maximum(1, np.ceil(edges / size)).astype(np.int64)
    out = [tri.reshape(-1, 3)]
    for n in np.unique(steps):
        if n == 1:
            continue
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        u, w = i[keep] / n, j[keep] / n  # barycentric weights of the second and third corners
        sel = tri[steps == n]
        a, b, c = sel[:, 0], sel[:, 1], sel[:, 2]
        pts = a[:, None, :] + u[None, :, None] * (b - a)[:, None, :] + w[None, :, None] * (c - a)[:, None, :]
        out.append(pts.reshape(-1, 3))
    return np.vstack(out)


class InsideGrid:
    """The inside of one closed triangle mesh, as a voxel grid with exact answers near the surface.

    Made by `InsideGrid.build` (or read back by `InsideGrid.cached`); the
    constructor takes the fields as they are stored.

    Args:
        triangles: The mesh's triangles (F x 3 x 3), for the exact answers near the surface.
        box: The mesh's own box (low corner, high corner) [scene units]: no point outside it is inside.
        low: The grid's low corner [scene units].
        size: A cell's edge [scene units].
        state: Each cell's state (`OUTSIDE`, `INSIDE` or `SURFACE`); its shape is the grid's.
    """

    def __init__(
        self, triangles: NDArray[np.float64], *, box: ArrayLike, low: ArrayLike, size: float, state: ArrayLike
    ) -> None:
        corners = np.asarray(box, dtype=np.float64)
        self.box = (tuple(corners[0].tolist()), tuple(corners[1].tolist()))
        self.low = np.asarray(low, dtype=np.float64)
        self.size = float(size)
        self.state = np.asarray(state, dtype=np.uint8)
        self.shape = tuple(int(v) for v in self.state.shape)
        self._exact = PointParity(np.asarray(triangles, dtype=np.float64))

    @classmethod
    def build(cls, mesh: TriMesh, *, max_cells: int = MAX_CELLS) -> InsideGrid:
        """The grid of ``mesh``, a closed mesh (no open edge; its windings are not read), in at most ``max_cells`` cells."""
        tri = np.ascontiguousarray(mesh.vertices[mesh.faces], dtype=np.float64)
        flat = tri.reshape(-1, 3)
        span = flat.max(axis=0) - flat.min(axis=0)
        pad = 1e-6 * float(np.linalg.norm(span)) + 1e-12
        size = max(float(np.prod(span + 2 * pad)) ** (1.0 / 3.0) / max_cells ** (1.0 / 3.0), pad)
        shape = tuple(int(math.ceil(float(s) / size)) + 2 for s in span + 2 * pad)
        while math.prod(shape) > max_cells:
            size *= 1.05
            shape = tuple(int(math.ceil(float(s) / size)) + 2 for s in span + 2 * pad)
        # one cell of margin all round (of the final size), so the outside is one region around the solid
        low = flat.min(axis=0) - pad - size
        surface = np.zeros(shape, dtype=bool)
        cells = np.floor((_surface_samples(tri, size) - low) / size).astype(np.int64)
        cells = np.clip(cells, 0, np.asarray(shape) - 1)
        surface[cells[:, 0], cells[:, 1], cells[:, 2]] = True
        surface = ndimage.binary_dilation(surface, structure=np.ones((3, 3, 3), dtype=bool))
        labels, count = ndimage.label(~surface)  # face-connected regions no surface crosses
        state = np.full(shape, SURFACE, dtype=np.uint8)
        if count:
            flat_labels = labels.ravel()
            ids, first = np.unique(flat_labels, return_index=True)
            keep = ids > 0
            ids, first = ids[keep], first[keep]
            centres = (np.stack(np.unravel_index(first, shape), axis=1) + 0.5) * size + low
            inside = ParityVote(tri).inside(centres)
            region = np.zeros(count + 1, dtype=np.uint8)
            region[ids] = np.where(inside, INSIDE, OUTSIDE)
            state = np.where(surface, np.uint8(SURFACE), region[labels]).astype(np.uint8)
        box = np.stack([flat.min(axis=0), flat.max(axis=0)])
        return cls(tri, box=box, low=low, size=size, state=state)

    @classmethod
    def cached(cls, mesh: TriMesh, *, max_cells: int = MAX_CELLS, cache_dir: Path | None = None) -> InsideGrid:
        """The grid of ``mesh``, read from the cache when these triangles were seen before, else built and stored.

        ``cache_dir``: default the decomposition cache (`sim.decompose.default_cache_dir`).
        A missing, unreadable or foreign entry is built again.
        """
        from sim.decompose import default_cache_dir, save_npz

        tri = np.ascontiguousarray(mesh.vertices[mesh.faces], dtype=np.float64)
        h = hashlib.sha256(f"passage-inside-v{CACHE_VERSION}:{max_cells}:".encode())
        h.update(tri.tobytes())
        file = (cache_dir or default_cache_dir()) / f"inside-{h.hexdigest()[:32]}.npz"
        try:
            with np.load(file) as data:
                return cls(tri, **{name: data[name] for name in data.files})
        except Exception:  # a missing or broken entry is built again
            pass
        grid = cls.build(mesh, max_cells=max_cells)
        save_npz(file, {"box": np.array(grid.box), "low": grid.low, "size": np.array(grid.size), "state": grid.state})
        return grid

    def holds(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether each point (N x 3) lies inside the mesh."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        idx = np.floor((pts - self.low) / self.size).astype(np.int64)
        within = np.all((idx >= 0) & (idx < np.asarray(self.shape)), axis=1)
        out = np.zeros(len(pts), dtype=bool)
        if not within.any():
            return out
        i = idx[within]
        s = self.state[i[:, 0], i[:, 1], i[:, 2]]
        got = s == INSIDE
        near = s == SURFACE
        if near.any():
            got[near] = self._exact.inside(pts[within][near])
        out[within] = got
        return out

"""A picture of a plan without the viewer: a PNG of the scene seen from above.

The scene's footprint (obstacles filled, the bounds framed), the rough path
as a broad translucent band over the part's outlines (so that where the
final path leaves it, as where the user pushed through a wall, both show),
the seeds (free and contact in two colours), the final path with the part's
outline at intervals along it, and on failure the
nearest pair in red with the interference normals. The part is drawn as the
scene gave it (`PartSpec.original_shapes`, as `review.scene_log` logs it),
not as its convex pieces: a mesh filled as its projection and outlined by
its silhouette (`_outline_edges`). SE(3) scenes are drawn
projected on the plane of the two axes along which the path moves most
(`projection_axes`): a part that drops through a plate is seen from the side.
Obstacles are cut, as in the teleop window's flat views, by the plane
through the path's median along the third axis: only the pieces that plane
crosses are drawn (`crossed_by`), so a back wall does not hide the plate, and
the plate cut there shows the opening the part goes through. An obstacle
kept as one concave mesh (`sim.world.World`) is cut exactly: the triangles'
crossings with the plane drawn as lines, and, for a closed mesh, the plane's
points inside it (ray parity on a grid of `SECTION_CELLS` a side) filled.
Matplotlib's Agg canvas is used directly (no pyplot, no global backend), and the file is written through a temporary file and a
rename, so a crash never leaves half a PNG.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch, Rectangle
from matplotlib.path import Path as MplPath
from numpy.typing import NDArray

from planner.report import Failure
from planner.seeds import Seed
from sim.bsp import open_edges, weld
from sim.mesh import ParityVote, unique_rows
from sim.shapes import concave_mesh
from sim.space import displacement_bound, interpolate, transform_points
from sim.spec import BoxShape, MeshShape, SceneSpec, Shape

__all__ = ["footprint", "projection_axes", "save_picture"]

#: Part outlines drawn along the final path (at most).
OUTLINES = 14
#: Grid points per side where a closed concave mesh's section is filled.
SECTION_CELLS = 200


def _hull(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Convex hull (counter-clockwise, M x 2) of 2D points, by Andrew's monotone chain."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) <= 2:
        return np.array(pts, dtype=np.float64).reshape(-1, 2)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=np.float64)


#: Axis names, for labels.
AXIS_NAMES = "xyz"


def projection_axes(scene: SceneSpec, configs: Sequence[Sequence[float]]) -> tuple[int, int]:
    """The two position axes the picture shows: x-y for se2; for se3 the two along which ``configs`` move most.

    A part that moves along z (a plate's hole, a vertical slot) is stacked in
    one spot seen from above; seen from the side it moves.
    """
    if scene.space != "se3" or len(configs) < 2:
        return (0, 1)
    pos = np.array([q[:3] for q in configs], dtype=np.float64)
    extent = np.ptp(pos, axis=0)
    a, b = sorted(int(i) for i in np.argsort(-extent, kind="stable")[:2])
    return (a, b)


def footprint(
    shape: Shape, to_world: NDArray[np.float64] | None = None, axes: tuple[int, int] = (0, 1)
) -> list[NDArray[np.float64]]:
    """The footprint of a shape on the plane of ``axes`` (default x-y) as polygons (each K x 2).

    A box gives one polygon (the hull of its projected corners); a mesh gives
    one triangle per face, whose union is its exact projection, concave or not.

    Args:
        shape: The shape, in its owner's frame.
        to_world: The shape's corners or vertices already placed in the world
            (N x 3); None means the owner's frame is the world.
    """
    pts = shape.corners() if to_world is None else to_world
    ax = list(axes)
    if isinstance(shape, BoxShape):
        return [_hull(pts[:, ax])]
    faces = np.asarray(shape.faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        return [_hull(pts[:, ax])] if len(pts) else []
    return list(pts[faces][:, :, ax])


@dataclass(frozen=True)
class _Drawn:
    """One placed part on the picture's plane.

    Attributes:
        fill: Its projection, every triangle (or box hull) one counter-clockwise subpath: filled by
            matplotlib's non-zero rule, each point is painted once, however many triangles cover it.
        outline: The projection's edges (S x 2 x 2): a box hull's sides, a mesh's edges where the
            surface folds over in the projection or ends (`_outline_edges`), not its inner triangles'.
    """

    fill: MplPath
    outline: NDArray[np.float64]


def _welded(shape: MeshShape) -> NDArray[np.int64]:
    """``shape``'s faces with coincident vertices made one index (a mesh read from a file splits them at seams)."""
    first, index = weld(np.asarray(shape.vertices, dtype=np.float64).reshape(-1, 3))
    return first[index][np.asarray(shape.faces, dtype=np.int64).reshape(-1, 3)]  # each vertex: its first coincident one


def _outline_edges(flat: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """The edges (S x 2 x 2) of a mesh projected to the plane (``flat``: its vertices, N x 2) that its projection shows.

    An edge between two faces that lie on its two sides in the projection is
    inside the projection and is left out; an edge of one face, or of two
    faces folded onto one side (a silhouette), is kept. Faces seen edge-on
    (no area in the projection) count as none. The windings are not read.
    """
    tri = flat[faces]
    d1, d2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    scale = float(np.ptp(flat, axis=0).max()) if len(flat) else 0.0
    live = faces[np.abs(area) > 1e-9 * scale * scale]
    if len(live) == 0:
        return np.zeros((0, 2, 2))
    a, b, c = (live[:, [0, 1, 2]].ravel(), live[:, [1, 2, 0]].ravel(), live[:, [2, 0, 1]].ravel())
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    e, p = flat[hi] - flat[lo], flat[c] - flat[lo]
    side = np.sign(e[:, 0] * p[:, 1] - e[:, 1] * p[:, 0])
    keys, _, edge, _ = unique_rows(np.stack([lo, hi], axis=1))
    left = np.bincount(edge, weights=side > 0, minlength=len(keys))
    right = np.bincount(edge, weights=side < 0, minlength=len(keys))
    shown = ~((left == 1) & (right == 1))
    return flat[keys[shown]]


class _PartDrawing:
    """The part as the scene gave it (`PartSpec.original_shapes`, as the Rerun log shows it), placed and projected."""

    def __init__(self, scene: SceneSpec, axes: tuple[int, int]) -> None:
        self.scene = scene
        self.axes = list(axes)
        shapes = scene.part.original_shapes()
        self.shapes = [(s, _welded(s) if isinstance(s, MeshShape) and len(s.faces) else None) for s in shapes]

    def at(self, q: Sequence[float]) -> _Drawn:
        """The part at configuration ``q``."""
        rings: list[NDArray[np.float64]] = []
        lines: list[NDArray[np.float64]] = []
        for shape, faces in self.shapes:
            placed = transform_points(self.scene.space, q, shape.corners())[:, self.axes]
            if faces is None:  # a box, or a mesh given by its vertices only: its hull
                ring = _hull(placed)
                rings.append(ring)
                lines.append(np.stack([ring, np.roll(ring, -1, axis=0)], axis=1))
                continue
            tri = placed[faces]
            d1, d2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
            area = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
            rings.extend(np.where((area < 0)[:, None, None], tri[:, ::-1], tri)[area != 0])
            lines.append(_outline_edges(placed, faces))
        fill = MplPath.make_compound_path(*(MplPath(np.vstack([r, r[:1]]), closed=True) for r in rings if len(r) >= 3))
        return _Drawn(fill, np.vstack(lines) if lines else np.zeros((0, 2, 2)))

    def draw(
        self, ax: Axes, q: Sequence[float], *, fc: Any = None, ec: Any = None, alpha: float, lw: float, zorder: int
    ) -> None:
        """Draw the part at ``q``: filled in ``fc`` and outlined in ``ec`` (either None: not)."""
        drawn = self.at(q)
        if fc is not None:
            ax.add_patch(PathPatch(drawn.fill, fc=fc, ec="none", alpha=alpha, zorder=zorder))
        if ec is not None and len(drawn.outline):
            ax.add_collection(
                LineCollection(list(drawn.outline), colors=[ec], linewidths=lw, alpha=alpha, zorder=zorder)
            )


def _along(scene: SceneSpec, path: Sequence[Sequence[float]], n: int) -> list[Sequence[float]]:
    """About ``n`` configurations evenly spaced (in part displacement) along ``path``, ends included."""
    if len(path) <= 1:
        return list(path)
    radius = scene.part.radius(scene.space)
    lengths = [displacement_bound(scene.space, a, b, radius) for a, b in zip(path[:-1], path[1:])]
    total = sum(lengths)
    if total <= 0:
        return [path[0]]
    out: list[Sequence[float]] = []
    seg, done = 0, 0.0
    for k in range(n):
        s = total * k / (n - 1)
        while seg < len(lengths) - 1 and done + lengths[seg] < s:
            done += lengths[seg]
            seg += 1
        t = 0.0 if lengths[seg] <= 0 else min(1.0, (s - done) / lengths[seg])
        out.append(list(interpolate(scene.space, path[seg], path[seg + 1], t)))
    return out


def mesh_section(
    mesh: MeshShape,
    axis: int,
    at: float,
    axes: tuple[int, int],
    low: tuple[float, float],
    high: tuple[float, float],
    cells: int = SECTION_CELLS,
) -> tuple[NDArray[np.float64], NDArray[np.bool_] | None]:
    """A concave mesh cut by the plane ``x[axis] = at``: its crossing segments, and where the plane lies inside.

    Returns:
        The segments (S x 2 x 2) in ``axes`` coordinates, and for a closed mesh a
        ``cells`` x ``cells`` mask over ``low``-``high`` (row: the second axis,
        upwards), True where the grid point lies inside; None for an open mesh.
    """
    verts = mesh.corners()
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    tri = verts[faces]
    side = tri[:, :, axis] - at
    segs = []
    for a, b in ((0, 1), (1, 2), (2, 0)):  # each edge crossing the plane gives one end of its face's segment
        sa, sb = side[:, a], side[:, b]
        cross = (sa < 0) != (sb < 0)
        t = np.where(cross, sa / np.where(cross, sa - sb, 1.0), 0.0)
        point = tri[:, a] + t[:, None] * (tri[:, b] - tri[:, a])
        segs.append(np.where(cross[:, None], point, np.nan))
    ends = np.stack(segs, axis=1)  # F x 3 edges x 3, NaN where the edge does not cross
    crossing = np.sum(~np.isnan(ends[:, :, 0]), axis=1) == 2
    pairs = ends[crossing][~np.isnan(ends[crossing][:, :, 0])].reshape(-1, 2, 3)[:, :, list(axes)]
    if open_edges(faces):
        return pairs, None
    u = np.linspace(low[0], high[0], cells)
    v = np.linspace(low[1], high[1], cells)
    uu, vv = np.meshgrid(u, v)
    pts = np.zeros((cells * cells, 3))
    pts[:, axes[0]], pts[:, axes[1]], pts[:, axis] = uu.ravel(), vv.ravel(), at
    return pairs, ParityVote(tri).inside(pts).reshape(cells, cells)


def crossed_by(shape: Shape, axis: int, at: float) -> bool:
    """Whether the plane ``x[axis] = at`` meets ``shape`` (its corners lie on both sides or on it)."""
    c = shape.corners()[:, axis]
    return bool(c.min() <= at <= c.max())


def save_picture(
    path: str | os.PathLike[str],
    scene: SceneSpec,
    *,
    rough: Sequence[Sequence[float]],
    seeds: Sequence[Seed],
    path_configs: Sequence[Sequence[float]],
    failure: Failure | None = None,
) -> None:
    """Write a PNG of the scene from above with the rough path, the seeds and the final path.

    Args:
        path: The PNG file to write (atomically).
        scene: The scene.
        rough: The rough path's configurations (captured samples).
        seeds: The seeds (free and contact).
        path_configs: The final path (may be empty, e.g. on failure).
        failure: The failure, drawn in red when given.
    """
    fig = Figure(figsize=(10.0, 7.0), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    moves = path_configs if len(path_configs) >= 2 else (rough if len(rough) >= 2 else [scene.start, scene.goal])
    axes = projection_axes(scene, moves)
    i, j = axes
    lo = (scene.bounds_low[i], scene.bounds_low[j])
    hi = (scene.bounds_high[i], scene.bounds_high[j])
    ax.add_patch(Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], fill=False, ec="0.6", lw=1.0, ls="--"))

    cut: tuple[int, float] | None = None  # SE(3): the plane through the path's median along the hidden axis
    if scene.space == "se3":
        k = next(a for a in range(3) if a not in axes)
        cut = (k, float(np.median([float(q[k]) for q in moves])))
    for ob in scene.obstacles:
        mesh = concave_mesh(ob.shapes) if cut is not None else None
        if mesh is not None and cut is not None:
            segs, inside = mesh_section(mesh, cut[0], cut[1], axes, lo, hi)
            if inside is not None and inside.any():
                rgba = np.zeros((*inside.shape, 4))
                rgba[inside] = ob.color
                ax.imshow(rgba, origin="lower", extent=(lo[0], hi[0], lo[1], hi[1]), zorder=1, interpolation="nearest")
            ax.add_collection(LineCollection(list(segs), colors=[ob.color], linewidths=1.5, zorder=1))
            continue
        polys = [p for s in ob.shapes if cut is None or crossed_by(s, *cut) for p in footprint(s, axes=axes)]
        ax.add_collection(PolyCollection(polys, facecolors=[ob.color], edgecolors="none", zorder=1))

    part = _PartDrawing(scene, axes)
    part_color = scene.part.color[:3]
    for q, alpha in zip((scene.start, scene.goal), (0.9, 0.35)):
        part.draw(ax, q, fc=part_color, alpha=alpha, lw=0.0, zorder=2)

    if len(rough) >= 2:
        xy = np.array([[q[i], q[j]] for q in rough], dtype=np.float64)
        # a broad band over the silhouettes and under the seeds and the final path: where the two part, both show
        ax.plot(
            xy[:, 0],
            xy[:, 1],
            color="tab:blue",
            lw=4.0,
            alpha=0.45,
            zorder=4.5,
            solid_capstyle="round",
            label="rough path",
        )

    for kind, color, marker in (("free", "tab:green", "o"), ("contact", "tab:orange", "D")):
        group = [s for s in seeds if s.kind == kind]
        if group:
            ax.scatter(
                [s.q[i] for s in group],
                [s.q[j] for s in group],
                s=18,
                c=color,
                marker=marker,
                edgecolors=["k" if s.valid else "red" for s in group],
                linewidths=0.5,
                zorder=5,
                label=f"{kind} seeds ({len(group)})",
            )

    if path_configs:
        along = _along(scene, path_configs, OUTLINES)
        cmap = matplotlib.colormaps["viridis"]
        for k, q_along in enumerate(along):
            edge = cmap(k / max(1, len(along) - 1))  # dark at the start, yellow at the goal
            part.draw(ax, q_along, ec=edge, alpha=0.85, lw=0.9, zorder=4)
        xy = np.array([[q[i], q[j]] for q in path_configs], dtype=np.float64)
        ax.plot(xy[:, 0], xy[:, 1], color="k", lw=2.0, zorder=6, label="final path")

    if failure is not None:
        for q_pair in failure.nearest_pair:
            part.draw(ax, q_pair, fc="red", ec="red", alpha=0.3, lw=1.0, zorder=7)
        if failure.interference:
            p = np.array([i.point for i in failure.interference], dtype=np.float64)
            n = np.array([i.normal for i in failure.interference], dtype=np.float64)
            ax.quiver(p[:, i], p[:, j], n[:, i], n[:, j], color="red", zorder=8, width=0.004, label="interference")
        ax.plot([], [], color="red", lw=6, alpha=0.3, label=f"nearest pair (segment {failure.segment})")

    params = ", ".join(f"{k}={v:g}" for k, v in scene.params.items())
    verdict = "path found" if path_configs else ("no path" if failure is not None else "")
    names = f"{AXIS_NAMES[i]}-{AXIS_NAMES[j]}"
    proj = f" ({names} projection)" if scene.space == "se3" else ""
    ax.set_title(f"{scene.name} {params}{proj}: {verdict}".strip().rstrip(":"))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel(AXIS_NAMES[i])
    ax.set_ylabel(AXIS_NAMES[j])
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    fig.tight_layout()

    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            fig.savefig(f, format="png")
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise

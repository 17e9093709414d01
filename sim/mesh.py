"""Triangle meshes for scenes: loading (trimesh), convex decomposition, its cache and its error.

PyBullet measures penetration exactly only between convex shapes:
a concave triangle mesh gives per-triangle depth, no point at all when fully
inside, and nothing against another concave mesh. So every concave mesh that
takes part in penetration queries is split into convex pieces once, by
`coacd <https://github.com/SarahWeiii/CoACD>`_ (default) or PyBullet's V-HACD,
and the pieces are cached by a content hash of the mesh (after scale) and the
decomposition settings.

Cache: ``$PASSAGE_CACHE`` if set, else ``$XDG_CACHE_HOME/passage/convex``,
else ``~/.cache/passage/convex``; a scene file may name its own folder
(``[decomposition] cache = "..."``, relative to the scene file). One ``.npz``
per mesh; deleting the folder only costs the decomposition time again.

The decomposition's error is measured as the paper's designers would check a
part: the pieces' total hull volume against the mesh volume (excess means
false collisions), and, by Monte Carlo, the volume inside the pieces but
outside the mesh (``excess``) and inside the mesh but outside every piece
(``missed``), both as fractions of the mesh volume.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sim.errors import SceneError

#: Decomposition methods -> description, for error messages.
METHODS: dict[str, str] = {
    "coacd": "CoACD (collision-aware approximate convex decomposition)",
    "vhacd": "PyBullet's V-HACD",
}
#: Bumped when the cache's contents change meaning.
CACHE_VERSION = 1
#: A mesh whose hull volume exceeds its volume by less than this fraction is treated as convex.
CONVEX_TOLERANCE = 1e-4

Vertices = NDArray[np.float64]
Faces = NDArray[np.int64]


@dataclass(frozen=True)
class TriMesh:
    """A triangle mesh as arrays.

    Attributes:
        vertices: N x 3 vertex positions [scene units].
        faces: M x 3 vertex indices, counter-clockwise seen from outside.
    """

    vertices: Vertices
    faces: Faces

    @property
    def volume(self) -> float:
        """Enclosed volume [scene units^3] (signed tetrahedra; exact for a closed mesh)."""
        return mesh_volume(self.vertices, self.faces)


@dataclass(frozen=True)
class DecompositionSettings:
    """How concave meshes are split into convex pieces.

    Attributes:
        method: "coacd" or "vhacd".
        threshold: CoACD's concavity threshold (smaller: finer, more pieces) [fraction of the mesh size].
        resolution: V-HACD's voxel resolution (more: finer, slower).
        max_pieces: At most this many pieces (-1: no limit; CoACD only).
        cache_dir: Where pieces are cached (None: the default cache, see the module doc).
    """

    method: str = "coacd"
    threshold: float = 0.05
    resolution: int = 100_000
    max_pieces: int = -1
    cache_dir: Path | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise SceneError(f"unknown decomposition method {self.method!r}; valid: {', '.join(METHODS)}")
        if not (0.0 < self.threshold <= 1.0):
            raise SceneError(f"decomposition threshold must be in (0, 1], got {self.threshold}")
        if not (10_000 <= self.resolution <= 64_000_000):
            raise SceneError(f"decomposition resolution must be in [10000, 64000000], got {self.resolution}")


@dataclass(frozen=True)
class Decomposition:
    """Convex pieces of a mesh, and how well they cover it.

    Attributes:
        pieces: The convex pieces (each a closed convex mesh), in the mesh frame.
        method: "convex" (the mesh was convex already), "coacd" or "vhacd".
        mesh_volume: Volume of the original mesh [scene units^3].
        hull_volume: Sum of the pieces' volumes [scene units^3] (overlaps count twice).
        cached: Whether the pieces came from the cache.
        key: The content hash the pieces are cached under.
    """

    pieces: tuple[TriMesh, ...]
    method: str
    mesh_volume: float
    hull_volume: float
    cached: bool
    key: str

    @property
    def volume_error(self) -> float:
        """``(hull_volume - mesh_volume) / mesh_volume``: > 0 means the pieces bulge out (false collisions)."""
        return (self.hull_volume - self.mesh_volume) / self.mesh_volume if self.mesh_volume > 0 else math.inf

    def summary(self) -> dict[str, float | int | str]:
        """A JSON-ready summary for `SceneSpec.extra` and reports."""
        return {
            "method": self.method,
            "pieces": len(self.pieces),
            "mesh_volume": round(self.mesh_volume, 6),
            "hull_volume": round(self.hull_volume, 6),
            "volume_error": round(self.volume_error, 6),
        }


def mesh_volume(vertices: Vertices, faces: Faces) -> float:
    """Volume [scene units^3] enclosed by a closed, outward-oriented triangle mesh."""
    v = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


def default_cache_dir() -> Path:
    """The decomposition cache folder (see the module doc)."""
    env = os.environ.get("PASSAGE_CACHE")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "passage" / "convex"


def load_mesh(path: Path, scale: Sequence[float] = (1.0, 1.0, 1.0), *, field: str = "mesh") -> TriMesh:
    """A mesh file (`.obj`, `.stl`, `.dae`, ...) as one triangle mesh, scaled per axis.

    Args:
        path: The file.
        scale: Per-axis scale applied to the vertices.
        field: The scene-file field that named it, for error messages.

    Raises:
        SceneError: missing, unreadable or empty file.
    """
    import trimesh

    if not path.is_file():
        raise SceneError(f"{field}: mesh file {str(path)!r} does not exist")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as e:  # trimesh raises many kinds on a bad file
        raise SceneError(f"{field}: cannot read mesh {str(path)!r}: {e}") from None
    verts = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
    if len(verts) < 4 or len(faces) < 4:
        raise SceneError(
            f"{field}: mesh {str(path)!r} has no closed surface ({len(verts)} vertices, {len(faces)} faces)"
        )
    if not np.all(np.isfinite(verts)):
        raise SceneError(f"{field}: mesh {str(path)!r} has non-finite vertices")
    verts = verts * np.asarray(scale, dtype=np.float64)
    if np.prod(scale) < 0:  # a mirroring scale turns the faces inside out
        faces = faces[:, ::-1].copy()
    return TriMesh(verts, faces)


def convex_hull(mesh: TriMesh) -> TriMesh:
    """The convex hull of a mesh's vertices, outward-oriented."""
    from scipy.spatial import ConvexHull

    try:
        hull = ConvexHull(mesh.vertices)
    except Exception as e:  # qhull: flat or degenerate input
        raise SceneError(f"a mesh is flat or degenerate (no convex hull): {e}") from None
    faces = np.asarray(hull.simplices, dtype=np.int64).copy()
    v = mesh.vertices
    centre = v[hull.vertices].mean(axis=0)
    normals = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    flip = np.einsum("ij,ij->i", normals, v[faces[:, 0]] - centre) < 0
    faces[flip] = faces[flip][:, ::-1]
    used = np.unique(faces)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return TriMesh(v[used].copy(), remap[faces])


def is_convex(mesh: TriMesh) -> bool:
    """Whether the mesh is (within `CONVEX_TOLERANCE`) its own convex hull."""
    vol = mesh.volume
    if vol <= 0:
        return False
    return convex_hull(mesh).volume <= vol * (1.0 + CONVEX_TOLERANCE)


def _key(mesh: TriMesh, settings: DecompositionSettings) -> str:
    h = hashlib.sha256()
    h.update(f"passage-convex-v{CACHE_VERSION}:{settings.method}:{settings.threshold!r}:".encode())
    h.update(f"{settings.resolution}:{settings.max_pieces}:".encode())
    h.update(np.ascontiguousarray(np.round(mesh.vertices, 9)).tobytes())
    h.update(np.ascontiguousarray(mesh.faces).tobytes())
    return h.hexdigest()[:32]


def _run_coacd(mesh: TriMesh, settings: DecompositionSettings) -> list[TriMesh]:
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(mesh.vertices, mesh.faces),
        threshold=settings.threshold,
        max_convex_hull=settings.max_pieces,
        seed=0,
    )
    return [TriMesh(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)) for v, f in parts]


def _run_vhacd(mesh: TriMesh, settings: DecompositionSettings) -> list[TriMesh]:
    import pybullet as p
    import trimesh

    with tempfile.TemporaryDirectory(prefix="passage-vhacd-") as tmp:
        src, out, log = (os.path.join(tmp, n) for n in ("in.obj", "out.obj", "log.txt"))
        trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(src)
        p.vhacd(src, out, log, resolution=settings.resolution)
        scene = trimesh.load(out, force="scene", process=False, group_material=False, split_object=True)
        geoms = list(getattr(scene, "geometry", {}).values())
    return [TriMesh(np.asarray(g.vertices, dtype=np.float64), np.asarray(g.faces, dtype=np.int64)) for g in geoms]


#: Decomposition methods -> functions.
_RUNNERS = {"coacd": _run_coacd, "vhacd": _run_vhacd}


def decompose(mesh: TriMesh, settings: DecompositionSettings | None = None) -> Decomposition:
    """Convex pieces of ``mesh``: itself if convex, else from the cache or a fresh decomposition.

    Every piece is replaced by its convex hull (outward-oriented), so the pieces
    are convex whatever the decomposer returns.
    """
    settings = settings or DecompositionSettings()
    vol = mesh.volume
    key = _key(mesh, settings)
    if vol <= 0:
        raise SceneError("a mesh encloses no volume (open, flat, or inside out); a closed surface is needed")
    if is_convex(mesh):
        hull = convex_hull(mesh)
        return Decomposition((hull,), "convex", vol, hull.volume, False, key)
    folder = settings.cache_dir or default_cache_dir()
    file = folder / f"{key}.npz"
    cached = False
    pieces: list[TriMesh] = []
    if file.is_file():
        try:
            with np.load(file) as data:
                n = int(data["count"])
                pieces = [TriMesh(data[f"v{i}"], data[f"f{i}"]) for i in range(n)]
            cached = True
        except Exception:  # a broken cache entry is recomputed
            pieces = []
    if not pieces:
        raw = _RUNNERS[settings.method](mesh, settings)
        pieces = [convex_hull(piece) for piece in raw if len(piece.vertices) >= 4]
        if not pieces:
            raise SceneError(f"{settings.method} returned no convex piece for a mesh of volume {vol:g}")
        try:
            folder.mkdir(parents=True, exist_ok=True)
            arrays: dict[str, NDArray[np.float64] | NDArray[np.int64]] = {"count": np.array(len(pieces))}
            for i, piece in enumerate(pieces):
                arrays[f"v{i}"] = piece.vertices
                arrays[f"f{i}"] = piece.faces
            tmp = file.with_suffix(f".{os.getpid()}.tmp.npz")
            np.savez(tmp, **arrays)  # type: ignore[arg-type]
            os.replace(tmp, file)
        except OSError:
            pass  # a read-only cache only costs time
    hull_vol = float(sum(piece.volume for piece in pieces))
    return Decomposition(tuple(pieces), settings.method, vol, hull_vol, cached, key)


def winding_inside(mesh: TriMesh, points: NDArray[np.float64], chunk: int = 2048) -> NDArray[np.bool_]:
    """Whether each point is inside the closed mesh (generalised winding number > 0.5)."""
    tri = mesh.vertices[mesh.faces]
    out = np.empty(len(points), dtype=bool)
    for s in range(0, len(points), chunk):
        p = points[s : s + chunk]
        a = tri[None, :, 0, :] - p[:, None, :]
        b = tri[None, :, 1, :] - p[:, None, :]
        c = tri[None, :, 2, :] - p[:, None, :]
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        det = np.einsum("ijk,ijk->ij", a, np.cross(b, c))
        div = (
            la * lb * lc
            + np.einsum("ijk,ijk->ij", a, b) * lc
            + np.einsum("ijk,ijk->ij", a, c) * lb
            + np.einsum("ijk,ijk->ij", b, c) * la
        )
        w = np.arctan2(det, div).sum(axis=1) / (2.0 * math.pi)
        out[s : s + chunk] = w > 0.5
    return out


def convex_inside(piece: TriMesh, points: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether each point is inside the convex, outward-oriented piece."""
    v = piece.vertices
    f = piece.faces
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    off = np.einsum("ij,ij->i", n, v[f[:, 0]])
    return np.all(points @ n.T <= off[None, :] + 1e-9 * np.linalg.norm(n, axis=1)[None, :], axis=1)


def coverage_error(
    mesh: TriMesh, pieces: Sequence[TriMesh], *, samples: int = 20_000, seed: int = 0
) -> dict[str, float]:
    """Monte Carlo error of a decomposition, as fractions of the mesh volume.

    Returns:
        ``{"excess": ..., "missed": ...}``: the volume inside some piece but
        outside the mesh (false collisions), and inside the mesh but outside
        every piece (missed collisions).
    """
    rng = np.random.default_rng(seed)
    lo = np.min([mesh.vertices.min(axis=0), *[pc.vertices.min(axis=0) for pc in pieces]], axis=0)
    hi = np.max([mesh.vertices.max(axis=0), *[pc.vertices.max(axis=0) for pc in pieces]], axis=0)
    pts = rng.uniform(lo, hi, size=(samples, 3))
    box = float(np.prod(hi - lo))
    in_mesh = winding_inside(mesh, pts)
    in_pieces = np.zeros(samples, dtype=bool)
    for pc in pieces:
        in_pieces |= convex_inside(pc, pts)
    vol = mesh.volume
    per_point = box / samples
    return {
        "excess": float(np.sum(in_pieces & ~in_mesh) * per_point / vol),
        "missed": float(np.sum(in_mesh & ~in_pieces) * per_point / vol),
    }


def inradius_bound(vertices: NDArray[np.float64]) -> float:
    """Distance [scene units] from the vertex mean of a convex point set to its hull's nearest face.

    A lower bound of the hull's inradius: eroding by less than it keeps the vertex mean inside.
    """
    from scipy.spatial import ConvexHull

    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    try:
        hull = ConvexHull(v)
    except Exception as e:  # qhull: flat or degenerate input
        raise SceneError(f"a convex piece is flat or degenerate (no convex hull): {e}") from None
    centre = v[hull.vertices].mean(axis=0)
    return float(-np.max(hull.equations[:, :3] @ centre + hull.equations[:, 3]))


def erode_convex(vertices: NDArray[np.float64], depth: float) -> TriMesh:
    """The convex hull of ``vertices`` with every face moved ``depth`` [scene units] inwards.

    The eroded piece is the set of points at least ``depth`` inside the hull
    (a Minkowski erosion), so a part made of eroded pieces that touches an
    obstacle overlaps the original part by at most about ``depth``.

    Raises:
        SceneError: ``depth`` is negative or not below `inradius_bound` (nothing would be left).
    """
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    limit = inradius_bound(v)
    if not (0.0 <= depth < limit):
        raise SceneError(f"cannot erode a convex piece by {depth:g}: must be in [0, {limit:.4g})")
    if depth == 0.0:
        return convex_hull(TriMesh(v, np.zeros((0, 3), dtype=np.int64)))
    hull = ConvexHull(v)
    centre = v[hull.vertices].mean(axis=0)
    halfspaces = hull.equations.copy()
    halfspaces[:, 3] += depth  # n.x + b <= 0  ->  n.x + b + depth <= 0
    inter = HalfspaceIntersection(halfspaces, centre)
    return convex_hull(TriMesh(np.asarray(inter.intersections, dtype=np.float64), np.zeros((0, 3), dtype=np.int64)))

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
        method: "convex" (the mesh is its own hull, kept exactly), "prism" (a
            planar footprint cut into convex prisms exactly, `footprint_prisms`),
            "coacd" or "vhacd".
        mesh_volume: Volume of the original mesh [scene units^3].
        hull_volume: Sum of the pieces' volumes [scene units^3] (overlaps count twice).
        cached: Whether the pieces came from the cache.
        key: The content hash the pieces are cached under.
        excess: Volume inside some piece but outside the mesh, as a fraction of
            the mesh volume (false collisions; Monte Carlo, 0 for exact methods).
        missed: Volume inside the mesh but outside every piece, as a fraction
            (missed collisions; Monte Carlo, 0 for exact methods).
    """

    pieces: tuple[TriMesh, ...]
    method: str
    mesh_volume: float
    hull_volume: float
    cached: bool
    key: str
    excess: float = 0.0
    missed: float = 0.0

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
            "excess": round(self.excess, 6),
            "missed": round(self.missed, 6),
            "cached": self.cached,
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


def is_convex(mesh: TriMesh, *, tolerance: float | None = None) -> bool:
    """Whether the mesh's surface lies on its convex hull's boundary, so the hull is the mesh exactly.

    Every triangle must lie in the plane of a hull facet (within ``tolerance``
    [scene units], default 1e-6 of the bounding-box diagonal). The test reads
    no winding, so it holds for meshes whose export left faces misoriented.
    """
    from scipy.spatial import ConvexHull

    v = np.asarray(mesh.vertices, dtype=np.float64)
    diag = float(np.linalg.norm(np.ptp(v, axis=0)))
    tol = tolerance if tolerance is not None else max(diag, 1e-12) * 1e-6
    try:
        eq = ConvexHull(v).equations
    except Exception:  # qhull: flat or degenerate input
        return False
    # planes of the hull, each once (qhull splits a facet into triangles)
    _, first = np.unique(np.round(eq / tol), axis=0, return_index=True)
    eq = eq[first]
    tri = v[mesh.faces]
    for s in range(0, len(tri), 4096):
        t = tri[s : s + 4096]
        dist = np.abs(np.einsum("fjk,pk->fpj", t, eq[:, :3]) + eq[None, :, 3, None]).max(axis=2)
        if not np.all(dist.min(axis=1) <= tol):
            return False
    return True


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


def footprint_prisms(mesh: TriMesh, low: float, high: float) -> list[TriMesh] | None:
    """A slab-like component's x-y footprint cut exactly into convex prisms spanning ``low..high`` in z.

    For planar problems, whose obstacles are outlines extruded along z (and
    sometimes tilted a little by the export): the faces facing up or down form
    two caps; the fuller cap's triangles (exports leave one open at times),
    projected to x-y, tile the footprint.
    They are merged greedily across shared edges while the union stays convex
    (Hertel-Mehlhorn), and each convex polygon is extruded. None when the
    mesh is no slab (faces neither upright nor facing up or down).
    """
    from scipy.spatial import ConvexHull

    v = mesh.vertices
    tri = v[mesh.faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(cross, axis=1) / 2.0
    nz = np.abs(cross[:, 2]) / np.maximum(2.0 * area, 1e-300)
    cap = nz > 0.5
    if np.any((nz > 0.1) & ~cap) or not np.any(cap):
        return None  # slanted sides: not an extrusion along z
    # the mid-surface: a least-squares plane z = a x + b y + c through the vertices
    coef, *_ = np.linalg.lstsq(np.c_[v[:, :2], np.ones(len(v))], v[:, 2], rcond=None)
    centre = tri.mean(axis=1)
    upper = cap & (centre[:, 2] > centre[:, :2] @ coef[:2] + coef[2])
    lower = cap & ~upper
    a_up = float(np.sum(area[upper] * nz[upper]))
    a_low = float(np.sum(area[lower] * nz[lower]))
    # CAD exports leave slabs open at the bottom (or the top): the fuller cap is the footprint
    upper = upper if a_up >= a_low else lower
    xy = v[:, :2]
    faces = mesh.faces[upper]
    parent = list(range(len(faces)))
    members: list[set[int]] = [set(map(int, f)) for f in faces]
    areas = [float(a * n) for a, n in zip(area[upper], nz[upper])]

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    edges: dict[tuple[int, int], list[int]] = {}
    for i, f in enumerate(faces):
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            edges.setdefault((int(min(a, b)), int(max(a, b))), []).append(i)
    for owners in edges.values():
        if len(owners) != 2:
            continue
        i, j = root(owners[0]), root(owners[1])
        if i == j:
            continue
        union = sorted(members[i] | members[j])
        if ConvexHull(xy[union]).volume <= (areas[i] + areas[j]) * (1.0 + 1e-9):
            parent[j] = i
            members[i] = set(union)
            areas[i] += areas[j]
    pieces = []
    for i in {root(k) for k in range(len(faces))}:
        ids = sorted(members[i])
        p = xy[ids]
        pieces.append(
            convex_hull(
                TriMesh(np.vstack([np.c_[p, np.full(len(p), low)], np.c_[p, np.full(len(p), high)]]), faces[:0])
            )
        )
    return pieces


def _cached_pieces(file: Path) -> tuple[list[TriMesh], float, float] | None:
    try:
        with np.load(file) as data:
            n = int(data["count"])
            pieces = [TriMesh(data[f"v{i}"], data[f"f{i}"]) for i in range(n)]
            return pieces, float(data["excess"]), float(data["missed"])
    except Exception:  # a missing or broken cache entry is recomputed
        return None


def _store_pieces(file: Path, pieces: Sequence[TriMesh], excess: float, missed: float) -> None:
    try:
        file.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, NDArray[np.float64] | NDArray[np.int64]] = {
            "count": np.array(len(pieces)),
            "excess": np.array(excess),
            "missed": np.array(missed),
        }
        for i, piece in enumerate(pieces):
            arrays[f"v{i}"] = piece.vertices
            arrays[f"f{i}"] = piece.faces
        tmp = file.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez(tmp, **arrays)  # type: ignore[arg-type]
        os.replace(tmp, file)
    except OSError:
        pass  # a read-only cache only costs time


def decompose(mesh: TriMesh, settings: DecompositionSettings | None = None, *, label: str = "a mesh") -> Decomposition:
    """Convex pieces of ``mesh``: itself if convex, else cached or fresh pieces.

    A convex mesh is kept as its hull (the same solid); any other mesh goes
    to the decomposer, every piece replaced by its convex hull, and the
    result's excess and missed volume measured (Monte Carlo) and cached with it.

    Args:
        mesh: A closed mesh (see `repair_components` for exports that are not).
        settings: How to decompose (default `DecompositionSettings()`).
        label: What the mesh is, for error messages (e.g. "world mesh 'maze.dae'").

    Raises:
        SceneError: the mesh encloses no volume, or the decomposer returned nothing.
    """
    settings = settings or DecompositionSettings()
    vol = mesh.volume
    key = _key(mesh, settings)
    if vol <= 0:
        raise SceneError(f"{label} encloses no volume (open, flat, or inside out); a closed surface is needed")
    if is_convex(mesh):
        hull = convex_hull(mesh)
        return Decomposition((hull,), "convex", vol, hull.volume, False, key)
    file = (settings.cache_dir or default_cache_dir()) / f"{key}.npz"
    hit = _cached_pieces(file)
    if hit is not None:
        pieces, excess, missed = hit
        return Decomposition(
            tuple(pieces), settings.method, vol, float(sum(p.volume for p in pieces)), True, key, excess, missed
        )
    raw = _RUNNERS[settings.method](mesh, settings)
    pieces = [convex_hull(piece) for piece in raw if len(piece.vertices) >= 4]
    if not pieces:
        raise SceneError(f"{settings.method} returned no convex piece for {label} (volume {vol:g})")
    err = coverage_error(mesh, pieces)
    _store_pieces(file, pieces, err["excess"], err["missed"])
    hull_vol = float(sum(piece.volume for piece in pieces))
    return Decomposition(tuple(pieces), settings.method, vol, hull_vol, False, key, err["excess"], err["missed"])


def parity_inside(mesh: TriMesh, points: NDArray[np.float64], chunk: int = 256) -> NDArray[np.bool_]:
    """Whether each point is inside the mesh: a ray from it crosses the surface an odd number of times.

    Reads no winding, so misoriented faces do not matter; the ray's direction
    is oblique so it rarely grazes an edge.
    """
    tri = mesh.vertices[mesh.faces]
    d = np.array([0.5773502691896258, 0.5773502691896258, 0.5773502691896258]) + np.array([1e-3, -2e-3, 3e-4])
    d /= np.linalg.norm(d)
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-300
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    out = np.empty(len(points), dtype=bool)
    for s in range(0, len(points), chunk):
        o = points[s : s + chunk]
        sv = o[:, None, :] - tri[None, :, 0, :]
        u = np.einsum("pfk,fk->pf", sv, p) * inv
        q = np.cross(sv, e1[None, :, :])
        w = (q @ d) * inv
        t = np.einsum("fk,pfk->pf", e2, q) * inv
        hits = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0)
        out[s : s + chunk] = hits.sum(axis=1) % 2 == 1
    return out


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
    samples = max(2000, min(samples, 40_000_000 // max(len(mesh.faces), 1)))
    lo = np.min([mesh.vertices.min(axis=0), *[pc.vertices.min(axis=0) for pc in pieces]], axis=0)
    hi = np.max([mesh.vertices.max(axis=0), *[pc.vertices.max(axis=0) for pc in pieces]], axis=0)
    pts = rng.uniform(lo, hi, size=(samples, 3))
    box = float(np.prod(hi - lo))
    in_mesh = parity_inside(mesh, pts)
    in_pieces = np.zeros(samples, dtype=bool)
    for pc in pieces:
        in_pieces |= convex_inside(pc, pts)
    vol = max(float(np.sum(in_mesh)) * box / samples, 1e-300)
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


@dataclass(frozen=True)
class Repair:
    """What `repair_components` did to a mesh.

    Attributes:
        components: The closed, outward-oriented connected components, largest volume first.
        merged_vertices: Vertices merged into another (same position within the tolerance).
        duplicate_faces: Faces dropped as a copy of another (either winding: double-sided exports).
        degenerate_faces: Faces dropped as having no area.
        open_components: Components with a boundary (holes), kept by their convex hull.
        flat_components: Components dropped as enclosing no volume (a flat sheet or a line).
    """

    components: tuple[TriMesh, ...]
    merged_vertices: int
    duplicate_faces: int
    degenerate_faces: int
    open_components: int
    flat_components: int

    def summary(self) -> dict[str, int]:
        """A JSON-ready summary for `SceneSpec.extra`."""
        return {
            "components": len(self.components),
            "merged_vertices": self.merged_vertices,
            "duplicate_faces": self.duplicate_faces,
            "degenerate_faces": self.degenerate_faces,
            "open_components": self.open_components,
            "flat_components": self.flat_components,
        }


def _merge_vertices(mesh: TriMesh, tol: float) -> tuple[Vertices, Faces]:
    key = np.round(mesh.vertices / tol).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return mesh.vertices[first], inverse.reshape(-1)[mesh.faces]


def _face_components(faces: Faces) -> tuple[int, NDArray[np.int64]]:
    """Components of faces joined across shared edges (scipy, no graph library)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(faces)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(m), 3)
    _, edge_id = np.unique(edges, axis=0, return_inverse=True)
    edge_id = edge_id.reshape(-1)
    # faces -> edges incidence; faces sharing an edge are joined through the edge node
    graph = coo_matrix((np.ones(3 * m), (owner, m + edge_id)), shape=(m + edge_id.max() + 1,) * 2)
    _, labels = connected_components(graph, directed=False)
    face_labels = labels[:m]
    _, compact = np.unique(face_labels, return_inverse=True)
    return int(compact.max()) + 1, compact.reshape(-1).astype(np.int64)


def _islands(faces: Faces) -> tuple[Faces, NDArray[np.int64]]:
    """Faces wound consistently across every two-face edge, and the island (consistently wound patch) of each.

    Each face is a node twice (as wound, and flipped); two faces sharing an
    edge join the nodes that agree on the edge's direction. The two mirror
    components of each patch hold one node of every face: the one with the
    smaller label is kept.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(faces)
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    owner = np.tile(np.arange(m), 3)
    _, edge_id, counts = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True, return_counts=True)
    edge_id = edge_id.reshape(-1)
    slots = np.argsort(edge_id, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)])
    two = np.flatnonzero(counts == 2)
    a, b = slots[starts[two]], slots[starts[two] + 1]
    fa, fb = owner[a], owner[b]
    same = directed[a, 0] == directed[b, 0]  # same direction along the edge: one of the two must flip
    rows = np.concatenate([fa, fa + m])
    cols = np.concatenate([np.where(same, fb + m, fb), np.where(same, fb, fb + m)])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(2 * m, 2 * m))
    _, labels = connected_components(graph, directed=False)
    keep, flip = labels[:m], labels[m:]
    out = faces.copy()
    flipped = flip < keep
    out[flipped] = out[flipped][:, ::-1]
    return out, np.minimum(keep, flip).astype(np.int64)


def _ray_hits(origins: Vertices, directions: Vertices, tri: NDArray[np.float64], eps: float) -> NDArray[np.int64]:
    """How many triangles each ray crosses beyond ``eps`` (Moller-Trumbore, vectorised)."""
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    out = np.zeros(len(origins), dtype=np.int64)
    for i, (o, d) in enumerate(zip(origins, directions)):
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        ok = np.abs(det) > 1e-14
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = o - tri[:, 0]
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = (q @ d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        out[i] = int(np.sum(ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > eps)))
    return out


def _outward(verts: Vertices, faces: Faces, islands: NDArray[np.int64], diag: float) -> Faces:
    """Each island turned so its normals point out of the component (ray parity, which needs no winding).

    A ray leaving a face along its normal crosses the closed surface an even
    number of times when the normal points outwards. Each island votes with
    rays from up to five of its largest faces, nudged off axis to miss edges.
    """
    tri = verts[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(cross, axis=1)
    normal = cross / np.maximum(area, 1e-300)[:, None]
    centre = tri.mean(axis=1)
    rng = np.random.default_rng(0)
    out = faces.copy()
    for island in np.unique(islands):
        members = np.flatnonzero(islands == island)
        chosen = members[np.argsort(-area[members])[:5]]
        d = normal[chosen] + rng.normal(scale=1e-3, size=(len(chosen), 3))
        d /= np.linalg.norm(d, axis=1)[:, None]
        o = centre[chosen] + d * diag * 1e-7
        odd = _ray_hits(o, d, tri, diag * 1e-9) % 2 == 1
        if 2 * int(np.sum(odd)) > len(chosen):
            out[members] = out[members][:, ::-1]
    return out


def _has_boundary(faces: Faces) -> bool:
    """Whether some edge belongs to one face only (a hole, or a T-junction of the export)."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.any(counts == 1))


def repair_components(mesh: TriMesh, *, tolerance: float | None = None) -> Repair:
    """A mesh as closed, outward-oriented connected components, whatever its export did to it.

    CAD exports (SketchUp's COLLADA among them) write every face twice, once
    per winding, and every vertex once per face: such a mesh encloses no
    volume. This merges vertices closer than ``tolerance``, drops degenerate
    faces and every copy of a face after the first (in either winding), splits
    the rest into components joined across edges, winds each consistently and
    turns it outwards (positive volume). A component with a boundary is
    replaced by its convex hull; one without volume (a sheet) is dropped.

    Args:
        mesh: Any triangle soup.
        tolerance: Vertex merge distance [scene units] (default: 1e-6 of the
            mesh's bounding-box diagonal).
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))) if len(v) else 0.0
    tol = tolerance if tolerance is not None else max(diag, 1e-12) * 1e-6
    verts, faces = _merge_vertices(TriMesh(v, np.asarray(mesh.faces, dtype=np.int64)), tol)
    merged = len(v) - len(verts)
    tri = verts[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    good = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    good &= area2 > (tol * diag)
    degenerate = int(np.sum(~good))
    faces = faces[good]
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    duplicates = len(faces) - len(first)
    faces = faces[np.sort(first)]
    if len(faces) == 0:
        return Repair((), merged, duplicates, degenerate, 0, 0)
    count, labels = _face_components(faces)
    out: list[TriMesh] = []
    open_count = flat = 0
    for c in range(count):
        f = faces[labels == c]
        used = np.unique(f)
        remap = np.full(len(verts), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        cv, cf = verts[used], remap[f]
        centre = cv.mean(axis=0)
        if np.linalg.svd(cv - centre, compute_uv=False)[-1] <= tol:  # a sheet or a line
            flat += 1
            continue
        if _has_boundary(cf):
            open_count += 1
        cf, islands = _islands(cf)
        size = max(float(np.ptp(cv, axis=0).max()), 1e-12)
        part = TriMesh(cv, _outward(cv, cf, islands, size))
        vol = mesh_volume(cv - centre, part.faces)  # about its centre: an open surface reads least wrong
        if abs(vol) <= 1e-9 * size**3:
            flat += 1
            continue
        if vol < 0:  # parity failed (an open surface): the larger reading wins
            part = TriMesh(cv, part.faces[:, ::-1].copy())
        out.append(part)
    out.sort(key=lambda m: -m.volume)
    return Repair(tuple(out), merged, duplicates, degenerate, open_count, flat)

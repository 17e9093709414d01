"""Convex decomposition of concave meshes (exact, else CoACD or V-HACD), its cache and its error.

PyBullet measures penetration exactly only between convex shapes:
a concave triangle mesh gives per-triangle depth, no point at all when fully
inside, and nothing against another concave mesh. So every concave mesh that
takes part in penetration queries is split into convex pieces once. First
exactly, by a binary space partition along the mesh's own face planes
(`sim.bsp`: no volume added or lost, fast on box-like CAD meshes); a mesh
too finely curved for that (more than ``exact_cells`` cells) is sliced by
planes until each piece bulges at most ``depth`` past it (`sim.slicing`, the
default), or goes to `coacd <https://github.com/SarahWeiii/CoACD>`_ or
PyBullet's V-HACD.
The pieces are cached by a content hash of the mesh (after scale) and the
decomposition settings.

Cache: ``$PASSAGE_CACHE`` if set, else ``$XDG_CACHE_HOME/passage/convex``,
else ``~/.cache/passage/convex``; a scene file may name its own folder
(``[decomposition] cache = "..."``, relative to the scene file). One ``.npz``
per mesh; deleting the folder only costs the decomposition time again.

A static obstacle need not be convex pieces: it never moves and is never
measured from inside by PyBullet alone (`sim.world.World` asks an inside
grid where no triangle is crossed). So with ``static=True`` a component that
no exact method splits is kept as its own triangles (method ``"surface"``),
unless ``DecompositionSettings.static`` asks for pieces: no volume added or
lost, nothing to compute or cache, and thin curved shells (which need
hundreds of sliced pieces and still bulge) stay exact. An open static
component (faces missing) is kept so at once, unless convex: its inside is
not defined, and an exact cut would close its gaps with walls that are not
in the data (cubicles' shipped solution then met them 1.25 deep, where the
second engine, reading the triangles, finds it free). A query against such
a mesh costs more where many of its triangles are near the part.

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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from sim.bsp import TooManyCellsError, bsp_pieces, open_edges, surface
from sim.errors import SceneError
from sim.mesh import ParityVote, TriMesh, convex_hull, convex_inside, face_cross, is_convex, parity_inside
from sim.slicing import capped, slice_pieces

#: Decomposition methods -> description, for error messages.
METHODS: dict[str, str] = {
    "slice": "plane slicing into nearly convex parts (sim.slicing)",
    "coacd": "CoACD (collision-aware approximate convex decomposition)",
    "vhacd": "PyBullet's V-HACD",
}
#: How static obstacle meshes the exact cut gives up on are kept (`DecompositionSettings.static`).
STATIC_KINDS = ("surface", "pieces")
#: A static obstacle kept as its own triangles is cut exactly only within this many cells, whatever
#: `DecompositionSettings.exact_cells` asks for the part: its triangles are exact too, and a finely
#: curved world cut into a thousand pieces is slower to query.
STATIC_EXACT_CELLS = 1500
#: Bumped when the cache's contents change meaning.
CACHE_VERSION = 11  # 10: a part kept as its own triangles, tried and taken out again


@dataclass(frozen=True)
class DecompositionSettings:
    """How concave meshes are split into convex pieces.

    Attributes:
        method: The approximate decomposer for meshes the exact cut gives up on: "slice"
            (plane slicing, `sim.slicing`), "coacd" or "vhacd".
        threshold: CoACD's concavity threshold (smaller: finer, more pieces) [fraction of the mesh size].
        depth: How deep a sliced part may stay concave, i.e. how far its hull may bulge past the
            surface [fraction of the mesh's bounding-box diagonal] ("slice" only).
        resolution: V-HACD's voxel resolution (more: finer, slower).
        max_pieces: At most this many pieces (-1: no limit for CoACD, 256 for slicing).
        cache_dir: Where pieces are cached (None: the default cache, see the module doc).
        exact: Try the exact cut (`sim.bsp`) before the approximate decomposer.
        exact_cells: The exact cut gives up beyond this many partition cells (a static
            obstacle kept as its own triangles: beyond `STATIC_EXACT_CELLS`, if that is fewer).
            4000 cuts alpha's tube (2,512 cells, its open ends capped) into 1,117 exact
            pieces, where the slicer gives 24 that bulge up to 0.3 past it (docs/scenes.md).
        feel_pieces: A moving part cut exactly into more pieces than this also gets a
            coarse cut by the approximate decomposer (`feel_cut`) for the teleop proxy, whose
            physics slows with every piece and whose penetration limit is half the thinnest.
        static: How a static obstacle's mesh that the exact cut gives up on is kept: "surface"
            (its own triangles, exact) or "pieces" (the approximate decomposer, as for the part).
    """

    method: str = "slice"
    threshold: float = 0.05
    depth: float = 0.002
    resolution: int = 100_000
    max_pieces: int = -1
    cache_dir: Path | None = None
    exact: bool = True
    exact_cells: int = 4000
    feel_pieces: int = 256
    static: str = "surface"

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise SceneError(f"unknown decomposition method {self.method!r}; valid: {', '.join(METHODS)}")
        if self.static not in STATIC_KINDS:
            raise SceneError(f"unknown static obstacle kind {self.static!r}; valid: {', '.join(STATIC_KINDS)}")
        if not (0.0 < self.threshold <= 1.0):
            raise SceneError(f"decomposition threshold must be in (0, 1], got {self.threshold}")
        if not (0.0 < self.depth <= 1.0):
            raise SceneError(f"decomposition depth must be in (0, 1], got {self.depth}")
        if not (10_000 <= self.resolution <= 64_000_000):
            raise SceneError(f"decomposition resolution must be in [10000, 64000000], got {self.resolution}")
        if self.exact_cells < 1:
            raise SceneError(f"decomposition exact_cells must be at least 1, got {self.exact_cells}")
        if self.feel_pieces < 1:
            raise SceneError(f"decomposition feel_pieces must be at least 1, got {self.feel_pieces}")


@dataclass(frozen=True)
class Decomposition:
    """Convex pieces of a mesh, and how well they cover it.

    Attributes:
        pieces: The convex pieces (each a closed convex mesh), in the mesh frame; for "surface",
            the mesh itself.
        method: "convex" (the mesh is its own hull, kept exactly), "prism" (a
            planar footprint cut into convex prisms exactly, `footprint_prisms`),
            "bsp" (cut exactly along its own face planes, `sim.bsp`), "surface"
            (a static obstacle kept as its own triangles), "slice", "coacd" or "vhacd".
        mesh_volume: Volume of the original mesh [scene units^3] (for "bsp", of the
            solid its faces bound, which a messy export's signed volume misses).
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
    def approximate(self) -> bool:
        """Whether the pieces only approximate the mesh (one of `METHODS`: they bulge past it, or miss some of it)."""
        return self.method in METHODS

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


def default_cache_dir() -> Path:
    """The decomposition cache folder (see the module doc)."""
    env = os.environ.get("PASSAGE_CACHE")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "passage" / "convex"


def _key(mesh: TriMesh, settings: DecompositionSettings, static: bool = False) -> str:
    h = hashlib.sha256()
    h.update(f"passage-convex-v{CACHE_VERSION}:{settings.method}:{settings.threshold!r}:{settings.depth!r}:".encode())
    if static and settings.static != "pieces":  # the pieces a static mesh may take differ
        h.update(f"static:{settings.static}:".encode())
    h.update(f"{settings.resolution}:{settings.max_pieces}:{settings.exact}:{settings.exact_cells}:".encode())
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


def _run_slice(mesh: TriMesh, settings: DecompositionSettings) -> list[TriMesh]:
    solid = surface(mesh)
    v = solid.vertices
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    limit = settings.max_pieces if settings.max_pieces > 0 else 256
    return list(slice_pieces(solid, depth=settings.depth * diag, max_pieces=limit).pieces)


#: Decomposition methods -> functions.
_RUNNERS = {"slice": _run_slice, "coacd": _run_coacd, "vhacd": _run_vhacd}


@dataclass(frozen=True)
class _Entry:
    """One cache entry: the pieces, how they were made, and their measured error."""

    pieces: list[TriMesh]
    method: str
    mesh_volume: float
    excess: float
    missed: float


def pack_pieces(prefix: str, pieces: Sequence[TriMesh]) -> dict[str, np.ndarray]:
    """Pieces as three arrays (vertices and faces end to end, and each piece's counts) for an ``.npz``.

    One array per piece made a cached load of alpha's 1,132 pieces read 2,264
    arrays, 1.3 s of its 4.
    """
    counts = np.array([(len(p.vertices), len(p.faces)) for p in pieces], dtype=np.int64).reshape(-1, 2)
    return {
        f"{prefix}v": np.concatenate([p.vertices for p in pieces]) if pieces else np.zeros((0, 3)),
        f"{prefix}f": np.concatenate([p.faces for p in pieces]) if pieces else np.zeros((0, 3), dtype=np.int64),
        f"{prefix}n": counts,
    }


def unpack_pieces(data: Mapping[str, np.ndarray], prefix: str) -> list[TriMesh]:
    """The pieces `pack_pieces` stored under ``prefix``."""
    counts = np.asarray(data[f"{prefix}n"], dtype=np.int64).reshape(-1, 2)
    v, f = np.asarray(data[f"{prefix}v"], dtype=np.float64), np.asarray(data[f"{prefix}f"], dtype=np.int64)
    vs, fs = np.cumsum(counts[:, 0])[:-1], np.cumsum(counts[:, 1])[:-1]
    return [TriMesh(pv, pf) for pv, pf in zip(np.split(v, vs), np.split(f, fs))] if len(counts) else []


def _cached_pieces(file: Path) -> _Entry | None:
    try:
        with np.load(file) as data:
            pieces = unpack_pieces(data, "p")
            return _Entry(
                pieces, str(data["method"]), float(data["mesh_volume"]), float(data["excess"]), float(data["missed"])
            )
    except Exception:  # a missing or broken cache entry is recomputed
        return None


def save_npz(file: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write a cache entry through a temporary file and a rename; a read-only cache only costs time."""
    try:
        file.parent.mkdir(parents=True, exist_ok=True)
        tmp = file.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez(tmp, **arrays)  # type: ignore[arg-type]
        os.replace(tmp, file)
    except OSError:
        pass


def _store_pieces(file: Path, entry: _Entry) -> None:
    arrays: dict[str, np.ndarray] = {
        "method": np.array(entry.method),
        "mesh_volume": np.array(entry.mesh_volume),
        "excess": np.array(entry.excess),
        "missed": np.array(entry.missed),
        **pack_pieces("p", entry.pieces),
    }
    save_npz(file, arrays)


def decompose(
    mesh: TriMesh, settings: DecompositionSettings | None = None, *, label: str = "a mesh", static: bool = False
) -> Decomposition:
    """Convex pieces of ``mesh``: itself if convex, else cached or fresh pieces.

    A convex mesh is kept as its hull (the same solid). Any other mesh is cut
    exactly along its face planes (`sim.bsp`) when that takes at most
    ``settings.exact_cells`` cells, else a static one is kept as its own
    triangles (``"surface"``, unless ``settings.static`` is "pieces"; an open
    static one at once: its inside is not defined) and any other goes to the
    approximate decomposer with every piece replaced by its
    convex hull. The result's excess and missed volume are measured (Monte
    Carlo) and cached with it.

    Args:
        mesh: A closed mesh (see `repair_components` for exports that are not).
        settings: How to decompose (default `DecompositionSettings()`).
        label: What the mesh is, for error messages (e.g. "world mesh 'maze.dae'").
        static: The mesh is a static obstacle (see the module doc).

    Raises:
        SceneError: the mesh encloses no volume, or the decomposer returned nothing.
    """
    settings = settings or DecompositionSettings()
    vol = mesh.volume
    key = _key(mesh, settings, static)
    if vol > 0 and is_convex(mesh):
        hull = convex_hull(mesh)
        return Decomposition((hull,), "convex", vol, hull.volume, False, key)
    surface = static and settings.static == "surface"
    if surface and open_edges(mesh.faces):  # an open mesh has no inside to cut: its faces are all there is
        return Decomposition((mesh,), "surface", vol, vol, False, key)
    file = (settings.cache_dir or default_cache_dir()) / f"{key}.npz"
    hit = _cached_pieces(file)
    if hit is not None:
        return _decomposition(hit, cached=True, key=key)
    cells = min(settings.exact_cells, STATIC_EXACT_CELLS) if surface else settings.exact_cells
    entry = _exact(mesh, cells) if settings.exact else None
    if entry is None and surface:
        return Decomposition((mesh,), "surface", vol, vol, False, key)
    if entry is None:
        if vol <= 0 and settings.method != "slice":  # the slicer reads a soup, not windings
            raise SceneError(f"{label} encloses no volume (open, flat, or inside out); a closed surface is needed")
        raw = _RUNNERS[settings.method](mesh, settings)
        pieces = [convex_hull(piece) for piece in raw if len(piece.vertices) >= 4]
        if not pieces:
            raise SceneError(f"{settings.method} returned no convex piece for {label} (volume {vol:g})")
        err = coverage_error(mesh, pieces)
        entry = _Entry(pieces, settings.method, vol if vol > 0 else err["volume"], err["excess"], err["missed"])
    _store_pieces(file, entry)
    return _decomposition(entry, cached=False, key=key)


def feel_cut(
    mesh: TriMesh, dec: Decomposition, settings: DecompositionSettings | None = None, *, label: str = "a mesh"
) -> Decomposition | None:
    """Coarse pieces of a moving part's ``mesh`` for the teleop proxy, when its cut ``dec`` has too many.

    A part cut exactly (``dec.method == "bsp"``) into more than
    ``settings.feel_pieces`` pieces is also decomposed by the approximate
    decomposer: those pieces cover the solid, bulging a little past it, and
    are few. They are grown to hold the exact ones (`covering`) and their
    error measured again; the grown pieces are cached like any cut, beside
    both cuts'. None when ``dec`` serves the proxy as well (an approximate cut
    is already coarse; see `sim.spec.PartSpec.feel`).
    """
    settings = settings or DecompositionSettings()
    if dec.method != "bsp" or len(dec.pieces) <= settings.feel_pieces:
        return None
    coarse = decompose(mesh, replace(settings, exact=False), label=label)
    file = (settings.cache_dir or default_cache_dir()) / f"{coarse.key}-{dec.key}-feel.npz"
    hit = _cached_pieces(file)
    if hit is not None:
        return _decomposition(hit, cached=True, key=coarse.key)
    pieces = covering(coarse.pieces, dec.pieces)
    if all(g is c for g, c in zip(pieces, coarse.pieces)):  # nothing grew
        return coarse
    err = coverage_error(mesh, pieces)  # grown, they bulge more than the decomposer measured
    entry = _Entry(list(pieces), coarse.method, coarse.mesh_volume, err["excess"], err["missed"])
    _store_pieces(file, entry)
    return _decomposition(entry, cached=False, key=coarse.key)


def covering(coarse: Sequence[TriMesh], exact: Sequence[TriMesh]) -> tuple[TriMesh, ...]:
    """The ``coarse`` pieces grown to hold the ``exact`` ones: each exact piece joins the coarse piece nearest holding it.

    An approximate cut covers the solid only as well as it reads the solid;
    near a seam or a sliver it can miss a little of what the exact cut keeps
    (alpha's sliced tube missed three exact vertices, by up to 0.85). So
    each coarse piece becomes the hull of itself and of the exact pieces it
    takes: those whose centre lies deepest inside it, or least outside. The
    union then holds every exact piece by construction: the proxy's part is
    never smaller than the part the planner checks.
    """
    planes = []
    for pc in coarse:
        n = face_cross(pc.vertices[pc.faces])
        n = n / np.linalg.norm(n, axis=1, keepdims=True)
        planes.append((n, np.einsum("ij,ij->i", n, pc.vertices[pc.faces[:, 0]])))
    centres = np.array([pc.vertices.mean(axis=0) for pc in exact]).reshape(-1, 3)
    # how far each centre lies outside each coarse piece (< 0: inside, by that depth)
    outside = np.column_stack([np.max(centres @ n.T - off, axis=1) for n, off in planes])
    owner = np.argmin(outside, axis=1)
    grown = []
    for i, pc in enumerate(coarse):
        taken = [exact[int(j)].vertices for j in np.flatnonzero(owner == i)]
        grown.append(convex_hull(TriMesh(np.vstack([pc.vertices, *taken]), pc.faces)) if taken else pc)
    return tuple(grown)


def _exact(mesh: TriMesh, max_cells: int) -> _Entry | None:
    """The exact cut of ``mesh`` (`bsp_pieces`), its error measured; None when it gives up.

    A surface open only where a tube ends (flat, convex holes) is capped first
    (`sim.slicing.capped`, as the slicer reads it): closed, each cell is
    inside or outside by exact ray parity. Left open, the cells across the
    holes were voted on, and alpha's tube got slivers reaching 21 past it.
    """
    solid = surface(mesh)
    if open_edges(solid.faces):
        shut = capped(solid)
        if not open_edges(shut.faces):
            mesh = shut
    try:
        cut = bsp_pieces(mesh, max_cells=max_cells)
    except TooManyCellsError:
        return None
    if not cut.pieces:
        return None
    err = coverage_error(mesh, cut.pieces)
    return _Entry(list(cut.pieces), "bsp", cut.volume, err["excess"], err["missed"])


def _decomposition(entry: _Entry, *, cached: bool, key: str) -> Decomposition:
    hull_vol = float(sum(piece.volume for piece in entry.pieces))
    return Decomposition(
        tuple(entry.pieces), entry.method, entry.mesh_volume, hull_vol, cached, key, entry.excess, entry.missed
    )


def coverage_error(
    mesh: TriMesh, pieces: Sequence[TriMesh], *, samples: int = 20_000, seed: int = 0
) -> dict[str, float]:
    """Monte Carlo error of a decomposition, as fractions of the mesh volume.

    Returns:
        ``{"excess": ..., "missed": ..., "volume": ...}``: the volume inside some
        piece but outside the mesh (false collisions), and inside the mesh but
        outside every piece (missed collisions); and the mesh's volume by ray
        parity [scene units^3], which a messy export's signed volume misses.
        On an open mesh (holes, cracks) the inside test is that of the slicer:
        flat convex holes capped, the majority of three rays.
    """
    rng = np.random.default_rng(seed)
    solid = surface(mesh)
    closed = not open_edges(solid.faces)
    samples = max(2000, min(samples, 40_000_000 // max(len(mesh.faces), 1)))
    lo = np.min([mesh.vertices.min(axis=0), *[pc.vertices.min(axis=0) for pc in pieces]], axis=0)
    hi = np.max([mesh.vertices.max(axis=0), *[pc.vertices.max(axis=0) for pc in pieces]], axis=0)
    pts = rng.uniform(lo, hi, size=(samples, 3))
    box = float(np.prod(hi - lo))
    if closed:  # each face once: a double-sided export's faces, counted twice, give every ray an even count
        in_mesh = parity_inside(solid, pts)
    else:
        shut = capped(solid)
        in_mesh = ParityVote(shut.vertices[shut.faces]).inside(pts)
    in_pieces = np.zeros(samples, dtype=bool)
    for pc in pieces:  # each piece tests only the points in its box that no piece holds yet
        lo_pc, hi_pc = pc.vertices.min(axis=0), pc.vertices.max(axis=0)
        near = np.flatnonzero(~in_pieces & np.all((pts >= lo_pc) & (pts <= hi_pc), axis=1))
        in_pieces[near] = convex_inside(pc, pts[near])
    vol = max(float(np.sum(in_mesh)) * box / samples, 1e-300)
    per_point = box / samples
    return {
        "excess": float(np.sum(in_pieces & ~in_mesh) * per_point / vol),
        "missed": float(np.sum(in_mesh & ~in_pieces) * per_point / vol),
        "volume": vol,
    }

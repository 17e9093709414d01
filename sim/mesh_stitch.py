"""Seams closed: rims of an export's strips that face each other a hair apart, stitched together.

SketchUp writes a bent tube (alpha's robot and world) as strips whose rims
run 0.05-0.13 apart, vertex facing vertex. That is a seam, not a hole, but
a ray slips through it, so ray parity (the slicer's inside test) reads the
tube's core as outside in places. `stitch_seams` closes such seams: each
vertex of an open edge (a rim vertex) that lies within a small fraction of
its shortest edge of another open edge, whose nearer end faces back an edge
of the vertex, is merged with that end or, between the ends, inserted into
the edge (its face is split there); a vertex on the edge itself (a
T-junction) needs no partner. Only rim vertices move and only open edges
are split, so a closed surface is left as it is, and a hole wider than the
tolerance stays open, as does a gap where a lone vertex comes near a long
edge (an obstacle a hair from a wall).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from sim.mesh import Faces, Vertices, unique_rows

#: A rim vertex is stitched to an open edge within this fraction of its own shortest edge (alpha's seams: at most 0.036).
RATIO = 0.05
#: Stitching rounds at most: a face takes one split per round, and a round may open the way for the next.
ROUNDS = 8


@dataclass(frozen=True)
class Stitch:
    """A surface with its seams stitched, and what it took.

    Attributes:
        vertices: The vertices, as given (a merged vertex stays, unused).
        faces: The faces after the stitch.
        snapped: Rim vertices merged into a facing rim vertex.
        inserted: Rim vertices inserted into a facing open edge (its face split there).
        open_before: Open edges (used by one face) before the stitch.
        open_after: Open edges after it.
    """

    vertices: Vertices
    faces: Faces
    snapped: int
    inserted: int
    open_before: int
    open_after: int


@dataclass(frozen=True)
class _Rims:
    """The open edges of a surface, each in its face's direction: ``start`` to ``end``, in face ``owner`` at ``slot``."""

    start: NDArray[np.int64]
    end: NDArray[np.int64]
    owner: NDArray[np.int64]
    slot: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.start)


def _rims(faces: Faces) -> _Rims:
    """The edges used by exactly one face (an edge shared by three is left alone)."""
    start = faces.reshape(-1)
    end = np.roll(faces, -1, axis=1).reshape(-1)
    key = np.sort(np.column_stack([start, end]), axis=1)
    _, _, inverse, counts = unique_rows(key)
    one = np.flatnonzero(counts[inverse] == 1)
    return _Rims(start[one], end[one], one // 3, one % 3)


def open_edge_count(faces: Faces) -> int:
    """How many edges are used by exactly one face."""
    return len(_rims(np.asarray(faces, dtype=np.int64))) if len(faces) else 0


def _shortest_edge(vertices: Vertices, faces: Faces) -> NDArray[np.float64]:
    """Each vertex's shortest incident edge (inf for an unused vertex)."""
    start = faces.reshape(-1)
    end = np.roll(faces, -1, axis=1).reshape(-1)
    length = np.linalg.norm(vertices[end] - vertices[start], axis=1)
    short = np.full(len(vertices), np.inf)
    np.minimum.at(short, start, length)
    np.minimum.at(short, end, length)
    return short


def _matches(
    vertices: Vertices, faces: Faces, rims: _Rims, ratio: float
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Each rim vertex's nearest open edge within its tolerance: (vertex, edge, parameter along the edge).

    The edge must not belong to a face of the vertex's own (a sliver's
    opposite edge is no seam), and, unless the vertex lies on it, the
    edge's nearer end must be matched back to an edge of the vertex: two
    rims facing each other, not a vertex near a long wall.
    """
    rim = np.unique(np.concatenate([rims.start, rims.end]))
    tol = ratio * _shortest_edge(vertices, faces)
    a, b = vertices[rims.start], vertices[rims.end]
    length = np.linalg.norm(b - a, axis=1)
    reach = length / 2.0 + float(tol[rim].max())
    near = cKDTree(vertices[rim]).query_ball_point((a + b) / 2.0, reach)
    sizes = np.fromiter((len(x) for x in near), dtype=np.int64, count=len(near))
    empty = np.zeros(0, dtype=np.int64)
    if not sizes.sum():
        return empty, empty, np.zeros(0)
    edge = np.repeat(np.arange(len(rims)), sizes)
    vert = rim[np.concatenate([np.asarray(x, dtype=np.int64) for x in near if len(x)])]
    own = np.any(faces[rims.owner[edge]] == vert[:, None], axis=1)
    edge, vert = edge[~own], vert[~own]
    ab = b[edge] - a[edge]
    t = np.einsum("ij,ij->i", vertices[vert] - a[edge], ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    foot = a[edge] + np.clip(t, 0.0, 1.0)[:, None] * ab
    dist = np.linalg.norm(vertices[vert] - foot, axis=1)
    ok = dist <= tol[vert]
    edge, vert, t, dist = edge[ok], vert[ok], t[ok], dist[ok]
    if not len(vert):
        return empty, empty, np.zeros(0)
    order = np.lexsort((edge, dist, vert))  # per vertex, the nearest edge (ties: the lower edge)
    first = order[np.r_[True, vert[order][1:] != vert[order][:-1]]]
    vert, edge, t, dist = vert[first], edge[first], t[first], dist[first]
    # a seam's rims face each other: the facing edge's nearer end is matched back to an edge of this
    # vertex. A lone vertex near a long edge (an obstacle a hair from a wall) is a gap, not a seam;
    # one on the edge itself (a T-junction of the export) needs no partner.
    back = np.full(len(vertices), -1, dtype=np.int64)
    back[vert] = edge
    near_end = back[np.where(t < 0.5, rims.start[edge], rims.end[edge])]
    mutual = (near_end >= 0) & (
        (rims.start[np.maximum(near_end, 0)] == vert) | (rims.end[np.maximum(near_end, 0)] == vert)
    )
    ok = mutual | (dist <= 1e-6 * tol[vert] / ratio)
    return vert[ok], edge[ok], t[ok]


def _merge(count: int, pairs: NDArray[np.int64]) -> NDArray[np.int64]:
    """Each vertex's representative when each pair is merged: the lowest index of its group."""
    if not len(pairs):
        return np.arange(count)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(count, count))
    _, labels = connected_components(graph, directed=False)
    low = np.full(int(labels.max()) + 1, count)
    np.minimum.at(low, labels, np.arange(count))
    return low[labels]


def _split(
    faces: Faces, rims: _Rims, edge: NDArray[np.int64], vert: NDArray[np.int64], t: NDArray[np.float64]
) -> Faces:
    """Faces with rim vertices inserted into their open edges: one edge per face, the rest wait a round.

    A face (u, w, c) whose edge u->w takes points p1..pn in order becomes the
    fan (u, p1, c), (p1, p2, c), ..., (pn, w, c): wound as it was.
    """
    chosen: dict[int, int] = {}  # face -> the edge it splits this round (the lowest)
    for k in np.unique(edge):
        chosen.setdefault(int(rims.owner[k]), int(k))
    keep = np.ones(len(faces), dtype=bool)
    new: list[NDArray[np.int64]] = []
    for face, k in chosen.items():
        on = edge == k
        s = int(rims.slot[k])
        u, w, c = faces[face, s], faces[face, (s + 1) % 3], faces[face, (s + 2) % 3]
        chain = np.concatenate([[u], vert[on][np.argsort(t[on], kind="stable")], [w]])
        new.append(np.column_stack([chain[:-1], chain[1:], np.full(len(chain) - 1, c)]))
        keep[face] = False
    return np.vstack([faces[keep], *new]) if new else faces


def distinct_faces(faces: Faces) -> Faces:
    """Each face once (the first, in either winding), in their order."""
    _, first, _, _ = unique_rows(np.sort(faces, axis=1))
    return faces[np.sort(first)]


def _clean(faces: Faces) -> Faces:
    """Faces with no repeated corner, each kept once (in either winding), in their order."""
    return distinct_faces(
        faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    )


def crowded_edges(faces: Faces) -> NDArray[np.int64]:
    """The edges used by more than two faces, as sorted (a, b) rows: where a sheet meets a wall."""
    key = np.sort(np.column_stack([faces.reshape(-1), np.roll(faces, -1, axis=1).reshape(-1)]), axis=1)
    uniq, _, _, counts = unique_rows(key)
    return np.asarray(uniq[counts > 2])


def _round(
    vertices: Vertices,
    faces: Faces,
    rims: _Rims,
    vert: NDArray[np.int64],
    edge: NDArray[np.int64],
    t: NDArray[np.float64],
    ratio: float,
) -> tuple[Faces, int, int] | None:
    """One round of merges and insertions: (faces, vertices merged, vertices inserted); None when nothing changes.

    A match whose result would give some edge a third face (a seam meeting
    a closed surface, not its facing rim) is dropped, and the round redone
    without it.
    """
    length = np.linalg.norm(vertices[rims.end[edge]] - vertices[rims.start[edge]], axis=1)
    end_tol = ratio * _shortest_edge(vertices, faces)[vert] / np.maximum(length, 1e-300)
    crowded = crowded_edges(faces)
    while len(vert):
        to_start, to_end = t <= end_tol, t >= 1.0 - end_tol
        inner = ~(to_start | to_end)
        pairs = np.concatenate(
            [
                np.column_stack([vert[to_start], rims.start[edge[to_start]]]),
                np.column_stack([vert[to_end], rims.end[edge[to_end]]]),
            ]
        )
        split = _split(faces, rims, edge[inner], vert[inner], t[inner])
        root = _merge(len(vertices), pairs)
        out = _clean(root[split])
        now, was = crowded_edges(out), np.sort(root[crowded], axis=1)
        new = now[~(now[:, None, :] == was[None, :, :]).all(axis=2).any(axis=1)] if len(was) else now
        bad = np.unique(new)
        if not len(bad):
            moved = np.unique(pairs)
            merged = int(np.sum(root[moved] != moved)) if len(moved) else 0
            return out, merged, len(split) - len(faces)  # each inserted vertex adds one face
        touched = np.isin(root[vert], bad) | np.isin(root[rims.start[edge]], bad) | np.isin(root[rims.end[edge]], bad)
        if touched.all() or not touched.any():  # nothing left, or no match to blame: the round is dropped
            break
        vert, edge, t, end_tol = vert[~touched], edge[~touched], t[~touched], end_tol[~touched]
    return None


def stitch_seams(vertices: Vertices, faces: Faces, *, ratio: float = RATIO, rounds: int = ROUNDS) -> Stitch:
    """``faces`` with each seam closed: rim vertices within ``ratio`` of their shortest edge of an open edge joined to it.

    A rim vertex whose nearest point on another open edge is within its
    tolerance of that edge's end is merged with the end (the lower index
    stays); else it is inserted into the edge. Rounds repeat until nothing
    changes, at most ``rounds``. A surface with no open edge comes back as
    it was (the same arrays).

    Args:
        vertices: (n, 3) positions.
        faces: (m, 3) vertex indices, each face once, none degenerate.
        ratio: The tolerance, as a fraction of each rim vertex's shortest incident edge.
        rounds: At most this many rounds.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    rims = _rims(faces) if len(faces) else _Rims(*(np.zeros(0, dtype=np.int64),) * 4)
    before = len(rims)
    snapped = inserted = 0
    for _ in range(rounds):
        if not len(rims):
            break
        vert, edge, t = _matches(vertices, faces, rims, ratio)
        step = _round(vertices, faces, rims, vert, edge, t, ratio)
        if step is None:
            break
        faces, merged, added = step
        snapped += merged
        inserted += added
        rims = _rims(faces) if len(faces) else _Rims(*(np.zeros(0, dtype=np.int64),) * 4)
    return Stitch(vertices, faces, snapped, inserted, before, len(rims))

"""The inside grid of a closed mesh, against shapes whose inside is known exactly."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sim.inside import INSIDE, OUTSIDE, SURFACE, InsideGrid
from sim.mesh import TriMesh, load_mesh

#: The L of ``l_part.obj`` as two boxes (low corner, high corner).
L_BOXES = (((-13.5, -2.25, -2.25), (13.5, 2.25, 2.25)), ((9.0, -2.25, -2.25), (13.5, 10.75, 2.25)))


def _in_boxes(points: np.ndarray, boxes: tuple) -> np.ndarray:
    return np.any([np.all((points > lo) & (points < hi), axis=1) for lo, hi in boxes], axis=0)


def _cube(half: float, inward: bool = False) -> TriMesh:
    v = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)])
    f = np.array(
        [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
         [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    )  # fmt: skip
    return TriMesh(v, f[:, ::-1].copy() if inward else f)


@pytest.mark.parametrize("cells", [500, 200_000])
def test_the_grid_holds_the_points_inside_the_ls_two_boxes(cells: int) -> None:
    m = load_mesh(Path(__file__).resolve().parent.parent / "scenes" / "l_part.obj")
    grid = InsideGrid.build(m, max_cells=cells)
    rng = np.random.default_rng(0)
    pts = rng.uniform((-15.0, -4.0, -4.0), (15.0, 12.0, 4.0), (6000, 3))
    on_face = pts.copy()
    on_face[:, 2] = rng.choice([-2.25, 2.25], len(pts)) + rng.normal(0.0, 0.01, len(pts))  # near the caps
    pts = np.vstack([pts, on_face])
    truth = _in_boxes(pts, L_BOXES)
    off = np.abs(np.abs(pts[:, 2]) - 2.25) > 1e-9
    assert np.array_equal(grid.holds(pts)[off], truth[off])
    assert truth.sum() > 1000 and (~truth).sum() > 1000
    # a coarse grid sends more points to the exact test, a fine one answers most from its cells
    assert set(np.unique(grid.state)) == ({SURFACE, OUTSIDE} if cells == 500 else {SURFACE, INSIDE, OUTSIDE})


def test_a_hollow_cubes_cavity_is_outside_and_its_shell_inside() -> None:
    outer, inner = _cube(1.0), _cube(0.8, inward=True)
    shell = TriMesh(np.vstack([outer.vertices, inner.vertices]), np.vstack([outer.faces, inner.faces + 8]))
    grid = InsideGrid.build(shell, max_cells=100_000)
    rng = np.random.default_rng(1)
    pts = rng.uniform(-1.2, 1.2, (20000, 3))
    a = np.abs(pts).max(axis=1)
    truth = (a < 1.0) & (a > 0.8)
    assert np.array_equal(grid.holds(pts), truth)
    # the cavity is a region of cells of its own, found outside by its parity
    assert grid.holds(np.zeros((1, 3)))[0] == np.False_
    assert not grid.holds(np.array([[5.0, 0.0, 0.0]]))[0]


@pytest.mark.parametrize("cells", [500, 20_000, 200_000])
def test_the_grid_is_as_fine_as_its_cell_budget_allows_with_a_cell_of_margin_all_round(cells: int) -> None:
    m = load_mesh(Path(__file__).resolve().parent.parent / "scenes" / "l_part.obj")
    grid = InsideGrid.build(m, max_cells=cells)
    lo, hi = np.array([-13.5, -2.25, -2.25]), np.array([13.5, 10.75, 2.25])  # the L's box
    # the budget kept, and within the 5 % steps by which the cell grows (1.05^3 in volume, and a cell's rounding)
    assert math.prod(grid.shape) <= cells
    assert math.prod(grid.shape) > cells / 1.5
    assert np.all(grid.low <= lo - grid.size) and np.all(grid.low > lo - 2 * grid.size)
    top = grid.low + np.asarray(grid.shape) * grid.size
    assert np.all(top >= hi + grid.size) and np.all(top < hi + 3 * grid.size)


def test_a_mesh_of_large_and_tiny_triangles_has_every_triangle_sampled() -> None:
    # a cube of half 1 (triangles 2.8 long, many cells) and one of half 0.02 at (3, 3, 3) (under a cell) in
    # one mesh: each triangle needs its own number of samples
    big, tiny = _cube(1.0), _cube(0.02)
    both = TriMesh(np.vstack([big.vertices, tiny.vertices + 3.0]), np.vstack([big.faces, tiny.faces + 8]))
    grid = InsideGrid.build(both, max_cells=100_000)
    assert grid.size > 0.05  # the tiny cube's edges (0.04, 0.057 across) are each within one cell
    rng = np.random.default_rng(2)
    pts = np.vstack([rng.uniform(-1.5, 3.5, (20000, 3)), rng.uniform(2.97, 3.03, (3000, 3))])
    truth = (np.abs(pts).max(axis=1) < 1.0) | (np.abs(pts - 3.0).max(axis=1) < 0.02)
    got = grid.holds(pts)
    assert got.dtype == np.bool_ and np.array_equal(got, truth)
    assert truth[:20000].sum() > 1000 and truth[20000:].sum() > 500
    # most of the big cube's inside is answered from its cells: its faces are marked all over
    assert (grid.state == INSIDE).sum() > 0.5 * (2.0 / grid.size) ** 3


def test_a_cached_grid_is_read_back_and_holds_the_same_points(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    m = load_mesh(Path(__file__).resolve().parent.parent / "scenes" / "l_part.obj")
    built = InsideGrid.cached(m, max_cells=50_000, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("inside-*.npz"))) == 1

    def no_build(*args: object, **kwargs: object) -> None:
        raise AssertionError("a cached grid is not built again")

    monkeypatch.setattr(InsideGrid, "build", no_build)
    read = InsideGrid.cached(m, max_cells=50_000, cache_dir=tmp_path)
    rng = np.random.default_rng(2)
    pts = rng.uniform((-15.0, -4.0, -4.0), (15.0, 12.0, 4.0), (8000, 3))
    truth = _in_boxes(pts, L_BOXES)
    assert np.array_equal(read.holds(pts), truth) and np.array_equal(built.holds(pts), truth)
    assert read.box == built.box and read.shape == built.shape
    # other triangles are another entry: the L moved by 1 is not answered from the L's grid
    moved = TriMesh(m.vertices + 1.0, m.faces)
    with pytest.raises(AssertionError, match="not built again"):
        InsideGrid.cached(moved, max_cells=50_000, cache_dir=tmp_path)

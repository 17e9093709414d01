"""What the teleop window shows, read back from its pixels (SDL dummy driver): goal, ghost, cut views, failure text."""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from haptics import Frame, KeyboardDevice, OverlayContact, PlanOverlay, TopView, run_session
from haptics._pygame import pygame
from haptics.colors import GHOST, GHOST_RIM, GOAL_COLOR, GOAL_FILL, rgb
from haptics.layout import depth_text, overlaps, place_labels, wrap_pixels
from haptics.panes import Pane
from haptics.proxy import ProxyState
from sim import World, load_scene
from sim.spec import SceneSpec


def _frame(q: tuple[float, ...], commanded: tuple[float, ...] | None = None) -> Frame:
    qa = np.asarray(q, dtype=np.float64)
    state = ProxyState(
        qa, np.asarray(commanded if commanded is not None else q, dtype=np.float64), 0.0, (0.0, 0.0, 0.0),
        None, None, False, False,
    )  # fmt: skip
    return Frame(state, 1.0, 250.0, False, 0, "help", None, 0.0, 0.0, 0.0)


def _pixel(view: TopView, x: float, y: float) -> tuple[int, int, int]:
    c = view.surface.get_at((int(round(x)), int(round(y))))
    return (c.r, c.g, c.b)


def _at(pane: Pane, point: tuple[float, float, float]) -> tuple[float, float]:
    # the pane's map written out: u rightward from ``low``, v downward from ``high``
    u, v = point[pane.axes[0]], point[pane.axes[1]]
    return (pane.origin[0] + (u - pane.low) * pane.scale, pane.origin[1] + (pane.high - v) * pane.scale)


@pytest.fixture
def view2d() -> Iterator[TopView]:
    view = TopView(load_scene("lhole", {"radius": 5.0}), headless=True)
    try:
        yield view
    finally:
        view.close()


@pytest.fixture
def view3d() -> Iterator[TopView]:
    view = TopView(load_scene("lhole3d", {"radius": 5.0}), headless=True)
    try:
        yield view
    finally:
        view.close()


def _identity(scene: SceneSpec, x: float, y: float = 0.0, z: float = 0.0) -> tuple[float, ...]:
    return (x, y, 0.0) if scene.space == "se2" else (x, y, z, 0.0, 0.0, 0.0, 1.0)


@pytest.mark.parametrize("fixture", ["view2d", "view3d"])
def test_the_goal_is_drawn_where_the_goal_is_in_the_goal_colour(fixture: str, request: pytest.FixtureRequest) -> None:
    view: TopView = request.getfixturevalue(fixture)
    scene = view.scene
    view.draw(_frame(scene.start))
    goal = (scene.goal[0], scene.goal[1], 0.0 if scene.space == "se2" else scene.goal[2])
    start = (scene.start[0], scene.start[1], 0.0 if scene.space == "se2" else scene.start[2])
    for pane in view.panes[:2]:  # the side view sees goal and start in one place
        assert _pixel(view, *_at(pane, goal)) == GOAL_FILL, pane.label
        assert _pixel(view, *_at(pane, start)) != GOAL_FILL, pane.label  # the part is there, not the goal
        # the goal's outline: its long arm ends 13.5 beyond the goal along x
        edge = _at(pane, (goal[0] - 13.5, goal[1], goal[2]))
        colours = {_pixel(view, edge[0] + dx, edge[1]) for dx in (-1, 0, 1)}
        assert GOAL_COLOR in colours, pane.label
    if view.perspective is not None:
        x, y, w, h = view.perspective.clip
        rgb_ = pygame.surfarray.array3d(view.surface)[x : x + w, y : y + h]
        assert int(np.sum(np.all(rgb_ == np.asarray(GOAL_COLOR), axis=2))) > 50  # the goal outlined in 3D too


def test_the_ghost_outline_stays_legible_over_the_part(view2d: TopView) -> None:
    scene = view2d.scene
    q = _identity(scene, -25.0)
    # the ghost 2 units ahead: its left edge (x = -36.5) crosses the part's long arm
    view2d.draw(_frame(q, _identity(scene, -23.0)))
    pane = view2d.panes[0]
    x0, y = _at(pane, (-36.5, 0.0, 0.0))
    row = [_pixel(view2d, x0 + dx, y) for dx in range(-8, 9)]
    ghost = [i for i, c in enumerate(row) if c == GHOST]
    assert len(ghost) >= 2, row  # a line, not a hairline
    rim = [i for i, c in enumerate(row) if c == GHOST_RIM]
    assert rim and min(rim) < min(ghost) and max(rim) > max(ghost), row  # a light rim on both sides, over orange
    part = rgb(scene.part.color)
    assert row[0] == part and row[-1] == part  # and the part around it keeps its own colour


def test_every_3d_view_shows_the_hole_in_the_plate(view3d: TopView) -> None:
    scene = view3d.scene
    plate = rgb(scene.obstacles[0].color)
    view3d.draw(_frame(scene.start))  # the part at the hole's height and side offset, before the plate
    top, front, side = view3d.panes
    # the hole's centre, away from where the part shows in each view (the side view sees the part on it)
    for pane, hole in ((top, (0.0, 0.0, 0.0)), (front, (0.0, 0.0, 0.0)), (side, (0.0, -3.5, 3.5))):
        assert _pixel(view3d, *_at(pane, hole)) != plate, pane.label
        solid = _at(pane, (0.0, -15.0, -15.0))  # the plate well away from the hole is drawn in its colour
        assert _pixel(view3d, *solid) == plate or pane is side, pane.label
    # the side view, not cut (the part is before the plate), shows the plate's silhouette around the hole
    ring = _pixel(view3d, *_at(side, (0.0, -15.0, -15.0)))
    assert ring != _pixel(view3d, *_at(side, (0.0, -3.5, 3.5)))
    # and cut at the part's height: with the part above the hole the top view's plate is solid there
    view3d.draw(_frame(_identity(scene, -25.0, 0.0, 15.0)))
    assert _pixel(view3d, *_at(top, (0.0, 0.0, 0.0))) == plate


def test_the_3d_view_paints_the_part_and_follows_it(view3d: TopView) -> None:
    scene = view3d.scene
    assert view3d.perspective is not None
    x, y, w, h = view3d.perspective.clip

    def part_columns() -> np.ndarray:
        rgb_ = pygame.surfarray.array3d(view3d.surface)[x : x + w, y : y + h].astype(int)
        orange = (rgb_[..., 0] > rgb_[..., 2] + 60) & (rgb_[..., 0] > 120)  # the part's shaded faces
        return np.nonzero(orange.any(axis=1))[0]

    view3d.draw(_frame(_identity(scene, -25.0)))
    before = part_columns()
    view3d.draw(_frame(_identity(scene, 25.0)))
    after = part_columns()
    assert len(before) > 20 and len(after) > 20
    assert after.mean() > before.mean() + 20  # +x is drawn to the right in the 3D view


def _contacts() -> tuple[OverlayContact, ...]:
    # six contacts around one corner of the hole: their labels cannot all sit at their points
    pts = [(-3.5, 5.0), (-3.4, 5.1), (-3.5, 4.8), (3.5, 5.0), (3.4, 5.2), (-3.5, -5.0)]
    depths = [1.234, -15.474, 0.04, 2.5, -0.3, 0.9]
    return tuple(
        OverlayContact(name, (x, y, 0.0), (-1.0, 0.0, 0.0), d, side)
        for (x, y), d, name, side in zip(
            pts, depths, ["wall_top", "wall_top", "wall_top", "wall_top", "wall_top", "wall_bottom"], "ababab"
        )
    )


def _overlay(scene: SceneSpec, deficit: tuple[str, ...] = ()) -> PlanOverlay:
    a = _identity(scene, -8.0, 2.0)
    b = _identity(scene, -4.0, 3.0)
    contacts = tuple(
        OverlayContact(c.obstacle, c.point if scene.space == "se3" else c.point, c.normal, c.depth, c.side)
        for c in _contacts()
    )
    suggestion = (
        "Segment 4 is blocked by wall_bottom and wall_top: your path went up to 3.81 deep there. Widen the opening "
        "between wall_bottom and wall_top or make the part smaller there (by up to 3.81), or re-record from seed 4 "
        "through another way."
    )
    return PlanOverlay((a, b), contacts, suggestion, (scene.start, a), a, 4, deficit)


@pytest.mark.parametrize("fixture", ["view2d", "view3d"])
def test_failure_labels_read_cleanly_and_never_overlap(fixture: str, request: pytest.FixtureRequest) -> None:
    view: TopView = request.getfixturevalue(fixture)
    deficit = ("clearance deficit: 0.4 per side (the part 0.8 thinner)", "or the opening 1.1 wider")
    view.draw_failure(_overlay(view.scene, deficit=deficit), ["Space / A / Return: re-record   Esc: quit"])
    layout = view.failure_layout
    assert layout is not None
    assert len(layout.labels) == len(_contacts()) * len(view.panes)
    placed = [b.rect for b in layout.labels if b.rect is not None]
    assert len(placed) >= len(layout.labels) // 2
    taken = [*placed, layout.panel, *layout.titles]
    for i, a in enumerate(placed):
        assert not any(overlaps(a, b) for b in taken[i + 1 :]), (a, taken)
    for b in layout.labels:
        assert re.fullmatch(r"wall_(top|bottom): \d+(\.\d+)? (deep|away)", b.text), b.text
    texts = {b.text for b in layout.labels}
    assert {"wall_top: 1.2 deep", "wall_top: 15 away", "wall_top: 0.040 deep", "wall_bottom: 0.90 deep"} <= texts
    # the suggestion wrapped inside the panel, every word kept, then the deficit and the keys
    pad = 8
    assert all(view.font.size(line)[0] <= layout.panel[2] - 2 * pad for line in layout.lines)
    said = " ".join(layout.lines)
    assert " ".join(_overlay(view.scene).suggestion.split()) in said
    assert "0.4 per side" in said and "1.1 wider" in said and "Esc: quit" in said
    # a label that found no free spot is listed in the panel, numbered
    unplaced = [b.text for b in layout.labels if b.rect is None]
    assert all(f"{i + 1}. {t}" in layout.lines for i, t in enumerate(unplaced))
    # the label boxes are drawn: white with purple text inside each
    for rect in placed:
        x, y, w, h = rect
        region = pygame.surfarray.array3d(view.surface)[x + 2 : x + w - 2, y + 2 : y + h - 2]
        assert np.any(np.all(region == (255, 255, 255), axis=2))
        assert np.any(region[..., 2].astype(int) - region[..., 1] > 60)  # purple text


def test_the_failure_panel_has_no_deficit_line_without_one(view2d: TopView) -> None:
    view2d.draw_failure(_overlay(view2d.scene), [])
    assert view2d.failure_layout is not None
    assert not any("deficit" in line for line in view2d.failure_layout.lines)


def test_the_header_keeps_the_saved_takes_samples(lhole5: World, tmp_path: Path) -> None:
    frames: list[tuple[Frame, str]] = []

    def key(k: int) -> pygame.event.Event:
        return pygame.event.Event(pygame.KEYDOWN, key=k, mod=0, unicode="", scancode=0)

    def hook(frame: Frame, view: TopView) -> None:
        n = len(frames)
        if n in (2, 40):
            pygame.event.post(key(pygame.K_SPACE))  # start, then stop, a take
        frames.append((frame, view.header(frame)))

    run_session(
        lhole5, KeyboardDevice("se2"), max_penetration=1.0, out=tmp_path / "k.jsonl", max_seconds=1.0, on_frame=hook
    )
    recorded = [f.samples for f, _ in frames if f.recording]
    saved = [(f, text) for f, text in frames if not f.recording and f.takes]
    assert recorded and saved
    f, text = saved[-1]
    assert f.samples == recorded[-1] + 1 or f.samples == recorded[-1]  # the closing sample may be written
    lines = (tmp_path / "k.jsonl").read_text().splitlines()
    assert f.samples == len(lines) - 1  # the file holds them: header + samples
    assert f"take 1 saved: {f.samples} samples" in text


def test_labels_are_placed_apart_even_on_one_point() -> None:
    rects = place_labels([(200.0, 200.0)] * 9, [(90, 20)] * 9, (0, 0, 500, 400), avoid=[(0, 0, 200, 100)])
    got = [r for r in rects if r is not None]
    assert len(got) == 9
    for i, a in enumerate(got):
        assert not any(overlaps(a, b) for b in got[i + 1 :])
        assert not overlaps(a, (0, 0, 200, 100)) and not overlaps(a, (194, 194, 12, 12))
        assert a[0] >= 0 and a[1] >= 0 and a[0] + a[2] <= 500 and a[1] + a[3] <= 400


def test_wrapping_keeps_every_word_within_the_width() -> None:
    text = "the part must be 0.8 thinner (0.4 per side), or the opening between wall_top and wall_bottom 0.8 wider"
    lines = wrap_pixels(text, 120, lambda s: 7 * len(s))
    assert " ".join(lines) == text
    assert all(7 * len(line) <= 120 for line in lines) and len(lines) > 3


def test_depths_read_as_unsigned_lengths() -> None:
    assert depth_text("wall", 1.234) == "wall: 1.2 deep"
    assert depth_text("wall", -15.474) == "wall: 15 away"
    assert depth_text("wall", -0.5083) == "wall: 0.51 away"


def test_the_overlay_carries_the_deficit_lines_when_the_failure_has_them() -> None:
    from passage.replan import Prefix, overlay_of
    from planner.report import Failure

    base = Failure(3, ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)), {"config": 1.0, "workspace": 1.0}, (), "s")
    prefix = Prefix.at((-25.0, 0.0, 0.0))
    assert overlay_of(base, prefix).deficit == ()
    got = overlay_of(replace(base, clearance_deficit=0.35, opening_deficit=0.9), prefix)
    assert any("0.35 per side" in line for line in got.deficit) and any("0.9 wider" in line for line in got.deficit)


def test_the_views_hull_is_qhulls_hull_counter_clockwise() -> None:
    """The monotone chain drawn every frame, against Qhull: the same corners, in counter-clockwise order.

    Points on an edge are left out (exactly collinear ones, in the last case).
    """
    from scipy.spatial import ConvexHull

    from haptics.panes import convex_hull

    rng = np.random.default_rng(3)
    for n in (3, 5, 12, 40):
        for _ in range(50):
            pts = rng.normal(size=(n, 2))
            pts = np.vstack([pts, pts[: n // 2]])  # with repeats
            got = convex_hull(pts)
            want = pts[ConvexHull(pts).vertices]
            assert sorted(map(tuple, got.tolist())) == sorted(map(tuple, want.tolist()))
            e1, e2 = np.roll(got, -1, axis=0) - got, np.roll(got, -2, axis=0) - np.roll(got, -1, axis=0)
            turn = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
            assert (turn > 0).all()
    assert convex_hull(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [1.0, 1.0]])).tolist() == [
        [0.0, 0.0],
        [2.0, 0.0],
        [2.0, 2.0],
        [0.0, 2.0],
    ]
    with pytest.raises(ValueError, match=r"N x 2 points, got shape \(4, 3\)"):
        convex_hull(np.zeros((4, 3)))  # a view's points, not world points


def test_a_concave_mesh_obstacle_is_drawn_as_its_triangles_not_its_hull() -> None:
    from sim import BoxShape, MeshShape, ObstacleSpec, PartSpec
    from sim.mesh import load_mesh

    l_mesh = load_mesh(Path(__file__).resolve().parent.parent / "scenes" / "l_part.obj")  # long arm along x
    scene = SceneSpec(
        name="l-obstacle", params={}, space="se3",
        bounds_low=(-20.0, -20.0, -20.0), bounds_high=(20.0, 20.0, 20.0),
        start=(-17.0, -15.0, 0.0, 0.0, 0.0, 0.0, 1.0), goal=(-15.0, -15.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        part=PartSpec("cube", (BoxShape((0.5, 0.5, 0.5)),)),
        obstacles=(ObstacleSpec("l", (MeshShape.from_arrays("l_part.obj", l_mesh.vertices, l_mesh.faces),)),),
    )  # fmt: skip
    view = TopView(scene, headless=True)
    try:
        view.draw(_frame(scene.start))
        colour = rgb(scene.obstacles[0].color)
        top = view.panes[0]
        # the arms in the obstacle's colour, the notch between them (inside the L's hull) not
        assert _pixel(view, *_at(top, (0.0, 0.0, 0.0))) == colour
        assert _pixel(view, *_at(top, (11.25, 8.0, 0.0))) == colour
        assert _pixel(view, *_at(top, (2.0, 7.0, 0.0))) != colour
        # the 3D view shades its faces: more than one tone of grey where the L is
        assert view.perspective is not None
        x, y, w, h = view.perspective.clip
        px = pygame.surfarray.array3d(view.surface)[x : x + w, y + 24 : y + h].reshape(-1, 3).astype(int)
        greys = {tuple(c) for c in px if abs(c[0] - c[1]) < 12 and abs(c[1] - c[2]) < 20 and c[0] < 200}
        assert len(greys) >= 3
    finally:
        view.close()

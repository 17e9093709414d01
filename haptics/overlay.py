"""What a failed plan leaves on screen: the plain-value overlay, and the failure screen drawn over a `TopView`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from haptics._pygame import pygame
from haptics.colors import BACKGROUND, GRID, INTERFERENCE_COLOR, NEAREST_COLOR, PATH_COLOR, TEXT
from haptics.layout import depth_text, inside, nearest_point, place_labels, wrap_pixels
from haptics.panes import Pane

if TYPE_CHECKING:
    from haptics.window import TopView

#: Pixel length of an interference normal arrow.
NORMAL_PX = 36.0


@dataclass(frozen=True)
class OverlayContact:
    """One interference contact of a failed plan, as the window draws it.

    Attributes:
        obstacle: Obstacle name.
        point: Contact point, world frame [scene units].
        normal: Direction the part would have to move to get out, world frame.
        depth: How deep the part is in (negative: how far apart) [scene units].
        side: "a" (start side of the nearest pair), "b" (goal side), or
            "user" (where the user's take was blocked).
    """

    obstacle: str
    point: tuple[float, ...]
    normal: tuple[float, ...]
    depth: float
    side: str


@dataclass(frozen=True)
class LabelBox:
    """A contact label of the failure screen, as laid out.

    Attributes:
        text: What it says ("wall_top: 1.2 deep").
        point: The contact's pixel [px].
        rect: Where the label is (x, y, w, h) [px], or None: listed in the text panel instead.
    """

    text: str
    point: tuple[float, float]
    rect: tuple[int, int, int, int] | None


@dataclass(frozen=True)
class FailureLayout:
    """Where the failure screen put its text (tests read it).

    Attributes:
        panel: The text panel's rectangle [px].
        lines: The panel's lines, top to bottom.
        labels: The contact labels, per view.
        titles: The views' title rectangles (labels stay off them) [px].
    """

    panel: tuple[int, int, int, int]
    lines: tuple[str, ...]
    labels: tuple[LabelBox, ...]
    titles: tuple[tuple[int, int, int, int], ...]


@dataclass(frozen=True)
class PlanOverlay:
    """What a failed plan leaves on screen (the paper's Fig. 2 re-planning step).

    Plain values only: `haptics` never imports `planner`; the application
    layer converts the planner's failure record into this.

    Attributes:
        nearest_pair: The closest configurations of the two trees (start side, goal side).
        contacts: The interference at both configurations of the pair.
        suggestion: The designer's advice, in plain words.
        prefix: The path connected so far, from the scene's start to ``seed``.
        seed: The last good seed: where a re-recorded take starts.
        segment: Index of the segment that failed.
        deficit: Lines on how much room is missing there (the part thinner,
            the opening wider), empty when not known.
    """

    nearest_pair: tuple[tuple[float, ...], tuple[float, ...]]
    contacts: tuple[OverlayContact, ...]
    suggestion: str
    prefix: tuple[tuple[float, ...], ...]
    seed: tuple[float, ...]
    segment: int
    deficit: tuple[str, ...] = ()


def _draw_contacts(view: TopView, overlay: PlanOverlay) -> list[tuple[Pane, OverlayContact, tuple[float, float]]]:
    """The interference contact points and their normals; returns each one's pixel per view."""
    surf = view.surface
    seen: list[tuple[Pane, OverlayContact, tuple[float, float]]] = []
    for pane in view.panes:
        view.clip(pane)
        for c in overlay.contacts:
            (px, py) = pane.to_screen(np.array([c.point]))[0]
            n = pane.direction(c.normal)
            norm = float(np.linalg.norm(n))
            pygame.draw.circle(surf, INTERFERENCE_COLOR, (px, py), 5)
            if norm > 1e-9:
                d = n / norm
                tip = (px + d[0] * NORMAL_PX, py + d[1] * NORMAL_PX)
                pygame.draw.line(surf, INTERFERENCE_COLOR, (px, py), tip, width=2)
                pygame.draw.circle(surf, INTERFERENCE_COLOR, tip, 3)
            seen.append((pane, c, (px, py)))
    view.unclip()
    return seen


def draw_overlay(view: TopView, overlay: PlanOverlay) -> list[tuple[Pane, OverlayContact, tuple[float, float]]]:
    """The connected prefix, the last good seed, the nearest pair (red outlines) and the interference."""
    for pane in view.panes:
        view.clip(pane)
        view.draw_polyline(pane, overlay.prefix, PATH_COLOR)
    view.unclip()
    for q in overlay.nearest_pair:
        view.draw_parts(q, NEAREST_COLOR, width=3)
    # the seed over the pair: often the pair's start side is the seed itself, and it is where to go
    view.draw_parts(overlay.seed, PATH_COLOR, width=2)
    return _draw_contacts(view, overlay)


def _panel_rect(view: TopView, overlay: PlanOverlay, height: int) -> tuple[int, int, int, int]:
    """Where the failure text goes: the se3 grid's fourth cell, else the corner hiding the fewest key points."""
    if view.perspective is not None:
        return view.perspective.clip
    ax, ay, aw, ah = view.area()
    w = min(470, aw - 20)
    h = min(height, ah - 8)
    pane = view.panes[0]
    keys = [c.point for c in overlay.contacts] + [overlay.seed[:3]] + [q[:3] for q in overlay.nearest_pair]
    pts = pane.to_screen(np.array([(k[0], k[1], 0.0) for k in keys]))
    for q in overlay.nearest_pair:
        pts += [p for poly in view.part_polygons(q, pane) for p in poly]
    corners = [
        (ax + 10, ay + 4),
        (ax + aw - w - 10, ay + 4),
        (ax + 10, ay + ah - h - 4),
        (ax + aw - w - 10, ay + ah - h - 4),
    ]

    def hidden(corner: tuple[int, int]) -> int:
        return sum(
            corner[0] - 20 <= x <= corner[0] + w + 20 and corner[1] - 20 <= y <= corner[1] + h + 20 for x, y in pts
        )

    drawn = pygame.surfarray.array3d(view.surface)
    bg = np.asarray(BACKGROUND)

    def covered(corner: tuple[int, int]) -> int:
        region = drawn[max(0, corner[0]) : corner[0] + w, max(0, corner[1]) : corner[1] + h]
        return int(np.sum(np.any(region != bg, axis=2)))

    # fewest key points hidden, then the least drawn (obstacles, paths); ties: the first (top left)
    best = min(corners, key=lambda c: (hidden(c), covered(c)))
    return (best[0], best[1], w, h)


def draw_failure(view: TopView, overlay: PlanOverlay, lines: list[str]) -> None:
    """The failed plan over the scene; the title, suggestion, clearance deficit and ``lines`` in a panel.

    Each contact gets an "obstacle: 1.2 deep" (or "... 3.4 away") label
    beside its point, none overlapping another, a view's title or the
    panel; one that finds no free spot is listed in the panel instead.
    """
    view.draw_scene(overlay.nearest_pair[0])
    seen = draw_overlay(view, overlay)
    title = f"No path: segment {overlay.segment} could not be connected (nearest pair in red)"
    body = [overlay.suggestion, *overlay.deficit]
    pad = 8
    width = 470 - 2 * pad if view.perspective is None else view.perspective.clip[2] - 2 * pad
    wrapped: list[tuple[str, tuple[int, int, int]]] = []
    for i, text in enumerate([title, *body, *lines]):
        color = NEAREST_COLOR if i == 0 else TEXT
        if i == len(body) + 1:
            wrapped.append(("", TEXT))  # a gap before the keys
        wrapped += [(line, color) for line in wrap_pixels(text, width, view.text_width)]
    # the labels first, to know which ones the panel must list
    panel = _panel_rect(view, overlay, 2 * pad + 18 * (len(wrapped) + 2))
    titles = tuple(view.title_rect(p) for p in view.panes if p.label and p.clip is not None)
    boxes: list[LabelBox] = []
    for pane in view.panes:
        mine = [(c, pt) for p, c, pt in seen if p is pane]
        texts = [depth_text(c.obstacle, c.depth) for c, _ in mine]
        sizes = [(view.text_width(t) + 8, 20) for t in texts]
        bounds = pane.clip or view.area()
        visible = [inside((int(pt[0]), int(pt[1]), 1, 1), bounds) for _, pt in mine]
        prefer = [tuple(pane.direction(c.normal)) for c, _ in mine]
        rects = place_labels(
            [pt for _, pt in mine],
            sizes,
            bounds,
            avoid=(panel, *titles),
            prefer=prefer,  # type: ignore[arg-type]
        )
        for text, (_, pt), rect, shown in zip(texts, mine, rects, visible):
            if shown:
                boxes.append(LabelBox(text, pt, rect))
    unplaced = [b for b in boxes if b.rect is None]
    listed = [f"{i + 1}. {b.text}" for i, b in enumerate(unplaced)]
    wrapped += [(line, INTERFERENCE_COLOR) for line in listed]
    panel = (
        (panel[0], panel[1], panel[2], min(panel[3], 2 * pad + 18 * len(wrapped)))
        if view.perspective is None
        else panel
    )
    _draw_labels(view, boxes, unplaced)
    x, y, w, h = panel
    pygame.draw.rect(view.surface, BACKGROUND, panel)
    pygame.draw.rect(view.surface, GRID, panel, width=1)
    shown_lines: list[str] = []
    for i, (line, color) in enumerate(wrapped):
        if y + pad + 18 * (i + 1) > y + h:
            break
        view.surface.blit(view.text(line, color), (x + pad, y + pad + 18 * i))
        shown_lines.append(line)
    view.failure_layout = FailureLayout(panel, tuple(shown_lines), tuple(boxes), titles)
    pygame.display.flip()


def _draw_labels(view: TopView, boxes: list[LabelBox], unplaced: list[LabelBox]) -> None:
    """Each placed label on a light box with a leader line to its point; a number at each unplaced one."""
    surf = view.surface
    for b in boxes:
        if b.rect is None:
            continue
        end = nearest_point(b.rect, b.point)
        if math.dist(end, b.point) > 8:
            pygame.draw.line(surf, INTERFERENCE_COLOR, b.point, end, width=1)
        pygame.draw.rect(surf, (255, 255, 255), b.rect)
        pygame.draw.rect(surf, INTERFERENCE_COLOR, b.rect, width=1)
        surf.blit(view.text(b.text, INTERFERENCE_COLOR), (b.rect[0] + 4, b.rect[1] + 4))
    for i, b in enumerate(unplaced):
        surf.blit(view.text(str(i + 1), INTERFERENCE_COLOR), (b.point[0] + 6, b.point[1] - 18))

"""The pygame window: a top view of an se2 session; top, front and side orthographic views of an se3 one.

`TopView` owns the window and the scene's drawing; its views (`haptics.panes`, `haptics.perspective`),
colours (`haptics.colors`), heads-up display (`haptics.hud`) and failure screen (`haptics.overlay`)
live in their own modules.
"""

from __future__ import annotations

import math
import os

import numpy as np

from haptics._pygame import pygame, use_dummy_video
from haptics.colors import (
    BACKGROUND,
    GHOST,
    GHOST_ALPHA,
    GHOST_RIM,
    GOAL_COLOR,
    GOAL_FILL,
    GRID,
    PATH_COLOR,
    RECORDING,
    SILHOUETTE_MIX,
    STATUS,
    TEXT,
    mix,
    rgb,
)
from haptics.hud import Frame, draw_force, draw_gauge, draw_mode, header
from haptics.overlay import FailureLayout, PlanOverlay, draw_failure, draw_overlay
from haptics.panes import PANE_GAP, SE3_PANES, Pane, convex_hull, section
from haptics.perspective import Axonometric, Face, mesh_faces, shape_faces
from sim.errors import DeviceError
from sim.shapes import concave_mesh
from sim.space import ConfigLike, config_to_pose, quaternions_to_matrices, transform_points
from sim.spec import BoxShape, SceneSpec


class TopView:
    """A pygame window showing the scene: from above (+z toward the viewer) for se2; for se3 three
    orthographic views in a 2 x 2 grid, top (x-y), front (x-z) and side (y-z), and a 3D view with
    the sticks' axis mode in the fourth cell.

    In the se3 views an obstacle is drawn cut through the part's position (a plate with a hole shows
    the hole in every view, whatever lies above or behind it), over its whole silhouette in a pale
    tint. The goal is a teal placement under everything; the commanded ghost a see-through blue
    fill (under the part) and a blue outline on a light rim (over it).

    Args:
        scene: The scene to show.
        size: Window size [px].
        headless: Use SDL's dummy video driver (nothing on screen, same drawing).

    Raises:
        DeviceError: no display could be opened (use ``--headless``).
    """

    def __init__(self, scene: SceneSpec, *, size: tuple[int, int] = (960, 640), headless: bool = False) -> None:
        if headless:
            use_dummy_video()
        try:
            pygame.display.init()
            pygame.font.init()
            self.surface = pygame.display.set_mode(size)
        except pygame.error as e:
            raise DeviceError(
                f"cannot open a window ({e}; SDL_VIDEODRIVER={os.environ.get('SDL_VIDEODRIVER', 'unset')}); "
                "use --headless"
            ) from None
        driver = pygame.display.get_driver()
        chosen = os.environ.get("SDL_VIDEODRIVER", "")
        if not headless and driver in ("offscreen", "dummy") and chosen != driver:
            pygame.display.quit()
            raise DeviceError(f"no display to open a window on (SDL fell back to its {driver} driver); use --headless")
        pygame.display.set_caption(f"Passage teleop: {scene.name}")
        scene = scene.for_feel()  # the part as the proxy moves it
        self.scene = scene
        self.size = size
        self.font = pygame.font.Font(None, 20)
        self._text_cache: dict[tuple[str, tuple[int, int, int]], pygame.Surface] = {}
        self._panel = 110  # px kept on the right for the gauge
        self._top, self._bottom = 28, 40
        #: The orthographic views; one (the whole area, unclipped) for se2.
        self.panes: tuple[Pane, ...] = self._se3_panes() if scene.space == "se3" else (self._se2_pane(),)
        #: The se3 3D view in the grid's fourth cell, or None.
        self.perspective: Axonometric | None = None
        #: Where the se3 axis mode is written (in the fourth cell, under the 3D view's title), or None.
        self.mode_origin: tuple[float, float] | None = None
        if scene.space == "se3":
            top, side = self.panes[0], self.panes[2]
            assert top.clip is not None and side.clip is not None
            cell = (side.clip[0], top.clip[1], side.clip[2], top.clip[3])
            self.perspective = Axonometric.fit("3D view", cell, self._focus())
            self.mode_origin = (cell[0] + 4, cell[1] + 22)
        self.scale = self.panes[0].scale
        self._obstacle_shapes = [(rgb(o.color), s) for o in scene.obstacles for s in o.shapes]
        #: Obstacles kept as one concave mesh (see `sim.world.World`): drawn triangle by triangle, as a backdrop.
        self._surfaces = [(rgb(o.color), m) for o in scene.obstacles if (m := concave_mesh(o.shapes)) is not None]
        self._surface_ids = {id(m) for _, m in self._surfaces}
        self._obstacle_corners = [s.corners() for _, s in self._obstacle_shapes]
        self._part_color = rgb(scene.part.color)
        self._part_shapes = [s.corners() for s in scene.part.shapes]
        self._part_boxes = [isinstance(s, BoxShape) for s in scene.part.shapes]
        self._part_all = np.vstack(self._part_shapes)
        self._part_splits = np.cumsum([len(c) for c in self._part_shapes])[:-1]
        self._placed: dict[tuple[float, ...], list[np.ndarray]] = {}
        self._polygons: dict[tuple[tuple[float, ...], tuple[int, int]], list[list[tuple[float, float]]]] = {}
        self._sections: dict[tuple[int, float], list[tuple[tuple[int, int, int], list[tuple[float, float]]]]] = {}
        self._obstacle_faces: list[Face] = []
        if self.perspective is not None:
            for color, shape in self._obstacle_shapes:
                if id(shape) in self._surface_ids:
                    continue
                self._obstacle_faces += shape_faces(
                    self.perspective, shape.corners(), color, isinstance(shape, BoxShape)
                )
        self._background = self._draw_background()
        #: A failed plan drawn under every teleop frame while the user re-records (None: nothing).
        self.overlay: PlanOverlay | None = None
        #: The last failure screen's layout (None before one is drawn).
        self.failure_layout: FailureLayout | None = None

    # -- geometry ---------------------------------------------------------------------
    def _se2_pane(self) -> Pane:
        w, h = self.size
        lo, hi = self.scene.bounds_low, self.scene.bounds_high
        sx = (w - self._panel - 20) / (hi[0] - lo[0])
        sy = (h - self._top - self._bottom) / (hi[1] - lo[1])
        return Pane("", (0, 1), (10.0, float(self._top)), min(sx, sy), lo[0], hi[1])

    def _se3_panes(self) -> tuple[Pane, ...]:
        # Columns share x (top above front), rows share z (front beside side): a third-angle layout.
        w, h = self.size
        lo, hi = self.scene.bounds_low, self.scene.bounds_high
        ext = [hi[i] - lo[i] for i in range(3)]
        scale = min(
            (w - self._panel - 20 - PANE_GAP) / (ext[0] + ext[1]),
            (h - self._top - self._bottom - PANE_GAP) / (ext[1] + ext[2]),
        )
        col_x = (10.0, 10.0 + ext[0] * scale + PANE_GAP)
        row_y = (float(self._top), self._top + ext[1] * scale + PANE_GAP)
        panes = []
        for label, axes, (col, row) in SE3_PANES:
            ox, oy = col_x[col], row_y[row]
            clip = (int(ox), int(oy), int(math.ceil(ext[axes[0]] * scale)), int(math.ceil(ext[axes[1]] * scale)))
            cut = 3 - axes[0] - axes[1]
            panes.append(Pane(label, axes, (ox, oy), scale, lo[axes[0]], hi[axes[1]], clip, cut))
        return tuple(panes)

    def _focus(self) -> np.ndarray:
        """The points the 3D view frames: obstacles, and the part at start and goal (N x 3)."""
        space = self.scene.space
        pts = [s.corners() for o in self.scene.obstacles for s in o.shapes]
        for q in (self.scene.start, self.scene.goal):
            pts += [transform_points(space, q, s.corners()) for s in self.scene.part.shapes]
        return np.vstack(pts)

    def area(self) -> tuple[int, int, int, int]:
        """The drawing area left of the gauge and between the top and bottom text lines [px]."""
        w, h = self.size
        return (0, self._top, w - self._panel, h - self._top - self._bottom)

    @staticmethod
    def _hull(pane: Pane, points: np.ndarray) -> np.ndarray:
        """The convex hull of 3D points seen in ``pane``, as 3D points (the unseen axis zero)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        hull = convex_hull(pts[:, list(pane.axes)])
        out = np.zeros((len(hull), 3))
        out[:, list(pane.axes)] = hull
        return out

    def to_screen(self, xy: np.ndarray) -> list[tuple[float, float]]:
        """World points (N x 2 or N x 3, scene units) as pixels of the first (top) view."""
        return self.panes[0].to_screen(xy)

    def placed_part(self, q: ConfigLike) -> list[np.ndarray]:
        """The part's children's corners at ``q``, world frame (one transform for all; the last few cached)."""
        key = tuple(float(v) for v in np.asarray(q).ravel())
        got = self._placed.get(key)
        if got is None:
            if len(self._placed) > 16:
                self._placed.clear()
            pos, quat = config_to_pose(self.scene.space, q)
            rot = quaternions_to_matrices(np.asarray([quat], dtype=np.float64))[0]
            world = self._part_all @ rot.T + np.asarray(pos)
            got = np.split(world, self._part_splits)
            self._placed[key] = got
            self._polygons = {k: v for k, v in self._polygons.items() if k[0] in self._placed}
        return got

    def part_polygons(self, q: ConfigLike, pane: Pane | None = None) -> list[list[tuple[float, float]]]:
        """The part's children at ``q`` as polygons of ``pane`` (default the first, top view)."""
        pane = pane or self.panes[0]
        placed = self.placed_part(q)
        key = (tuple(float(v) for v in np.asarray(q).ravel()), pane.axes)
        got = self._polygons.get(key)
        if got is None:
            got = [pane.to_screen(self._hull(pane, c)) for c in placed]
            self._polygons[key] = got
        return got

    def text(self, text: str, color: tuple[int, int, int] = TEXT) -> pygame.Surface:
        """``text`` rendered in ``color`` (the last few hundred cached)."""
        key = (text, color)
        surf = self._text_cache.get(key)
        if surf is None:
            if len(self._text_cache) > 256:
                self._text_cache.clear()
            surf = self.font.render(text, True, color)
            self._text_cache[key] = surf
        return surf

    def text_width(self, text: str) -> int:
        """Pixel width of ``text`` in the window's font."""
        return int(self.font.size(text)[0])

    def clip(self, pane: Pane | Axonometric) -> None:
        """Clip drawing to ``pane``'s rectangle (none for an unclipped view)."""
        self.surface.set_clip(pane.clip)

    def unclip(self) -> None:
        """Draw on the whole window again."""
        self.surface.set_clip(None)

    def title_rect(self, pane: Pane | Axonometric) -> tuple[int, int, int, int]:
        """Where ``pane``'s title is written (x, y, w, h) [px]."""
        assert pane.clip is not None
        x, y = pane.clip[0] + 4, pane.clip[1] + 4
        return (x - 2, y - 2, self.text_width(pane.label) + 4, 18)

    # -- drawing ----------------------------------------------------------------------
    def _draw_background(self) -> pygame.Surface:
        """What never moves: the background, whole obstacles (pale where a view cuts them), the frames."""
        bg = pygame.Surface(self.size)
        bg.fill(BACKGROUND)
        for pane in self.panes:
            bg.set_clip(pane.clip)
            for color, mesh in self._surfaces:  # a concave mesh: its triangles' union is its exact projection
                tri = mesh.corners()[np.asarray(mesh.faces, dtype=np.int64)]
                for t in tri:
                    pygame.draw.polygon(bg, color, pane.to_screen(t))
            for color, shape in self._obstacle_shapes:
                if id(shape) in self._surface_ids:
                    continue
                # a mesh is not cut (its hull would be wrong inside), it is drawn whole
                pale = pane.cut is not None and isinstance(shape, BoxShape)
                poly = pane.to_screen(self._hull(pane, shape.corners()))
                pygame.draw.polygon(bg, mix(color, BACKGROUND, SILHOUETTE_MIX) if pale else color, poly)
            bg.set_clip(None)
        axo = self.perspective
        if axo is not None and self._surfaces:
            # the concave meshes as the 3D view's backdrop, far to near; boxes and the part are painted over them
            bg.set_clip(axo.clip)
            for color, mesh in self._surfaces:
                for f in mesh_faces(axo, mesh.corners(), np.asarray(mesh.faces), color):
                    pygame.draw.polygon(bg, f.color, axo.to_screen(f.points))
            bg.set_clip(None)
        frames: list[Pane | Axonometric] = list(self.panes)
        if self.perspective is not None:
            frames.append(self.perspective)
        for view in frames:
            if view.clip is not None:
                pygame.draw.rect(bg, GRID, view.clip, width=1)
                if view.label:
                    bg.blit(self.text(view.label), (view.clip[0] + 4, view.clip[1] + 4))
        return bg

    def _cut(self, index: int, pane: Pane, at: float) -> list[tuple[tuple[int, int, int], list[tuple[float, float]]]]:
        """The obstacles' boxes cut by the plane ``pane.cut = at``, as (colour, polygon) (cached)."""
        key = (index, round(at, 2))
        got = self._sections.get(key)
        if got is None:
            if len(self._sections) > 512:
                self._sections.clear()
            assert pane.cut is not None
            got = []
            for (color, shape), corners in zip(self._obstacle_shapes, self._obstacle_corners):
                if not isinstance(shape, BoxShape):
                    continue
                poly = section(corners, pane.cut, key[1], pane.axes)
                if poly is not None:
                    pts = np.zeros((len(poly), 3))
                    pts[:, list(pane.axes)] = poly
                    got.append((color, pane.to_screen(pts)))
            self._sections[key] = got
        return got

    def draw_scene(self, q: ConfigLike | None = None) -> None:
        """The background, the goal, and the obstacles cut through the part's position at ``q``."""
        self.surface.blit(self._background, (0, 0))
        self._draw_goal()
        if q is None:
            q = self.scene.start
        pos = np.asarray(q, dtype=np.float64)
        for i, pane in enumerate(self.panes):
            if pane.cut is None:
                continue
            self.clip(pane)
            for color, poly in self._cut(i, pane, float(pos[pane.cut])):
                pygame.draw.polygon(self.surface, color, poly)
        self.unclip()

    def _draw_goal(self) -> None:
        """The part at the scene's goal: a pale teal fill with an outline and the word "goal"."""
        goal = self.scene.goal
        for pane in self.panes:
            self.clip(pane)
            polys = self.part_polygons(goal, pane)
            for poly in polys:
                pygame.draw.polygon(self.surface, GOAL_FILL, poly)
            for poly in polys:
                pygame.draw.polygon(self.surface, GOAL_COLOR, poly, width=2)
            top = min(y for poly in polys for _, y in poly)
            left = min(x for poly in polys for x, _ in poly)
            self.surface.blit(self.text("goal", GOAL_COLOR), (left, top - 18))
        self.unclip()

    def draw_polyline(
        self, pane: Pane, configs: tuple[tuple[float, ...], ...] | list[tuple[float, ...]], color: tuple[int, int, int]
    ) -> None:
        """The positions of ``configs`` joined by a 2 px line in ``pane``."""
        if len(configs) >= 2:
            # q[:3] is (x, y, yaw) in se2 (the pane reads x, y) and the position in se3.
            pts = pane.to_screen(np.array([q[:3] for q in configs]))
            pygame.draw.lines(self.surface, color, False, pts, width=2)

    def draw_parts(self, q: ConfigLike, color: tuple[int, int, int], width: int = 0) -> None:
        """The part at ``q`` in every view (``width`` 0: filled)."""
        for pane in self.panes:
            self.clip(pane)
            for poly in self.part_polygons(q, pane):
                pygame.draw.polygon(self.surface, color, poly, width=width)
        self.unclip()

    def _draw_ghost_fill(self, q: ConfigLike) -> None:
        """The commanded configuration's see-through blue fill (drawn under the part: it shows where they part)."""
        polys = [(pane, poly) for pane in self.panes for poly in self.part_polygons(q, pane)]
        xs = [x for _, poly in polys for x, _ in poly]
        ys = [y for _, poly in polys for _, y in poly]
        x0, y0 = int(min(xs)) - 1, int(min(ys)) - 1
        layer = pygame.Surface((int(max(xs)) - x0 + 2, int(max(ys)) - y0 + 2), pygame.SRCALPHA)
        for pane, poly in polys:
            layer.set_clip(None if pane.clip is None else pygame.Rect(pane.clip).move(-x0, -y0))
            pygame.draw.polygon(layer, (*GHOST, GHOST_ALPHA), [(x - x0, y - y0) for x, y in poly])
        self.surface.blit(layer, (x0, y0))

    def _draw_ghost_outline(self, q: ConfigLike) -> None:
        """The commanded configuration's outline: blue, 2 px, on a light rim (legible over the part)."""
        outlines = [(pane, poly) for pane in self.panes for poly in self.part_polygons(q, pane)]
        for color, width in ((GHOST_RIM, 6), (GHOST, 2)):
            for pane, poly in outlines:
                self.clip(pane)
                pygame.draw.polygon(self.surface, color, poly, width=width)
        self.unclip()

    def _draw_perspective(self, q: ConfigLike, ghost: ConfigLike | None = None) -> None:
        """The 3D view: obstacles and the part painted far to near; the goal, the ghost and the part outlined on top."""
        view = self.perspective
        if view is None:
            return
        self.clip(view)
        faces = list(self._obstacle_faces)
        for corners, box in zip(self.placed_part(q), self._part_boxes):
            faces += shape_faces(view, corners, self._part_color, box)
        for f in sorted(faces, key=lambda f: f.depth):
            pygame.draw.polygon(self.surface, f.color, view.to_screen(f.points))
        # outlines over everything: the goal, the ghost, and the part itself where the obstacles hide it
        for config, color in ((self.scene.goal, GOAL_COLOR), (ghost, GHOST), (q, self._part_color)):
            if config is None:
                continue
            for corners in self.placed_part(config):
                pts = np.asarray(view.to_screen(corners))
                hull = convex_hull(pts)
                if len(hull) >= 3:
                    pygame.draw.polygon(self.surface, color, [tuple(p) for p in hull], width=2)
        self.unclip()

    def draw_path(
        self, path: tuple[tuple[float, ...], ...] | list[tuple[float, ...]], q: ConfigLike, lines: list[str]
    ) -> None:
        """A planned path (green) with the part at ``q`` on it; ``lines``: the first at the top, the rest below."""
        self.draw_scene(q)
        for pane in self.panes:
            self.clip(pane)
            self.draw_polyline(pane, path, PATH_COLOR)
        self.unclip()
        if path:
            self.draw_parts(path[-1], PATH_COLOR, width=2)
        self.draw_parts(q, self._part_color)
        self._draw_perspective(q)
        w, h = self.size
        if lines:
            self.surface.blit(self.text(lines[0], PATH_COLOR), (10, 6))
        for i, line in enumerate(lines[1:3]):
            self.surface.blit(self.text(line), (10, h - 36 + 18 * i))
        pygame.display.flip()

    def draw_failure(self, overlay: PlanOverlay, lines: list[str]) -> None:
        """The failed plan over the scene, its text in a panel (see `haptics.overlay.draw_failure`)."""
        draw_failure(self, overlay, lines)

    def header(self, frame: Frame) -> str:
        """The top line: recording state, the take's samples (kept after it is saved), time and rates."""
        return header(frame)

    def draw(self, frame: Frame) -> None:
        """Draw one frame and flip it to the screen."""
        surf = self.surface
        st = frame.state
        self.draw_scene(st.q)
        w, h = self.size
        if self.overlay is not None:
            draw_overlay(self, self.overlay)
        self._draw_ghost_fill(st.commanded)
        self.draw_parts(st.q, self._part_color)
        self._draw_ghost_outline(st.commanded)
        self._draw_perspective(st.q, st.commanded)
        for pane in self.panes:
            self.clip(pane)
            draw_force(self, pane, frame)
        self.unclip()
        draw_gauge(self, frame)
        draw_mode(self, frame)
        if frame.recording:
            pygame.draw.circle(surf, RECORDING, (16, 14), 7)
        surf.blit(self.text(self.header(frame)), (30, 6))
        x = 10
        if frame.status:
            surf.blit(self.text(frame.status, STATUS), (x, h - 36))
            x += self.text_width(frame.status) + 24
        if frame.message:
            surf.blit(self.text(frame.message, GHOST), (x, h - 36))
        surf.blit(self.text(frame.help), (10, h - 18))
        pygame.display.flip()

    def show_message(self, lines: list[str]) -> None:
        """Replace the view by a few lines of text (e.g. the planning's progress)."""
        self.surface.fill(BACKGROUND)
        for i, line in enumerate(lines):
            self.surface.blit(self.text(line), (20, 20 + 22 * i))
        pygame.display.flip()

    def save(self, path: str | os.PathLike[str]) -> None:
        """Save the current frame as an image (PNG by the suffix)."""
        pygame.image.save(self.surface, os.fspath(path))

    def close(self) -> None:
        """Close the window."""
        pygame.display.quit()

"""The pygame window: a top view of an se2 session; top, front and side orthographic views of an se3 one."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from haptics._pygame import pygame, use_dummy_video
from haptics.proxy import ProxyState
from sim.errors import DeviceError
from sim.space import ConfigLike, transform_points
from sim.spec import SceneSpec

BACKGROUND = (246, 246, 242)
GRID = (226, 226, 220)
TEXT = (30, 30, 34)
GHOST = (40, 100, 230)
#: The force arrow's colour: nothing else on screen uses it (tests look for it).
FORCE_COLOR = (220, 20, 160)
RECORDING = (215, 30, 30)
GAUGE_OK = (60, 170, 90)
GAUGE_HIGH = (230, 140, 30)
STATUS = (170, 60, 20)
#: The nearest pair of a failed plan: red part outlines (nothing else on screen uses it; tests look for it).
NEAREST_COLOR = (230, 20, 40)
#: Interference contact points and their normals.
INTERFERENCE_COLOR = (120, 30, 200)
#: The connected prefix of a failed plan, and the final path of a successful one.
PATH_COLOR = (20, 150, 70)
#: Pixel length of an interference normal arrow.
NORMAL_PX = 36.0


def rgb(color: tuple[float, ...]) -> tuple[int, int, int]:
    """An RGBA colour in [0, 1] as pygame's 0-255 RGB."""
    return (int(round(color[0] * 255)), int(round(color[1] * 255)), int(round(color[2] * 255)))


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise, K x 2) of 2D points (N x 2), by the monotone chain."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) <= 2:
        return np.asarray(pts)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for pt in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], pt) <= 0:
            lower.pop()
        lower.append(pt)
    upper: list[tuple[float, float]] = []
    for pt in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], pt) <= 0:
            upper.pop()
        upper.append(pt)
    return np.asarray(lower[:-1] + upper[:-1])


@dataclass(frozen=True)
class Frame:
    """Everything one drawn frame shows.

    Attributes:
        state: The proxy (part, ghost, penetration, force).
        max_penetration: The user's limit [scene units].
        max_force: Force [scene force units] drawn as a full-length arrow.
        recording: Whether a take is open.
        samples: Samples in the current take.
        help: The device's controls.
        status: Device news (e.g. an unplugged pad), or None.
        t: Session time [s].
        physics_hz: Physics steps per wall-clock second so far.
        fps: Frames per wall-clock second so far.
        message: A line about the planning, or None.
    """

    state: ProxyState
    max_penetration: float
    max_force: float
    recording: bool
    samples: int
    help: str
    status: str | None
    t: float
    physics_hz: float
    fps: float
    message: str | None = None
    mode: str | None = None


@dataclass(frozen=True)
class Pane:
    """One orthographic view: two world axes mapped onto a rectangle of the window.

    Attributes:
        label: What the view is called on screen ("top (x-y)"), or "" for none.
        axes: World axes (0 x, 1 y, 2 z) drawn rightward and upward.
        origin: Window pixel of the view's top-left corner [px].
        scale: Pixels per scene unit.
        low: World coordinate of the left edge along ``axes[0]`` [scene units].
        high: World coordinate of the top edge along ``axes[1]`` [scene units].
        clip: The view's rectangle (x, y, w, h) [px] drawing is clipped to, or None (no clip).
    """

    label: str
    axes: tuple[int, int]
    origin: tuple[float, float]
    scale: float
    low: float
    high: float
    clip: tuple[int, int, int, int] | None = None

    def to_screen(self, points: np.ndarray) -> list[tuple[float, float]]:
        """World points (N x k, k > both axes; scene units) as window pixels."""
        pts = np.asarray(points, dtype=np.float64)
        pts = pts.reshape(-1, pts.shape[-1])
        u, v = pts[:, self.axes[0]], pts[:, self.axes[1]]
        sx = self.origin[0] + (u - self.low) * self.scale
        sy = self.origin[1] + (self.high - v) * self.scale
        return [(float(a), float(b)) for a, b in zip(sx, sy)]

    def direction(self, vec: tuple[float, ...] | np.ndarray) -> np.ndarray:
        """A world vector's projection as a screen direction (y grows downward), unnormalised."""
        return np.array([float(vec[self.axes[0]]), -float(vec[self.axes[1]])])


#: The se3 views: label, axes, and the 2 x 2 grid cell (column, row); the top-right cell holds the axis mode.
SE3_PANES: tuple[tuple[str, tuple[int, int], tuple[int, int]], ...] = (
    ("top (x-y)", (0, 1), (0, 0)),
    ("front (x-z)", (0, 2), (0, 1)),
    ("side (y-z)", (1, 2), (1, 1)),
)
#: Pixels between two views of the grid.
PANE_GAP = 14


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


def wrap_text(text: str, width: int) -> list[str]:
    """``text`` broken into lines of at most ``width`` characters, at spaces."""
    lines: list[str] = []
    line = ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    if line:
        lines.append(line)
    return lines


class TopView:
    """A pygame window showing the scene: from above (+z toward the viewer) for se2, and for se3
    three orthographic views in a 2 x 2 grid, top (x-y), front (x-z) and side (y-z), with the
    sticks' axis mode in the fourth cell.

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
        self.scene = scene
        self.size = size
        self.font = pygame.font.Font(None, 20)
        self._text_cache: dict[tuple[str, tuple[int, int, int]], pygame.Surface] = {}
        self._panel = 110  # px kept on the right for the gauge
        self._top, self._bottom = 28, 40
        #: The views drawn; one (the whole area, unclipped) for se2.
        self.panes: tuple[Pane, ...] = self._se3_panes() if scene.space == "se3" else (self._se2_pane(),)
        #: Where the se3 axis mode is written (the grid's free cell), or None.
        self.mode_origin: tuple[float, float] | None = None
        if scene.space == "se3":
            top, side = self.panes[0], self.panes[2]
            self.mode_origin = (side.origin[0] + 4, top.origin[1] + 4)
        self.scale = self.panes[0].scale
        self._obstacles = [
            (pane, rgb(o.color), [pane.to_screen(self._hull(pane, s.corners())) for s in o.shapes])
            for pane in self.panes
            for o in scene.obstacles
        ]
        self._part_color = rgb(scene.part.color)
        self._part_shapes = [s.corners() for s in scene.part.shapes]
        #: A failed plan drawn under every teleop frame while the user re-records (None: nothing).
        self.overlay: PlanOverlay | None = None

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
            panes.append(Pane(label, axes, (ox, oy), scale, lo[axes[0]], hi[axes[1]], clip))
        return tuple(panes)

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

    def part_polygons(self, q: ConfigLike, pane: Pane | None = None) -> list[list[tuple[float, float]]]:
        """The part's children at ``q`` as polygons of ``pane`` (default the first, top view)."""
        pane = pane or self.panes[0]
        return [pane.to_screen(self._hull(pane, transform_points(self.scene.space, q, c))) for c in self._part_shapes]

    def _text(self, text: str, color: tuple[int, int, int] = TEXT) -> pygame.Surface:
        key = (text, color)
        surf = self._text_cache.get(key)
        if surf is None:
            if len(self._text_cache) > 256:
                self._text_cache.clear()
            surf = self.font.render(text, True, color)
            self._text_cache[key] = surf
        return surf

    def _clip(self, pane: Pane) -> None:
        self.surface.set_clip(pane.clip)

    def _unclip(self) -> None:
        self.surface.set_clip(None)

    # -- drawing ----------------------------------------------------------------------
    def _draw_scene(self) -> None:
        """Background, the views' frames and labels, and obstacles."""
        self.surface.fill(BACKGROUND)
        for pane, color, polys in self._obstacles:
            self._clip(pane)
            for poly in polys:
                pygame.draw.polygon(self.surface, color, poly)
        self._unclip()
        for pane in self.panes:
            if pane.clip is not None:
                pygame.draw.rect(self.surface, GRID, pane.clip, width=1)
            if pane.label:
                self.surface.blit(self._text(pane.label), (pane.origin[0] + 4, pane.origin[1] + 4))

    def _draw_polyline(
        self, pane: Pane, configs: tuple[tuple[float, ...], ...] | list[tuple[float, ...]], color: tuple[int, int, int]
    ) -> None:
        if len(configs) >= 2:
            # q[:3] is (x, y, yaw) in se2 (the pane reads x, y) and the position in se3.
            pts = pane.to_screen(np.array([q[:3] for q in configs]))
            pygame.draw.lines(self.surface, color, False, pts, width=2)

    def _draw_parts(self, q: ConfigLike, color: tuple[int, int, int], width: int = 0) -> None:
        """The part at ``q`` in every view (``width`` 0: filled)."""
        for pane in self.panes:
            self._clip(pane)
            for poly in self.part_polygons(q, pane):
                pygame.draw.polygon(self.surface, color, poly, width=width)
        self._unclip()

    def _draw_overlay(self, overlay: PlanOverlay) -> None:
        """The connected prefix, the last good seed, the nearest pair (red outlines) and the interference."""
        surf = self.surface
        for pane in self.panes:
            self._draw_polyline(pane, overlay.prefix, PATH_COLOR)
        self._draw_parts(overlay.seed, PATH_COLOR, width=1)
        for q in overlay.nearest_pair:
            self._draw_parts(q, NEAREST_COLOR, width=3)
        for pane in self.panes:
            self._clip(pane)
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
                label = f"{c.obstacle} {c.side}: depth {c.depth:.3f}"
                surf.blit(self._text(label, INTERFERENCE_COLOR), (px + 8, py + 4))
        self._unclip()

    def draw_failure(self, overlay: PlanOverlay, lines: list[str]) -> None:
        """The failed plan over the scene, with the suggestion and ``lines`` (the keys) below the title."""
        self._draw_scene()
        self._draw_overlay(overlay)
        text = [f"no path: segment {overlay.segment} could not be connected (nearest pair in red)"]
        text += list(overlay.deficit)
        text += wrap_text(overlay.suggestion, 110)
        for i, line in enumerate(text + lines):
            color = NEAREST_COLOR if i == 0 else TEXT
            self.surface.blit(self._text(line, color), (10, 6 + 18 * i))
        pygame.display.flip()

    def draw_path(
        self, path: tuple[tuple[float, ...], ...] | list[tuple[float, ...]], q: ConfigLike, lines: list[str]
    ) -> None:
        """A planned path (green) with the part at ``q`` on it, and ``lines`` of text at the top."""
        self._draw_scene()
        for pane in self.panes:
            self._clip(pane)
            self._draw_polyline(pane, path, PATH_COLOR)
        self._unclip()
        if path:
            self._draw_parts(path[-1], PATH_COLOR, width=1)
        self._draw_parts(q, self._part_color)
        for i, line in enumerate(lines):
            self.surface.blit(self._text(line), (10, 6 + 18 * i))
        pygame.display.flip()

    def draw(self, frame: Frame) -> None:
        """Draw one frame and flip it to the screen."""
        surf = self.surface
        self._draw_scene()
        w, h = self.size
        if self.overlay is not None:
            self._draw_overlay(self.overlay)
        st = frame.state
        self._draw_parts(st.q, self._part_color)
        self._draw_parts(st.commanded, GHOST, width=1)
        for pane in self.panes:
            self._clip(pane)
            self._draw_force(pane, frame)
        self._unclip()
        self._draw_gauge(frame)
        self._draw_mode(frame)
        rec = "REC" if frame.recording else "not recording"
        if frame.recording:
            pygame.draw.circle(surf, RECORDING, (16, 14), 7)
        top = f"{rec}  samples {frame.samples}  t {frame.t:6.2f} s  physics {frame.physics_hz:6.0f} Hz  {frame.fps:4.0f} fps"
        surf.blit(self._text(top), (30, 6))
        if frame.status:
            surf.blit(self._text(frame.status, STATUS), (10, h - 36))
        if frame.message:
            surf.blit(self._text(frame.message, GHOST), (w // 2 - 100, h - 36))
        surf.blit(self._text(frame.help), (10, h - 18))
        pygame.display.flip()

    def _draw_mode(self, frame: Frame) -> None:
        """The sticks' axis mode in the grid's free cell (se3 only), a line per ";"-separated part."""
        if self.mode_origin is None or not frame.mode:
            return
        x, y = self.mode_origin
        lines = [line for part in frame.mode.split(";") for line in wrap_text(part, 40)]
        for i, line in enumerate(lines):
            self.surface.blit(self._text(line, GHOST), (x, y + 18 * i))

    def _draw_force(self, pane: Pane, frame: Frame) -> None:
        st = frame.state
        f = st.force_norm
        if f <= 0.0:
            return
        base = st.contact_point if st.contact_point is not None else tuple(float(v) for v in st.q[:3])
        if self.scene.space == "se2" and st.contact_point is None:
            base = (float(st.q[0]), float(st.q[1]), 0.0)
        (bx, by) = pane.to_screen(np.array([base]))[0]
        # Foreshortened in a view the force is not parallel to; absent where it points at the viewer.
        d = pane.direction(st.force) / f
        if float(np.linalg.norm(d)) < 1e-6:
            return
        length = 12.0 + 90.0 * min(1.5, f / frame.max_force)
        tip = (bx + d[0] * length, by + d[1] * length)
        pygame.draw.line(self.surface, FORCE_COLOR, (bx, by), tip, width=4)
        ang = math.atan2(d[1], d[0])
        head = [
            tip,
            (tip[0] - 12 * math.cos(ang - 0.45), tip[1] - 12 * math.sin(ang - 0.45)),
            (tip[0] - 12 * math.cos(ang + 0.45), tip[1] - 12 * math.sin(ang + 0.45)),
        ]
        pygame.draw.polygon(self.surface, FORCE_COLOR, head)

    def _draw_gauge(self, frame: Frame) -> None:
        w, h = self.size
        x = w - self._panel + 30
        top, bottom = self._top + 20, h - self._bottom - 20
        height = bottom - top
        pygame.draw.rect(self.surface, GRID, (x, top, 30, height))
        # The bar's full height is 1.25 x the max, so the max line sits below the top.
        full = 1.25 * frame.max_penetration
        frac = min(1.0, frame.state.penetration / full)
        color = GAUGE_HIGH if frame.state.penetration > 0.8 * frame.max_penetration else GAUGE_OK
        pygame.draw.rect(self.surface, color, (x, bottom - frac * height, 30, frac * height))
        y_max = bottom - height / 1.25
        pygame.draw.line(self.surface, RECORDING, (x - 6, y_max), (x + 36, y_max), width=2)
        self.surface.blit(self._text(f"max {frame.max_penetration:.2f}"), (x - 20, y_max - 16))
        self.surface.blit(self._text(f"depth {frame.state.penetration:.3f}"), (x - 24, bottom + 4))

    def show_message(self, lines: list[str]) -> None:
        """Replace the view by a few lines of text (e.g. the planning's progress)."""
        self.surface.fill(BACKGROUND)
        for i, line in enumerate(lines):
            self.surface.blit(self._text(line), (20, 20 + 22 * i))
        pygame.display.flip()

    def save(self, path: str | os.PathLike[str]) -> None:
        """Save the current frame as an image (PNG by the suffix)."""
        pygame.image.save(self.surface, os.fspath(path))

    def close(self) -> None:
        """Close the window."""
        pygame.display.quit()

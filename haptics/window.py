"""The pygame window: an SE(2) top view of the teleop session (3D scenes are shown from above)."""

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


@dataclass(frozen=True)
class OverlayContact:
    """One interference contact of a failed plan, as the window draws it.

    Attributes:
        obstacle: Obstacle name.
        point: Contact point, world frame [scene units].
        normal: Direction the part would have to move to get out, world frame.
        depth: How deep the part is in (negative: how far apart) [scene units].
        side: "a" (start side of the nearest pair) or "b" (goal side).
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
    """

    nearest_pair: tuple[tuple[float, ...], tuple[float, ...]]
    contacts: tuple[OverlayContact, ...]
    suggestion: str
    prefix: tuple[tuple[float, ...], ...]
    seed: tuple[float, ...]
    segment: int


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
    """A pygame window showing the scene from above (+z toward the viewer).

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
        w, h = size
        lo, hi = scene.bounds_low, scene.bounds_high
        self._panel = 110  # px kept on the right for the gauge
        self._top, self._bottom = 28, 40
        sx = (w - self._panel - 20) / (hi[0] - lo[0])
        sy = (h - self._top - self._bottom) / (hi[1] - lo[1])
        self.scale = min(sx, sy)
        self._x0, self._y1 = lo[0], hi[1]
        self._ox, self._oy = 10.0, float(self._top)
        self._obstacles = [
            (rgb(o.color), [self.to_screen(convex_hull(s.corners()[:, :2])) for s in o.shapes]) for o in scene.obstacles
        ]
        self._part_color = rgb(scene.part.color)
        self._part_shapes = [s.corners() for s in scene.part.shapes]
        #: A failed plan drawn under every teleop frame while the user re-records (None: nothing).
        self.overlay: PlanOverlay | None = None

    # -- geometry ---------------------------------------------------------------------
    def to_screen(self, xy: np.ndarray) -> list[tuple[float, float]]:
        """World points (N x 2, scene units) as window pixels."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        sx = self._ox + (xy[:, 0] - self._x0) * self.scale
        sy = self._oy + (self._y1 - xy[:, 1]) * self.scale
        return [(float(a), float(b)) for a, b in zip(sx, sy)]

    def part_polygons(self, q: ConfigLike) -> list[list[tuple[float, float]]]:
        """The part's children at ``q`` as window polygons."""
        return [self.to_screen(convex_hull(transform_points(self.scene.space, q, c)[:, :2])) for c in self._part_shapes]

    def _text(self, text: str, color: tuple[int, int, int] = TEXT) -> pygame.Surface:
        key = (text, color)
        surf = self._text_cache.get(key)
        if surf is None:
            if len(self._text_cache) > 256:
                self._text_cache.clear()
            surf = self.font.render(text, True, color)
            self._text_cache[key] = surf
        return surf

    # -- drawing ----------------------------------------------------------------------
    def _draw_scene(self) -> None:
        """Background and obstacles."""
        self.surface.fill(BACKGROUND)
        for color, polys in self._obstacles:
            for poly in polys:
                pygame.draw.polygon(self.surface, color, poly)

    def _draw_polyline(
        self, configs: tuple[tuple[float, ...], ...] | list[tuple[float, ...]], color: tuple[int, int, int]
    ) -> None:
        if len(configs) >= 2:
            pts = self.to_screen(np.array([q[:2] for q in configs]))
            pygame.draw.lines(self.surface, color, False, pts, width=2)

    def _draw_overlay(self, overlay: PlanOverlay) -> None:
        """The connected prefix, the last good seed, the nearest pair (red outlines) and the interference."""
        surf = self.surface
        self._draw_polyline(overlay.prefix, PATH_COLOR)
        for poly in self.part_polygons(overlay.seed):
            pygame.draw.polygon(surf, PATH_COLOR, poly, width=1)
        for q in overlay.nearest_pair:
            for poly in self.part_polygons(q):
                pygame.draw.polygon(surf, NEAREST_COLOR, poly, width=3)
        for c in overlay.contacts:
            (px, py) = self.to_screen(np.array([c.point[:2]]))[0]
            n = np.array([c.normal[0], -c.normal[1]])  # screen y grows downward
            norm = float(np.linalg.norm(n))
            pygame.draw.circle(surf, INTERFERENCE_COLOR, (px, py), 5)
            if norm > 1e-9:
                d = n / norm
                tip = (px + d[0] * NORMAL_PX, py + d[1] * NORMAL_PX)
                pygame.draw.line(surf, INTERFERENCE_COLOR, (px, py), tip, width=2)
                pygame.draw.circle(surf, INTERFERENCE_COLOR, tip, 3)
            label = f"{c.obstacle} {c.side}: depth {c.depth:.3f}"
            surf.blit(self._text(label, INTERFERENCE_COLOR), (px + 8, py + 4))

    def draw_failure(self, overlay: PlanOverlay, lines: list[str]) -> None:
        """The failed plan over the scene, with the suggestion and ``lines`` (the keys) below the title."""
        self._draw_scene()
        self._draw_overlay(overlay)
        text = [f"no path: segment {overlay.segment} could not be connected (nearest pair in red)"]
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
        self._draw_polyline(path, PATH_COLOR)
        if path:
            for poly in self.part_polygons(path[-1]):
                pygame.draw.polygon(self.surface, PATH_COLOR, poly, width=1)
        for poly in self.part_polygons(q):
            pygame.draw.polygon(self.surface, self._part_color, poly)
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
        for poly in self.part_polygons(st.q):
            pygame.draw.polygon(surf, self._part_color, poly)
        for poly in self.part_polygons(st.commanded):
            pygame.draw.polygon(surf, GHOST, poly, width=1)
        self._draw_force(frame)
        self._draw_gauge(frame)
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

    def _draw_force(self, frame: Frame) -> None:
        st = frame.state
        f = st.force_norm
        if f <= 0.0:
            return
        base = st.contact_point if st.contact_point is not None else (float(st.q[0]), float(st.q[1]), 0.0)
        (bx, by) = self.to_screen(np.array([base[:2]]))[0]
        d = np.array([st.force[0], -st.force[1]]) / f  # screen y grows downward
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

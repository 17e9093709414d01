"""The pygame window: a top view of an se2 session; top, front and side orthographic views of an se3 one."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from haptics._pygame import pygame, use_dummy_video
from haptics.layout import depth_text, inside, nearest_point, place_labels, wrap_pixels
from haptics.proxy import ProxyState
from sim.errors import DeviceError
from sim.space import ConfigLike, config_to_pose, quaternions_to_matrices, transform_points
from sim.spec import BoxShape, SceneSpec

BACKGROUND = (246, 246, 242)
GRID = (226, 226, 220)
TEXT = (30, 30, 34)
GHOST = (40, 100, 230)
#: The ghost's see-through fill (alpha 0-255) and the light rim that keeps its outline legible over the part.
GHOST_ALPHA = 60
GHOST_RIM = (255, 255, 255)
#: The goal: a teal outline around a pale fill, under everything else (tests look for the fill).
GOAL_COLOR = (0, 128, 118)
GOAL_FILL = (194, 230, 224)
#: How much of an obstacle's colour its silhouette keeps (the rest is background) in a cut view.
SILHOUETTE_MIX = 0.3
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
        mode: The device's axis mode (";"-separated parts), or None.
        takes: Takes opened so far (``samples`` counts the open take, or the last one saved).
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
    takes: int = 0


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
        cut: The world axis the view looks along, when obstacles are shown cut through the
            part's position on it (their full silhouettes pale behind), or None: shown whole.
    """

    label: str
    axes: tuple[int, int]
    origin: tuple[float, float]
    scale: float
    low: float
    high: float
    clip: tuple[int, int, int, int] | None = None
    cut: int | None = None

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


#: The se3 views: label, axes, and the 2 x 2 grid cell (column, row); the top-right cell holds the 3D view.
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


def mix(color: tuple[int, int, int], other: tuple[int, int, int], amount: float) -> tuple[int, int, int]:
    """``amount`` of ``color`` and the rest of ``other``."""
    return (
        int(round(amount * color[0] + (1 - amount) * other[0])),
        int(round(amount * color[1] + (1 - amount) * other[1])),
        int(round(amount * color[2] + (1 - amount) * other[2])),
    )


def section(points: np.ndarray, axis: int, at: float, axes: tuple[int, int]) -> np.ndarray | None:
    """The cut of the convex hull of ``points`` (N x 3) by the plane ``axis = at``, as a polygon in ``axes``.

    Every segment between two points that crosses the plane is intersected
    with it; the hull's edges are among those segments, so the convex hull of
    the crossings is the exact cut. Returns K x 2 (counter-clockwise) or None
    where the plane misses the shape.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    d = pts[:, axis] - at
    i, j = np.triu_indices(len(pts), k=1)
    di, dj = d[i], d[j]
    cross = (di * dj <= 0.0) & ~((di == 0.0) & (dj == 0.0))
    on = pts[d == 0.0]
    t = di[cross] / (di[cross] - dj[cross])
    hits = pts[i[cross]] + t[:, None] * (pts[j[cross]] - pts[i[cross]])
    allp = np.vstack([hits, on]) if len(on) else hits
    if len(allp) < 3:
        return None
    hull = convex_hull(allp[:, list(axes)])
    return hull if len(hull) >= 3 else None


#: Corner indices of a box's six faces, in `BoxShape.corners` order (index = 4 * (x > 0) + 2 * (y > 0) + (z > 0)).
BOX_FACES = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))
#: Where the 3D view looks from (a direction toward the viewer): the start side, from the left, above.
VIEW_FROM = (-0.72, -0.52, 0.46)
#: Light direction of the 3D view's shading.
LIGHT = (-0.3, -0.55, 0.78)


@dataclass(frozen=True)
class Axonometric:
    """The 3D view: an oblique parallel projection of the scene into a rectangle of the window.

    Attributes:
        label: Its title on screen.
        clip: Its rectangle (x, y, w, h) [px].
        right: World direction drawn rightward (unit).
        up: World direction drawn upward (unit).
        toward: World direction toward the viewer (unit).
        centre: Window pixel of the world origin [px].
        scale: Pixels per scene unit.
    """

    label: str
    clip: tuple[int, int, int, int]
    right: tuple[float, float, float]
    up: tuple[float, float, float]
    toward: tuple[float, float, float]
    centre: tuple[float, float]
    scale: float

    @staticmethod
    def fit(label: str, clip: tuple[int, int, int, int], points: np.ndarray) -> Axonometric:
        """The view of ``points`` (N x 3, scene units) filling ``clip`` below its title."""
        toward = np.asarray(VIEW_FROM, dtype=np.float64)
        toward /= np.linalg.norm(toward)
        right = np.cross((0.0, 0.0, 1.0), toward)
        right /= np.linalg.norm(right)
        up = np.cross(toward, right)
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        u, v = pts @ right, pts @ up
        x, y, w, h = clip
        scale = 0.92 * min(w / float(u.max() - u.min()), (h - 24) / float(v.max() - v.min()))
        cx = x + w / 2 - scale * float(u.max() + u.min()) / 2
        cy = y + 24 + (h - 24) / 2 + scale * float(v.max() + v.min()) / 2
        return Axonometric(label, clip, tuple(right), tuple(up), tuple(toward), (cx, cy), scale)  # type: ignore[arg-type]

    def to_screen(self, points: np.ndarray) -> list[tuple[float, float]]:
        """World points (N x 3, scene units) as window pixels."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        u, v = pts @ np.asarray(self.right), pts @ np.asarray(self.up)
        return [(self.centre[0] + self.scale * a, self.centre[1] - self.scale * b) for a, b in zip(u, v)]

    def depth(self, points: np.ndarray) -> float:
        """How near the mean of ``points`` is to the viewer (larger: nearer)."""
        return float(np.asarray(points, dtype=np.float64).reshape(-1, 3).mean(axis=0) @ np.asarray(self.toward))


@dataclass(frozen=True)
class Face:
    """One flat polygon of the 3D view.

    Attributes:
        points: Its corners, world frame (K x 3) [scene units].
        color: Its shaded colour.
        depth: Nearness to the viewer (painted far to near).
    """

    points: np.ndarray
    color: tuple[int, int, int]
    depth: float


def shape_faces(view: Axonometric, corners: np.ndarray, color: tuple[int, int, int], box: bool) -> list[Face]:
    """The faces of one shape (its ``corners``, world frame) that turn toward the viewer, shaded.

    A box shows its (up to three) visible faces; any other shape its convex
    silhouette as one flat face.
    """
    pts = np.asarray(corners, dtype=np.float64).reshape(-1, 3)
    toward, light = np.asarray(view.toward), np.asarray(LIGHT) / np.linalg.norm(LIGHT)
    if not box:
        return [Face(pts, mix(color, (0, 0, 0), 0.85), view.depth(pts))]
    centre = pts.mean(axis=0)
    faces = []
    for idx in BOX_FACES:
        quad = pts[list(idx)]
        n = quad.mean(axis=0) - centre
        norm = float(np.linalg.norm(n))
        if norm < 1e-12 or float(n @ toward) <= 0.0:
            continue
        shade = 0.6 + 0.4 * max(0.0, float(n @ light) / norm)
        faces.append(Face(quad, mix(color, (0, 0, 0), shade), view.depth(quad)))
    return faces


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

    def _area(self) -> tuple[int, int, int, int]:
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

    def _text(self, text: str, color: tuple[int, int, int] = TEXT) -> pygame.Surface:
        key = (text, color)
        surf = self._text_cache.get(key)
        if surf is None:
            if len(self._text_cache) > 256:
                self._text_cache.clear()
            surf = self.font.render(text, True, color)
            self._text_cache[key] = surf
        return surf

    def _width(self, text: str) -> int:
        return int(self.font.size(text)[0])

    def _clip(self, pane: Pane | Axonometric) -> None:
        self.surface.set_clip(pane.clip)

    def _unclip(self) -> None:
        self.surface.set_clip(None)

    def _title_rect(self, pane: Pane | Axonometric) -> tuple[int, int, int, int]:
        assert pane.clip is not None
        x, y = pane.clip[0] + 4, pane.clip[1] + 4
        return (x - 2, y - 2, self._width(pane.label) + 4, 18)

    # -- drawing ----------------------------------------------------------------------
    def _draw_background(self) -> pygame.Surface:
        """What never moves: the background, whole obstacles (pale where a view cuts them), the frames."""
        bg = pygame.Surface(self.size)
        bg.fill(BACKGROUND)
        for pane in self.panes:
            bg.set_clip(pane.clip)
            for color, shape in self._obstacle_shapes:
                # a mesh is not cut (its hull would be wrong inside), it is drawn whole
                pale = pane.cut is not None and isinstance(shape, BoxShape)
                poly = pane.to_screen(self._hull(pane, shape.corners()))
                pygame.draw.polygon(bg, mix(color, BACKGROUND, SILHOUETTE_MIX) if pale else color, poly)
            bg.set_clip(None)
        frames: list[Pane | Axonometric] = list(self.panes)
        if self.perspective is not None:
            frames.append(self.perspective)
        for view in frames:
            if view.clip is not None:
                pygame.draw.rect(bg, GRID, view.clip, width=1)
                if view.label:
                    bg.blit(self._text(view.label), (view.clip[0] + 4, view.clip[1] + 4))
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

    def _draw_scene(self, q: ConfigLike | None = None) -> None:
        """The background, the goal, and the obstacles cut through the part's position at ``q``."""
        self.surface.blit(self._background, (0, 0))
        self._draw_goal()
        if q is None:
            q = self.scene.start
        pos = np.asarray(q, dtype=np.float64)
        for i, pane in enumerate(self.panes):
            if pane.cut is None:
                continue
            self._clip(pane)
            for color, poly in self._cut(i, pane, float(pos[pane.cut])):
                pygame.draw.polygon(self.surface, color, poly)
        self._unclip()

    def _draw_goal(self) -> None:
        """The part at the scene's goal: a pale teal fill with an outline and the word "goal"."""
        goal = self.scene.goal
        for pane in self.panes:
            self._clip(pane)
            polys = self.part_polygons(goal, pane)
            for poly in polys:
                pygame.draw.polygon(self.surface, GOAL_FILL, poly)
            for poly in polys:
                pygame.draw.polygon(self.surface, GOAL_COLOR, poly, width=2)
            top = min(y for poly in polys for _, y in poly)
            left = min(x for poly in polys for x, _ in poly)
            self.surface.blit(self._text("goal", GOAL_COLOR), (left, top - 18))
        self._unclip()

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
                self._clip(pane)
                pygame.draw.polygon(self.surface, color, poly, width=width)
        self._unclip()

    def _draw_perspective(self, q: ConfigLike, ghost: ConfigLike | None = None) -> None:
        """The 3D view: obstacles and the part painted far to near; the goal, the ghost and the part outlined on top."""
        view = self.perspective
        if view is None:
            return
        self._clip(view)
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
        self._unclip()

    def _draw_contacts(self, overlay: PlanOverlay) -> list[tuple[Pane, OverlayContact, tuple[float, float]]]:
        """The interference contact points and their normals; returns each one's pixel per view."""
        surf = self.surface
        seen: list[tuple[Pane, OverlayContact, tuple[float, float]]] = []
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
                seen.append((pane, c, (px, py)))
        self._unclip()
        return seen

    def _draw_overlay(self, overlay: PlanOverlay) -> list[tuple[Pane, OverlayContact, tuple[float, float]]]:
        """The connected prefix, the last good seed, the nearest pair (red outlines) and the interference."""
        for pane in self.panes:
            self._clip(pane)
            self._draw_polyline(pane, overlay.prefix, PATH_COLOR)
        self._unclip()
        for q in overlay.nearest_pair:
            self._draw_parts(q, NEAREST_COLOR, width=3)
        # the seed over the pair: often the pair's start side is the seed itself, and it is where to go
        self._draw_parts(overlay.seed, PATH_COLOR, width=2)
        return self._draw_contacts(overlay)

    def _panel_rect(self, overlay: PlanOverlay, height: int) -> tuple[int, int, int, int]:
        """Where the failure text goes: the se3 grid's fourth cell, else the corner hiding the fewest key points."""
        if self.perspective is not None:
            return self.perspective.clip
        ax, ay, aw, ah = self._area()
        w = min(470, aw - 20)
        h = min(height, ah - 8)
        pane = self.panes[0]
        keys = [c.point for c in overlay.contacts] + [overlay.seed[:3]] + [q[:3] for q in overlay.nearest_pair]
        pts = pane.to_screen(np.array([(k[0], k[1], 0.0) for k in keys]))
        for q in overlay.nearest_pair:
            pts += [p for poly in self.part_polygons(q, pane) for p in poly]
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

        drawn = pygame.surfarray.array3d(self.surface)
        bg = np.asarray(BACKGROUND)

        def covered(corner: tuple[int, int]) -> int:
            region = drawn[max(0, corner[0]) : corner[0] + w, max(0, corner[1]) : corner[1] + h]
            return int(np.sum(np.any(region != bg, axis=2)))

        # fewest key points hidden, then the least drawn (obstacles, paths); ties: the first (top left)
        best = min(corners, key=lambda c: (hidden(c), covered(c)))
        return (best[0], best[1], w, h)

    def draw_failure(self, overlay: PlanOverlay, lines: list[str]) -> None:
        """The failed plan over the scene; the title, suggestion, clearance deficit and ``lines`` in a panel.

        Each contact gets an "obstacle: 1.2 deep" (or "... 3.4 away") label
        beside its point, none overlapping another, a view's title or the
        panel; one that finds no free spot is listed in the panel instead.
        """
        self._draw_scene(overlay.nearest_pair[0])
        seen = self._draw_overlay(overlay)
        title = f"No path: segment {overlay.segment} could not be connected (nearest pair in red)"
        body = [overlay.suggestion, *overlay.deficit]
        pad = 8
        width = 470 - 2 * pad if self.perspective is None else self.perspective.clip[2] - 2 * pad
        wrapped: list[tuple[str, tuple[int, int, int]]] = []
        for i, text in enumerate([title, *body, *lines]):
            color = NEAREST_COLOR if i == 0 else TEXT
            if i == len(body) + 1:
                wrapped.append(("", TEXT))  # a gap before the keys
            wrapped += [(line, color) for line in wrap_pixels(text, width, self._width)]
        # the labels first, to know which ones the panel must list
        panel = self._panel_rect(overlay, 2 * pad + 18 * (len(wrapped) + 2))
        titles = tuple(self._title_rect(p) for p in self.panes if p.label and p.clip is not None)
        boxes: list[LabelBox] = []
        for pane in self.panes:
            mine = [(c, pt) for p, c, pt in seen if p is pane]
            texts = [depth_text(c.obstacle, c.depth) for c, _ in mine]
            sizes = [(self._width(t) + 8, 20) for t in texts]
            bounds = pane.clip or self._area()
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
            if self.perspective is None
            else panel
        )
        self._draw_labels(boxes, unplaced)
        x, y, w, h = panel
        pygame.draw.rect(self.surface, BACKGROUND, panel)
        pygame.draw.rect(self.surface, GRID, panel, width=1)
        shown_lines: list[str] = []
        for i, (line, color) in enumerate(wrapped):
            if y + pad + 18 * (i + 1) > y + h:
                break
            self.surface.blit(self._text(line, color), (x + pad, y + pad + 18 * i))
            shown_lines.append(line)
        self.failure_layout = FailureLayout(panel, tuple(shown_lines), tuple(boxes), titles)
        pygame.display.flip()

    def _draw_labels(self, boxes: list[LabelBox], unplaced: list[LabelBox]) -> None:
        """Each placed label on a light box with a leader line to its point; a number at each unplaced one."""
        surf = self.surface
        for b in boxes:
            if b.rect is None:
                continue
            end = nearest_point(b.rect, b.point)
            if math.dist(end, b.point) > 8:
                pygame.draw.line(surf, INTERFERENCE_COLOR, b.point, end, width=1)
            pygame.draw.rect(surf, (255, 255, 255), b.rect)
            pygame.draw.rect(surf, INTERFERENCE_COLOR, b.rect, width=1)
            surf.blit(self._text(b.text, INTERFERENCE_COLOR), (b.rect[0] + 4, b.rect[1] + 4))
        for i, b in enumerate(unplaced):
            surf.blit(self._text(str(i + 1), INTERFERENCE_COLOR), (b.point[0] + 6, b.point[1] - 18))

    def draw_path(
        self, path: tuple[tuple[float, ...], ...] | list[tuple[float, ...]], q: ConfigLike, lines: list[str]
    ) -> None:
        """A planned path (green) with the part at ``q`` on it; ``lines``: the first at the top, the rest below."""
        self._draw_scene(q)
        for pane in self.panes:
            self._clip(pane)
            self._draw_polyline(pane, path, PATH_COLOR)
        self._unclip()
        if path:
            self._draw_parts(path[-1], PATH_COLOR, width=2)
        self._draw_parts(q, self._part_color)
        self._draw_perspective(q)
        w, h = self.size
        if lines:
            self.surface.blit(self._text(lines[0], PATH_COLOR), (10, 6))
        for i, line in enumerate(lines[1:3]):
            self.surface.blit(self._text(line), (10, h - 36 + 18 * i))
        pygame.display.flip()

    def header(self, frame: Frame) -> str:
        """The top line: recording state, the take's samples (kept after it is saved), time and rates."""
        if frame.recording:
            rec = f"REC  take {max(1, frame.takes)}: {frame.samples} samples"
        elif frame.takes:
            rec = f"not recording  take {frame.takes} saved: {frame.samples} samples"
        else:
            rec = "not recording"
        return f"{rec}  t {frame.t:6.2f} s  physics {frame.physics_hz:6.0f} Hz  {frame.fps:4.0f} fps"

    def draw(self, frame: Frame) -> None:
        """Draw one frame and flip it to the screen."""
        surf = self.surface
        st = frame.state
        self._draw_scene(st.q)
        w, h = self.size
        if self.overlay is not None:
            self._draw_overlay(self.overlay)
        self._draw_ghost_fill(st.commanded)
        self._draw_parts(st.q, self._part_color)
        self._draw_ghost_outline(st.commanded)
        self._draw_perspective(st.q, st.commanded)
        for pane in self.panes:
            self._clip(pane)
            self._draw_force(pane, frame)
        self._unclip()
        self._draw_gauge(frame)
        self._draw_mode(frame)
        if frame.recording:
            pygame.draw.circle(surf, RECORDING, (16, 14), 7)
        surf.blit(self._text(self.header(frame)), (30, 6))
        x = 10
        if frame.status:
            surf.blit(self._text(frame.status, STATUS), (x, h - 36))
            x += self._width(frame.status) + 24
        if frame.message:
            surf.blit(self._text(frame.message, GHOST), (x, h - 36))
        surf.blit(self._text(frame.help), (10, h - 18))
        pygame.display.flip()

    def _draw_mode(self, frame: Frame) -> None:
        """The sticks' axis mode in the grid's fourth cell (se3 only), a line per ";"-separated part."""
        if self.mode_origin is None or not frame.mode:
            return
        x, y = self.mode_origin
        lines = [line for part in frame.mode.split(";") for line in wrap_text(part, 40)]
        for i, line in enumerate(lines):
            text = self._text(line, GHOST)
            pygame.draw.rect(self.surface, BACKGROUND, (x - 2, y + 18 * i - 2, text.get_width() + 4, 18))
            self.surface.blit(text, (x, y + 18 * i))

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

"""Text layout for the window: pixel-width line wrapping, and labels placed beside points without overlap.

Pure functions on rectangles (x, y, w, h in pixels); nothing here draws.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

#: A rectangle on screen: left, top, width, height [px].
Rect = tuple[int, int, int, int]

#: Distances [px] from its point at which a label is tried, nearest first.
LABEL_RADII = (10.0, 28.0, 50.0, 80.0, 120.0, 170.0)
#: Directions tried at each distance after the preferred one: the eight compass points.
COMPASS = tuple((math.cos(a), math.sin(a)) for a in (k * math.pi / 4 for k in (0, 2, 6, 4, 1, 7, 3, 5)))
#: Pixels kept free around every other label's point.
POINT_MARGIN = 6


def wrap_pixels(text: str, width: int, measure: Callable[[str], int]) -> list[str]:
    """``text`` broken at spaces into lines no wider than ``width`` pixels (a longer word stands alone).

    Args:
        text: The text.
        width: Widest line [px].
        measure: Pixel width of a string (e.g. ``lambda s: font.size(s)[0]``).
    """
    if measure(text) <= width:
        return [text] if text.strip() else []  # fits: kept as written (spacing included)
    lines: list[str] = []
    line = ""
    for word in text.split():
        candidate = f"{line} {word}" if line else word
        if line and measure(candidate) > width:
            lines.append(line)
            line = word
        else:
            line = candidate
    if line:
        lines.append(line)
    return lines


def overlaps(a: Rect, b: Rect) -> bool:
    """Whether two rectangles share any pixel."""
    return a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3] and b[1] < a[1] + a[3]


def inside(a: Rect, bounds: Rect) -> bool:
    """Whether ``a`` lies wholly within ``bounds``."""
    return (
        a[0] >= bounds[0]
        and a[1] >= bounds[1]
        and a[0] + a[2] <= bounds[0] + bounds[2]
        and a[1] + a[3] <= bounds[1] + bounds[3]
    )


def _rect_at(point: tuple[float, float], direction: tuple[float, float], radius: float, size: tuple[int, int]) -> Rect:
    # the rectangle's centre moved out along the direction until its near edge is ``radius`` away
    w, h = size
    dx, dy = direction
    cx = point[0] + dx * (radius + w / 2)
    cy = point[1] + dy * (radius + h / 2)
    return (int(round(cx - w / 2)), int(round(cy - h / 2)), w, h)


def place_labels(
    points: Sequence[tuple[float, float]],
    sizes: Sequence[tuple[int, int]],
    bounds: Rect,
    *,
    avoid: Sequence[Rect] = (),
    prefer: Sequence[tuple[float, float] | None] | None = None,
) -> list[Rect | None]:
    """Rectangles for labels of ``sizes`` beside ``points``, none overlapping another, ``avoid`` or a point.

    Each label, in order, takes the first free spot: in its preferred
    direction (e.g. the contact normal, out into free space) and then the
    compass points, at growing distances (`LABEL_RADII`). A spot must lie in
    ``bounds`` and keep `POINT_MARGIN` from every point.

    Args:
        points: Where each label belongs [px].
        sizes: Each label's (width, height) [px].
        bounds: The area labels must stay in.
        avoid: Rectangles already taken (a text panel, a view's title).
        prefer: A screen direction per label tried first (None: compass only).

    Returns:
        Per label its rectangle, or None where no free spot was found.
    """
    taken: list[Rect] = list(avoid)
    m = POINT_MARGIN
    dots = [(int(px) - m, int(py) - m, 2 * m, 2 * m) for px, py in points]
    out: list[Rect | None] = []
    for i, (point, size) in enumerate(zip(points, sizes)):
        dirs: list[tuple[float, float]] = []
        p = prefer[i] if prefer is not None else None
        if p is not None and math.hypot(*p) > 1e-9:
            n = math.hypot(*p)
            dirs.append((p[0] / n, p[1] / n))
        dirs += COMPASS
        found: Rect | None = None
        for radius in LABEL_RADII:
            for d in dirs:
                r = _rect_at(point, d, radius, size)
                if not inside(r, bounds):
                    continue
                if any(overlaps(r, t) for t in taken) or any(overlaps(r, dot) for dot in dots):
                    continue
                found = r
                break
            if found is not None:
                break
        if found is not None:
            taken.append(found)
        out.append(found)
    return out


def nearest_point(rect: Rect, point: tuple[float, float]) -> tuple[float, float]:
    """The point of ``rect`` closest to ``point`` (where a leader line meets the label)."""
    x = min(max(point[0], rect[0]), rect[0] + rect[2])
    y = min(max(point[1], rect[1]), rect[1] + rect[3])
    return (x, y)


def length_text(value: float) -> str:
    """A length for a label: two significant digits, no sign, no exponent (1.234 -> "1.2", 15.47 -> "15")."""
    v = abs(float(value))
    if v >= 10:
        return f"{v:.0f}"
    if v >= 1:
        return f"{v:.1f}"
    if v >= 0.1:
        return f"{v:.2f}"
    return f"{v:.3f}"


def depth_text(obstacle: str, depth: float) -> str:
    """A contact's label: how deep the part is in (``depth`` > 0) or how far it is from ``obstacle``."""
    if depth > 0:
        return f"{obstacle}: {length_text(depth)} deep"
    return f"{obstacle}: {length_text(depth)} away"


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

"""The teleop frame's heads-up display: what one frame shows, the header line, the force arrow, the gauge, the mode."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from haptics._pygame import pygame
from haptics.colors import BACKGROUND, FORCE_COLOR, GAUGE_HIGH, GAUGE_OK, GHOST, GRID, RECORDING
from haptics.layout import wrap_text
from haptics.panes import Pane
from haptics.proxy import ProxyState

if TYPE_CHECKING:
    from haptics.window import TopView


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


def header(frame: Frame) -> str:
    """The top line: recording state, the take's samples (kept after it is saved), time and rates."""
    if frame.recording:
        rec = f"REC  take {max(1, frame.takes)}: {frame.samples} samples"
    elif frame.takes:
        rec = f"not recording  take {frame.takes} saved: {frame.samples} samples"
    else:
        rec = "not recording"
    return f"{rec}  t {frame.t:6.2f} s  physics {frame.physics_hz:6.0f} Hz  {frame.fps:4.0f} fps"


def draw_mode(view: TopView, frame: Frame) -> None:
    """The sticks' axis mode in the grid's fourth cell (se3 only), a line per ";"-separated part."""
    if view.mode_origin is None or not frame.mode:
        return
    x, y = view.mode_origin
    lines = [line for part in frame.mode.split(";") for line in wrap_text(part, 40)]
    for i, line in enumerate(lines):
        text = view.text(line, GHOST)
        pygame.draw.rect(view.surface, BACKGROUND, (x - 2, y + 18 * i - 2, text.get_width() + 4, 18))
        view.surface.blit(text, (x, y + 18 * i))


def draw_force(view: TopView, pane: Pane, frame: Frame) -> None:
    """The force on the part as an arrow in ``pane`` from the contact (else the part's position), longer when harder."""
    st = frame.state
    f = st.force_norm
    if f <= 0.0:
        return
    base = st.contact_point if st.contact_point is not None else tuple(float(v) for v in st.q[:3])
    if view.scene.space == "se2" and st.contact_point is None:
        base = (float(st.q[0]), float(st.q[1]), 0.0)
    (bx, by) = pane.to_screen(np.array([base]))[0]
    # Foreshortened in a view the force is not parallel to; absent where it points at the viewer.
    d = pane.direction(st.force) / f
    if float(np.linalg.norm(d)) < 1e-6:
        return
    length = 12.0 + 90.0 * min(1.5, f / frame.max_force)
    tip = (bx + d[0] * length, by + d[1] * length)
    pygame.draw.line(view.surface, FORCE_COLOR, (bx, by), tip, width=4)
    ang = math.atan2(d[1], d[0])
    head = [
        tip,
        (tip[0] - 12 * math.cos(ang - 0.45), tip[1] - 12 * math.sin(ang - 0.45)),
        (tip[0] - 12 * math.cos(ang + 0.45), tip[1] - 12 * math.sin(ang + 0.45)),
    ]
    pygame.draw.polygon(view.surface, FORCE_COLOR, head)


def draw_gauge(view: TopView, frame: Frame) -> None:
    """The penetration gauge right of the drawing area: a bar, the user's limit as a red line, both as numbers."""
    ax, ay, aw, ah = view.area()
    x = aw + 30
    top, bottom = ay + 20, ay + ah - 20
    height = bottom - top
    pygame.draw.rect(view.surface, GRID, (x, top, 30, height))
    # The bar's full height is 1.25 x the max, so the max line sits below the top.
    full = 1.25 * frame.max_penetration
    frac = min(1.0, frame.state.penetration / full)
    color = GAUGE_HIGH if frame.state.penetration > 0.8 * frame.max_penetration else GAUGE_OK
    pygame.draw.rect(view.surface, color, (x, bottom - frac * height, 30, frac * height))
    y_max = bottom - height / 1.25
    pygame.draw.line(view.surface, RECORDING, (x - 6, y_max), (x + 36, y_max), width=2)
    view.surface.blit(view.text(f"max {frame.max_penetration:.2f}"), (x - 20, y_max - 16))
    view.surface.blit(view.text(f"depth {frame.state.penetration:.3f}"), (x - 24, bottom + 4))

"""The window's colours, and the helpers that turn a scene's RGBA into them and blend them."""

from __future__ import annotations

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


def rgb(color: tuple[float, ...]) -> tuple[int, int, int]:
    """An RGBA colour in [0, 1] as pygame's 0-255 RGB."""
    return (int(round(color[0] * 255)), int(round(color[1] * 255)), int(round(color[2] * 255)))


def mix(color: tuple[int, int, int], other: tuple[int, int, int], amount: float) -> tuple[int, int, int]:
    """``amount`` of ``color`` and the rest of ``other``."""
    return (
        int(round(amount * color[0] + (1 - amount) * other[0])),
        int(round(amount * color[1] + (1 - amount) * other[1])),
        int(round(amount * color[2] + (1 - amount) * other[2])),
    )

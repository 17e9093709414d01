"""Shared fixtures: headless worlds that must be released."""

from __future__ import annotations

import gc
import os
from collections.abc import Callable, Iterator
from typing import Any

import pybullet as p
import pytest
from hypothesis import settings

os.environ.setdefault("RERUN_ANALYTICS", "off")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

from planner import quiet_ompl  # noqa: E402
from sim import World, load_scene  # noqa: E402

quiet_ompl()

# no wall-clock deadline on property tests: a loaded machine (or mutation testing's instrumented code) is
# slower, and speed is measured by `passage bench`, not asserted here
settings.register_profile("passage", deadline=None)
settings.load_profile("passage")


def _world(scene: str, **params: float) -> Iterator[World]:
    world = World(load_scene(scene, params))
    client = world.client
    try:
        yield world
    finally:
        world.close()
        gc.collect()
        assert not p.isConnected(physicsClientId=client), "the World fixture left its client connected"


@pytest.fixture
def lhole5() -> Iterator[World]:
    """The paper's scene at its tightest feasible radius."""
    yield from _world("lhole", radius=5.0)


@pytest.fixture(scope="module")
def lhole5_module() -> Iterator[World]:
    """`lhole5` shared by a module's tests (for tests that only query it)."""
    yield from _world("lhole", radius=5.0)


@pytest.fixture
def lhole8() -> Iterator[World]:
    """An easier hole."""
    yield from _world("lhole", radius=8.0)


@pytest.fixture
def lhole22() -> Iterator[World]:
    """The Fig. 7 case: the arms are thicker than the hole."""
    yield from _world("lhole", radius=2.2)


@pytest.fixture
def lhole3d() -> Iterator[World]:
    """The 3D L-in-a-hole at radius 5."""
    yield from _world("lhole3d", radius=5.0)


@pytest.fixture
def display() -> Iterator[None]:
    """pygame's event queue needs the video system: a dummy 64 x 64 window, closed afterwards."""
    from haptics._pygame import pygame

    pygame.display.init()
    pygame.display.set_mode((64, 64))
    pygame.event.clear()
    yield
    pygame.display.quit()


@pytest.fixture
def attach_pad() -> Iterator[Callable[..., Any]]:
    """Attaches virtual SDL pads (`haptics.devices.virtual_pad.VirtualPad`); all unplugged afterwards.

    Their events reach pygame's queue once the video system runs (a window,
    or the session's own).
    """
    from haptics._pygame import pygame
    from haptics.devices.virtual_pad import VirtualPad

    pads: list[VirtualPad] = []

    def attach(**kwargs: Any) -> VirtualPad:
        pad = VirtualPad(**kwargs)
        pads.append(pad)
        return pad

    yield attach
    for pad in pads:
        pad.detach()
    # with the joystick system shut down (a closed window quits pygame) no pad can be left in it
    if pygame.joystick.get_init():
        assert pygame.joystick.get_count() == 0, "a virtual pad was left attached"

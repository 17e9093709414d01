"""Shared fixtures: headless worlds that must be released."""

from __future__ import annotations

import gc
import os
from collections.abc import Iterator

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


@pytest.fixture
def lhole8() -> Iterator[World]:
    """An easier hole."""
    yield from _world("lhole", radius=8.0)


@pytest.fixture
def lhole22() -> Iterator[World]:
    """The Fig. 7 case: the arms are thicker than the hole."""
    yield from _world("lhole", radius=2.2)

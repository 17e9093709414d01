"""Passage: a physics-simulator-driven haptic testbed for interactive assembly path planning.

This package is the application layer: the ``passage`` command and the Rerun
logging. The libraries are `sim` (the PyBullet world), `haptics` (devices and
the teleop loop) and `planner` (retraction, connection, baselines).
"""

__version__ = "0.1.0"

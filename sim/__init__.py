"""The PyBullet world of Passage: scenes, the part and its obstacles, and geometric queries.

Conventions (one place; see `sim.space`): SE(2) is ``[x, y, yaw]``, SE(3) is
``[x, y, z, qx, qy, qz, qw]``, quaternions are xyzw, units are scene units and
radians.
"""

from sim import ompl_app as _ompl_app  # noqa: E402,F401 - registers '.cfg' in FILE_LOADERS
from sim import scene_file as _scene_file  # noqa: E402,F401 - registers '.toml' in FILE_LOADERS
from sim.errors import DeviceError, ParameterError, PassageError, RecordingError, SceneError
from sim.scenes import BUILTIN_SCENES, load_scene, parse_params
from sim.spec import BoxShape, MeshShape, ObstacleSpec, PartSpec, SceneSpec
from sim.world import Contact, MotionCheck, World

__all__ = [
    "BUILTIN_SCENES",
    "BoxShape",
    "Contact",
    "DeviceError",
    "MeshShape",
    "MotionCheck",
    "ObstacleSpec",
    "ParameterError",
    "PartSpec",
    "PassageError",
    "RecordingError",
    "SceneError",
    "SceneSpec",
    "World",
    "load_scene",
    "parse_params",
]

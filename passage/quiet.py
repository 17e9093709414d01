"""Importing PyBullet without its banner.

PyBullet prints "pybullet build time: ..." to stderr at import. An input
error must be one line on stderr, so the banner goes to /dev/null.
"""

from __future__ import annotations

import os
import sys


def import_pybullet_quietly() -> None:
    """Import pybullet once with file descriptor 2 pointed at /dev/null."""
    if "pybullet" in sys.modules:
        return
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet  # noqa: F401
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)

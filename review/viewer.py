"""The Rerun viewer of this environment, and the check that a file is a Rerun recording.

The native viewer is the ``rerun`` executable installed beside this Python
(``<sys.prefix>/bin/rerun``, the one matching the SDK that wrote the file);
it can also serve the web viewer on localhost (no display needed). This
module does not import rerun: the command line stays quick to start.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from sim.errors import ParameterError, PassageError

#: The first bytes of every ``.rrd`` file (Rerun's stream header).
RRD_MAGIC = (b"RRF0", b"RRF1", b"RRF2")


def rerun_executable() -> Path:
    """The ``rerun`` CLI of this environment.

    Raises:
        PassageError: when it is not installed here.
    """
    exe = Path(sys.prefix) / ("Scripts/rerun.exe" if os.name == "nt" else "bin/rerun")
    if not exe.is_file():
        raise PassageError(f"no Rerun viewer at {exe}; install the pinned rerun-sdk (pip install -r requirements.txt)")
    return exe


def check_rrd(path: str | os.PathLike[str]) -> Path:
    """``path`` if it is a readable Rerun recording.

    Raises:
        ParameterError: missing, a directory, unreadable, or not an ``.rrd``.
    """
    p = Path(path)
    try:
        with open(p, "rb") as f:
            head = f.read(4)
    except FileNotFoundError:
        raise ParameterError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise ParameterError(f"{p}: is a directory, not a Rerun recording (.rrd)") from None
    except OSError as e:
        raise ParameterError(f"{p}: cannot read ({e.strerror})") from None
    if head not in RRD_MAGIC:
        raise ParameterError(
            f"{p}: not a Rerun recording (.rrd); write one with `passage play --rrd` or `passage demo`"
        )
    return p


def run_viewer(cmd: list[str], env: dict[str, str]) -> int:
    """Run the viewer in a session of its own and wait; stopping us (Ctrl-C) stops all of it.

    The ``rerun`` script starts the real viewer as a child, so the whole
    process group is ended, not just the script.
    """
    try:
        proc = subprocess.Popen(cmd, env=env, start_new_session=True)
    except OSError as e:
        raise PassageError(f"cannot start the Rerun viewer {cmd[0]}: {e.strerror}") from None
    try:
        return proc.wait()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()

"""``passage review FILE.rrd``: open a recording in the Rerun viewer of this environment.

The native viewer is the ``rerun`` executable installed beside this Python
(``<sys.prefix>/bin/rerun``, the one matching the SDK that wrote the file);
``--web`` serves the web viewer on localhost instead (no display needed).
This module does not import rerun: the command line stays quick to start.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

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


def viewer_command(args: argparse.Namespace) -> list[str]:
    """The argv that opens ``args.file`` (native viewer, or the web viewer with ``--web``)."""
    rrd = check_rrd(args.file)
    cmd = [str(rerun_executable()), str(rrd.resolve())]
    if args.web:
        cmd += [
            "--serve-web",
            "--bind",
            "127.0.0.1",
            "--web-viewer-port",
            str(args.port),
            "--port",
            str(args.grpc_port),
        ]
    return cmd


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


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a port must be an integer, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"a port must be in 0..65535, got {value}")
    return value


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``review`` to the ``passage`` subcommands (``subparsers`` from ``add_subparsers``)."""
    p: argparse.ArgumentParser = subparsers.add_parser("review", help="open a .rrd recording in the Rerun viewer")
    p.add_argument("file", metavar="FILE.rrd", help="a Rerun recording written by play, teleop or demo")
    p.add_argument("--web", action="store_true", help="serve the web viewer on localhost instead of a window")
    p.add_argument("--port", type=_port, default=9090, help="web viewer HTTP port (with --web; 0 picks one)")
    p.add_argument("--grpc-port", type=_port, default=9876, help="the viewer's data port (with --web)")
    return p


def cmd_review(args: argparse.Namespace) -> int:
    """``passage review``: run the viewer on the file until it is closed (or Ctrl-C with ``--web``).

    Returns:
        0 when the viewer exited cleanly, else the viewer's own exit status.
    """
    cmd = viewer_command(args)
    if args.web:
        print(f"serving the web viewer for {args.file} at http://127.0.0.1:{args.port} (Ctrl-C to stop)")
    env = dict(os.environ)
    env.setdefault("RERUN_ANALYTICS", "off")
    rc = run_viewer(cmd, env)
    if rc != 0 and not args.web:
        print(
            f"passage review: the viewer exited with status {rc} (no display? try `passage review --web {args.file}`)",
            file=sys.stderr,
        )
    return rc

"""``passage review FILE.rrd``: open a recording in the Rerun viewer of this environment.

``--web`` serves the web viewer on localhost instead of a window (no display
needed). The viewer itself is found and run by `review.viewer`.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from review.viewer import check_rrd, rerun_executable, run_viewer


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
    help_ = "open a Rerun recording (.rrd) in the viewer: the capture and every stage of the plan"
    p: argparse.ArgumentParser = subparsers.add_parser(
        "review", help=help_, description=help_ + " (--web: in a browser, no display needed)."
    )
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

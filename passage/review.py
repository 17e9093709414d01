"""``passage review FILE.rrd``: open a recording in the Rerun viewer of this environment.

``--web`` serves the web viewer on localhost instead of a window (no display
needed). The viewer itself is found and run by `review.viewer`.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from review.viewer import check_ports, check_rrd, free_port, rerun_executable, run_viewer, serving, web_url
from sim.errors import ParameterError

#: The only interface the web viewer listens on.
HOST = "127.0.0.1"


def viewer_command(args: argparse.Namespace) -> list[str]:
    """The argv that opens ``args.file`` (native viewer, or the web viewer with ``--web`` on the given ports)."""
    rrd = check_rrd(args.file)
    cmd = [str(rerun_executable()), str(rrd.resolve())]
    if args.web:
        cmd += [
            "--serve-web",
            "--bind",
            HOST,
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
    """``passage review``: run the viewer on the file until it is closed (or Ctrl-C / SIGTERM with ``--web``).

    With ``--web`` both ports are checked first (one taken: one line, exit
    2), port 0 becomes a free one, and the address printed, once the viewer
    answers, is the one that opens the recording.

    Returns:
        0 when the viewer exited cleanly, 130 / 143 when stopped by SIGINT / SIGTERM,
        else the viewer's own exit status.
    """
    check_rrd(args.file)
    if args.web:
        if args.port == 0:
            args.port = free_port(HOST)
        if args.grpc_port == 0:
            args.grpc_port = free_port(HOST)
        if args.port == args.grpc_port:
            raise ParameterError(f"--port and --grpc-port must differ, both are {args.port}")
        check_ports({"--port": args.port, "--grpc-port": args.grpc_port}, HOST)
    cmd = viewer_command(args)
    env = dict(os.environ)
    env.setdefault("RERUN_ANALYTICS", "off")
    if not args.web:
        rc = run_viewer(cmd, env)
        if rc not in (0, 130, 143):
            print(
                f"passage review: the viewer exited with status {rc} (no display? try `passage review --web {args.file}`)",
                file=sys.stderr,
            )
        return rc
    env.setdefault("RUST_LOG", "warn")  # the viewer's own log would bury the address printed here
    url = web_url(args.port, args.grpc_port, HOST)

    def announce() -> None:
        print(f"serving {args.file} in the web viewer: open {url} (Ctrl-C to stop)", flush=True)

    rc = run_viewer(cmd, env, ready=lambda: serving(args.port, args.grpc_port, HOST), on_ready=announce)
    if rc in (130, 143):
        print(
            f"passage review: stopped ({'SIGINT' if rc == 130 else 'SIGTERM'}); the viewer is closed", file=sys.stderr
        )
    elif rc != 0:
        print(f"passage review: the web viewer exited with status {rc}", file=sys.stderr)
    return rc

"""The Rerun viewer of this environment, and the check that a file is a Rerun recording.

The native viewer is the ``rerun`` executable installed beside this Python
(``<sys.prefix>/bin/rerun``, the one matching the SDK that wrote the file);
it can also serve the web viewer on localhost (no display needed). This
module does not import rerun: the command line stays quick to start.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Callable
from pathlib import Path
from urllib.parse import quote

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


def web_url(web_port: int, grpc_port: int, host: str = "127.0.0.1") -> str:
    """The web viewer's address that opens the served recording (the bare address shows a welcome page).

    The page reads the recording from the viewer's gRPC proxy named in its ``url`` query.
    """
    source = quote(f"rerun+http://{host}:{grpc_port}/proxy", safe="")
    return f"http://{host}:{web_port}/?url={source}"


def port_in_use(port: int, host: str = "127.0.0.1") -> bool:
    """Whether something listens on ``host:port`` (a port only lingering after a close counts as free)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return True
    return False


def free_port(host: str = "127.0.0.1") -> int:
    """A port nothing listens on now (the OS's pick)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def check_ports(ports: dict[str, int], host: str = "127.0.0.1") -> None:
    """Each named port (option -> port) is free on ``host``.

    Raises:
        ParameterError: one is taken (the message names the option and the port).
    """
    for option, port in ports.items():
        if port_in_use(port, host):
            raise ParameterError(
                f"{option} {port}: {host}:{port} is in use (another viewer still running?); "
                f"stop it or choose another {option}"
            )


def serving(web_port: int, grpc_port: int, host: str = "127.0.0.1") -> bool:
    """Whether the web viewer answers HTTP on ``web_port`` and the gRPC port accepts connections."""
    try:
        with urllib.request.urlopen(f"http://{host}:{web_port}/", timeout=1.0) as r:
            if r.status != 200:
                return False
        with socket.create_connection((host, grpc_port), timeout=1.0):
            return True
    except OSError:
        return False


class _StopSignalError(Exception):
    """SIGTERM (or SIGINT) caught while the viewer runs."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise_stop(signum: int, frame: object) -> None:
    raise _StopSignalError(signum)


def _group_alive(pgid: int) -> bool:
    """Whether any process of group ``pgid`` is still running (zombies waiting to be reaped do not count)."""
    proc = Path("/proc")
    if not proc.is_dir():
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return False
        return True
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            return True
    return False


def stop_group(proc: subprocess.Popen[bytes], timeout: float = 5.0) -> None:
    """End ``proc``'s whole process group (the ``rerun`` script and the viewer it started): TERM, then KILL."""
    pgid = proc.pid
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(pgid, sig)
        except ProcessLookupError:
            break
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if proc.poll() is not None and not _group_alive(pgid):
                return
            time.sleep(0.05)
    proc.wait()


#: Seconds the web viewer gets to start serving.
SERVE_TIMEOUT = 60.0


def run_viewer(
    cmd: list[str],
    env: dict[str, str],
    *,
    ready: Callable[[], bool] | None = None,
    on_ready: Callable[[], None] | None = None,
) -> int:
    """Run the viewer in a process group of its own and wait; SIGINT or SIGTERM ends all of it.

    The ``rerun`` script starts the real viewer as a child, so the whole
    process group is ended, not just the script, and waited for: its ports
    are free when this returns.

    Args:
        cmd: The viewer's argv.
        env: Its environment.
        ready: Polled until true before ``on_ready`` (e.g. the web viewer answers).
        on_ready: Called once ready (at once without ``ready``).

    Returns:
        The viewer's exit status; 128 + the signal number when stopped by SIGINT or SIGTERM.

    Raises:
        PassageError: the viewer could not be started, or never served within `SERVE_TIMEOUT`.
    """
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    in_main = threading.current_thread() is threading.main_thread()
    if in_main:
        for s in previous:
            signal.signal(s, _raise_stop)
    proc: subprocess.Popen[bytes] | None = None
    try:
        try:
            proc = subprocess.Popen(cmd, env=env, start_new_session=True)
        except OSError as e:
            raise PassageError(f"cannot start the Rerun viewer {cmd[0]}: {e.strerror}") from None
        if ready is not None:
            end = time.monotonic() + SERVE_TIMEOUT
            while not ready():
                if proc.poll() is not None:
                    return proc.returncode or 1
                if time.monotonic() > end:
                    raise PassageError(f"the Rerun viewer did not serve within {SERVE_TIMEOUT:g} s")
                time.sleep(0.1)
        if on_ready is not None:
            on_ready()
        return proc.wait()
    except (_StopSignalError, KeyboardInterrupt) as e:
        signum = e.signum if isinstance(e, _StopSignalError) else signal.SIGINT
        return 128 + int(signum)
    finally:
        if proc is not None and (proc.poll() is None or _group_alive(proc.pid)):
            stop_group(proc)
        if in_main:
            for s, h in previous.items():
                signal.signal(s, h)

"""`passage review --web` for real: the printed address opens the recording, signals stop it all, ports are checked."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
import urllib.request
from pathlib import Path

import pytest

from passage.cli import main
from review.logger import RerunLogger
from review.scene_log import default_blueprint
from sim import load_scene

REPO = Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _listening(port: int) -> bool:
    # a connection attempt, not a bind: independent of how the launcher checks its ports
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.5):
            return True
    except OSError:
        return False


def _descendants(pid: int) -> set[int]:
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat[stat.rindex(")") + 2 :].split()[1])
    found: set[int] = set()
    frontier = {pid}
    while frontier:
        kids = {p for p, pp in parents.items() if pp in frontier}
        frontier = kids - found
        found |= kids
    return found


def _running(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2 :].split()[0] != "Z"


@pytest.fixture(scope="module")
def rrd(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("review") / "scene.rrd"
    with RerunLogger(path) as log:
        log.log_scene(load_scene("lhole", {"radius": 5.0}))
    return path


def _start(rrd: Path, web: int, grpc: int) -> tuple[subprocess.Popen[str], str]:
    env = {**os.environ, "RERUN_ANALYTICS": "off", "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "passage", "review", "--web", "--port", str(web), "--grpc-port", str(grpc), str(rrd)],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.append(proc.stdout.readline() if proc.stdout else ""), daemon=True)
    reader.start()
    reader.join(timeout=120)
    if not lines or not lines[0]:
        proc.kill()
        pytest.fail(f"no address printed; stderr: {proc.stderr.read() if proc.stderr else ''}")
    return proc, lines[0]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_web_review_prints_the_recordings_address_and_a_signal_stops_every_process(
    rrd: Path, sig: signal.Signals
) -> None:
    web, grpc = _free_port(), _free_port()
    proc, line = _start(rrd, web, grpc)
    try:
        url = line.split("open ", 1)[1].split()[0]
        assert url.startswith(f"http://127.0.0.1:{web}/?url=")
        assert f"?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy" in url
        query = urllib.parse.parse_qs(urllib.parse.urlparse(url).query)
        assert query["url"] == [f"rerun+http://127.0.0.1:{grpc}/proxy"]
        with urllib.request.urlopen(url, timeout=10) as r:  # the page itself answers
            assert r.status == 200 and b"<html" in r.read().lower()
        assert _listening(grpc)
        children = _descendants(proc.pid)
        assert children, "the viewer runs in child processes"
    finally:
        proc.send_signal(sig)
        rc = proc.wait(timeout=30)
    assert rc == 128 + int(sig)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and (any(_running(p) for p in children) or _listening(web) or _listening(grpc)):
        time.sleep(0.1)
    assert not [p for p in children if _running(p)]
    assert not _listening(web) and not _listening(grpc)
    # and the same ports serve again at once
    again, line = _start(rrd, web, grpc)
    again.send_signal(signal.SIGTERM)
    assert again.wait(timeout=30) == 143 and "open http://" in line


def test_a_port_in_use_is_one_line_and_exit_2(rrd: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["review", "--web", "--port", str(port), "--grpc-port", str(_free_port()), str(rrd)]) == 2
        out = capsys.readouterr()
        assert out.out == ""
        assert len(out.err.strip().splitlines()) == 1 and f"--port {port}" in out.err and "in use" in out.err
        assert main(["review", "--web", "--port", str(_free_port()), "--grpc-port", str(port), str(rrd)]) == 2
        assert f"--grpc-port {port}" in capsys.readouterr().err


def test_penetration_and_force_have_plots_of_their_own() -> None:
    import rerun.blueprint as rrb

    views: list[rrb.TimeSeriesView] = []

    def walk(node: object) -> None:
        if isinstance(node, rrb.TimeSeriesView):
            views.append(node)
        for child in getattr(node, "contents", None) or []:
            if not isinstance(child, str):
                walk(child)

    walk(default_blueprint(load_scene("lhole", {"radius": 5.0})).root_container)
    shown = {v.name: v.contents for v in views}
    pen = [n for n, c in shown.items() if c and any("penetration" in e for e in c)]
    force = [n for n, c in shown.items() if c and any("force" in e for e in c)]
    assert len(pen) == 1 and len(force) == 1 and pen != force
    assert not any("force" in e for e in shown[pen[0]] or []) and not any(
        "penetration" in e for e in shown[force[0]] or []
    )

"""``passage teleop`` stopped by a signal mid-capture: SIGTERM closes the recording, kill -9 loses at most a line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim.recording import load_recording

REPO = Path(__file__).resolve().parents[1]
R5 = REPO / "recordings" / "lhole_r5.jsonl"
#: Complete sample lines to wait for before signalling: the loop is running by then.
LINES_BEFORE_SIGNAL = 4


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.update(SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy", RERUN_ANALYTICS="off", PYTHONUNBUFFERED="1")
    return env


def _capture(out: Path) -> subprocess.Popen[str]:
    """A realtime headless capture of the r5 script, started once its file has a few samples."""
    cmd = [sys.executable, "-m", "passage", "teleop", "--device", f"script:{R5}", "--headless", "--realtime"]
    proc = subprocess.Popen(
        [*cmd, "--no-plan", "--out", str(out)],
        cwd=REPO,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        if out.exists() and out.read_text().count("\n") >= 1 + LINES_BEFORE_SIGNAL:
            break
        if proc.poll() is not None:
            pytest.fail(f"teleop ended before the signal: {proc.communicate()}")
        time.sleep(0.05)
    else:
        proc.kill()
        pytest.fail("teleop did not start capturing within 20 s")
    time.sleep(0.5)  # mid-capture: the r5 script takes ~8 s of session time
    return proc


def test_sigterm_mid_capture_closes_the_recording_and_exits_143(tmp_path: Path) -> None:
    out = tmp_path / "term.jsonl"
    proc = _capture(out)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 128 + signal.SIGTERM
    assert err.strip().count("\n") == 0 and "SIGTERM" in err and "Traceback" not in err
    text = out.read_text()
    assert text.endswith("\n")
    rec = load_recording(out)
    assert len(rec.samples) >= 2 and rec.warnings == ()
    assert rec.samples[-1].t < 7.0  # stopped mid-script, not run to the end


def test_sigint_mid_capture_exits_130_with_a_valid_recording(tmp_path: Path) -> None:
    out = tmp_path / "int.jsonl"
    proc = _capture(out)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=20)
    assert proc.returncode == 128 + signal.SIGINT
    rec = load_recording(out)
    assert len(rec.samples) >= 2 and out.read_text().endswith("\n")


def test_kill_9_mid_capture_loses_at_most_the_last_line_and_play_reads_the_rest(tmp_path: Path) -> None:
    out = tmp_path / "killed.jsonl"
    proc = _capture(out)
    proc.kill()
    proc.communicate(timeout=20)
    lines = out.read_text().split("\n")
    complete = lines[1:-1]  # every line but the header and what follows the last newline
    assert all(json.loads(ln)["q"] for ln in complete) and len(complete) >= LINES_BEFORE_SIGNAL
    rec = load_recording(out)
    assert len(rec.samples) >= len(complete)
    cut = out.with_name("cut.jsonl")  # the same file cut mid-line, as a kill during a write leaves it
    cut.write_text(out.read_text().rstrip("\n")[:-7])
    cut_rec = load_recording(cut)
    assert len(cut_rec.samples) == len(rec.samples) - 1 and cut_rec.warnings
    report = tmp_path / "killed.report.json"
    play = subprocess.run(
        [sys.executable, "-m", "passage", "play", str(out), "--report", str(report), "--time-budget", "5"],
        cwd=REPO,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert play.returncode in (0, 1), play.stderr
    assert "Traceback" not in play.stderr and report.exists()

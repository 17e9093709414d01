"""Recordings: round trips, crash-cut files, and every bad input as a typed error."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import RecordingError
from sim.recording import (
    Recording,
    RecordingHeader,
    RecordingWriter,
    Sample,
    load_recording,
    parse_recording,
)
from tests.test_baseline import run_passage

HEADER = RecordingHeader(
    scene={"name": "lhole", "params": {"radius": 5.0}}, space="se2", device="test", max_penetration=1.0
)


def _write(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n")
    return path


def test_round_trip_keeps_every_sample(tmp_path: Path) -> None:
    f = tmp_path / "r.jsonl"
    with RecordingWriter(f, HEADER) as w:
        for i in range(5):
            w.append(Sample(t=0.1 * i, q=(-25.0 + i, 0.0, 0.01 * i), penetration=0.0, force=(0.0, 0.0, 0.0)))
    rec = load_recording(f)
    assert len(rec.samples) == 5 and rec.samples[3].q == (-22.0, 0.0, 0.03)
    assert rec.header.scene == HEADER.scene and not rec.warnings


def test_writer_flushes_every_line(tmp_path: Path) -> None:
    f = tmp_path / "r.jsonl"
    w = RecordingWriter(f, HEADER)
    w.append(Sample(t=0.0, q=(-25.0, 0.0, 0.0)))
    # readable from another handle before close: flushed per line
    assert len(f.read_text().splitlines()) == 2
    w.close()


def test_writer_never_overwrites(tmp_path: Path) -> None:
    f = tmp_path / "r.jsonl"
    f.write_text("precious")
    with pytest.raises(RecordingError, match="exists"):
        RecordingWriter(f, HEADER)
    assert f.read_text() == "precious"


def test_cut_last_line_loads_the_complete_samples_with_a_warning(tmp_path: Path) -> None:
    lines = [HEADER.to_json()] + [Sample(t=i * 0.1, q=(-25.0 + i, 0.0, 0.0)).to_json() for i in range(4)]
    text = "\n".join(lines) + "\n" + lines[-1][:17]
    rec = parse_recording(text)
    assert len(rec.samples) == 4 and rec.warnings and "cut" in rec.warnings[0]


BAD = {
    "not json": ["{nope"],
    "wrong format": [json.dumps({"format": "x", "version": 1})],
    "wrong version": [HEADER.to_json().replace('"version": 1', '"version": 9')],
    "unknown scene": [HEADER.to_json().replace('"lhole"', '"nowhere"')],
    "bad radius": [HEADER.to_json().replace('"radius": 5.0', '"radius": -1')],
    "string param": [HEADER.to_json().replace('"radius": 5.0', '"radius": "5"')],
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_header_is_a_recording_error(case: str) -> None:
    with pytest.raises(RecordingError):
        parse_recording("\n".join(BAD[case] + [Sample(t=0, q=(0.0, 0.0, 0.0)).to_json()] * 2) + "\n")


@pytest.mark.parametrize(
    ("sample", "match"),
    [
        ('{"t": 1, "q": [0, 0]}', "q"),
        ('{"t": 1, "q": [0, 0, NaN]}', "finite"),
        ('{"t": 1, "q": [0, 0, 1e999]}', "finite"),
        ('{"q": [0, 0, 0]}', "'t'"),
        ('{"t": 1, "q": [99, 0, 0]}', "bounds"),
        ('{"t": 0, "q": [0, 0, 0]}', "increase"),
        ("[1, 2]", "object"),
    ],
)
def test_bad_sample_names_the_problem(sample: str, match: str) -> None:
    text = "\n".join([HEADER.to_json(), Sample(t=0.0, q=(-25.0, 0.0, 0.0)).to_json(), sample]) + "\n"
    with pytest.raises(RecordingError, match=match):
        parse_recording(text)


def test_one_sample_is_too_few() -> None:
    with pytest.raises(RecordingError, match="two samples"):
        parse_recording(HEADER.to_json() + "\n" + Sample(t=0.0, q=(-25.0, 0.0, 0.0)).to_json() + "\n")


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=400))
def test_any_bytes_give_a_recording_or_a_recording_error(data: bytes) -> None:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return
    try:
        rec = parse_recording(text)
    except RecordingError:
        return
    assert isinstance(rec, Recording)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.text(max_size=60), max_size=5))
def test_header_then_garbage_lines_give_a_recording_or_a_recording_error(lines: list[str]) -> None:
    with contextlib.suppress(RecordingError):
        parse_recording("\n".join([HEADER.to_json(), *lines]))


@pytest.mark.parametrize("content", ["", "garbage\n", HEADER.to_json() + "\n"])
def test_play_bad_recording_is_exit_2_one_line_and_keeps_the_old_report(tmp_path: Path, content: str) -> None:
    rec = tmp_path / "bad.jsonl"
    rec.write_text(content)
    report = tmp_path / "report.json"
    report.write_text("earlier")
    proc = run_passage("play", str(rec), "--report", str(report))
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) <= 3 and "Traceback" not in proc.stderr
    assert report.read_text() == "earlier"


def test_play_missing_file_is_exit_2(tmp_path: Path) -> None:
    proc = run_passage("play", str(tmp_path / "none.jsonl"))
    assert proc.returncode == 2 and "no such file" in proc.stderr

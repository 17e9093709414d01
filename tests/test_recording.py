"""Recordings: round trips, crash-cut files, and every bad input as a typed error."""

from __future__ import annotations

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
from tests.cli_in_process import passage_main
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


def _assert_well_formed(rec: Recording, text: str) -> None:
    """What an accepted recording promises: its header, two or more in-bounds samples, time increasing."""
    assert rec.header.space == "se2" and rec.header.scene["name"] == "lhole"
    assert len(rec.samples) >= 2
    assert all(b.t > a.t for a, b in zip(rec.samples, rec.samples[1:]))
    for s in rec.samples:
        assert len(s.q) == 3 and -45.0 - 1e-9 <= s.q[0] <= 45.0 + 1e-9 and -30.0 - 1e-9 <= s.q[1] <= 30.0 + 1e-9
    # every sample line of the text is in it, except a last line cut short (reported as a warning)
    lines = [ln for ln in text.split("\n")[1:] if ln.strip()]
    assert len(rec.samples) == len(lines) - (1 if rec.warnings else 0)


def _assert_one_line_error(e: RecordingError) -> None:
    msg = str(e)
    assert msg.startswith("recording") and "\n" not in msg and len(msg) < 400


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=400))
def test_any_bytes_give_a_recording_or_a_recording_error(data: bytes) -> None:
    text = data.decode("utf-8", errors="replace")
    try:
        rec = parse_recording(text)
    except RecordingError as e:
        _assert_one_line_error(e)
    else:
        _assert_well_formed(rec, text)


def _near_good_lines(steps: list[tuple[int, float, float, float]]) -> list[str]:
    """Sample lines whose time goes up by the given steps (a step <= 0 breaks the order)."""
    t = 0.0
    out = []
    for dt, x, y, yaw in steps:
        t += dt
        out.append(json.dumps({"t": t, "q": [x, y, yaw]}))
    return out


# near-good lines (mostly increasing times, positions mostly in bounds) with at most one bad line put
# among them, so that both branches of the checks below are taken
_near_good = st.lists(
    st.tuples(st.integers(-1, 4), st.floats(-50.0, 50.0), st.floats(-32.0, 32.0), st.floats(-4.0, 4.0)), max_size=6
).map(_near_good_lines)
_bad = st.builds(
    lambda t, q: json.dumps({"t": t, "q": q}),
    st.floats(-1.0, 5.0) | st.just(float("nan")),
    st.lists(st.floats(-60.0, 60.0) | st.just(float("inf")), min_size=2, max_size=4),
)
_lines = st.builds(
    lambda good, bad: [*good[: bad[0][0]], bad[0][1], *good[bad[0][0] :]] if bad else good,
    _near_good,
    st.lists(st.tuples(st.integers(0, 6), _bad | st.text(max_size=60)), max_size=1),
)


@settings(max_examples=200, deadline=None)
@given(_lines, st.booleans())
def test_header_then_any_lines_give_a_well_formed_recording_or_a_one_line_error(
    lines: list[str], newline_at_end: bool
) -> None:
    text = "\n".join([HEADER.to_json(), *lines]) + ("\n" if newline_at_end else "")
    try:
        rec = parse_recording(text)
    except RecordingError as e:
        _assert_one_line_error(e)
    else:
        _assert_well_formed(rec, text)


def test_the_fuzzed_lines_can_be_accepted() -> None:
    # the strategy above reaches the accepting branch, so its checks are not vacuous
    ok = "\n".join([HEADER.to_json(), json.dumps({"t": 0.0, "q": [1, 2, 0]}), json.dumps({"t": 1.0, "q": [3, 4, 0]})])
    _assert_well_formed(parse_recording(ok), ok)


@pytest.mark.parametrize("content", ["", "garbage\n", HEADER.to_json() + "\n"])
def test_play_bad_recording_is_exit_2_one_line_and_keeps_the_old_report(tmp_path: Path, content: str) -> None:
    rec = tmp_path / "bad.jsonl"
    rec.write_text(content)
    report = tmp_path / "report.json"
    report.write_text("earlier")
    proc = passage_main("play", str(rec), "--report", str(report))  # in process: the same `main` the command runs
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) <= 3 and "Traceback" not in proc.stderr
    assert report.read_text() == "earlier"


def test_play_missing_file_is_exit_2(tmp_path: Path) -> None:
    proc = run_passage("play", str(tmp_path / "none.jsonl"))  # the process a user starts
    assert proc.returncode == 2 and "no such file" in proc.stderr

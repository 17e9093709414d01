"""The planning screen names what runs now: the segment being searched, not the last one done."""

from __future__ import annotations

from passage.replan import PlanJob, Prefix, Progress, ProgressLogger
from passage.teleop_loop import progress_lines
from planner.connect import Connection
from planner.stage_log import NullLogger


def _conn(segment: int, success: bool) -> Connection:
    return Connection(segment, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), success, (), False, 0, 0, 0.0)


def test_after_a_segment_connects_the_next_one_is_named_as_running() -> None:
    got: list[Progress] = []
    log = ProgressLogger(NullLogger(), got.append)
    log.log_seeds([object()] * 22)  # type: ignore[list-item]
    for k in range(20):
        log.log_connection(_conn(k, True))
    assert got[-1].text == "connection 20/21: segment 19 connected"
    assert got[-1].running.startswith("connecting segment 20 of 21")
    log.log_text("segment 20: searching again for 1.2 s per attempt")
    assert got[-1].running == "connecting segment 20 of 21 (seeds 20 and 21): searching again for 1.2 s per attempt"
    log.log_connection(_conn(20, True))
    assert [p.stage for p in got[-2:]] == ["connection", "smoothing"] and got[-1].running.startswith("smoothing")


def test_a_failed_segment_names_the_analysis_as_running() -> None:
    got: list[Progress] = []
    log = ProgressLogger(NullLogger(), got.append)
    log.log_seeds([object()] * 4)  # type: ignore[list-item]
    log.log_connection(_conn(0, False))
    assert "segment 0 FAILED" in got[-1].text and got[-1].running.startswith("analysing why segment 0 failed")


def test_the_planning_screen_says_what_runs_now_and_for_how_long() -> None:
    job = PlanJob("take.jsonl", "take.report.json", None, Prefix.at((-25.0, 0.0, 0.0)))
    latest = Progress("connection", "connection 20/21: segment 19 connected", 3.0, "connecting segment 20 of 21")
    lines = progress_lines(job, latest, [latest], 18.0)
    assert lines[1] == "now: connecting segment 20 of 21, for 15.0 s"
    assert lines[-1].endswith("connection 20/21: segment 19 connected")
    assert progress_lines(job, None, [], 0.5)[1] == "now: starting the planning process"

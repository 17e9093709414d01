"""The failure record of a blocked segment, and the deficit search's parts, checked against the geometry.

The interference is compared with the separating-axis model of
`tests.geometry_model` (which shares no code with `sim`), the search's
bookkeeping with a model of probes whose answer is known. How close the
search's value comes to the analytic passage condition on the r2.2 hole is
`tests/test_faithful.py`'s (a minute of planning); the probes here plan the
r9 hole, which the part passes as it is.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner import failure, pipeline
from planner.connect import Connection
from planner.failure import (
    GUIDE_SPACING,
    DeficitParams,
    _continued,
    _probe,
    _smallest,
    analyze_failure,
    clearance_deficit,
    has_opening,
    max_erosion,
    opening_deficit,
)
from planner.report import Failure
from planner.seeds import Seed
from sim import ParameterError, World, load_scene
from sim.recording import Sample, load_recording
from sim.spec import BoxShape, MeshShape, PartSpec
from tests import geometry_model as gm

REPO = Path(__file__).resolve().parents[1]
R9 = REPO / "recordings" / "lhole_r9.jsonl"
#: What can hide between two checks: tolerance + resolution / 2, plus the model's own sampling.
SLIP = 1e-3 + 0.05 / 2 + 1e-6
ZERO = (0.0, 0.0, 0.0)


def _sample(t: float, q: tuple[float, ...]) -> Sample:
    return Sample(t, q, 0.0, ZERO)


def _failed(q_a: tuple[float, ...], q_b: tuple[float, ...], pair: Any = None, segment: int = 0) -> Connection:
    return Connection(segment, q_a, q_b, False, (), False, 0, 1, 0.0, nearest_pair=pair)


def _seed(q: tuple[float, ...], index: int) -> Seed:
    return Seed(q, index, "contact", True, 0.0)


# --- the record ------------------------------------------------------------------------------------

#: A take at the r2.2 hole: free, then 0.55 into the bottom wall, 1.05 into the top one (the segment's end),
#: then 1.55 into the bottom wall (past the segment), by the model.
TAKE_22 = [
    _sample(0.0, (-25.0, 0.0, 0.0)),
    _sample(1.0, (0.0, -0.5, 0.0)),
    _sample(2.0, (0.0, 1.0, 0.0)),
    _sample(3.0, (0.0, -1.5, 0.0)),
    _sample(4.0, (25.0, 0.0, 0.0)),
]


def _pen(samples: Sequence[Sample]) -> list[float]:
    return [gm.penetration(s.q, 2.2) for s in samples]


def test_the_take_of_the_record_tests_is_where_the_model_says() -> None:
    assert _pen(TAKE_22) == pytest.approx([-8.0, 0.55, 1.05, 1.55, -8.0], abs=1e-9)
    assert gm.wall_depths(TAKE_22[2].q, 2.2)["wall_bottom"] < 0 < gm.wall_depths(TAKE_22[1].q, 2.2)["wall_bottom"]


def test_the_record_names_the_walls_the_user_pushed_into_at_the_segments_deepest_sample(lhole22: World) -> None:
    seeds = [_seed(TAKE_22[0].q, 0), _seed((0.0, 1.0, 0.0), 2), _seed(TAKE_22[4].q, 4)]
    q_a, q_b = (-20.0, 0.0, 0.0), (20.0, 0.0, 0.0)  # 3 from the wall's faces, 40 apart
    # the deficit search's deadline already past: no probe runs
    f = analyze_failure(
        lhole22, _failed(q_a, q_b, (q_a, q_b)), seeds, _pen(TAKE_22), 41.5, samples=TAKE_22, deadline=0.0
    )
    user = [i for i in f.interference if i.side == "user"]
    # the deepest sample of samples 0-2 (seed 0 to seed 1) is sample 2, in the top wall only; not sample 3
    assert [i.obstacle for i in user] == ["wall_top"]
    assert user[0].depth == pytest.approx(gm.wall_depths(TAKE_22[2].q, 2.2)["wall_top"], abs=1e-4)
    assert -3.5 - 1e-6 <= user[0].point[0] <= 3.5 + 1e-6 and user[0].point[1] >= 2.2 - 1e-6  # on the top wall
    assert user[0].normal == pytest.approx((0.0, -1.0, 0.0), abs=1e-6)  # out of the top wall: down
    assert f.clearance_deficit is None and f.opening_deficit is None
    assert f.suggestion.startswith("Segment 0 is blocked by wall_top: your path went up to 1.05 deep there.")
    assert "Widen the clearance at wall_top" in f.suggestion and "by up to 1.05" in f.suggestion
    assert "re-record from seed 0" in f.suggestion


def test_the_record_measures_the_nearest_pair_against_every_wall_within_the_gap(lhole22: World) -> None:
    seeds = [_seed(TAKE_22[0].q, 0), _seed((0.0, 1.0, 0.0), 2), _seed(TAKE_22[4].q, 4)]
    q_a, q_b = (-20.0, 0.0, 0.0), (20.0, 0.0, 0.0)
    f = analyze_failure(lhole22, _failed(q_a, q_b, (q_a, q_b), segment=1), seeds, _pen(TAKE_22), 41.5, segment_offset=3)
    assert f.segment == 4 and f.nearest_pair == (q_a, q_b)
    assert f.gap == {"config": 41.5, "workspace": pytest.approx(40.0)}
    # both walls on both sides, at the model's distance (3 from the faces: beyond the margin, within the gap)
    for side, q in (("a", q_a), ("b", q_b)):
        found = {i.obstacle: i for i in f.interference if i.side == side}
        model = gm.wall_depths(q, 2.2)
        assert set(found) == {"wall_top", "wall_bottom"}
        assert len([i for i in f.interference if i.side == side]) == 2  # the closest pair of points per wall only
        for name, i in found.items():
            assert i.depth == pytest.approx(model[name], abs=1e-4) and model[name] == pytest.approx(-3.0)
            assert abs(abs(i.point[0]) - 3.5) < 1e-4 and abs(i.normal[0]) == pytest.approx(1.0, abs=1e-6)
    assert not [i for i in f.interference if i.side == "user"]  # no samples given
    # without the user's samples the pair names both walls, and the deepest of the segment's samples counts
    assert f.suggestion.startswith("Segment 4 is blocked by wall_bottom and wall_top: your path went up to 1.55")
    assert "Widen the opening between wall_bottom and wall_top" in f.suggestion and "seed 4" in f.suggestion


def test_a_pair_close_together_is_measured_within_the_margin(lhole22: World) -> None:
    seeds = [_seed(TAKE_22[0].q, 0), _seed(TAKE_22[4].q, 4)]
    q_a, q_b = (-17.8, 0.0, 0.0), (-17.4, 0.0, 0.0)  # 0.8 and 0.4 from the wall, 0.4 apart
    f = analyze_failure(lhole22, _failed(TAKE_22[0].q, TAKE_22[4].q, (q_a, q_b)), seeds, [-1.0] * 5, 0.4)
    for side, q in (("a", q_a), ("b", q_b)):
        model = gm.wall_depths(q, 2.2)
        found = {i.obstacle: i.depth for i in f.interference if i.side == side}
        assert found == {name: pytest.approx(d, abs=1e-4) for name, d in model.items()}
    # the user's path never went in: no deficit, and the advice is to re-record the segment or wait longer
    assert f.suggestion == (
        "Segment 0 could not be connected near wall_bottom and wall_top (gap 0.4); "
        "re-record between seed 0 and seed 1, or give the connection more time."
    )


def test_a_pair_far_from_every_wall_names_none(lhole22: World) -> None:
    q_a, q_b = (-40.0, 20.0, 0.0), (-39.0, 20.0, 0.0)  # 23 from the wall
    f = analyze_failure(lhole22, _failed(q_a, q_b), [_seed(q_a, 0), _seed(q_b, 1)], [-1.0, -1.0], 1.0)
    assert f.nearest_pair == (q_a, q_b) and f.interference == ()  # no pair: the connection's seeds
    assert "near no obstacle within reach (gap 1)" in f.suggestion


def test_a_pair_farther_from_the_walls_than_the_reachs_cap_names_none(lhole22: World) -> None:
    q_a, q_b = (-39.0, 0.0, 0.0), (39.0, 0.0, 0.0)  # 22 from the wall's faces, 78 apart: beyond the cap of 20
    assert min(gm.wall_depths(q_a, 2.2).values()) == pytest.approx(-22.0)
    f = analyze_failure(lhole22, _failed(q_a, q_b), [_seed(q_a, 0), _seed(q_b, 1)], [-1.0, -1.0], 78.0)
    assert f.interference == ()


def test_a_segment_the_user_pushed_into_less_than_a_unit_is_blocked_there(lhole22: World) -> None:
    seeds = [_seed(TAKE_22[0].q, 0), _seed(TAKE_22[1].q, 1), _seed(TAKE_22[4].q, 4)]
    q_a, q_b = (-20.0, 0.0, 0.0), (20.0, 0.0, 0.0)
    f = analyze_failure(
        lhole22, _failed(q_a, q_b, (q_a, q_b)), seeds, _pen(TAKE_22), 40.0, samples=TAKE_22, deadline=0.0
    )
    user = [i for i in f.interference if i.side == "user"]
    assert [i.obstacle for i in user] == ["wall_bottom"] and user[0].depth == pytest.approx(0.55, abs=1e-4)
    assert f.suggestion.startswith("Segment 0 is blocked by wall_bottom: your path went up to 0.55 deep there.")


def test_the_deficits_are_searched_on_the_segment_from_seed_to_seed_with_half_the_budget_each(
    lhole22: World, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: dict[str, tuple[Any, ...]] = {}

    def lack(scene: Any, samples: Any, seed: int, params: Any, *, deadline: float) -> float:
        calls["clearance"] = (scene, list(samples), seed, params, deadline)
        return 0.3

    def wider(scene: Any, samples: Any, seed: int, params: Any, *, largest: float, deadline: float) -> float:
        calls["opening"] = (scene, list(samples), seed, params, largest, deadline)
        return 1.2

    monkeypatch.setattr(failure, "clearance_deficit", lack)
    monkeypatch.setattr(failure, "opening_deficit", wider)
    seeds = [_seed((-24.0, 0.0, 0.0), 0), _seed((0.0, 3.0, 0.0), 2), _seed(TAKE_22[4].q, 4)]
    params = DeficitParams(budget=10.0)
    before = time.perf_counter()
    conn = _failed(seeds[0].q, seeds[1].q)
    f = analyze_failure(lhole22, conn, seeds, _pen(TAKE_22), 1.0, samples=TAKE_22, deficit=params, seed=7)
    scene, segment, seed, given, c_deadline = calls["clearance"]
    assert scene == lhole22.scene and seed == 7 and given is params
    # the segment's samples, its ends moved onto the seeds
    assert [s.q for s in segment] == [seeds[0].q, TAKE_22[1].q, seeds[1].q]
    assert calls["opening"][:4] == (scene, segment, 7, params) and calls["opening"][4] == pytest.approx(2.1)
    o_deadline = calls["opening"][5]
    # a hole scene: the erosion gets the first half of the budget, the opening what is left of all of it
    assert o_deadline - c_deadline == pytest.approx(5.0) and before < c_deadline < before + 10.0
    assert (f.clearance_deficit, f.opening_deficit) == (0.3, 1.2)
    assert f.suggestion == (
        "Segment 0 is blocked by wall_top, where your path went 1.05 deep: the part must be 0.6 thinner "
        "(0.3 off every side), or the clearance at wall_top 1.2 wider; or re-record from seed 0 through another way."
    )
    # a segment pushed into less than a unit is searched too
    calls.clear()
    analyze_failure(lhole22, conn, [seeds[0], _seed(TAKE_22[1].q, 1)], _pen(TAKE_22), 1.0, samples=TAKE_22)
    assert len(calls["clearance"][1]) == 2 and calls["opening"][4] == pytest.approx(2 * 0.55)  # samples 0-1
    # one deficit found: the advice gives that one
    monkeypatch.setattr(failure, "opening_deficit", lambda *a, **k: None)
    f = analyze_failure(lhole22, conn, seeds, _pen(TAKE_22), 1.0, samples=TAKE_22, deficit=params)
    assert (f.clearance_deficit, f.opening_deficit) == (0.3, None)
    assert ": the part must be 0.6 thinner (0.3 off every side); or re-record from seed 0" in f.suggestion
    monkeypatch.setattr(failure, "opening_deficit", wider)
    # a deadline cuts both
    analyze_failure(lhole22, conn, seeds, _pen(TAKE_22), 1.0, samples=TAKE_22, deficit=params, deadline=before + 1)
    assert calls["clearance"][4] == calls["opening"][5] == before + 1


def test_a_scene_without_a_hole_parameter_gives_the_erosion_the_whole_budget(
    lhole22: World, monkeypatch: pytest.MonkeyPatch
) -> None:
    deadlines: list[float] = []

    def lack(scene: Any, samples: Any, seed: int, params: Any, *, deadline: float) -> None:
        deadlines.append(deadline)

    monkeypatch.setattr(failure, "clearance_deficit", lack)
    monkeypatch.setattr(failure, "has_opening", lambda scene: False)
    seeds = [_seed((-24.0, 0.0, 0.0), 0), _seed((0.0, 3.0, 0.0), 2)]
    before = time.perf_counter()
    f = analyze_failure(
        lhole22, _failed(seeds[0].q, seeds[1].q), seeds, _pen(TAKE_22), 1.0, samples=TAKE_22,
        deficit=DeficitParams(budget=100.0),
    )  # fmt: skip
    after = time.perf_counter()
    assert deadlines and before + 100.0 <= deadlines[0] <= after + 100.0
    assert f.clearance_deficit is None and f.opening_deficit is None


# --- the search's parts -----------------------------------------------------------------------------


POSITIVE = "clearance deficit parameters must be > 0"
COUNTS = "clearance deficit needs check budgets >= 1 and max_probes >= 2"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"tolerance": 0.0}, POSITIVE),
        ({"probe_budget": 0.0}, POSITIVE),
        ({"budget": 0.0}, POSITIVE),
        ({"first_checks": 0}, COUNTS),
        ({"probe_checks": 0}, COUNTS),
        ({"search_checks": 0}, COUNTS),
        ({"max_probes": 1}, COUNTS),
    ],
)
def test_bad_deficit_parameters_are_parameter_errors(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ParameterError, match=f"^{re.escape(message)}$"):
        DeficitParams(**kwargs)


def test_the_smallest_deficit_parameters_are_accepted() -> None:
    p = DeficitParams(
        tolerance=1e-9, first_checks=1, probe_checks=1, max_probes=2, search_checks=1, probe_budget=1e-9, budget=1e-9
    )
    assert (p.first_checks, p.max_probes) == (1, 2)


def test_the_largest_erosion_keeps_a_twentieth_of_the_thinnest_piece_in_the_scenes_axes() -> None:
    flat = load_scene("lhole", {"radius": 5.0})
    assert max_erosion(flat) == pytest.approx(0.95 * 2.25)  # the arms' half thickness
    # a piece thin in z counts in space only (a planar part is a tall prism)
    thin = PartSpec("thin", (BoxShape((6.0, 3.0, 1.0)), BoxShape((4.0, 5.0, 2.0), position=(0.0, 8.0, 0.0))))
    assert max_erosion(replace(flat, part=thin)) == pytest.approx(0.95 * 3.0)
    spatial = load_scene("lhole3d", {"radius": 5.0})
    assert max_erosion(replace(spatial, part=thin)) == pytest.approx(0.95 * 1.0)
    # a mesh piece: its inradius bound (a cube of half side 1.5 about its vertex mean)
    cube = np.array([[x, y, z] for x in (-1.5, 1.5) for y in (-1.5, 1.5) for z in (-1.5, 1.5)])
    mesh = MeshShape("cube.obj", vertices=tuple((float(x), float(y), float(z)) for x, y, z in cube))
    assert max_erosion(replace(spatial, part=PartSpec("m", (mesh, BoxShape((4.0, 4.0, 4.0)))))) == pytest.approx(
        0.95 * 1.5
    )


def test_only_a_built_in_scene_with_a_radius_has_an_opening() -> None:
    assert has_opening(load_scene("lhole", {"radius": 5.0})) and has_opening(load_scene("lhole3d", {"radius": 5.0}))
    s = load_scene("lhole", {"radius": 5.0})
    assert not has_opening(replace(s, source="file"))
    assert not has_opening(replace(s, name="lhole-loosened"))
    assert not has_opening(replace(s, params={}))


def test_the_search_finds_a_threshold_within_the_tolerance_from_above() -> None:
    for threshold in (0.01, 0.7, 1.9, 2.1):
        tried: list[float] = []

        def connects(x: float, threshold: float = threshold, tried: list[float] = tried) -> bool:
            tried.append(x)
            return x >= threshold

        found = _smallest(connects, 2.1375, 0.025, math.inf, max_probes=40)
        assert found is not None and threshold <= found <= threshold + 0.025 and found in tried, (threshold, found)
        assert found == min(x for x in tried if x >= threshold)  # the least value that connected
        assert tried[0] == 2.1375 and all(0 < x <= 2.1375 for x in tried)
        assert len(tried) < 40  # stopped by the bracket, not by the count


class Probes:
    """A model of the probes: whether each value connects, and the values tried, in order."""

    def __init__(self, answer: Callable[[float], bool]) -> None:
        self.answer = answer
        self.tried: list[float] = []

    def __call__(self, x: float) -> bool:
        self.tried.append(x)
        return self.answer(x)


def test_a_failure_far_below_a_success_is_tried_again_from_close_by() -> None:
    # a model of probes guided by their last success: one more than `reach` below it misses a way that is there
    last = [2.0]

    def connects(x: float, threshold: float = 0.45, reach: float = 0.3) -> bool:
        ok = x >= threshold and last[-1] - x <= reach
        if ok:
            last.append(x)
        return ok

    probes = Probes(connects)
    found = _smallest(probes, 2.0, 0.025, math.inf, max_probes=40)
    assert len(set(probes.tried)) < len(probes.tried)  # a failure tried again
    assert found is not None and 0.45 <= found <= 0.45 + 0.025 and len(probes.tried) < 40


def test_the_search_gallops_down_from_the_cap_while_probes_connect() -> None:
    probes = Probes(lambda x: x >= 0.5)
    _smallest(probes, 8.0, 0.025, math.inf, max_probes=5)
    # steps doubling from an eighth of the cap, at most a quarter of it
    assert probes.tried == pytest.approx([8.0, 7.0, 5.0, 3.0, 1.0])
    # at least twice the tolerance
    probes = Probes(lambda x: x >= 0.5)
    _smallest(probes, 1.2, 0.1, math.inf, max_probes=2)
    assert probes.tried == pytest.approx([1.2, 1.0])
    # after a failure, half the way back up, then on down
    probes = Probes(lambda x: x >= 5.5)
    _smallest(probes, 8.0, 0.025, math.inf, max_probes=5)
    assert probes.tried == pytest.approx([8.0, 7.0, 5.0, 6.0, 5.5])


def test_the_search_tries_the_cap_twice_and_gives_up_if_it_fails_twice() -> None:
    never = Probes(lambda x: False)
    assert _smallest(never, 2.0, 0.025, math.inf) is None and never.tried == [2.0, 2.0]
    # a second try that connects: the search goes on from there
    answers = iter([False, True])
    found = _smallest(lambda x: next(answers, x >= 1.0), 2.0, 0.025, math.inf, max_probes=40)
    assert found is not None and 1.0 <= found <= 1.025
    answers = iter([False, True])
    twice = Probes(lambda x: next(answers, True))
    _smallest(twice, 2.0, 0.025, math.inf, max_probes=3)
    assert twice.tried == [2.0, 2.0, 1.75]  # both tries at the cap count
    # with the clock or the checks spent after the first failure: no second try
    never = Probes(lambda x: False)
    assert _smallest(never, 2.0, 0.025, 0.0) is None and never.tried == [2.0]
    never = Probes(lambda x: False)
    assert _smallest(never, 2.0, 0.025, math.inf, more=lambda: False) is None and never.tried == [2.0]


def test_the_search_stops_at_its_probe_count_the_clock_or_its_checks() -> None:
    always = Probes(lambda x: True)
    assert _smallest(always, 8.0, 0.025, math.inf, max_probes=3) == 5.0 and always.tried == [8.0, 7.0, 5.0]
    always = Probes(lambda x: True)
    assert _smallest(always, 8.0, 0.025, math.inf, more=iter([True, True, False]).__next__) == 5.0
    assert always.tried == [8.0, 7.0, 5.0]
    always = Probes(lambda x: True)
    assert _smallest(always, 8.0, 0.025, 0.0) == 8.0 and always.tried == [8.0]
    always = Probes(lambda x: True)
    _smallest(always, 8.0, 1e-9, math.inf)
    assert len(always.tried) == 12  # the default count


def test_each_probe_after_a_success_is_guided_by_its_path_with_the_smaller_budget() -> None:
    params = DeficitParams(first_checks=300, probe_checks=100, search_checks=700)
    user = [_sample(0.0, (0.0, 0.0, 0.0))]
    seen: list[tuple[float, list[Sample], int]] = []

    def probe(x: float, guide: Sequence[Sample], checks: int) -> tuple[list[Sample] | None, int]:
        seen.append((x, list(guide), checks))
        return ([_sample(x, (x, 0.0, 0.0))] if x >= 1.0 else None), checks

    connects, more = _continued(probe, user, params)
    assert not connects(0.5) and more()  # 400 left of 700, a first probe's 300 with it
    assert not connects(0.6) and not more()  # 100 left: less than a first probe's budget
    assert connects(2.0) is True  # a probe called anyway: spends its own budget
    assert more() is False  # 0 left
    assert [(s[1], s[2]) for s in seen] == [(user, 300), (user, 300), (user, 300)]
    connects, more = _continued(probe, user, params)
    assert connects(2.0) and connects(1.5) and not connects(0.7) and connects(1.2)
    assert [(s[1][0].q[0] if s[1] != user else None, s[2]) for s in seen[3:]] == [
        (None, 300), (2.0, 100), (1.5, 100), (1.5, 100)
    ]  # fmt: skip
    assert more()  # 700 - 300 - 3 x 100 = 100 left, a probe's 100


# --- probes that plan ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def r9_take() -> list[Sample]:
    return list(load_recording(R9).samples)


def test_a_probe_returns_a_verified_path_between_the_segments_ends_as_samples_half_a_unit_apart(
    r9_take: list[Sample],
) -> None:
    scene = load_scene("lhole", {"radius": 9.0})
    found, checks = _probe(scene, r9_take, 1, DeficitParams(), math.inf, 30_000)
    assert found is not None and checks > 0
    assert found[0] == r9_take[0] and found[-1].q == r9_take[-1].q
    qs = [s.q for s in found]
    r = max(float(np.linalg.norm(c)) for arm in gm.l_part(0.0, 0.0, 0.0) for c in arm)
    steps = [math.dist(a[:2], b[:2]) + r * abs(b[2] - a[2]) for a, b in zip(qs, qs[1:])]
    assert max(steps) <= GUIDE_SPACING + 1e-6 and all(b.t > a.t for a, b in zip(found, found[1:]))
    assert gm.path_penetration([list(q) for q in qs], radius=9.0) <= SLIP  # the model agrees


def test_a_probe_plans_its_segment_from_its_first_sample(r9_take: list[Sample]) -> None:
    scene = load_scene("lhole", {"radius": 9.0})
    free = [i for i, s in enumerate(r9_take) if gm.penetration(s.q, 9.0) < -0.5]
    a = next(i for i in free if r9_take[i].q[0] > -20.0)
    b = next(i for i in free if r9_take[i].q[0] > 10.0)
    middle = r9_take[a : b + 1]  # from left of the wall to past it, free at both ends
    found, _ = _probe(scene, middle, 1, DeficitParams(), math.inf, 30_000)
    assert found is not None and found[0] == middle[0] and found[-1].q == middle[-1].q
    qs = [s.q for s in found]
    r = max(float(np.linalg.norm(c)) for arm in gm.l_part(0.0, 0.0, 0.0) for c in arm)
    assert max(math.dist(a[:2], b[:2]) + r * abs(b[2] - a[2]) for a, b in zip(qs, qs[1:])) <= GUIDE_SPACING + 1e-6


class FakePlanner:
    """`InteractivePlanner`'s stand-in: records what a probe asks of it and returns ``report``."""

    def __init__(self, report: Any) -> None:
        self.report = report
        self.made: list[tuple[World, Any, int]] = []

    def __call__(self, world: World, params: Any, *, seed: int) -> Any:
        self.made.append((world, params, seed))
        return self

    def plan(self, samples: Sequence[Sample]) -> Any:
        return self


def test_a_probe_plans_within_its_budget_and_counts_only_a_verified_path_without_failure(
    r9_take: list[Sample], monkeypatch: pytest.MonkeyPatch
) -> None:
    scene = load_scene("lhole", {"radius": 9.0})
    path = tuple(s.q for s in r9_take[::10]) + (r9_take[-1].q,)
    ok = FakePlanner(replace_report(path_verified=True, failure=None, path=path, collision_checks=77))
    monkeypatch.setattr(pipeline, "InteractivePlanner", ok)
    end = time.perf_counter() + 0.5  # less than a second left: still a probe, of what is left
    found, checks = _probe(scene, r9_take, 5, DeficitParams(probe_budget=3.0), end, 1234)
    (world, params, seed), *_ = ok.made
    assert found is not None and checks == 77 and seed == 5
    assert (params.segment_checks, params.deficit, params.certify) == (1234, None, False)
    assert params.draw_checks == 0  # nobody sees a probe's path: no checks spent drawing it to the user
    assert 0 < params.time_budget <= 0.5
    assert world.scene.start == r9_take[0].q and world.scene.goal == r9_take[-1].q
    # a path with a failure, or not verified, is no success of a probe
    for bad in (
        replace_report(path_verified=True, failure="blocked", path=path, collision_checks=9),
        replace_report(path_verified=False, failure=None, path=path, collision_checks=9),
    ):
        monkeypatch.setattr(pipeline, "InteractivePlanner", FakePlanner(bad))
        assert _probe(scene, r9_take, 5, DeficitParams(), math.inf, 1234) == (None, 9)


def replace_report(**fields: Any) -> Any:
    """A stand-in for a `PlanReport` with just the fields a probe reads."""
    return type("Report", (), fields)()


def test_a_probe_out_of_time_or_without_a_way_finds_nothing_within_its_checks(
    r9_take: list[Sample], monkeypatch: pytest.MonkeyPatch
) -> None:
    scene = load_scene("lhole", {"radius": 9.0})
    assert _probe(scene, r9_take, 1, DeficitParams(), time.perf_counter() - 1.0, 30_000) == (None, 0)
    # a failing probe searches no deficit of its own and asks no certificate: it is only a probe
    records: list[Failure] = []
    real = pipeline.analyze_failure

    def spy(*args: Any, **kwargs: Any) -> Failure:
        assert kwargs["samples"] is None and kwargs["deficit"] is None
        records.append(real(*args, **kwargs))
        return records[-1]

    monkeypatch.setattr(pipeline, "analyze_failure", spy)
    monkeypatch.setattr(pipeline, "certify", lambda *a: pytest.fail("a probe asked for a certificate"))
    blocked = load_scene("lhole", {"radius": 2.2})  # the arms are thicker than this hole
    found, checks = _probe(blocked, r9_take, 1, DeficitParams(), math.inf, 200)
    assert found is None and checks > 0 and records


def test_a_part_that_passes_as_it_is_needs_no_erosion_and_no_wider_hole(r9_take: list[Sample]) -> None:
    scene = load_scene("lhole", {"radius": 9.0})
    params = DeficitParams(tolerance=0.5, search_checks=10**7, budget=600.0, probe_budget=120.0)
    lack = clearance_deficit(scene, r9_take, 1, params)
    assert lack is not None and 0 < lack <= 0.5
    wider = opening_deficit(scene, r9_take, 1, params, largest=3.0)
    assert wider is not None and 0 < wider <= 2 * 0.5  # the width: twice the half-width's growth
    # the given parameters rule: with 3 probes, all connecting, the third is the value (steps of a quarter cap)
    three = replace(params, max_probes=3)
    assert clearance_deficit(scene, r9_take, 1, three) == pytest.approx(max_erosion(scene) / 2)
    assert opening_deficit(scene, r9_take, 1, three, largest=3.0) == pytest.approx(2 * 1.5)


class FakeProbes:
    """`_probe`'s stand-in: records each call; a value at or above ``threshold`` connects. Spends its budget."""

    def __init__(self, threshold: float, value: Callable[[Any], float]) -> None:
        self.threshold, self.value = threshold, value
        self.calls: list[tuple[Any, list[Sample], int, float, int]] = []

    def __call__(
        self, scene: Any, guide: Sequence[Sample], seed: int, params: DeficitParams, end: float, checks: int
    ) -> tuple[list[Sample] | None, int]:
        self.calls.append((scene, list(guide), seed, end, checks))
        x = self.value(scene)
        return ([_sample(x, (x, 0.0, 0.0))] if x >= self.threshold else None), checks


def test_the_erosion_probes_erode_the_part_and_spend_the_searchs_checks(
    r9_take: list[Sample], monkeypatch: pytest.MonkeyPatch
) -> None:
    fake = FakeProbes(1.0, lambda s: s.extra["loosening"]["part_erosion"])
    monkeypatch.setattr(failure, "_probe", fake)
    scene = load_scene("lhole", {"radius": 9.0})
    params = DeficitParams(first_checks=300, probe_checks=100, search_checks=900)
    deadline = time.perf_counter() + 1.0  # before the search's own wall-clock cap
    found = clearance_deficit(scene, r9_take, 7, params, deadline=deadline)
    (first, guide, seed, end, checks), *rest = fake.calls
    # the part eroded by the probe's value, down to a twentieth of the arms' half thickness
    assert first.extra["loosening"]["part_erosion"] == max_erosion(scene)
    assert [b.half_extents[1] for b in first.part.shapes[:1]] == pytest.approx([0.05 * 2.25])
    assert guide == r9_take and seed == 7 and end == deadline and checks == 300
    assert [c[4] for c in rest] == [100] * len(rest) and all(c[2] == 7 for c in rest)
    assert len(fake.calls) == 1 + (900 - 300) // 100  # stopped by the search's checks, not the count (16)
    assert found is not None and found >= 1.0


def test_the_opening_probes_widen_the_hole_and_spend_the_searchs_checks(
    r9_take: list[Sample], monkeypatch: pytest.MonkeyPatch
) -> None:
    fake = FakeProbes(0.5, lambda s: s.params["radius"] - 9.0)
    monkeypatch.setattr(failure, "_probe", fake)
    scene = load_scene("lhole", {"radius": 9.0})
    params = DeficitParams(first_checks=300, probe_checks=100, search_checks=900)
    deadline = time.perf_counter() + 1.0
    wider = opening_deficit(scene, r9_take, 7, params, largest=0.8, deadline=deadline)
    assert fake.calls[0][0].params["radius"] == pytest.approx(9.8)  # a cap below a unit is still searched
    assert all(c[2] == 7 and c[3] == deadline for c in fake.calls) and [c[4] for c in fake.calls[:2]] == [300, 100]
    assert len(fake.calls) <= 1 + (900 - 300) // 100
    assert wider is not None and 2 * 0.5 <= wider <= 2 * 0.8


def test_no_opening_is_searched_without_a_hole_parameter_or_room_in_the_wall(r9_take: list[Sample]) -> None:
    scene = load_scene("lhole", {"radius": 9.0})
    assert opening_deficit(replace(scene, source="file"), r9_take, 1, largest=3.0) is None
    assert opening_deficit(load_scene("lhole", {"radius": 29.5}), r9_take, 1, largest=3.0) is None

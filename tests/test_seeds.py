"""From rough path to seeds: which samples are kept, and what their seeds are, measured against the world.

Rough paths are written out here along the lhole r5 wall (its -x face at x = -3.5, the part's long arm
reaching 13.5 in +x from its origin), so the expected samples follow from the geometry; the shipped r5
recording gives the statistics of many retractions.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner.budget import Stop
from planner.retraction import Retraction, RetractionParams, retract
from planner.seeds import (
    CLOSE_FACTOR,
    CLOSE_SLACK,
    FAR_FACTOR,
    FAR_SLACK,
    SeedParams,
    make_seeds,
    seeds_from,
    select_samples,
)
from sim import ParameterError, World, load_scene
from sim.recording import load_recording
from sim.space import ConfigLike
from tests.geometry_model import penetration as model_penetration

RECORDINGS = Path(__file__).resolve().parent.parent / "recordings"


@pytest.fixture(scope="module")
def world(lhole5_module: World) -> World:
    return lhole5_module


@pytest.fixture(scope="module")
def r5_configs() -> list[tuple[float, ...]]:
    return [s.q for s in load_recording(RECORDINGS / "lhole_r5.jsonl").samples]


def _line(x0: float, y0: float, x1: float, y1: float, n: int) -> list[list[float]]:
    """``n`` + 1 samples from (x0, y0) to (x1, y1), yaw 0 (steps exact in binary for quarter-unit steps)."""
    return [[x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n, 0.0] for i in range(n + 1)]


# -- parameters -----------------------------------------------------------------------------------


@pytest.mark.parametrize("field", ["free_spacing", "contact_spacing", "reseed_spacing"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_a_spacing_that_is_not_positive_is_a_parameter_error(field: str, value: float) -> None:
    with pytest.raises(ParameterError, match=r"^seed spacings must be > 0$"):
        SeedParams(**{field: value})


def test_a_negative_duplicate_distance_is_a_parameter_error_and_zero_is_allowed() -> None:
    with pytest.raises(ParameterError, match=r"^seed spacings must be > 0$"):
        SeedParams(duplicate_distance=-1e-9)
    assert SeedParams(duplicate_distance=0.0).duplicate_distance == 0.0
    tiny = SeedParams(free_spacing=1e-9, contact_spacing=1e-9, reseed_spacing=1e-9)
    assert tiny.free_spacing == tiny.contact_spacing == tiny.reseed_spacing == 1e-9


def test_the_default_spacings_are_denser_in_contact_and_when_reseeding() -> None:
    # the docstring's ordering, which the pipeline relies on: re-seeding falls between contact seeds
    d = SeedParams()
    assert d.reseed_spacing < d.contact_spacing < d.free_spacing
    assert 0.0 < d.duplicate_distance < d.reseed_spacing


# -- which samples --------------------------------------------------------------------------------


def test_free_samples_are_kept_once_the_part_has_travelled_the_free_spacing(world: World) -> None:
    path = _line(-44.0, 0.0, -20.0, 0.0, 96)  # 0.25 a step, the part's +x end 3 or more from the wall
    assert all(model_penetration(q, 5.0) < -2.9 for q in path)
    picked = select_samples(world, path, SeedParams())
    # every 6.0 of travel, the travel reaching exactly the spacing counts
    assert [i for i, _, _ in picked] == [0, 24, 48, 72, 96]
    assert all(pen == 0.0 for _, _, pen in picked)
    # start and goal are kept whatever the spacing: the goal 1.6 after the last kept sample here
    assert [i for i, _, _ in select_samples(world, path, SeedParams(free_spacing=10.0))] == [0, 40, 80, 96]
    assert [i for i, _, _ in select_samples(world, path, SeedParams(free_spacing=100.0))] == [0, 96]
    # a contact margin beyond the world's query distance (4): the wall is "near" from 6 off (x > -23)
    wide = select_samples(world, path, SeedParams(contact_margin=6.0))
    assert [i for i, _, _ in wide] == [0, 24, 48, 72, 85, 89, 93, 96]


def test_samples_near_the_wall_are_kept_every_contact_spacing(world: World) -> None:
    # sliding up along the wall's -x face 0.5 off it: near (below the contact margin) all the way
    path = _line(-17.5, 10.0, -17.5, 20.0, 40)
    assert all(-0.5 - 1e-9 <= model_penetration(q, 5.0) <= -0.5 + 1e-9 for q in path)
    picked = select_samples(world, path, SeedParams())
    assert [i for i, _, _ in picked] == list(range(0, 41, 4))
    assert all(d == pytest.approx(0.5, abs=1e-6) and pen == 0.0 for _, d, pen in picked)
    # a contact margin below the gap makes the same samples free: kept every free spacing
    assert [i for i, _, _ in select_samples(world, path, SeedParams(contact_margin=0.25))] == [0, 24, 40]


def test_samples_inside_the_wall_are_kept_densely_with_their_penetration(world: World) -> None:
    path = _line(-16.5, 10.0, -16.5, 20.0, 40)  # 0.5 deep in the top wall all the way
    picked = select_samples(world, path, SeedParams())
    assert [i for i, _, _ in picked] == list(range(0, 41, 4))
    for i, d, pen in picked:
        assert pen == pytest.approx(model_penetration(path[i], 5.0), abs=world.scene.tolerance)
        assert d == pytest.approx(-pen)


def test_a_take_is_thinned_as_the_rule_says_with_no_check_of_a_sample_too_close_to_matter(
    world: World, r5_configs: list[tuple[float, ...]]
) -> None:
    # the rule applied plainly, every sample checked: what select_samples must pick, with fewer checks
    params = SeedParams()
    want: list[int] = []
    last: ConfigLike | None = None
    for i, q in enumerate(r5_configs):
        d = world.signed_distance(q, params.contact_margin)
        spacing = params.contact_spacing if d < params.contact_margin else params.free_spacing
        if last is None or i == len(r5_configs) - 1 or world.distance_bound(last, q) >= spacing:
            want.append(i)
            last = q
    c0 = world.collision_checks
    picked = select_samples(world, r5_configs, params)
    checks = world.collision_checks - c0
    assert [i for i, _, _ in picked] == want
    assert len(want) <= checks < len(r5_configs) / 2  # the take is sampled far finer than a unit of travel


def test_a_rough_path_of_fewer_than_two_samples_is_a_parameter_error(world: World) -> None:
    with pytest.raises(ParameterError, match=r"^a rough path needs at least two samples$"):
        select_samples(world, [[-30.0, 0.0, 0.0]], SeedParams())
    assert [i for i, _, _ in select_samples(world, [[-30.0, 0.0, 0.0], [-30.0, 0.0, 0.0]], SeedParams())] == [0, 1]


# -- the seeds ------------------------------------------------------------------------------------


def test_free_samples_are_seeds_as_captured_and_samples_inside_are_retracted_out(world: World) -> None:
    # free along y = 10, then into the top wall 0.5 deep, sliding up it, and back out
    path = (
        _line(-30.0, 10.0, -16.5, 10.0, 54) + _line(-16.5, 10.25, -16.5, 20.0, 39) + _line(-17.5, 20.0, -30.0, 20.0, 50)
    )
    seeds, retractions = make_seeds(world, path, SeedParams(), RetractionParams(), np.random.default_rng(0))
    assert seeds[0].sample_index == 0 and seeds[-1].sample_index == len(path) - 1
    assert [s.sample_index for s in seeds] == sorted({s.sample_index for s in seeds})
    contact = [s for s in seeds if s.kind == "contact"]
    assert len(contact) >= 9  # the stretch in the wall: 9.75 long at the contact spacing
    assert [(i, r.q) for i, r in retractions] == [(s.sample_index, s.q) for s in contact]
    for s in seeds:
        sample = path[s.sample_index]
        depth = model_penetration(sample, 5.0)
        if s.kind == "free":
            assert depth < 0.0 and s.valid and s.original_penetration == 0.0 and s.retraction is None
            assert s.q == tuple(sample)
        else:
            # in the wall, or touching it (read inside by a hair: only clearly free samples are kept)
            assert depth > -1e-9
            assert s.original_penetration == pytest.approx(max(0.0, depth), abs=world.scene.tolerance)
            assert s.retraction is not None and s.retraction.success and s.valid
            # out, by the model too, and near the sample (the nearest way out is 0.5 back along -x)
            assert model_penetration(s.q, 5.0) <= world.scene.tolerance + 1e-6 and world.is_valid(s.q)
            assert world.distance_bound(sample, s.q) <= FAR_FACTOR * s.original_penetration + FAR_SLACK


def test_a_free_sample_out_of_bounds_is_brought_back_in(world: World) -> None:
    # nothing to touch at x < -45, but the bounds end there: such a sample is no valid seed as it is
    # (0.5 out: brought back in, it stays within the far bound of a free sample, FAR_SLACK)
    path = [[-40.0, 0.0, 0.0], [-43.0, 0.0, 0.0], [-45.5, 0.0, 0.0], [-43.0, 0.0, 0.0], [-40.0, 0.0, 0.0]]
    assert world.signed_distance(path[2]) > 0.0 and not world.in_bounds(path[2])
    seeds, _ = make_seeds(world, path, SeedParams(free_spacing=1.0), RetractionParams(), np.random.default_rng(0))
    assert [s.sample_index for s in seeds] == [0, 1, 2, 3, 4]
    out = [s for s in seeds if not world.in_bounds(path[s.sample_index])]
    assert out and all(s.kind == "contact" for s in out)
    for s in seeds:
        assert s.valid and world.in_bounds(s.q) and world.is_valid(s.q)


def test_a_duplicate_sample_is_one_seed_and_the_goal_is_kept_itself(world: World) -> None:
    a, m, b = [-30.0, 0.0, 0.0], [-27.0, 0.0, 0.0], [-24.0, 0.0, 0.0]
    goal = [-24.0, 0.0005, 0.0]  # within the duplicate distance of b
    params = SeedParams(free_spacing=3.0)
    seeds, _ = make_seeds(world, [a, m, b, goal], params, RetractionParams(), np.random.default_rng(0))
    assert [s.sample_index for s in seeds] == [0, 1, 3]  # the goal replaces the last seed, b
    assert seeds[-1].q == tuple(goal) and seeds[1].q == tuple(m)
    # a duplicate in the middle (kept by a spacing finer than the duplicate distance) is dropped, and
    # the seeds after it still come
    a2 = [-30.0, 0.0005, 0.0]
    fine = SeedParams(free_spacing=1e-4, duplicate_distance=1e-3)
    seeds, _ = make_seeds(world, [a, a2, m, b], fine, RetractionParams(), np.random.default_rng(0))
    assert [s.sample_index for s in seeds] == [0, 2, 3]
    # at exactly the duplicate distance, two seeds are one
    seeds, _ = make_seeds(
        world,
        [a, b, [-23.5, 0.0, 0.0]],
        SeedParams(duplicate_distance=0.5),
        RetractionParams(),
        np.random.default_rng(0),
    )
    assert [s.sample_index for s in seeds] == [0, 2]


def test_neighbouring_seeds_in_contact_move_with_the_rough_path(
    world: World, r5_configs: list[tuple[float, ...]]
) -> None:
    # each retraction starts from the previous one's correction: consecutive contact seeds are as far
    # apart as their samples, not scattered around the obstacle (the median excess is 0.04 at most
    # over these rng seeds with the hint, 0.2 to 0.25 without it, when this was written)
    for rng_seed in range(3):
        seeds, _ = make_seeds(world, r5_configs, SeedParams(), RetractionParams(), np.random.default_rng(rng_seed))
        pairs = [(a, b) for a, b in zip(seeds, seeds[1:]) if a.kind == b.kind == "contact"]
        assert len(pairs) >= 20
        excess = [
            world.distance_bound(a.q, b.q)
            - world.distance_bound(r5_configs[a.sample_index], r5_configs[b.sample_index])
            for a, b in pairs
        ]
        assert np.median(excess) < 0.1, rng_seed


def test_a_retraction_that_went_far_is_retried_and_the_nearest_kept(
    world: World, r5_configs: list[tuple[float, ...]]
) -> None:
    # one descent throws the part well past the surface now and then; the retries keep the nearest
    # (4 of 38 contact seeds moved more than the retry bound with them, 21 to 27 without, when written)
    for rng_seed in range(3):
        seeds, _ = make_seeds(world, r5_configs, SeedParams(), RetractionParams(), np.random.default_rng(rng_seed))
        contact = [s for s in seeds if s.kind == "contact"]
        assert len(contact) >= 30
        moved = [world.distance_bound(r5_configs[s.sample_index], s.q) for s in contact]
        over = sum(m > CLOSE_FACTOR * s.original_penetration + CLOSE_SLACK for m, s in zip(moved, contact))
        assert over <= len(contact) // 4, rng_seed


def test_a_seed_thrown_far_from_its_sample_is_not_valid_and_guides_no_other(
    world: World, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a retraction that lands far away (here: in free space 20 back) is a valid configuration but no
    # guide for the connection: the seed is kept for the log, marked not valid
    path = _line(-16.5, 10.0, -16.5, 12.0, 2)
    hints: list[ConfigLike | None] = []

    def far(w: World, q: ConfigLike, params: RetractionParams, rng: np.random.Generator, **kw: Any) -> Retraction:
        hints.append(kw.get("hint"))
        return retract(w, [-36.5, float(q[1]), 0.0], params, rng, stop=kw.get("stop"))

    monkeypatch.setattr("planner.seeds.retract", far)
    picked = select_samples(world, path, SeedParams())
    found: list[tuple[int, Retraction]] = []
    seeds = seeds_from(world, path, picked, RetractionParams(), np.random.default_rng(0), found)
    assert [s.sample_index for s in seeds] == [0, 1, 2] and len(found) == 3
    for s, (i, r) in zip(seeds, found):
        assert s.kind == "contact" and s.retraction is r and r.success and s.sample_index == i
        assert s.valid is False and s.q == r.q and world.is_valid(s.q)
        assert s.original_penetration == pytest.approx(model_penetration(path[i], 5.0), abs=world.scene.tolerance)
    assert hints == [None] * len(hints)  # a far correction is not carried to the next sample


def test_no_seeds_past_the_deadline(world: World) -> None:
    path = _line(-16.5, 10.0, -16.5, 20.0, 40)
    picked = select_samples(world, path, SeedParams())
    found: list[tuple[int, Retraction]] = []
    rng = np.random.default_rng(0)
    assert seeds_from(world, path, picked, RetractionParams(), rng, found, stop=Stop(-math.inf)) == [] and found == []
    assert len(seeds_from(world, path, picked, RetractionParams(), rng, found, stop=Stop(math.inf))) == len(picked)


def test_seeding_ends_at_its_budgets_check_count(world: World) -> None:
    path = _line(-16.5, 10.0, -16.5, 20.0, 40)  # the long arm's end 0.5 into the wall: every sample retracted
    picked = select_samples(world, path, SeedParams())
    c0 = world.collision_checks
    seeds_from(world, path, picked, RetractionParams(), np.random.default_rng(0), [])
    budget = (world.collision_checks - c0) // 3
    c0 = world.collision_checks
    found: list[tuple[int, Retraction]] = []
    seeds = seeds_from(
        world, path, picked, RetractionParams(), np.random.default_rng(0), found, stop=Stop(checks=c0 + budget)
    )
    # the descent under way ends (a trial and its landing at most) and no other starts
    assert budget <= world.collision_checks - c0 <= budget + 2 + 30
    assert 0 < len(seeds) < len(picked) and [s.sample_index for s in seeds] == [i for i, _, _ in picked[: len(seeds)]]
    assert [i for i, _ in found] == [s.sample_index for s in seeds]


class _Spy:
    """`retract` as the seeds call it, recording each call's sample, hint and outcome."""

    def __init__(self) -> None:
        self.calls: list[tuple[tuple[float, ...], ConfigLike | None, Retraction]] = []

    def __call__(
        self,
        w: World,
        q: ConfigLike,
        params: RetractionParams,
        rng: np.random.Generator,
        *,
        hint: ConfigLike | None = None,
        stop: Stop | None = None,
    ) -> Retraction:
        r = retract(w, q, params, rng, hint=hint, stop=stop)
        self.calls.append((tuple(float(v) for v in q), hint, r))
        return r


def test_only_a_retraction_that_went_far_is_retried_and_the_nearest_try_is_the_seed(
    world: World, r5_configs: list[tuple[float, ...]], monkeypatch: pytest.MonkeyPatch
) -> None:
    spy = _Spy()
    monkeypatch.setattr("planner.seeds.retract", spy)
    retried = failed = 0
    for params in (RetractionParams(), RetractionParams(max_iterations=3)):  # the second fails on deep samples
        spy.calls.clear()
        seeds, _ = make_seeds(world, r5_configs, SeedParams(), params, np.random.default_rng(0))
        by_sample: dict[tuple[float, ...], list[Retraction]] = {}
        for q, _, r in spy.calls:
            by_sample.setdefault(q, []).append(r)
        contact = [s for s in seeds if s.kind == "contact"]
        assert len(by_sample) == len(contact)
        for s in contact:
            q = tuple(world.normalize(r5_configs[s.sample_index]).tolist())
            tries = by_sample[q]
            first = tries[0]
            went_far = (
                first.success and world.distance_bound(q, first.q) > CLOSE_FACTOR * s.original_penetration + CLOSE_SLACK
            )
            # a failed descent would only fail again, a near one is kept: one try; a far one gets two more
            assert len(tries) == (3 if went_far else 1), s.sample_index
            retried += went_far
            moved = [world.distance_bound(q, r.q) for r in tries if r.success]
            if moved:
                assert world.distance_bound(q, s.q) == min(moved)
            else:
                assert not s.valid and s.q == first.q
                failed += 1
    assert failed >= 1
    assert retried >= 3  # (6 of 38 samples with the default parameters when this was written)


def test_in_3d_only_the_translation_of_a_correction_carries_over(monkeypatch: pytest.MonkeyPatch) -> None:
    # the part's +x end 0.5 deep in the plate beside the hole, sliding along +y: each retraction turns
    # the part a little too, but the next one starts from its own sample's orientation
    spy = _Spy()
    monkeypatch.setattr("planner.seeds.retract", spy)
    path = [[-16.5, 10.0 + 0.25 * i, 0.0, 0.0, 0.0, 0.0, 1.0] for i in range(41)]
    with World(load_scene("lhole3d", {"radius": 5.0})) as w3:
        assert all(model_penetration(q, 5.0) == pytest.approx(0.5, abs=1e-9) for q in path)
        seeds, _ = make_seeds(w3, path, SeedParams(), RetractionParams(), np.random.default_rng(0))
        assert all(s.valid and model_penetration(s.q, 5.0) <= w3.scene.tolerance + 1e-6 for s in seeds)
        hinted = [(q, np.asarray(h)) for q, h, _ in spy.calls if h is not None]
        assert len(hinted) >= 5
        for q, hint in hinted:
            assert np.allclose(hint[3:], q[3:], atol=1e-12)
        turned = sum(not np.allclose(s.q[3:], path[s.sample_index][3:], atol=1e-6) for s in seeds)
        assert turned >= 1  # the corrections did turn the part

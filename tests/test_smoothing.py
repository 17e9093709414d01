"""Greedy shortcuts, the deviation measure and the nearest pair of two trees: valid, shorter, exact."""

from __future__ import annotations

import numpy as np
import pytest

from planner.pipeline import InteractivePlanner
from planner.smoothing import RoughPath, shortcut, smooth_within
from sim import World
from sim.recording import load_recording
from sim.space import interpolate
from tests.geometry_model import path_penetration
from tests.test_pipeline import RECORDINGS, SLIP


def _dense_path_through_the_hole(world: World) -> list[list[float]]:
    """A valid path through the r5 hole (the pipeline's, on the shipped recording), 8 vertices per motion."""
    rec = load_recording(RECORDINGS / "lhole_r5.jsonl")
    rep = InteractivePlanner(world, seed=1).plan(rec.samples, max_penetration=rec.header.max_penetration).report
    assert rep.success
    out: list[list[float]] = []
    for a, b in zip(rep.path, rep.path[1:]):
        out.extend(interpolate(world.space, a, b, k / 8).tolist() for k in range(8))
    out.append(list(rep.path[-1]))
    return out


def test_free_space_collapses_to_one_straight_motion(lhole5: World) -> None:
    path = [[-40.0, 30.0 - i, 0.0] for i in range(15)]  # far from the wall, all free
    assert lhole5.check_path(path).valid
    out = shortcut(lhole5, path)
    assert len(out) == 2
    assert np.allclose(out[0], path[0]) and np.allclose(out[-1], path[-1])


def test_shortcuts_stay_valid_and_never_cut_through_the_wall(lhole5: World) -> None:
    path = _dense_path_through_the_hole(lhole5)
    assert lhole5.check_path(path).valid
    out = shortcut(lhole5, path)
    assert 2 < len(out) < len(path)  # shortened, but start to goal is not one straight motion
    assert np.allclose(out[0], path[0]) and np.allclose(out[-1], path[-1])
    assert lhole5.check_path(out).valid
    # an independent model agrees: nothing deeper than what can slip between two checks
    assert path_penetration([list(q) for q in out], radius=5.0) <= SLIP
    # every kept vertex is one of the input's, in order
    idx = [next(i for i, q in enumerate(path) if np.allclose(q, v)) for v in out]
    assert idx == sorted(idx)


def test_smoothing_keeps_a_window_whose_shortcut_strays_from_the_user(lhole5: World) -> None:
    path = _dense_path_through_the_hole(lhole5)
    rough = RoughPath(lhole5, [s.q for s in load_recording(RECORDINGS / "lhole_r5.jsonl").samples])
    free = smooth_within(lhole5, path, rough, limit=1e9)
    tight = smooth_within(lhole5, path, rough, limit=0.0)
    assert len(free) < len(path)
    # a zero limit only takes shortcuts that add no deviation to their window
    assert rough.deviation(tight)["max"] <= rough.deviation(path)["max"] + 1e-9
    assert lhole5.check_path(tight).valid and lhole5.check_path(free).valid
    # a middle limit: every jump that is not one of the path's own motions stays within it
    mid = smooth_within(lhole5, path, rough, limit=1.0)
    own = {(tuple(a), tuple(b)) for a, b in zip(path[:-1], path[1:])}
    for a, b in zip(mid[:-1], mid[1:]):
        if (tuple(a), tuple(b)) not in own:
            assert rough.deviation([a, b])["max"] <= 1.0 + 1e-9


def test_nearest_pair_of_two_large_trees_is_the_brute_force_one() -> None:
    from planner.connect import nearest_pair, pairwise_distance

    rng = np.random.default_rng(5)
    for space, dim in (("se2", 3), ("se3", 7)):
        a, b = rng.normal(size=(1500, dim)) * 10, rng.normal(size=(1200, dim)) * 10  # 1.8M pairs: k-d tree path
        if space == "se3":
            for q in (a, b):
                q[:, 3:] /= np.linalg.norm(q[:, 3:], axis=1, keepdims=True)
        i, j = nearest_pair(space, 5.0, a, b)
        brute = min(float(pairwise_distance(space, 5.0, a[k : k + 300], b).min()) for k in range(0, len(a), 300))
        assert float(pairwise_distance(space, 5.0, a[i : i + 1], b[j : j + 1])[0, 0]) == pytest.approx(brute, abs=1e-12)

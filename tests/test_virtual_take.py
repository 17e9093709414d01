"""The virtual user's take through the real headless teleop loop: it gets through the hole to the goal."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from haptics.devices.scripted import ScriptedDevice
from haptics.proxy import PhysicsProxy
from haptics.session import run_session
from passage.virtual_take import take_max_penetration, virtual_take
from sim import SceneError, SceneSpec, World, load_scene
from sim.recording import Recording, load_recording
from sim.spec import penetration_limit

REPO = Path(__file__).resolve().parents[1]

# A configuration of the L in the radius-5 hole, tilted as the virtual user's way (planned
# at radius 6) passes it: the long arm sinks about 0.65 into both wall halves at once.
IN_HOLE = (-10.05, 6.06, -0.86)


def _goal_gap(scene: SceneSpec, q: tuple[float, ...]) -> tuple[float, float]:
    """Position distance [scene units] and rotation angle [rad] from ``q`` to the scene's goal."""
    a, g = np.asarray(q), np.asarray(scene.goal)
    k = len(scene.bounds_low)
    dist = float(np.linalg.norm(a[:k] - g[:k]))
    if scene.space == "se2":
        return dist, abs((a[2] - g[2] + math.pi) % (2 * math.pi) - math.pi)
    dot = abs(float(np.dot(a[3:] / np.linalg.norm(a[3:]), g[3:] / np.linalg.norm(g[3:]))))
    return dist, 2.0 * math.acos(min(1.0, dot))


def _check_take(scene: SceneSpec, take: Recording, script: Recording, max_pen: float) -> None:
    """The take ends at the goal, within the relaxed rules, along the script (re-checked by the world)."""
    samples = take.samples
    dist, angle = _goal_gap(scene, samples[-1].q)
    assert dist < 0.1 and angle < 0.02, f"the take ends {dist:.3g} from the goal"
    with World(scene) as world:
        # sample by sample, by the world's own penetration query, not the loop's record
        depths = [world.penetration(s.q) for s in samples]
        assert max(depths) <= max_pen + scene.tolerance
        assert max(depths) > 0.1  # it did sink into the wall on the way
        wholes = {o.name: o.whole for o in scene.obstacles}
        touched = [{wholes[c.obstacle] for c in world.contacts(s.q, 0.0) if c.depth > scene.tolerance} for s in samples]
        assert max(len(t) for t in touched) == 1
    # the part went where the rough path goes: every script configuration is near the take
    take_pos = np.array([s.q[: len(scene.bounds_low)] for s in samples])
    script_pos = np.array([s.q[: len(scene.bounds_low)] for s in script.samples])
    nearest = np.min(np.linalg.norm(script_pos[:, None, :] - take_pos[None, :, :], axis=2), axis=1)
    assert float(nearest.max()) < 1.0


@pytest.mark.parametrize(
    "name",
    [
        "lhole_r5_two_sided.jsonl",  # sinks into both halves of the wall in the hole
        "lhole_r10_under_the_wall.jsonl",  # slides the short arm under the wall's face
        "lhole3d_r5.jsonl",
    ],
)
def test_the_virtual_users_way_gets_through_the_teleop_loop_to_the_goal(name: str, tmp_path: Path) -> None:
    # The defects: the loop counted the two halves of the holed wall as two obstacles and undid
    # every step into the hole, where the way (planned a unit wider) sinks into both; and a
    # contact point PyBullet kept from the wall's side face pushed back with the whole pull
    # while the arm slid under the wall. The takes ended left of the wall, 21 to 36 from the goal.
    script = load_recording(REPO / "recordings" / name)
    scene = script.scene_spec()
    max_pen = take_max_penetration(scene, script.header.max_penetration)
    device = ScriptedDevice(scene.space, script.configs)
    with World(scene) as world:
        result = run_session(world, device, max_penetration=max_pen, out=tmp_path / "take.jsonl", max_seconds=60)
    assert result.ended_by == "quit" and device.skipped == 0
    _check_take(scene, load_recording(tmp_path / "take.jsonl", scene=scene), script, max_pen)


def test_virtual_take_plans_and_drives_the_loop_as_the_demo_does(tmp_path: Path) -> None:
    scene = load_scene("lhole", {"radius": 5.0})
    take = virtual_take(scene, seed=1, out_dir=tmp_path)
    assert take.session.ended_by == "quit"
    assert take.path == tmp_path / "rough.jsonl" and take.path.is_file()
    script = load_recording(tmp_path / "script.jsonl", scene=scene)
    assert len(script.samples) == len(take.script.samples)
    _check_take(scene, take.recording, script, take.max_penetration)
    assert take.max_penetration <= penetration_limit(scene)
    assert take.user_s == take.plan_s + take.loop_s and take.loop_s > 0 and take.plan_s > 0


def test_virtual_take_without_a_folder_leaves_no_file() -> None:
    scene = load_scene("lhole", {"radius": 9.0})
    take = virtual_take(scene, seed=3)
    assert take.path is None and take.recording.path is not None
    assert not Path(take.recording.path).exists()
    assert len(take.recording.samples) > 10


def _one_step_in_the_hole(scene: SceneSpec) -> tuple[bool, float]:
    with World(scene) as world:
        proxy = PhysicsProxy(world, max_penetration=1.0, start=np.asarray(IN_HOLE))
        state = proxy.step(np.zeros(3))
        proxy.close()
        return state.blocked, world.penetration(state.q)


def test_two_pieces_of_one_wall_are_one_obstacle_but_two_obstacles_are_not() -> None:
    scene = load_scene("lhole", {"radius": 5.0})
    with World(scene) as world:
        sunk = {c.obstacle: c.depth for c in world.contacts(IN_HOLE, 0.0)}
    assert sunk["wall_top"] > 0.5 and sunk["wall_bottom"] > 0.5  # both halves, under the max of 1.0
    blocked, depth = _one_step_in_the_hole(scene)
    assert not blocked and depth <= 1.0
    # the same boxes as two separate obstacles: the rule "one obstacle at a time" pushes back
    apart = replace(scene, obstacles=tuple(replace(o, group=None) for o in scene.obstacles))
    blocked_apart, _ = _one_step_in_the_hole(apart)
    assert blocked_apart


def test_the_take_max_penetration_is_the_scripts_depth_within_the_limit() -> None:
    scene = load_scene("lhole", {"radius": 5.0})
    assert take_max_penetration(scene, 0.2) == 1.0
    assert take_max_penetration(scene, 1.2) == pytest.approx(1.2)
    assert take_max_penetration(scene, 5.0) == penetration_limit(scene)


def test_a_scene_file_groups_obstacles_into_one_for_the_rules() -> None:
    from sim.scene_file import parse_scene

    data = {
        "space": "se2",
        "start": [-10.0, 0.0, 0.0],
        "goal": [10.0, 0.0, 0.0],
        "bounds": {"low": [-20.0, -20.0], "high": [20.0, 20.0]},
        "part": {"shapes": [{"box": [1.0, 1.0, 1.0]}]},
        "obstacles": [
            {"name": "upper", "group": "wall", "shapes": [{"box": [1.0, 5.0, 5.0], "position": [0.0, 8.0, 0.0]}]},
            {"name": "lower", "group": "wall", "shapes": [{"box": [1.0, 5.0, 5.0], "position": [0.0, -8.0, 0.0]}]},
            {"name": "post", "shapes": [{"box": [1.0, 1.0, 5.0], "position": [5.0, 15.0, 0.0]}]},
        ],
    }
    scene = parse_scene(data, path=Path("grouped.toml"), check=False)
    assert [o.whole for o in scene.obstacles] == ["wall", "wall", "post"]
    bad = {**data, "obstacles": [{**data["obstacles"][0], "group": 3}]}  # type: ignore[dict-item]
    with pytest.raises(SceneError, match=r"obstacles\[0\]\.group"):
        parse_scene(bad, path=Path("bad.toml"), check=False)
    shipped = load_scene(str(REPO / "scenes" / "lhole3d_mesh.toml"))
    assert {o.whole for o in shipped.obstacles} == {"plate"}


def test_the_benchmarks_interactive_row_comes_from_the_virtual_take(monkeypatch: pytest.MonkeyPatch) -> None:
    import passage.virtual_take as vt
    from bench.harness import INTERACTIVE, BenchTask, run_task

    takes: list[vt.Take] = []

    def spy(scene: SceneSpec, **kw: object) -> vt.Take:
        takes.append(virtual_take(scene, **kw))  # type: ignore[arg-type]
        return takes[-1]

    monkeypatch.setattr(vt, "virtual_take", spy)
    row = run_task(BenchTask("lhole", (("radius", 8.0),), 8.0, INTERACTIVE, 1, 2, 30.0))
    assert len(takes) == 1 and takes[0].session.steps > 0  # the teleop loop ran
    assert row.error == "" and row.success
    assert row.user_s == takes[0].user_s

"""A virtual user's take: it finds its way, then drives the teleop loop headless, as a person would.

Shared by ``passage demo`` and the benchmark's interactive rows, so both plan
from the same kind of capture: the virtual user (`planner.virtual_user`)
plans a rough path in a loosened copy of the scene, and a scripted device
(`haptics.devices.scripted.ScriptedDevice`) follows it through the very
teleop loop a gamepad drives (`haptics.session.run_session`, the physics
proxy with its relaxed rules), headless and as fast as the machine allows.
The take is what that loop records, not the script.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

from haptics.devices.scripted import ScriptedDevice
from haptics.proxy import ProxyParams
from haptics.session import SessionResult, run_session
from planner.guided_user import SEARCH_LABEL, Guide, GuidedUserParams, guided_capture
from planner.virtual_user import VirtualUserParams, VirtualUserPath, capture
from sim import SceneSpec, World
from sim.recording import Recording, load_recording, write_recording
from sim.spec import penetration_limit

#: Simulated time [s] after which a take is cut: a way that gets through takes well under 30 s; a
#: blocked one gives up each target in turn, which at a few hundred targets can take many minutes.
MAX_TAKE_S = 120.0
#: The virtual user's max penetration is at least this [scene units] (or the scene's limit, if thinner).
MIN_MAX_PENETRATION = 1.0


@dataclass(frozen=True)
class Take:
    """One capture by the virtual user through the headless teleop loop.

    Attributes:
        recording: The take as recorded by the loop (loaded back from its file).
        script: What the virtual user planned and followed.
        session: The loop's statistics (steps, blocked steps, rates, why it ended).
        max_penetration: The max penetration [scene units] the loop enforced.
        skipped: Script configurations the virtual user gave up as blocked.
        plan_s: Wall-clock time the virtual user took to find its way [s] (its
            planners, in the loosened scene; `VirtualUserPath.user_s`).
        loop_s: Wall-clock time of the headless teleop loop [s].
        path: The take's file, or None when it was written to a temporary folder.
        user: Which user made the take: `planner.guided_user.SEARCH_LABEL` (the knowledge-free
            user, who searched a loosened scene) or the `Guide.label` of the route a guided user followed.
    """

    recording: Recording
    script: VirtualUserPath
    session: SessionResult
    max_penetration: float
    skipped: int
    plan_s: float
    loop_s: float
    path: Path | None
    user: str = SEARCH_LABEL

    @property
    def user_s(self) -> float:
        """The user's time [s]: finding the way plus driving the loop (wall clock, both)."""
        return self.plan_s + self.loop_s


def take_max_penetration(scene: SceneSpec, script_depth: float) -> float:
    """The max penetration [scene units] the virtual user sets for ``scene``.

    Its script's deepest sample ``script_depth``, at least
    ``MIN_MAX_PENETRATION``, never above the proxy's limit
    (`sim.spec.penetration_limit`).
    """
    limit = penetration_limit(scene)
    return min(max(min(MIN_MAX_PENETRATION, limit), script_depth), limit)


#: A headless take draws one frame in this many (2 of the loop's 60 Hz): nobody watches it, so
#: the frames only keep the window's drawing in the loop the user runs, and the take is the same
#: however many are drawn. Drawing was most of a take's time: Twistycool's loop took 70 s drawing
#: every frame and 43 s drawing one in 4; on alpha-1.5 (42 pieces, each outlined in three views)
#: one in 4 was 60 % of the loop (docs/benchmarks.md).
HEADLESS_DRAW_EVERY = 30


def virtual_take(
    scene: SceneSpec,
    *,
    seed: int | None,
    out_dir: str | Path | None = None,
    user_params: VirtualUserParams | None = None,
    proxy_params: ProxyParams | None = None,
    max_seconds: float | None = MAX_TAKE_S,
    guide: Guide | None = None,
    guided_params: GuidedUserParams | None = None,
) -> Take:
    """The virtual user finds its way through ``scene`` and drives the teleop loop headless along it.

    Args:
        scene: The scene (at full size; the user plans in a loosened copy).
        seed: Seed of the user's planner and hand.
        out_dir: Folder for ``script.jsonl`` (the plan followed) and
            ``rough.jsonl`` (the take), both replaced if there; None: a
            temporary folder, removed before returning.
        user_params: How the virtual user loosens the scene and moves.
        proxy_params: Physics settings of the teleop proxy.
        max_seconds: Stop the loop after this much simulated time [s] (None: only when the script ends).
        guide: The route a guided user follows (`planner.guided_user`); None: the
            knowledge-free user finds its own way.
        guided_params: How the guided user's hand strays (with ``guide`` only; its hand
            is ``user_params`` when given).

    Returns:
        The take, with its timings and the loop's statistics.

    Raises:
        PassageError: the virtual user found no way, even loosened.
    """
    if guide is None:
        script = capture(scene, seed=seed, params=user_params)
    else:
        gp = guided_params or GuidedUserParams()
        if user_params is not None:
            gp = replace(gp, hand=user_params)
        script = guided_capture(scene, guide, seed=seed, params=gp)
    max_pen = take_max_penetration(scene, script.header.max_penetration)
    with tempfile.TemporaryDirectory(prefix="passage-take-") as tmp:
        folder = Path(out_dir) if out_dir is not None else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        write_recording(folder / "script.jsonl", script.header, script.samples, overwrite=True)
        rough = folder / "rough.jsonl"
        rough.unlink(missing_ok=True)  # the previous take in this folder
        device = ScriptedDevice(scene.space, [s.q for s in script.samples], name=script.header.device)
        t1 = time.perf_counter()
        with World(scene.for_feel()) as world:  # the proxy moves the part's coarse pieces
            session = run_session(
                world,
                device,
                max_penetration=max_pen,
                out=rough,
                headless=True,
                draw_every=HEADLESS_DRAW_EVERY,
                proxy_params=proxy_params,
                max_seconds=max_seconds,
            )
        loop_s = time.perf_counter() - t1
        recording = load_recording(session.recording or rough, scene=scene)
    return Take(
        recording=recording,
        script=script,
        session=session,
        max_penetration=max_pen,
        skipped=device.skipped,
        plan_s=script.user_s,
        loop_s=loop_s,
        path=rough if out_dir is not None else None,
        user=SEARCH_LABEL if guide is None else guide.label,
    )

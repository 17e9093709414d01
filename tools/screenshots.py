"""The README's pictures of what a person sees, taken from real windows on an X server (``make screenshots``).

``window OUT``: the teleop window (SDL's X11 driver, not the dummy one) in
three states, grabbed from the X server with ImageMagick's ``import``:
``window_2d.png`` (the L-hole, a virtual user pressing into the wall),
``window_3d.png`` (the 3D scene's four views) and ``failure.png`` (the Fig. 7
case, radius 2.2, planned for real: the failure screen).

``viewer OUT``: ``viewer.png``, the Rerun web viewer in a real Chromium
window showing a played recording, served by ``passage review --web``.

Run each under its own X server (``tools/screenshots.sh`` does); every
process started here is ended here.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from haptics import TopView
    from sim.spec import SceneSpec

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run as a script from any directory: the project's own code

#: Chromium in a real window under Xvfb, software GL, nothing but loopback.
CHROMIUM_FLAGS = (
    "--no-sandbox",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--test-type",  # no "unsupported command-line flag" bar over the page
    "--window-position=0,0",
)


def grab(path: Path) -> None:
    """The whole X screen (the window fills it) as a PNG at ``path``."""
    subprocess.run(["import", "-window", "root", str(path)], check=True)


def shrink(path: Path, limit: int = 300_000) -> None:
    """Re-encode ``path`` with a 256-colour palette when it is larger than ``limit`` bytes."""
    if path.stat().st_size > limit:
        subprocess.run(["convert", str(path), "-colors", "256", f"PNG8:{path}"], check=True)


def _once(action: Callable[[], None]) -> Callable[[], bool]:
    done: list[bool] = []

    def run() -> bool:
        if not done:
            action()
            done.append(True)
        return True

    return run


def _open(scene: SceneSpec) -> TopView:
    """A real window on the X server; reopened after a close, SDL has been seen to miss it once."""
    from haptics import TopView
    from sim.errors import DeviceError

    for attempt in range(3):
        try:
            return TopView(scene)
        except DeviceError:
            if attempt == 2:
                raise
            time.sleep(1.0)
    raise AssertionError("unreachable")


def window_shots(out: Path) -> None:
    """The teleop window in a 2D session, a 3D session, and on a failed plan's screen."""
    os.environ.pop("SDL_VIDEODRIVER", None)  # the X server's window, for real
    from haptics import Frame, ScriptedDevice, run_session
    from passage.teleop_loop import teleop_loop
    from sim import World, load_scene
    from sim.recording import load_recording

    work = Path(tempfile.mkdtemp(prefix="passage-shots-"))
    # 2D: the virtual user of the shipped radius-5 take, caught pressing into the wall
    r5 = REPO / "recordings" / "lhole_r5.jsonl"
    scene = load_recording(r5).scene_spec()
    view = _open(scene)
    shot = _once(lambda: grab(out / "window_2d.png"))
    try:
        with World(scene) as world:

            def deep(frame: Frame, v: TopView) -> None:
                if frame.t > 3.0 and frame.state.penetration > 0.2 and frame.state.force_norm > 0:
                    shot()

            run_session(
                world, ScriptedDevice.from_file(r5, scene), max_penetration=1.0, out=work / "r5.jsonl",
                view=view, on_frame=deep, max_seconds=30, realtime=True,
            )  # fmt: skip
    finally:
        view.close()
    # 3D: the part driven into the plate beside the hole (the short arm does not fit), in contact
    scene3 = load_scene("lhole3d", {"radius": 5.0})
    view = _open(scene3)
    shot = _once(lambda: grab(out / "window_3d.png"))
    try:
        with World(scene3) as world:
            target = [(-25.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), (-9.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0)]

            def pressed(frame: Frame, v: TopView) -> None:
                if frame.state.force_norm > 0 and frame.t > 2.0:
                    shot()

            run_session(
                world, ScriptedDevice("se3", target, stall_s=2.0), max_penetration=1.0, out=work / "3d.jsonl",
                view=view, on_frame=pressed, max_seconds=20, realtime=True,
            )  # fmt: skip
    finally:
        view.close()
    # the Fig. 7 case: the arms are thicker than the hole; the plan fails and says why
    r22 = REPO / "recordings" / "lhole_r2.2.jsonl"
    scene22 = load_recording(r22).scene_spec()
    view = _open(scene22)
    device = ScriptedDevice.from_file(r22, scene22)
    try:

        def failure(frame: int, v: TopView) -> None:
            if frame == 10 and v.failure_layout is not None:
                grab(out / "failure.png")

        teleop_loop(
            scene22, device, view, out=work / "r22.jsonl", max_penetration=1.0, seed=1,
            choice_frames=12, animation_passes=1, on_screen=failure, say=lambda _: None,
        )  # fmt: skip
    finally:
        device.close()
        view.close()
    for name in ("window_2d.png", "window_3d.png", "failure.png"):
        if not (out / name).exists():
            raise SystemExit(f"screenshots: {name} was not taken (the state it waits for never came)")
        shrink(out / name)


def _pixels(path: Path) -> bytes:
    import pygame

    return bytes(pygame.image.tobytes(pygame.image.load(str(path)), "RGB"))


def _free_port() -> int:
    from review.viewer import free_port

    return free_port()


def viewer_shot(out: Path, chromium: str, wait: float, settle: float) -> None:
    """The Rerun web viewer, in Chromium, on a recording played through the pipeline."""
    work = Path(tempfile.mkdtemp(prefix="passage-viewer-"))
    env = {**os.environ, "RERUN_ANALYTICS": "off", "SDL_VIDEODRIVER": "dummy", "PYTHONPATH": str(REPO)}
    rrd = work / "r5.rrd"
    py = sys.executable
    # a capture through the teleop loop (the shipped take has no forces), then the pipeline on it
    take = work / "take.jsonl"
    subprocess.run(
        [py, "-m", "passage", "teleop", "--headless", "--no-plan", "--device",
         f"script:{REPO / 'recordings' / 'lhole_r5.jsonl'}", "--out", str(take)],
        cwd=REPO, env=env, check=True, stdout=subprocess.DEVNULL,
    )  # fmt: skip
    subprocess.run(
        [py, "-m", "passage", "play", str(take), "--rrd", str(rrd), "--report", str(work / "r5.report.json"),
         "--seed", "1"],
        cwd=REPO, env=env, check=False, stdout=subprocess.DEVNULL,
    )  # fmt: skip
    if not rrd.exists():
        raise SystemExit("screenshots: passage play wrote no .rrd")
    web, grpc = _free_port(), _free_port()
    review = subprocess.Popen(
        [py, "-m", "passage", "review", "--web", "--port", str(web), "--grpc-port", str(grpc), str(rrd)],
        cwd=REPO, env=env, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    browser: subprocess.Popen[bytes] | None = None
    try:
        line = review.stdout.readline() if review.stdout else ""
        if "open " not in line:
            raise SystemExit(f"screenshots: passage review printed no address ({line!r})")
        url = line.split("open ", 1)[1].split()[0]
        profile = work / "chromium-profile"
        size = os.environ.get("SHOT_SIZE", "1280,900")
        browser = subprocess.Popen(
            [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--window-size={size}", url],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
        )  # fmt: skip
        # the viewer's bundle loads under software GL, then the recording streams in (slowly here):
        # after ``settle`` seconds, wait for three grabs alike (everything arrived and drawn), at most ``wait``
        time.sleep(settle)
        end = time.monotonic() + wait
        seen: list[bytes] = []
        while True:
            grab(work / "viewer.png")
            seen.append(_pixels(work / "viewer.png"))
            if (len(seen) >= 3 and seen[-1] == seen[-2] == seen[-3]) or time.monotonic() > end:
                break
            time.sleep(15)
        shutil.copy(work / "viewer.png", out / "viewer.png")
        shrink(out / "viewer.png")
    finally:
        if browser is not None:
            os.killpg(browser.pid, signal.SIGTERM)
            try:
                browser.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(browser.pid, signal.SIGKILL)
                browser.wait()
        review.send_signal(signal.SIGTERM)
        review.wait(timeout=30)


def main() -> None:
    """Take the pictures named on the command line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=["window", "viewer"])
    p.add_argument("--out", default=str(REPO / "docs"))
    p.add_argument("--chromium", default="chromium")
    p.add_argument("--wait", type=float, default=300.0, help="most seconds the recording gets to stream in")
    p.add_argument("--settle", type=float, default=120.0, help="seconds before the first grab")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.what == "window":
        window_shots(out)
    else:
        viewer_shot(out, args.chromium, args.wait, args.settle)


if __name__ == "__main__":
    main()

"""Rough-path recordings (`.jsonl`): the one module that reads and writes them.

JSON Lines, append-only, flushed per line so a crash loses at most the last
sample. Line 1 is the header::

    {"format": "passage.recording", "version": 1, "scene": {"name": ..., "params": {...}},
     "space": "se2"|"se3", "device": ..., "max_penetration": ..., "created": ISO-8601}

Each further line is a sample ``{"t": s, "q": [...], "penetration": d, "force": [fx, fy, fz]}``.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from sim.errors import PassageError, RecordingError
from sim.scenes import load_scene
from sim.space import CONFIG_DIM, ConfigLike
from sim.spec import SceneSpec

FORMAT = "passage.recording"
VERSION = 1


@dataclass(frozen=True)
class Sample:
    """One captured configuration.

    Attributes:
        t: Capture time since the recording started [s].
        q: Configuration in the scene's space.
        penetration: Penetration depth at q when captured [scene units].
        force: Contact force cue [fx, fy, fz] (world frame, scene force units).
    """

    t: float
    q: tuple[float, ...]
    penetration: float = 0.0
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def to_json(self) -> str:
        """The sample as one JSON line (no newline)."""
        return json.dumps(
            {"t": self.t, "q": list(self.q), "penetration": self.penetration, "force": list(self.force)},
            allow_nan=False,
        )


@dataclass(frozen=True)
class RecordingHeader:
    """The first line of a recording.

    Attributes:
        scene: ``{"name": ..., "params": {...}}`` of the scene captured in.
        space: "se2" or "se3".
        device: What drove the part ("gamepad", "keyboard", "script:FILE", "virtual_user").
        max_penetration: The user's penetration limit during capture [scene units].
        created: ISO-8601 time the recording was started.
    """

    scene: dict[str, Any]
    space: str
    device: str
    max_penetration: float
    created: str = field(default_factory=lambda: _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"))

    def to_json(self) -> str:
        """The header as one JSON line (no newline)."""
        return json.dumps(
            {
                "format": FORMAT,
                "version": VERSION,
                "scene": self.scene,
                "space": self.space,
                "device": self.device,
                "max_penetration": self.max_penetration,
                "created": self.created,
            },
            allow_nan=False,
        )


@dataclass(frozen=True)
class Recording:
    """A loaded recording.

    Attributes:
        header: Its header.
        samples: Its samples, in capture order.
        warnings: What was tolerated while loading (e.g. a cut last line).
        path: Where it was read from, if a file.
    """

    header: RecordingHeader
    samples: tuple[Sample, ...]
    warnings: tuple[str, ...] = ()
    path: str | None = None

    @property
    def configs(self) -> list[tuple[float, ...]]:
        """The sampled configurations."""
        return [s.q for s in self.samples]

    def scene_spec(self) -> SceneSpec:
        """The scene the recording was captured in."""
        return load_scene(self.header.scene["name"], self.header.scene.get("params", {}))


class RecordingWriter:
    """Append samples to a new recording, one flushed line each.

    Args:
        path: File to create; an existing file is never overwritten.
        header: The header line.
        overwrite: Replace an existing file.
    """

    def __init__(self, path: str | os.PathLike[str], header: RecordingHeader, *, overwrite: bool = False) -> None:
        self.path = Path(path)
        self.header = header
        self.count = 0
        if self.path.exists() and not overwrite:
            raise RecordingError(f"{self.path}: exists; choose another --out or remove it")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f: IO[str] | None = open(self.path, "w", encoding="utf-8")  # noqa: SIM115 - closed in close()
        self._write(header.to_json())

    def _write(self, line: str) -> None:
        if self._f is None:
            raise RecordingError(f"{self.path}: recording already closed")
        self._f.write(line + "\n")
        self._f.flush()

    def append(self, sample: Sample) -> None:
        """Write one sample and flush it to the OS."""
        self._write(sample.to_json())
        self.count += 1

    def close(self) -> None:
        """Flush to disk and close (idempotent)."""
        if self._f is not None:
            self._f.flush()
            os.fsync(self._f.fileno())
            self._f.close()
            self._f = None

    @property
    def closed(self) -> bool:
        """Whether the file has been closed."""
        return self._f is None

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        self.close()


def write_recording(
    path: str | os.PathLike[str], header: RecordingHeader, samples: Iterable[Sample], *, overwrite: bool = False
) -> None:
    """Write a whole recording at once (used by the virtual user)."""
    with RecordingWriter(path, header, overwrite=overwrite) as w:
        for s in samples:
            w.append(s)


def _finite_list(value: Any, n: int | None, what: str) -> tuple[float, ...]:
    if not isinstance(value, list) or (n is not None and len(value) != n):
        raise RecordingError(f"{what} must be a list of {n} numbers, got {value!r}"[:200])
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise RecordingError(f"{what} must hold finite numbers, got {v!r}"[:200])
        out.append(float(v))
    return tuple(out)


def _number(obj: dict[str, Any], key: str, where: str, *, default: float | None = None) -> float:
    if key not in obj:
        if default is not None:
            return default
        raise RecordingError(f"{where}: missing field {key!r}")
    v = obj[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise RecordingError(f"{where}: {key!r} must be a finite number, got {v!r}"[:200])
    return float(v)


def parse_header(line: str, where: str) -> RecordingHeader:
    """Validate and parse a header line."""
    try:
        obj = json.loads(line)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise RecordingError(f"{where}: line 1 is not JSON; a recording starts with its header") from None
    if not isinstance(obj, dict):
        raise RecordingError(f"{where}: line 1 must be a JSON object (the header)")
    if obj.get("format") != FORMAT:
        raise RecordingError(f"{where}: not a recording (format must be {FORMAT!r}, got {obj.get('format')!r})"[:200])
    if obj.get("version") != VERSION:
        raise RecordingError(
            f"{where}: unsupported version {obj.get('version')!r}; this Passage reads version {VERSION}"
        )
    scene = obj.get("scene")
    if not isinstance(scene, dict) or not isinstance(scene.get("name"), str):
        raise RecordingError(f"{where}: header 'scene' must be {{name, params}}")
    params = scene.get("params", {})
    if not isinstance(params, dict) or not all(
        isinstance(k, str) and isinstance(v, (int, float)) and not isinstance(v, bool) for k, v in params.items()
    ):
        raise RecordingError(f"{where}: header scene params must map names to numbers")
    space = obj.get("space")
    if space not in CONFIG_DIM:
        raise RecordingError(f"{where}: header space must be one of {', '.join(CONFIG_DIM)}, got {space!r}"[:200])
    maxp = _number(obj, "max_penetration", f"{where}: header", default=0.0)
    if maxp < 0:
        raise RecordingError(f"{where}: header max_penetration must be >= 0, got {maxp}")
    device = obj.get("device", "unknown")
    created = obj.get("created", "")
    return RecordingHeader(
        scene={"name": scene["name"], "params": {k: float(v) for k, v in params.items()}},
        space=str(space),
        device=str(device),
        max_penetration=maxp,
        created=str(created),
    )


def parse_sample(line: str, dim: int, where: str) -> Sample:
    """Validate and parse one sample line."""
    obj = json.loads(line)
    if not isinstance(obj, dict):
        raise RecordingError(f"{where}: a sample must be a JSON object")
    t = _number(obj, "t", where)
    if "q" not in obj:
        raise RecordingError(f"{where}: missing field 'q'")
    q = _finite_list(obj["q"], dim, f"{where}: q")
    pen = _number(obj, "penetration", where, default=0.0)
    force = _finite_list(obj.get("force", [0.0, 0.0, 0.0]), 3, f"{where}: force")
    return Sample(t=t, q=q, penetration=pen, force=(force[0], force[1], force[2]))


def parse_recording(text: str, where: str = "recording", *, scene: SceneSpec | None = None) -> Recording:
    """Parse and validate a whole recording's text.

    A last line cut by a crash (no newline, not JSON) is dropped with a warning.

    Raises:
        RecordingError: bad header, bad sample, time not increasing, too few
            samples, a configuration out of the scene's bounds.
    """
    lines = text.split("\n")
    trailing_cut = bool(lines) and lines[-1] != ""
    if lines and lines[-1] == "":
        lines.pop()
    if not lines or not lines[0].strip():
        raise RecordingError(f"{where}: empty file; a recording starts with its header")
    header = parse_header(lines[0], where)
    dim = CONFIG_DIM[header.space]
    if scene is None:
        try:
            scene = load_scene(header.scene["name"], header.scene["params"])
        except PassageError as e:
            raise RecordingError(f"{where}: header scene: {e}") from None
    if scene.space != header.space:
        raise RecordingError(f"{where}: header space {header.space} does not match scene space {scene.space}")
    warnings: list[str] = []
    samples: list[Sample] = []
    k = len(scene.bounds_low)
    for i, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            s = parse_sample(line, dim, f"{where}:{i}")
        except (json.JSONDecodeError, UnicodeDecodeError):
            if i == len(lines) and trailing_cut:
                warnings.append(
                    f"{where}:{i}: last line cut short (a crash?); loaded the {len(samples)} complete samples"
                )
                break
            raise RecordingError(f"{where}:{i}: not JSON") from None
        if samples and not s.t > samples[-1].t:
            raise RecordingError(f"{where}:{i}: time must increase (t={s.t:g} after t={samples[-1].t:g})")
        if any(not (lo - 1e-9 <= v <= hi + 1e-9) for v, lo, hi in zip(s.q[:k], scene.bounds_low, scene.bounds_high)):
            raise RecordingError(f"{where}:{i}: q {list(s.q)} is outside the scene bounds")
        if header.space == "se3" and sum(v * v for v in s.q[3:]) < 1e-12:
            raise RecordingError(f"{where}:{i}: q has a zero quaternion")
        samples.append(s)
    if len(samples) < 2:
        raise RecordingError(f"{where}: needs at least two samples, got {len(samples)}")
    return Recording(header=header, samples=tuple(samples), warnings=tuple(warnings))


def load_recording(path: str | os.PathLike[str], *, scene: SceneSpec | None = None) -> Recording:
    """Read and validate a recording file (see `parse_recording`)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise RecordingError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise RecordingError(f"{p}: is a directory, not a recording") from None
    except OSError as e:
        raise RecordingError(f"{p}: cannot read ({e.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise RecordingError(f"{p}: not UTF-8 text; a recording is JSON Lines") from None
    rec = parse_recording(text, str(p), scene=scene)
    return Recording(header=rec.header, samples=rec.samples, warnings=rec.warnings, path=str(p))


def samples_from_configs(configs: Sequence[ConfigLike], times: Sequence[float]) -> list[Sample]:
    """Samples with the given configurations and times (penetration and force filled in later)."""
    return [Sample(t=float(t), q=tuple(float(v) for v in q)) for q, t in zip(configs, times, strict=True)]

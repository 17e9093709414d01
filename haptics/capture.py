"""Capture (paper §3.2): samples denser in contact than in free space, each flushed as it is taken."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from haptics.proxy import ProxyState
from sim.errors import ParameterError
from sim.recording import RecordingHeader, RecordingWriter, Sample
from sim.spec import SceneSpec


@dataclass(frozen=True)
class CaptureRates:
    """How often the capture samples.

    Attributes:
        free_hz: Rate in free space [Hz].
        contact_hz: Rate in (or near) contact [Hz].
    """

    free_hz: float = 10.0
    contact_hz: float = 60.0

    def __post_init__(self) -> None:
        if not (0 < self.free_hz <= self.contact_hz):
            raise ParameterError(f"need 0 < free_hz <= contact_hz, got {self.free_hz}, {self.contact_hz}")

    def interval(self, in_contact: bool) -> float:
        """Time [s] between samples in this state."""
        return 1.0 / (self.contact_hz if in_contact else self.free_hz)


def take_path(out: str | os.PathLike[str], take: int) -> Path:
    """The file of the ``take``-th recording of a session (1: ``out`` itself, then ``stem-2.jsonl``...)."""
    base = Path(out)
    return base if take == 1 else base.with_name(f"{base.stem}-{take}{base.suffix}")


class Capture:
    """Records proxy states to `.jsonl` takes; each start opens a new take.

    Args:
        scene: The scene (for the header and bounds).
        out: Path of the first take; later takes get ``-2``, ``-3``... suffixes.
        device: Device name for the header.
        rates: Sampling rates.
        on_sample: Called with each sample once it is written (e.g. a live Rerun logger).
    """

    def __init__(
        self,
        scene: SceneSpec,
        out: str | os.PathLike[str],
        *,
        device: str,
        rates: CaptureRates | None = None,
        on_sample: Callable[[Sample], None] | None = None,
    ) -> None:
        self.scene = scene
        self.out = Path(out)
        self.device = device
        self.rates = rates or CaptureRates()
        self.on_sample = on_sample
        self.paths: list[Path] = []
        self.samples = 0
        self._writer: RecordingWriter | None = None
        self._last_take = 0  # samples of the last take closed
        self._t0 = 0.0
        self._last_t = -1.0
        self._last: ProxyState | None = None
        self._low = np.asarray(scene.bounds_low)
        self._high = np.asarray(scene.bounds_high)

    @property
    def recording(self) -> bool:
        """Whether a take is open."""
        return self._writer is not None

    @property
    def take_samples(self) -> int:
        """Samples in the open take, or in the last one closed (0 before any)."""
        return self._writer.count if self._writer is not None else self._last_take

    def start(self, t: float, state: ProxyState, max_penetration: float) -> Path:
        """Open a new take at session time ``t`` [s] and write ``state`` as its first sample."""
        if self._writer is not None:
            return self._writer.path
        path = take_path(self.out, len(self.paths) + 1)
        header = RecordingHeader(
            scene=self.scene.describe(), space=self.scene.space, device=self.device, max_penetration=max_penetration
        )
        self._writer = RecordingWriter(path, header)
        self.paths.append(path)
        self._t0 = t
        self._last_t = -1.0
        self._write(t, state)
        return path

    def _write(self, t: float, state: ProxyState) -> None:
        assert self._writer is not None
        q = state.q.copy()
        k = len(self._low)
        q[:k] = np.clip(q[:k], self._low, self._high)  # a recording stays in bounds
        rel = round(t - self._t0, 6)
        sample = Sample(
            t=rel,
            q=tuple(float(v) for v in q),
            penetration=float(state.penetration),
            force=(float(state.force[0]), float(state.force[1]), float(state.force[2])),
        )
        self._writer.append(sample)
        self._last_t = rel
        self.samples += 1
        if self.on_sample is not None:
            self.on_sample(sample)

    def offer(self, t: float, state: ProxyState) -> bool:
        """Record ``state`` at session time ``t`` [s] if it is time for a sample; True if written."""
        self._last = state
        if self._writer is None:
            return False
        due = self._last_t + self.rates.interval(state.in_contact)
        if t - self._t0 + 1e-9 < due:
            return False
        self._write(t, state)
        return True

    def stop(self, t: float) -> Path | None:
        """Close the take, writing the latest state as its last sample; returns its path."""
        if self._writer is None:
            return None
        if self._last is not None and round(t - self._t0, 6) > self._last_t:
            self._write(t, self._last)
        path = self._writer.path
        self._last_take = self._writer.count
        self._writer.close()
        self._writer = None
        return path

    def close(self, t: float) -> None:
        """Stop any open take."""
        self.stop(t)

"""The throttle of the recorder's per-message warnings (no ROS).

A run with a lasting fault (a gap in every batch, a garbled writer) would otherwise log a line per
message. ``NoteThrottle.passed`` lets a note (``batch_routing.Note``) of each kind through at most
once per ``period_s`` (the first at once, then the first after the period has passed since the
last one let through), as rclpy's ``throttle_duration_sec`` does per call site; the notes it holds
back are dropped (the counters in the status and the bag's custom_data keep the totals).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

from .batch_routing import Note

__all__ = ["NoteThrottle"]


class NoteThrottle:
    """period_s [s] per note kind; clock: monotonic seconds."""

    def __init__(self, period_s: float = 1.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.period_s = float(period_s)
        self._clock = clock
        self._last: dict[str, float] = {}

    def passed(self, notes: Iterable[Note]) -> list[Note]:
        """The notes of ``notes`` to log now."""
        out = []
        for note in notes:
            now = self._clock()
            last = self._last.get(note.kind)
            if last is None or now - last >= self.period_s:
                self._last[note.kind] = now
                out.append(note)
        return out

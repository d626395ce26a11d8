"""One log line per kind and period: the simulator's repeated warnings (pure core: no ROS).

A bad, refused or stale command may come every step; its warning goes out at most once per
``period_s`` for each kind (``key``), and the question is asked before the line is built, so a
throttled line costs one dictionary look-up. (rclpy's own throttle looks up the caller's frame
and file on every call, ~0.1 ms here: too dear for a line that may come every step.)
"""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["LogThrottle", "LOG_THROTTLE_S"]

#: Repeated warnings (bad, refused, stale commands...): at most one line per kind this often [s].
LOG_THROTTLE_S = 1.0


class LogThrottle:
    """``allow(key)`` is True at most once per ``period_s`` [s] for each key: the first time, and
    then once ``period_s`` has passed since the last True. ``clock`` gives the time [s]
    (``time.monotonic`` unless a test passes its own)."""

    def __init__(self, period_s: float = LOG_THROTTLE_S,
                 clock: Callable[[], float] = time.monotonic):
        self.period_s = float(period_s)
        self._clock = clock
        self._next: dict[str, float] = {}

    def allow(self, key: str) -> bool:
        """Whether a line of kind ``key`` may go out now (if so, the next one waits a period)."""
        now = self._clock()
        if now < self._next.get(key, 0.0):
            return False
        self._next[key] = now + self.period_s
        return True

"""Wall-clock schedule of a real-time run: when each step is due, how late it started, which
steps count as deadline misses (pure core: no ROS).

The run's wall origin ``t0`` is the moment the simulation clock starts (the realtime simulator
holds the start state until the controller answered sample 0). The step from sample k to sample
k + 1 produces the state of simulation time (k + 1) dt, so it is due at

    due(k) = t0 + (k + 1) dt                                   [s, time.monotonic()]

and its lateness is ``t_start - due(k)`` (>= 0 when the step never runs early). A step is a
deadline miss when its lateness exceeds ``tolerance`` [s]. (Measuring from ``t0 + k dt`` instead,
as the first realtime simulator did, made every step one period late: 5000 misses of 5000.)

Lateness is kept in a histogram of ``bin_s`` wide bins up to ``max_s`` (later steps land in the
last bin; the exact maximum is kept apart), so the memory is bounded whatever the run length and
p50 / p99 are exact to one bin (1 us by default).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import SimError

__all__ = ["StepSchedule"]


class StepSchedule:
    """Due times and lateness statistics of a run with period ``dt`` [s].

    tolerance [s]: lateness beyond it is a deadline miss; bin_s, max_s [s]: histogram bin width
    and range. ``start(t0)`` fixes the origin; ``record(k, t)`` books the step k -> k + 1 started
    at wall time t and returns its lateness [s].
    """

    def __init__(self, dt: float, tolerance: float, bin_s: float = 1e-6, max_s: float = 0.1):
        if not (dt > 0 and tolerance >= 0 and bin_s > 0 and max_s > bin_s):
            raise ValueError(f"StepSchedule: need dt > 0, tolerance >= 0, 0 < bin_s < max_s; got "
                             f"dt={dt}, tolerance={tolerance}, bin_s={bin_s}, max_s={max_s}")
        self.dt = float(dt)
        self.tolerance = float(tolerance)
        self.bin_s = float(bin_s)
        self._counts = np.zeros(int(math.ceil(max_s / bin_s)) + 1, dtype=np.int64)
        self._last_bin = self._counts.size - 1
        self.t0: float | None = None
        self.steps = 0
        self.misses = 0
        self.max_lateness = 0.0

    def start(self, t0: float) -> None:
        """Origin of the schedule: the wall time [s] at which sample 0 counts as taken."""
        self.t0 = float(t0)

    @property
    def started(self) -> bool:
        return self.t0 is not None

    def _origin(self) -> float:
        if self.t0 is None:
            raise SimError("StepSchedule: start(t0) was not called before the first step")
        return self.t0

    def due(self, k: int) -> float:
        """Wall time [s] at which the step from sample k to k + 1 is due."""
        return self._origin() + (k + 1) * self.dt

    def record(self, k: int, t: float) -> float:
        """Book the step k -> k + 1 started at wall time t [s]; returns its lateness [s]."""
        late = t - (self._origin() + (k + 1) * self.dt)
        b = int(late / self.bin_s) if late > 0.0 else 0
        self._counts[b if b < self._last_bin else self._last_bin] += 1
        self.steps += 1
        if late > self.tolerance:
            self.misses += 1
        if late > self.max_lateness:
            self.max_lateness = late
        return late

    def percentile(self, q: float) -> float | None:
        """Lateness [s] that q percent (0..100) of the booked steps did not exceed (upper edge of
        its histogram bin; the exact maximum for the top); None before the first step."""
        if self.steps == 0:
            return None
        rank = max(1, int(math.ceil(q / 100.0 * self.steps)))
        b = int(np.searchsorted(np.cumsum(self._counts), rank))
        if b >= self._last_bin:
            return self.max_lateness
        return min((b + 1) * self.bin_s, self.max_lateness)

    def summary(self) -> dict[str, float | None]:
        """lateness_p50_ms, lateness_p99_ms, lateness_max_ms [ms] (None before any step)."""
        return {"lateness_p50_ms": _ms(self.percentile(50.0)),
                "lateness_p99_ms": _ms(self.percentile(99.0)),
                "lateness_max_ms": _ms(self.max_lateness if self.steps else None)}


def _ms(seconds: float | None) -> float | None:
    return None if seconds is None else 1e3 * seconds

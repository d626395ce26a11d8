"""Setpoints ahead of need: what the trajectory publishes for a /clock time, and windows of them.

The trajectory's setpoints lie on the grid t_j = j * period. Two outputs carry them, each kept a
horizon ahead of the /clock time t (every t_j <= t + horizon sent, each once):

* the stream (``setpoint``, rrr3_msgs/CartesianSetpoint): one message per grid setpoint;
* windows (``setpoint/window``, rrr3_msgs/CartesianSetpointWindow): at a low rate, one message
  holding every grid setpoint not sent yet up to t + horizon, as flat arrays. Windows of one
  trajectory are consecutive and do not overlap: together they hold exactly the stream's
  setpoints (the same ``ButterflyTrajectory.setpoint`` call per grid point, bit for bit).

``GridSchedule`` decides which grid indices an output sends for a /clock time (a burst up to
``max_catch_up``, a jump beyond it), ``planned_motion`` evaluates them. On the controller's side
``window_arrays`` reads a window's arrays (malformed: ``SetpointWindowError``), and
``take_window`` puts every setpoint of it into the controller's ``SetpointBuffer`` with the checks
made on arrival (stale, duplicate, non-finite), counting what it leaves out; the model check
(reachable, singular, margin: rrr3_control.setpoint_check) is made when a sample uses the
setpoint (``PlannedSetpoint``), so that a window of 100 setpoints costs the controller one check
per sample as the stream does, not 100 checks in one callback on the 1 kHz path.

Pure Python and numpy: no ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from .errors import ControlConfigError, SetpointWindowError
from .setpoint_buffer import Pairing, SetpointBuffer
from .trajectory import ButterflyTrajectory, Setpoint

__all__ = ["Advance", "GridSchedule", "planned_motion", "WindowArrays", "window_arrays",
           "PlannedSetpoint", "WindowIntake", "take_window", "out_of_order"]

#: Extra grid setpoints a steady output may send for one /clock beyond horizon / period.
DEPTH_SLACK = 8


class Advance(NamedTuple):
    """What ``GridSchedule.advance`` sends: grid indices first..last (inclusive; empty when
    first > last); burst: more than the window, all sent; skipped: indices jumped over (> 0:
    a clock jump, only the window of the new time is sent)."""

    first: int
    last: int
    burst: bool = False
    skipped: int = 0

    @property
    def size(self) -> int:
        """How many indices are sent."""
        return max(0, self.last - self.first + 1)


class GridSchedule:
    """The grid indices one output sends so that every t_j <= t + ``horizon`` is sent, once.

    period [s] (> 0): the grid; horizon [s] (>= 0): how far ahead of the /clock time; max_catch_up
    [s]: a /clock advance needing more than the window (``depth`` = ceil(horizon / period) + 8
    indices) is a burst up to this much simulated time (every index in between is sent: the
    controller needs each), beyond it a jump (a garbage stamp, a system-time clock): only the
    window of the new time is sent, the rest skipped. Counters: ``published``, ``caught_up``
    (bursts), ``clock_jumps``, ``skipped``."""

    def __init__(self, period: float, horizon: float, max_catch_up: float):
        if not (math.isfinite(period) and period > 0.0):
            raise ControlConfigError(f"setpoint grid: period must be > 0, got {period!r}")
        if not (math.isfinite(horizon) and horizon >= 0.0):
            raise ControlConfigError(f"setpoint grid: horizon must be >= 0, got {horizon!r}")
        self.period = float(period)
        self.horizon = float(horizon)
        self.depth = int(math.ceil(self.horizon / self.period)) + DEPTH_SLACK
        self.max_catch_up = max(self.depth, int(math.floor(float(max_catch_up) / self.period)))
        self.next = 0
        self.published = 0
        self.caught_up = 0
        self.clock_jumps = 0
        self.skipped = 0

    def advance(self, t: float) -> Advance:
        """The indices to send for /clock time ``t`` [s]; marks them sent (a non-finite t sends
        nothing)."""
        horizon = t + self.horizon + 1e-9 * self.period
        if not math.isfinite(horizon):
            return Advance(self.next, self.next - 1)  # nothing
        last = math.floor(horizon / self.period)  # index of the last grid point to send
        count = last - self.next + 1
        burst, skipped = False, 0
        if self.depth < count <= self.max_catch_up:
            self.caught_up += 1
            burst = True
        elif count > self.max_catch_up:
            first = last - self.depth + 1
            skipped = first - self.next
            self.clock_jumps += 1
            self.skipped += skipped
            self.next = first
        first = self.next
        if last >= first:
            self.published += last - first + 1
            self.next = last + 1
        return Advance(first, last, burst, skipped)


def planned_motion(trajectory: ButterflyTrajectory, first: int, last: int, period: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The setpoints of grid indices first..last: times (N,) [s] and pose, velocity,
    acceleration (N, 3), each row ``trajectory.setpoint(j * period)`` (the stream's call, so a
    window holds the stream's values bit for bit)."""
    n = max(0, last - first + 1)
    times = np.array([j * period for j in range(first, last + 1)], dtype=float)
    pose, vel, acc = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    for i, j in enumerate(range(first, last + 1)):
        sp = trajectory.setpoint(j * period)
        pose[i], vel[i], acc[i] = sp.pose, sp.velocity, sp.acceleration
    return times, pose, vel, acc


class WindowArrays(NamedTuple):
    """A window's setpoints: pose, velocity, acceleration (N, 3) and finite (N,) (every entry
    of row i finite)."""

    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    finite: np.ndarray


def window_arrays(count: int, pose: Any, velocity: Any, acceleration: Any) -> WindowArrays:
    """The (N, 3) arrays of a window of ``count`` stamps from its flat arrays (3 * count values
    each); SetpointWindowError when a length does not match."""
    out = []
    for name, flat in (("pose", pose), ("velocity", velocity), ("acceleration", acceleration)):
        a = np.array(flat, dtype=float)
        if a.ndim != 1 or a.shape[0] != 3 * count:
            raise SetpointWindowError(
                f"malformed setpoint window: {count} stamps but {a.size} {name} values "
                f"(3 per stamp)")
        out.append(a.reshape(count, 3))
    finite = np.isfinite(out[0]).all(axis=1) & np.isfinite(out[1]).all(axis=1) \
        & np.isfinite(out[2]).all(axis=1)
    return WindowArrays(out[0], out[1], out[2], finite)


def out_of_order(keys: Any) -> int:
    """How many keys of a window are not above the one before (0 for a window in order)."""
    k = np.asarray(keys, dtype=np.int64)
    return int(np.count_nonzero(np.diff(k) <= 0)) if k.size > 1 else 0


@dataclass(frozen=True)
class PlannedSetpoint:
    """Setpoint ``index`` of a window, not yet checked against the controller's model (the check
    runs when a sample uses it)."""

    arrays: WindowArrays
    index: int

    def setpoint(self) -> Setpoint:
        a, i = self.arrays, self.index
        return Setpoint(a.pose[i], a.velocity[i], a.acceleration[i])


@dataclass
class WindowIntake:
    """What ``take_window`` did with a window: setpoints ``taken`` into the buffer (``refused``
    among them: non-finite, stored as the refusal marker so that their samples are answered with
    the last good setpoint held), ``duplicates`` (a stamp the buffer holds already: ignored),
    ``stale`` (a stamp at or before the last answered sample: dropped), ``out_of_order`` (keys not
    above the one before), ``refused_at`` (the keys refused), and the ``pairing`` of the sample
    that waited for one of them (answer it now), if any."""

    taken: int = 0
    refused: int = 0
    duplicates: int = 0
    stale: int = 0
    out_of_order: int = 0
    refused_at: list[int] = field(default_factory=list)
    pairing: Pairing | None = None


def take_window(buffer: SetpointBuffer, keys: Any, arrays: WindowArrays, last_key: int | None,
                refused: Any) -> WindowIntake:
    """Put every setpoint of a window (pairing ``keys`` (N,), ``arrays``) into ``buffer``:
    a key at or before ``last_key`` (the last answered sample's; None before the first answer),
    or at or before the key a setpoint of this window just completed, is stale; a key the buffer
    holds is a duplicate (the first setpoint of a stamp stays); a non-finite row goes in as
    ``refused``; every other row as a PlannedSetpoint. The order of the keys does not matter
    (the buffer is keyed by stamp); it is counted."""
    out = WindowIntake(out_of_order=out_of_order(keys))
    floor = last_key
    for i, key in enumerate(int(k) for k in keys):
        if floor is not None and key <= floor:
            out.stale += 1
            continue
        if buffer.holds(key):
            out.duplicates += 1
            continue
        if arrays.finite[i]:
            sp: Any = PlannedSetpoint(arrays, i)
        else:
            sp = refused
            out.refused += 1
            out.refused_at.append(key)
        out.taken += 1
        pairing = buffer.offer_setpoint(key, sp)
        if pairing is not None:  # at most one sample waits: this answers it
            out.pairing = pairing
            floor = key
    return out

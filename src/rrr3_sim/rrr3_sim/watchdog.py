"""The realtime simulator's watchdog: zero torque while the controller is silent (pure core).

Every command of this run's session (a fresh or a late answer) ``feed``s the watchdog with its
wall arrival time; the clock start feeds it too. At each realtime step ``check(now, t)``: after
more than ``timeout`` [s wall] without a command the watchdog trips (the step gets zero torque),
and the first step with commands back clears it. Each trip is counted (``trips``); the
simulation time of the first one is kept (``first_trip_time``). The check returns the change
(``TRIPPED``, ``CLEARED``) so that the node logs and publishes a status once per change.
"""

from __future__ import annotations

import enum

from .errors import SimError

__all__ = ["Watchdog", "Change"]


class Change(enum.Enum):
    """What a ``Watchdog.check`` changed."""

    NONE = "none"
    TRIPPED = "tripped"  # silent for longer than the timeout: zero torque from this step on
    CLEARED = "cleared"  # commands are back


class Watchdog:
    """Silence detection with ``timeout`` [s wall] (module docstring). Attributes: ``tripped``
    (zero torque now), ``trips`` (count), ``first_trip_time`` [s of simulation] (None before),
    ``last_command`` [s wall] (None before the first ``feed``)."""

    def __init__(self, timeout: float):
        if not timeout > 0:
            raise SimError(f"watchdog: need timeout > 0 s, got {timeout!r}")
        self.timeout = float(timeout)
        self.last_command: float | None = None
        self.tripped = False
        self.trips = 0
        self.first_trip_time: float | None = None

    def feed(self, now: float) -> None:
        """A command (or the clock start) at wall time ``now`` [s]."""
        self.last_command = now

    def silence(self, now: float) -> float:
        """Wall seconds since the last ``feed``."""
        if self.last_command is None:
            raise SimError("watchdog: feed() was not called before the first check")
        return now - self.last_command

    def check(self, now: float, t: float) -> Change:
        """The watchdog at a step at wall time ``now`` [s] and simulation time ``t`` [s]."""
        if self.silence(now) > self.timeout:
            if self.tripped:
                return Change.NONE
            self.tripped = True
            self.trips += 1
            if self.first_trip_time is None:
                self.first_trip_time = t
            return Change.TRIPPED
        if self.tripped:
            self.tripped = False
            return Change.CLEARED
        return Change.NONE

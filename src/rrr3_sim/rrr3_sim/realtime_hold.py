"""The torque a realtime step gets: the latest command held, or zero (pure core: no ROS).

In realtime the step k -> k + 1 runs on the wall clock's schedule, whatever the controller
does. The answer to the current sample (``answer``) is held from the next step on and marks
that step's command fresh; a late answer (``late``: a step already passed) is held only when it
is newer than the one held, and is no fresh command. At each step (``check``, then ``take``):

* the ``watchdog.Watchdog`` (fed by every command of this session): after ``watchdog_timeout``
  of silence the step gets zero torque;
* else the held torque;
* a step without a fresh command is a missed command (``missed_commands``, counted whatever the
  torque); freshness is used up by the step.

Before the first command the held torque is zero. The node validates each torque
(``command_arbiter.CommandArbiter.torque``; a rejected one is held as zeros).
"""

from __future__ import annotations

import numpy as np

from .counters import CommandCounters
from .watchdog import Change, Watchdog

__all__ = ["RealtimeHold"]


class RealtimeHold:
    """The held torque of a realtime run (module docstring). watchdog: fed here by every
    command; counters: where missed commands are counted. Attributes: ``tau`` (3,) held,
    ``step`` (the sample it answers, -1 before any), ``fresh`` (the current sample's answer
    came)."""

    def __init__(self, watchdog: Watchdog, counters: CommandCounters):
        self.watchdog = watchdog
        self.counters = counters
        self.tau = np.zeros(3)
        self.step = -1
        self.fresh = False

    def answer(self, step: int, tau: np.ndarray, now: float) -> None:
        """The answer to the current sample ``step`` arrived at wall time ``now`` [s]."""
        self.tau = tau
        self.step = step
        self.fresh = True
        self.watchdog.feed(now)

    def late(self, step: int, now: float) -> bool:
        """A late answer (a step already passed) arrived at ``now``: the controller is alive.
        True when it is newer than the held one (then ``hold_late`` its torque)."""
        self.watchdog.feed(now)
        return step > self.step

    def hold_late(self, step: int, tau: np.ndarray) -> None:
        """Hold a late answer's torque (no fresh command)."""
        self.tau = tau
        self.step = step

    def check(self, now: float, t: float) -> Change:
        """The watchdog at the step at wall time ``now`` [s], simulation time ``t`` [s]: its
        change (the node reports it before the step)."""
        return self.watchdog.check(now, t)

    def take(self) -> np.ndarray:
        """The torque of the step just ``check``ed: zeros while the watchdog is tripped, else the
        held torque; a step without a fresh command is counted missed."""
        tau = np.zeros(3) if self.watchdog.tripped else self.tau
        if not self.fresh:
            self.counters.missed_commands += 1
        self.fresh = False
        return tau

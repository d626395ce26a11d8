"""What the simulator logs of the commands it judges and of its watchdog (pure core: no ROS).

Each verdict of ``command_arbiter.CommandArbiter`` but the current one has its warning:

* refused (another session): names the command's and this run's session, the running count and
  the command publishers the graph shows;
* future (a step never sampled) and stale (a step already passed): the step and the one the
  simulator is at, the running count;
* rejected (a bad message or an effort that is not three finite numbers): the reason and the
  first values; that step gets zero torque (``torque``).

Each kind at most once per ``log_throttle.LogThrottle`` period (a bad command may come every
step): a method returns its line, or None when the throttle holds it back. The watchdog's
lines (tripped, cleared) are not throttled: they come once per change.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .command_arbiter import CommandArbiter, Verdict
from .command_interfaces import FLOAT64_MULTI_ARRAY, JOINT_STATE, TORQUE_COMMAND, Command
from .counters import CommandCounters
from .log_throttle import LogThrottle
from .watchdog import Watchdog

__all__ = ["VerdictWarnings", "KIND"]

#: The commands of each command_interface as the log names them.
KIND = {TORQUE_COMMAND: "torque", FLOAT64_MULTI_ARRAY: "Float64MultiArray effort",
        JOINT_STATE: "JointState effort"}
#: at most this many values of a rejected effort are shown
SHOWN = 6


class VerdictWarnings:
    """The warnings of one run (module docstring). arbiter: the run's ``CommandArbiter`` (its
    counters and session); interface: the ``command_interface`` (its name in the lines);
    throttle: a ``LogThrottle`` (default: one line per kind a second)."""

    def __init__(self, arbiter: CommandArbiter, interface: str = TORQUE_COMMAND,
                 throttle: LogThrottle | None = None):
        self.arbiter = arbiter
        self.counters: CommandCounters = arbiter.counters
        self.kind = KIND[interface]
        self.throttle = throttle if throttle is not None else LogThrottle()

    def torque(self, cmd: Command) -> tuple[np.ndarray, str | None]:
        """The torque (3,) a command of the current step gets (``CommandArbiter.torque``), and
        the warning of a rejected one (zero torque; counted), else None."""
        if cmd.bad:
            self.counters.rejected_commands += 1
            why, shown, more = cmd.why, "", False
        else:
            check = self.arbiter.torque(cmd.effort)
            if check.ok:
                return check.applied(), None
            n = check.size
            why, shown = check.why, f": {list(cmd.effort or [])[:SHOWN]!r}"
            more = isinstance(n, int) and n > SHOWN
        line = None
        if self.throttle.allow("rejected"):
            line = (f"rejected {self.kind} command for step {cmd.step} ({why}{shown}"
                    f"{'...' if more else ''}); zero torque for that step "
                    f"({self.counters.rejected_commands} rejected so far)")
        return np.zeros(3), line

    def of(self, verdict: Verdict, cmd: Command, at: int,
           publishers: Sequence[str] = ()) -> str | None:
        """The warning of a verdict but ``Verdict.CURRENT`` (``refused``, ``future``,
        ``stale``) of a command ``cmd`` while at step ``at``; None for the current one."""
        if verdict is Verdict.REFUSED:
            return self.refused(cmd, publishers)
        if verdict is Verdict.FUTURE:
            return self.future(cmd, at)
        if verdict is Verdict.STALE:
            return self.stale(cmd, at)
        return None

    def refused(self, cmd: Command, publishers: Sequence[str]) -> str | None:
        """A command of another session (``Verdict.REFUSED``)."""
        if not self.throttle.allow("refused"):
            return None
        return (f"refused a torque command for step {cmd.step} with session {cmd.session} "
                f"(this run's: {self.arbiter.session}): another cell's controller or a stray "
                f"publisher ({self.counters.refused_commands} refused so far; command "
                f"publishers {list(publishers) or '?'})")

    def future(self, cmd: Command, at: int) -> str | None:
        """A command for a step never sampled (``Verdict.FUTURE``) while at step ``at``."""
        if not self.throttle.allow("future"):
            return None
        return (f"command for step {cmd.step} while at step {at}: ignored "
                f"({self.counters.rejected_commands} rejected so far)")

    def stale(self, cmd: Command, at: int) -> str | None:
        """A command for a step already passed (``Verdict.STALE``) while at step ``at``."""
        if not self.throttle.allow("stale"):
            return None
        return (f"command for step {cmd.step} while at step {at}: stale "
                f"({self.counters.stale_commands} stale so far; duplicates of re-sent "
                "samples, late answers or stale garbage)")

    @staticmethod
    def watchdog_tripped(watchdog: Watchdog, now: float, t: float) -> str:
        """The line of ``watchdog`` (``watchdog.Watchdog``) tripped at wall time ``now`` [s],
        simulation time ``t`` [s]."""
        return (f"watchdog: no torque command for {watchdog.silence(now):.3f} s (> "
                f"watchdog_timeout = {watchdog.timeout:g} s) at t = {t:.3f} s: zero torque "
                f"({watchdog.trips} trips so far)")

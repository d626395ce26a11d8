"""The course of one simulator run, and what its steady timer asks for (pure core: no ROS).

A run goes waiting -> started (sample 0 published) -> [realtime: clock running, from the
answer to sample 0] -> done, stopped (an error) or halted (ended from outside); ``stopped`` is
true for all three ends. Wall times [s, time.monotonic()]: ``t_created``; ``last_progress``, the
moment the current sample went out (the command timeout counts from it, not from before the plant
step that made it: a step that compiles a kernel is not the controller's silence); ``t_run``, the
first step's origin (lockstep: sample 0 published; realtime: the clock start); ``t_end``.

The node's steady timer (every ``resend_period``) asks ``tick(now)`` what to do:

* ``STARTUP``: not started: check the start-up blockers (``start_gate.StartGate``);
* ``SMOKE``: realtime ``smoke_test``: start and run the clock at once (no controller needed);
* ``TIMEOUT``: no answer for ``command_timeout`` since the sample went out: stop
  (``timeout_reason`` says why);
* ``RESEND``: publish the current sample again (counted: ``resends``): lockstep after
  ``resend_period`` without an answer (start-up races), realtime on every tick while it holds the
  start state, sample 0, until the controller answers it;
* ``IDLE``: nothing (stopped, realtime with the clock running, or lockstep within the period).
"""

from __future__ import annotations

import enum

from .counters import CommandCounters
from .errors import SimError

__all__ = ["RunState", "Tick", "TIMING_MODES"]

TIMING_MODES = ("lockstep", "realtime")


class Tick(enum.Enum):
    """What the steady timer does now (module docstring)."""

    IDLE = "idle"
    STARTUP = "startup"
    SMOKE = "smoke"
    TIMEOUT = "timeout"
    RESEND = "resend"


class RunState:
    """The state of one run (module docstring).

    timing: 'lockstep' or 'realtime'; command_timeout, resend_period [s wall]; smoke_test:
    realtime starts at once; counters: where resends are counted; now: the creation time [s wall].
    Attributes: ``started``, ``clock_running``, ``done``, ``error`` (str or None), ``halted`` (the
    reason of an end from outside, or None) and the wall times of the module docstring.
    """

    def __init__(self, timing: str, command_timeout: float, resend_period: float,
                 smoke_test: bool, counters: CommandCounters, now: float):
        if timing not in TIMING_MODES:
            raise SimError(f"run: timing must be one of {TIMING_MODES}, got {timing!r}")
        self.timing = timing
        self.realtime = timing == "realtime"
        self.command_timeout = float(command_timeout)
        self.resend_period = float(resend_period)
        self.smoke_test = bool(smoke_test)
        self.counters = counters
        self.started = False
        self.clock_running = False
        self.done = False
        self.error: str | None = None
        self.halted: str | None = None
        self.t_created = now
        self.last_progress = now
        self.t_run: float | None = None
        self.t_end: float | None = None

    @property
    def stopped(self) -> bool:
        """True once the run ended (done, error or halted)."""
        return self.done or self.error is not None or self.halted is not None

    @property
    def state(self) -> str:
        """'stopped' (an error), 'done', 'running' (started) or 'waiting' (the diagnostics')."""
        return ("stopped" if self.error is not None else "done" if self.done else
                "running" if self.started else "waiting")

    @property
    def clock_shown(self) -> bool:
        """The status's and summary's ``clock_running``: realtime the clock, lockstep started."""
        return self.clock_running if self.realtime else self.started

    def tick(self, now: float) -> Tick:
        """What the steady timer does at wall time ``now`` (module docstring); a RESEND is
        counted."""
        if self.stopped:
            return Tick.IDLE
        if self.realtime:
            if self.clock_running:
                return Tick.IDLE
            if self.smoke_test:
                return Tick.SMOKE
        if not self.started:
            return Tick.STARTUP
        idle = now - self.last_progress
        if idle >= self.command_timeout:
            return Tick.TIMEOUT
        if self.realtime or idle >= self.resend_period:
            self.counters.resends += 1
            return Tick.RESEND
        return Tick.IDLE

    def timeout_reason(self, step: int, t: float, topic: str, subscribers: int) -> str:
        """The stop message of a TIMEOUT at sample ``step`` (time ``t`` [s]); ``subscribers``
        of the sample topic ``topic`` (its matched count now)."""
        if not self.realtime:
            why = (f"nothing subscribes to {topic}" if subscribers == 0 else
                   "a subscriber exists but no TorqueCommand with that step arrived")
            return (f"lockstep: no command for step {step} (t = {t:.6f} s) within "
                    f"command_timeout = {self.command_timeout} s ({why}): is the controller "
                    "running, and does it receive setpoints? Stopping.")
        return (f"realtime: no command for step 0 within command_timeout = "
                f"{self.command_timeout} s of holding the start state ({subscribers} "
                f"subscriber(s) of {topic}; refused {self.counters.refused_commands}): is the "
                "controller running, does it echo the session and receive setpoints? Stopping.")

    # ---- transitions ---------------------------------------------------------------------------
    def start(self, now: float) -> None:
        """Sample 0 goes out at ``now`` (lockstep: the first step's origin)."""
        self.started = True
        self.last_progress = now
        if not self.realtime:
            self.t_run = now

    def start_clock(self, now: float) -> None:
        """Realtime: the schedule's origin is ``now``."""
        self.clock_running = True
        self.t_run = now

    def progress(self, now: float) -> None:
        """The next sample went out at ``now``."""
        self.last_progress = now

    def finish(self, now: float) -> None:
        """The run's duration is reached."""
        self.done = True
        self.t_end = now

    def stop(self, reason: str, now: float) -> None:
        """The run ends with an error."""
        self.error = reason
        self.t_end = now

    def halt(self, reason: str, now: float) -> bool:
        """The run ends from outside; False (nothing changed) once stopped."""
        if self.stopped:
            return False
        self.halted = reason
        self.t_end = now
        return True

    def close(self, now: float) -> None:
        """The node goes: the run ends now unless it already ended."""
        if self.t_end is None:
            self.t_end = now

    def wall_time(self, now: float) -> float | None:
        """Wall seconds from the first step's origin to the end (or ``now``); None before."""
        if self.t_run is None:
            return None
        return (self.t_end if self.t_end is not None else now) - self.t_run

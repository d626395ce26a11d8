"""Which torque command may act on the plant: the session and step arbitration (pure core).

The simulator draws a run token, the ``session`` (``draw_session``), puts it in every sample
(ActuatorState) and accepts only commands that echo it; the command's ``step`` says which sample
it answers. ``CommandArbiter.judge`` gives one ``Verdict`` per command, in this order:

* ``REFUSED``: another session, or none (0): a stray publisher or another cell's controller;
  counted (``refused_commands``), never acts;
* ``EARLY``: this session before its first sample went out (nothing carries it yet): ignored,
  not counted;
* ``FUTURE``: a step never sent: counted as rejected (``rejected_commands``), ignored;
* ``STALE``: a step already passed (a duplicate answer to a re-sent sample, a late answer,
  stale garbage): counted (``stale_commands``); only the realtime hold may still use its torque;
* ``CURRENT``: the answer to the current sample.

``CommandArbiter.torque`` checks a command's torque (an unbounded float64[] on the wire): exactly
three finite numbers, else it is rejected (counted) and the step gets zero torque. The node logs
what the verdicts say; the counters are the shared ``counters.CommandCounters``.
"""

from __future__ import annotations

import enum
import secrets
from dataclasses import dataclass
from typing import Any

import numpy as np

from .counters import CommandCounters
from .errors import SimError

__all__ = ["Verdict", "TorqueCheck", "CommandArbiter", "draw_session"]


def draw_session() -> int:
    """A run token: a random non-zero uint64 from the OS's entropy (secrets), one per run."""
    while True:
        token = secrets.randbits(64)
        if token:
            return token


class Verdict(enum.Enum):
    """What a command is to the run (module docstring)."""

    REFUSED = "refused"
    EARLY = "early"
    FUTURE = "future"
    STALE = "stale"
    CURRENT = "current"


@dataclass(frozen=True)
class TorqueCheck:
    """A command's torque: ``tau`` (3,) when it holds exactly three finite numbers, else None
    with ``why`` ('not numbers', 'n values instead of 3', 'NaN or inf') and ``size`` (the number
    of values, '?' when they are not numbers)."""

    tau: np.ndarray | None
    why: str = ""
    size: int | str = 3

    @property
    def ok(self) -> bool:
        return self.tau is not None

    def applied(self) -> np.ndarray:
        """The torque the step gets: ``tau``, or zeros for a rejected command."""
        return np.zeros(3) if self.tau is None else self.tau


class CommandArbiter:
    """The verdicts on the commands of one run (module docstring).

    counters: where refused, rejected and stale commands are counted; session: this run's token
    (non-zero; None: ``draw_session()``).
    """

    def __init__(self, counters: CommandCounters, session: int | None = None):
        self.session = draw_session() if session is None else int(session)
        if self.session == 0:
            raise SimError("command arbiter: the session must not be 0 (0 is 'no session')")
        self.counters = counters

    def judge(self, session: int, step: int, current_step: int, started: bool) -> Verdict:
        """The verdict on a command with ``session`` and ``step`` while the run is at sample
        ``current_step`` (``started``: the first sample went out); counts it."""
        if session != self.session:
            self.counters.refused_commands += 1
            return Verdict.REFUSED
        if not started:
            return Verdict.EARLY
        if step > current_step:
            self.counters.rejected_commands += 1
            return Verdict.FUTURE
        if step < current_step:
            self.counters.stale_commands += 1
            return Verdict.STALE
        return Verdict.CURRENT

    def torque(self, effort: Any) -> TorqueCheck:
        """The check of a command's ``effort``; a rejected one is counted
        (``rejected_commands``)."""
        try:
            tau: np.ndarray | None = np.array(effort, dtype=float)
        except (TypeError, ValueError):
            tau = None
        if tau is not None and tau.shape == (3,) and np.isfinite(tau).all():
            return TorqueCheck(tau)
        self.counters.rejected_commands += 1
        if tau is None:
            return TorqueCheck(None, "not numbers", "?")
        why = f"{tau.size} values instead of 3" if tau.shape != (3,) else "NaN or inf"
        return TorqueCheck(None, why, int(tau.size))

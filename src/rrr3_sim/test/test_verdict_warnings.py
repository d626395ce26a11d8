"""VerdictWarnings: the lines of the refused, future, stale and rejected commands (with the
running counts, throttled per kind), the torque a command gets, and the watchdog's line (pure
core, no ROS)."""

import numpy as np

from rrr3_sim.command_arbiter import CommandArbiter, Verdict
from rrr3_sim.command_interfaces import FLOAT64_MULTI_ARRAY, Command
from rrr3_sim.counters import CommandCounters
from rrr3_sim.log_throttle import LogThrottle
from rrr3_sim.verdict_warnings import VerdictWarnings
from rrr3_sim.watchdog import Watchdog


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _warnings(interface="torque_command"):
    clock = _Clock()
    arbiter = CommandArbiter(CommandCounters())
    return VerdictWarnings(arbiter, interface, LogThrottle(1.0, clock)), arbiter, clock


def test_a_good_torque_passes_unwarned_and_a_bad_one_gets_zeros_and_a_counted_line():
    w, arbiter, clock = _warnings(FLOAT64_MULTI_ARRAY)
    tau, line = w.torque(Command(arbiter.session, 3, [1.0, 2.0, 3.0]))
    assert line is None and np.array_equal(tau, [1.0, 2.0, 3.0])
    tau, line = w.torque(Command(arbiter.session, 4, [1.0] * 8))
    assert np.array_equal(tau, np.zeros(3)) and arbiter.counters.rejected_commands == 1
    assert line is not None and "Float64MultiArray effort" in line and "step 4" in line
    assert "8 values instead of 3" in line and line.count("1.0") == 6 and "...)" in line
    assert "1 rejected so far" in line
    # throttled: counted, no line, until a period has passed
    tau, line = w.torque(Command(arbiter.session, 5, None, why="no effort"))
    assert line is None and arbiter.counters.rejected_commands == 2
    clock.t = 1.5
    _, line = w.torque(Command(arbiter.session, 6, [float("nan")] * 3))
    assert line is not None and "NaN or inf" in line and "3 rejected so far" in line


def test_each_verdict_has_its_line_with_the_running_count():
    w, arbiter, _clock = _warnings()
    arbiter.counters.refused_commands, arbiter.counters.stale_commands = 4, 7
    refused = w.of(Verdict.REFUSED, Command(99, 10, [0.0] * 3), 12, ["/stray", "/controller"])
    assert refused is not None and "session 99" in refused and str(arbiter.session) in refused
    assert "4 refused so far" in refused and "'/stray'" in refused
    assert w.of(Verdict.REFUSED, Command(98, 11, None), 12) is None  # throttled
    stale = w.of(Verdict.STALE, Command(arbiter.session, 3, None), 12)
    assert stale == ("command for step 3 while at step 12: stale (7 stale so far; duplicates "
                     "of re-sent samples, late answers or stale garbage)")
    future = w.of(Verdict.FUTURE, Command(arbiter.session, 30, None), 12)
    assert future is not None and "step 30 while at step 12: ignored" in future
    assert w.of(Verdict.CURRENT, Command(arbiter.session, 12, None), 12) is None
    fresh, _, _ = _warnings()
    unknown = fresh.refused(Command(1, 1, None), [])  # no graph check yet
    assert unknown is not None and "command publishers ?" in unknown


def test_the_watchdog_line_names_the_silence_the_timeout_and_the_trips():
    dog = Watchdog(0.05)
    dog.feed(10.0)
    dog.check(10.2, 1.5)
    line = VerdictWarnings.watchdog_tripped(dog, 10.2, 1.5)
    assert line == ("watchdog: no torque command for 0.200 s (> watchdog_timeout = 0.05 s) at "
                    "t = 1.500 s: zero torque (1 trips so far)")

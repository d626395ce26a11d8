"""RealtimeHold: the answer to the current sample is held and fresh for one step; a step without
a fresh answer is a missed command (with the held torque); a late answer is held only when newer;
the watchdog's zero torque."""

import numpy as np

from rrr3_sim.counters import CommandCounters
from rrr3_sim.realtime_hold import RealtimeHold
from rrr3_sim.watchdog import Change, Watchdog

A, B, C = np.array([1.0, 2.0, 3.0]), np.array([-1.0, 0.0, 1.0]), np.array([5.0, 5.0, 5.0])


def _hold(timeout=0.05, t0=0.0):
    counters = CommandCounters()
    hold = RealtimeHold(Watchdog(timeout), counters)
    hold.watchdog.feed(t0)  # the clock start
    return hold, counters


def _step(hold, now, t=0.0):
    change = hold.check(now, t)
    return hold.take(), change


def test_zero_before_the_first_answer_and_a_miss():
    hold, c = _hold()
    tau, change = _step(hold, 0.001)
    np.testing.assert_array_equal(tau, np.zeros(3))
    assert change is Change.NONE and c.missed_commands == 1


def test_an_answer_is_fresh_for_one_step_then_held_as_a_miss():
    hold, c = _hold()
    hold.answer(0, A, 0.0005)
    tau, _ = _step(hold, 0.001)
    np.testing.assert_array_equal(tau, A)
    assert c.missed_commands == 0 and not hold.fresh
    tau, _ = _step(hold, 0.002)  # no answer to sample 1: the held torque, a miss
    np.testing.assert_array_equal(tau, A)
    assert c.missed_commands == 1


def test_a_late_answer_is_held_only_when_newer_and_is_no_fresh_command():
    hold, c = _hold()
    hold.answer(5, A, 0.001)
    assert not hold.late(4, 0.002)  # older than the held answer: not held
    assert hold.late(6, 0.003)
    hold.hold_late(6, B)
    assert (hold.step, hold.fresh) == (6, True)  # the answer to 5 is still fresh
    _step(hold, 0.004)
    assert hold.late(7, 0.005)
    hold.hold_late(7, C)
    tau, _ = _step(hold, 0.006)
    np.testing.assert_array_equal(tau, C)
    assert c.missed_commands == 1  # the late answer's step was a miss


def test_silence_beyond_the_watchdog_timeout_gives_zero_torque_still_counted_missed():
    hold, c = _hold(timeout=0.05)
    hold.answer(0, A, 0.0)
    tau, change = _step(hold, 0.06, t=0.06)
    np.testing.assert_array_equal(tau, np.zeros(3))
    assert change is Change.TRIPPED and c.missed_commands == 0  # the answer was fresh
    tau, change = _step(hold, 0.07)
    assert change is Change.NONE and c.missed_commands == 1
    np.testing.assert_array_equal(tau, np.zeros(3))
    hold.late(0, 0.075)  # any command of the session feeds the watchdog, a late one too
    tau, change = _step(hold, 0.08)
    assert change is Change.CLEARED
    np.testing.assert_array_equal(tau, A)
    assert hold.watchdog.trips == 1 and hold.watchdog.first_trip_time == 0.06

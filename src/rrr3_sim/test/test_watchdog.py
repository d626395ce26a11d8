"""Watchdog: trips after more than the timeout without a command, once per silence, clears when
commands are back; trips counted, the first one's simulation time kept."""

import pytest

from rrr3_sim.errors import SimError
from rrr3_sim.watchdog import Change, Watchdog


def test_trips_after_the_timeout_once_per_silence_and_clears():
    w = Watchdog(0.25)  # binary-exact times below: 'exactly the timeout' is exact
    w.feed(10.0)
    assert w.check(10.25, 0.1) is Change.NONE and not w.tripped  # exactly the timeout: not yet
    assert w.silence(10.5) == 0.5
    assert w.check(10.5, 0.2) is Change.TRIPPED and w.tripped
    assert w.check(10.75, 0.3) is Change.NONE and w.tripped  # still silent: no second trip
    assert (w.trips, w.first_trip_time) == (1, 0.2)
    w.feed(11.0)
    assert w.check(11.125, 0.4) is Change.CLEARED and not w.tripped
    assert w.check(11.25, 0.5) is Change.NONE
    assert w.check(12.0, 0.6) is Change.TRIPPED
    assert (w.trips, w.first_trip_time) == (2, 0.2)  # the first trip's time stays


def test_a_check_before_any_feed_and_a_bad_timeout_are_errors():
    with pytest.raises(SimError, match="feed"):
        Watchdog(0.05).check(1.0, 0.0)
    with pytest.raises(SimError, match="timeout > 0"):
        Watchdog(0.0)

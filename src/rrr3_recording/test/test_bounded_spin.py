"""rrr3_recording.bounded_spin without ROS (a fake executor and clock): spin_until_ready returns
once the problems are gone, early on stop, and raises naming the problems after the timeout or
when the recorder stopped; drain spins until patience idle turns and raises while messages keep
arriving past the timeout."""
from __future__ import annotations

import pytest

from rrr3_recording.bounded_spin import drain, spin_until_ready
from rrr3_recording.errors import RecorderError


class _Executor:
    """Each spin_once advances the clock by its timeout and runs ``on_spin``."""

    def __init__(self, on_spin=lambda: None) -> None:
        self.now = 0.0
        self.spins = 0
        self.on_spin = on_spin

    def spin_once(self, timeout_sec: float) -> None:
        self.spins += 1
        self.now += max(timeout_sec, 0.001)
        self.on_spin()

    def clock(self) -> float:
        return self.now


def test_ready_once_the_problems_are_gone():
    ex = _Executor()
    problems = lambda: [] if ex.spins >= 3 else ["/clock: no match"]  # noqa: E731
    took = spin_until_ready(ex, problems, lambda: None, lambda: False, 1.0, clock=ex.clock)
    assert ex.spins == 3 and took == pytest.approx(0.03)


def test_not_ready_in_time_names_the_problems_and_stop_returns_early():
    ex = _Executor()
    with pytest.raises(RecorderError, match=r"within 0.5 s .*: /clock: no match; /setpoint"):
        spin_until_ready(ex, lambda: ["/clock: no match", "/setpoint"], lambda: None,
                         lambda: False, 0.5, clock=ex.clock)
    assert 45 <= ex.spins <= 55
    ex = _Executor()
    assert spin_until_ready(ex, lambda: ["x"], lambda: None, lambda: False, 5.0,
                            stop=lambda: ex.spins >= 2, clock=ex.clock) == pytest.approx(0.02)
    with pytest.raises(RecorderError, match="stopped before the run started: disk full"):
        spin_until_ready(ex, lambda: ["x"], lambda: "disk full", lambda: True, 5.0,
                         clock=ex.clock)


def test_drain_waits_for_patience_idle_spins():
    written = [0]
    ex = _Executor()
    ex.on_spin = lambda: written.__setitem__(0, written[0] + (1 if ex.spins <= 4 else 0))
    got = drain(ex, lambda: written[0], lambda: False, timeout=10.0, patience=5,
                idle_wait=0.01, clock=ex.clock)
    assert got == 4 and ex.spins == 4 + 5


def test_drain_ends_when_closed_and_raises_while_messages_keep_coming():
    ex = _Executor()
    assert drain(ex, lambda: 0, lambda: True, clock=ex.clock) == 0 and ex.spins == 0
    written = [0]
    ex.on_spin = lambda: written.__setitem__(0, written[0] + 1)
    with pytest.raises(RecorderError, match=r"still arriving after 0.1 s of draining \(1\d taken"):
        drain(ex, lambda: written[0], lambda: False, timeout=0.1, idle_wait=0.01,
              clock=ex.clock)

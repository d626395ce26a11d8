"""CommandArbiter: the session and step verdicts on torque commands, in their order, each counted
where the node's counters say; the torque check's reasons; the run token."""

import math

import numpy as np
import pytest

from rrr3_sim.command_arbiter import CommandArbiter, Verdict, draw_session
from rrr3_sim.counters import CommandCounters
from rrr3_sim.errors import SimError

SESSION = 0x1234_5678_9ABC_DEF0


def _arbiter():
    counters = CommandCounters()
    return CommandArbiter(counters, session=SESSION), counters


def test_draw_session_gives_distinct_non_zero_uint64_tokens():
    tokens = {draw_session() for _ in range(500)}
    assert len(tokens) == 500 and all(0 < t < 2 ** 64 for t in tokens)
    assert CommandArbiter(CommandCounters()).session != CommandArbiter(CommandCounters()).session


def test_session_zero_is_no_session():
    with pytest.raises(SimError, match="must not be 0"):
        CommandArbiter(CommandCounters(), session=0)


def test_another_session_is_refused_before_anything_else():
    arb, c = _arbiter()
    # refused whatever the step and even before the first sample
    assert arb.judge(0, 5, 5, started=True) is Verdict.REFUSED
    assert arb.judge(SESSION + 1, 5, 5, started=True) is Verdict.REFUSED
    assert arb.judge(SESSION - 1, 99, 5, started=False) is Verdict.REFUSED
    assert c.refused_commands == 3 and c.rejected_commands == c.stale_commands == 0


def test_this_session_before_the_first_sample_is_ignored_uncounted():
    arb, c = _arbiter()
    assert arb.judge(SESSION, 0, 0, started=False) is Verdict.EARLY
    assert arb.judge(SESSION, 7, 0, started=False) is Verdict.EARLY
    assert c.as_dict() == CommandCounters().as_dict()


def test_steps_future_stale_and_current():
    arb, c = _arbiter()
    assert arb.judge(SESSION, 11, 10, started=True) is Verdict.FUTURE
    assert arb.judge(SESSION, 9, 10, started=True) is Verdict.STALE
    assert arb.judge(SESSION, 0, 10, started=True) is Verdict.STALE
    assert arb.judge(SESSION, 10, 10, started=True) is Verdict.CURRENT
    assert (c.rejected_commands, c.stale_commands, c.refused_commands) == (1, 2, 0)


def test_a_good_torque_passes_unchanged():
    arb, c = _arbiter()
    check = arb.torque([1.0, -0.5, 2.5])
    assert check.ok and check.why == ""
    np.testing.assert_array_equal(check.applied(), [1.0, -0.5, 2.5])
    assert c.rejected_commands == 0


@pytest.mark.parametrize("effort, why, size", [
    ([1.0, math.nan, 0.0], "NaN or inf", 3),
    ([1.0, 0.0, -math.inf], "NaN or inf", 3),
    ([1.0, 2.0], "2 values instead of 3", 2),
    ([], "0 values instead of 3", 0),
    ([0.0] * 8, "8 values instead of 3", 8),
    (["a", "b", "c"], "not numbers", "?"),
])
def test_a_bad_torque_is_rejected_counted_and_gives_zero_torque(effort, why, size):
    arb, c = _arbiter()
    check = arb.torque(effort)
    assert not check.ok and check.tau is None
    assert (check.why, check.size) == (why, size)
    np.testing.assert_array_equal(check.applied(), np.zeros(3))
    assert c.rejected_commands == 1

"""LogThrottle: one line per kind and period, the kinds independent."""

from rrr3_sim.log_throttle import LOG_THROTTLE_S, LogThrottle


def test_one_line_per_kind_and_period():
    now = [100.0]
    th = LogThrottle(1.0, clock=lambda: now[0])
    assert th.allow("stale") and not th.allow("stale")
    now[0] = 100.5
    assert th.allow("refused")  # another kind: its own period
    now[0] = 100.999
    assert not th.allow("stale")
    now[0] = 101.0
    assert th.allow("stale") and not th.allow("stale") and not th.allow("refused")
    now[0] = 101.5
    assert th.allow("refused")
    assert LogThrottle().period_s == LOG_THROTTLE_S == 1.0

"""rrr3_common.stamps: integer-nanosecond sim time, the pairing key of every node."""
from __future__ import annotations

from builtin_interfaces.msg import Time

from rrr3_common.stamps import msg_stamp_ns, set_stamp, stamp_ns


def test_stamps_round_trip_through_builtin_interfaces_time():
    for ns in (0, 1, 999_999_999, 1_000_000_000, 5_000_000_001, 2_147_483_647_999_999_999):
        t = Time()
        set_stamp(t, ns)
        assert 0 <= t.nanosec < 1_000_000_000
        assert msg_stamp_ns(t) == ns


def test_the_grid_k_dt_gives_distinct_exact_keys():
    dt = 1e-3
    keys = [stamp_ns(k * dt) for k in range(200_000)]  # 200 s at 1 kHz
    assert keys == [k * 1_000_000 for k in range(200_000)]  # round to nearest, not truncation
    assert stamp_ns(0.1 + 0.2) == 300_000_000  # 0.30000000000000004 s
    assert stamp_ns(2.9999999996) == 3_000_000_000 and stamp_ns(2.9999999994) == 2_999_999_999


def test_decimation_of_a_rate_in_simulation_time():
    from rrr3_common.stamps import decimation

    assert decimation(30.0, 1e-3) == 33
    assert decimation(1.0, 1e-3) == 1000
    assert decimation(5000.0, 1e-3) == 1       # faster than the grid: every step
    assert decimation(0.0, 1e-3) == 0          # off


def test_the_pairing_key_is_the_stamp_in_microseconds_rounded_to_nearest():
    from rrr3_common.stamps import pairing_key

    assert [pairing_key(stamp_ns(k * 1e-3)) for k in range(5)] == [0, 1000, 2000, 3000, 4000]
    # a stamp rounded either way by a nanosecond grid still pairs with its instant
    assert pairing_key(2_999_999_999) == pairing_key(3_000_000_000) == pairing_key(3_000_000_499)
    assert pairing_key(3_000_000_500) == 3_000_001

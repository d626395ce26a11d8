"""Simulation-time stamps as integer nanoseconds, shared by every node that pairs messages by stamp.

The simulator stamps sample k with ``stamp_ns(k * dt)``, the trajectory stamps the setpoint of time
t with ``stamp_ns(t)``, and the controller pairs a sample with the setpoint of the same key: one
rounding rule (round to the nearest nanosecond) in one place keeps the keys equal. ``pairing_key``
is that key: the stamp in whole microseconds. Messages are
duck-typed (``builtin_interfaces/Time``: ``sec``, ``nanosec``), so this module imports no ROS.
"""

from __future__ import annotations

__all__ = ["stamp_ns", "msg_stamp_ns", "set_stamp", "pairing_key", "decimation"]

_NS = 1_000_000_000


def stamp_ns(t: float) -> int:
    """Simulation time t [s] as integer nanoseconds (round to nearest)."""
    return int(round(float(t) * 1e9))


def msg_stamp_ns(stamp) -> int:
    """builtin_interfaces/Time ``stamp`` as integer nanoseconds."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def set_stamp(stamp, ns: int) -> None:
    """Write integer nanoseconds ns (>= 0) into builtin_interfaces/Time ``stamp`` (in place)."""
    stamp.sec, stamp.nanosec = divmod(int(ns), _NS)


def decimation(rate_hz: float, period: float) -> int:
    """Grid steps between two publications at rate_hz [Hz of simulation time] on a grid of
    period [s] (at least 1); 0 when rate_hz <= 0 (publication off)."""
    if rate_hz <= 0:
        return 0
    return max(1, int(round(1.0 / (float(rate_hz) * float(period)))))


def pairing_key(ns: int) -> int:
    """Pairing key of a stamp of ns [ns]: microseconds, rounded to nearest (sim time grids are far
    coarser than 1 us, so a sample and the setpoint of the same instant share the key)."""
    return (int(ns) + 500) // 1000

"""Setpoints ahead of need (rrr3_control.setpoint_window): the grid schedule of an output, windows
of setpoints taken into the controller's SetpointBuffer, and what the buffer answers from them
compared with the per-setpoint stream; overlapping and garbled windows."""
from __future__ import annotations

import numpy as np
import pytest

from rrr3_control.errors import ControlConfigError, SetpointWindowError
from rrr3_control.setpoint_buffer import Action, SetpointBuffer
from rrr3_control.setpoint_window import (
    GridSchedule,
    PlannedSetpoint,
    planned_motion,
    take_window,
    window_arrays,
)
from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params

PERIOD = 1e-3
REFUSED = object()


def _key(j: int) -> int:
    """The pairing key of grid index j (microseconds; the node's rrr3_common.stamps rule)."""
    return (int(round(j * PERIOD * 1e9)) + 500) // 1000


def _window(traj, first: int, last: int):
    _t, pose, vel, acc = planned_motion(traj, first, last, PERIOD)
    keys = [_key(j) for j in range(first, last + 1)]
    return keys, window_arrays(len(keys), pose.ravel(), vel.ravel(), acc.ravel())


def _answer(buf, k):
    """Offer sample k (key of grid index k); the setpoint it is answered with, as a Setpoint."""
    d = buf.offer_sample(_key(k), k, f"s{k}")
    assert d.action is Action.PROCESS, f"sample {k}: {d.action}"
    sp = d.pairing.setpoint
    return sp.setpoint() if isinstance(sp, PlannedSetpoint) else sp


# ------------------------------------------------------------------------------ the schedule
def test_a_schedule_sends_every_grid_index_once_up_to_the_horizon():
    s = GridSchedule(PERIOD, 0.05, 1.0)
    sent: list[int] = []
    for k in range(0, 300, 7):  # /clock every 7 steps
        a = s.advance(k * PERIOD)
        assert a.last == k + 50  # t_c + horizon, on the grid
        sent.extend(range(a.first, a.last + 1))
    assert sent == list(range(0, 294 + 51))
    assert (s.published, s.caught_up, s.clock_jumps, s.skipped) == (len(sent), 0, 0, 0)
    assert s.advance(294 * PERIOD).size == 0  # the same time again: nothing new


def test_a_burst_is_sent_whole_and_a_jump_only_its_window():
    s = GridSchedule(PERIOD, 0.01, 0.1)  # depth 18, max_catch_up 100
    assert (s.depth, s.max_catch_up) == (18, 100)
    s.advance(0.0)
    a = s.advance(0.05)  # 50 new: a burst
    assert (a.first, a.last, a.burst, a.skipped) == (11, 60, True, 0)
    a = s.advance(10.0)  # a jump: only the window of the new time
    assert (a.size, a.skipped) == (18, 10010 - 18 + 1 - 61)
    assert (s.caught_up, s.clock_jumps) == (1, 1)
    assert s.advance(float("nan")).size == 0


def test_a_schedule_refuses_a_bad_period():
    with pytest.raises(ControlConfigError):
        GridSchedule(0.0, 0.05, 1.0)


# ------------------------------------------------------------------------ windows vs the stream
def _stream_and_window_buffers(traj, n, window_every, window_length, overlap=0):
    """Drive two buffers through the same lockstep run of n samples with /clock every step: one
    fed by the stream (lookahead 0.05 s, each setpoint as it is sent), one by windows
    (every ``window_every`` steps, ``window_length`` ahead; ``overlap``: each window also repeats
    that many setpoints sent before). Returns the answers of both and the window intakes."""
    stream, windows = SetpointBuffer(), SetpointBuffer()
    s_sched = GridSchedule(PERIOD, 0.05, 1.0)
    w_sched = GridSchedule(PERIOD, window_length, 1.0)
    intakes, answers_s, answers_w = [], [], []
    last_key = None
    for k in range(n):
        a = s_sched.advance(k * PERIOD)
        for j in range(a.first, a.last + 1):
            assert stream.offer_setpoint(_key(j), traj.setpoint(j * PERIOD)) is None
        if k % window_every == 0:
            a = w_sched.advance(k * PERIOD)
            if a.size:
                keys, arrays = _window(traj, max(0, a.first - overlap), a.last)
                intakes.append(take_window(windows, keys, arrays, last_key, REFUSED))
                assert intakes[-1].pairing is None  # ahead of need: nothing waited
        answers_s.append(_answer(stream, k))
        answers_w.append(_answer(windows, k))
        last_key = _key(k)
    return answers_s, answers_w, intakes


@pytest.mark.parametrize("overlap", [0, 200])
def test_windows_answer_each_sample_with_the_streams_setpoint_bit_for_bit(overlap):
    traj = ButterflyTrajectory(load_trajectory_params())
    answers_s, answers_w, intakes = _stream_and_window_buffers(traj, 1000, 100, 0.25, overlap)
    for k, (a, b) in enumerate(zip(answers_s, answers_w, strict=True)):
        for f in ("pose", "velocity", "acceleration"):
            assert getattr(a, f).tobytes() == getattr(b, f).tobytes(), (k, f)
    assert sum(i.taken for i in intakes) == 900 + 250 + 1  # grid 0 .. 0.9 s + 0.25 s, once
    dup = sum(i.duplicates for i in intakes)
    stale = sum(i.stale for i in intakes)
    if overlap:  # each window repeats 200 sent before: the held ones ignored, the used stale
        assert dup + stale == overlap * (len(intakes) - 1) and dup > 0 and stale > 0
    else:
        assert dup == stale == 0
    assert all(i.refused == 0 and i.out_of_order == 0 for i in intakes)


def test_a_window_completes_the_sample_that_waited_for_it():
    traj = ButterflyTrajectory(load_trajectory_params())
    buf = SetpointBuffer()
    assert buf.offer_sample(_key(0), 0, "s0").action is Action.WAIT
    keys, arrays = _window(traj, 0, 99)
    got = take_window(buf, keys, arrays, None, REFUSED)
    assert got.pairing is not None and got.pairing.step == 0
    assert isinstance(got.pairing.setpoint, PlannedSetpoint)
    assert got.pairing.setpoint.setpoint().pose.tobytes() == traj.setpoint(0.0).pose.tobytes()
    assert got.taken == 100 and len(buf) == 99


# --------------------------------------------------------------------------- garbled windows
def test_a_garbled_window_is_counted_and_every_good_setpoint_still_answers():
    """NaN rows go in as refused (their samples hold the last good setpoint), stamps out of order
    are each taken by their own stamp, repeated and passed stamps are counted and left out."""
    traj = ButterflyTrajectory(load_trajectory_params())
    buf = SetpointBuffer()
    keys, arrays = _window(traj, 0, 19)
    assert take_window(buf, keys, arrays, None, REFUSED).taken == 20
    for k in range(10):
        _answer(buf, k)
    _t, pose, vel, acc = planned_motion(traj, 5, 39, PERIOD)
    order = list(range(35))[::-1]  # grid 39 .. 5, reversed
    pose, vel, acc = pose[order], vel[order], acc[order]
    pose[3, 1] = np.nan   # grid 36
    acc[10, 2] = np.inf   # grid 29
    keys = [_key(j) for j in range(39, 4, -1)]
    keys[20] = keys[19]   # grid 20 repeated where grid 19 was
    got = take_window(buf, keys, window_arrays(35, pose.ravel(), vel.ravel(), acc.ravel()),
                      _key(9), REFUSED)
    assert got.out_of_order == 34
    assert got.stale == 5  # grid 5..9: answered already
    assert got.duplicates == 10  # grid 10..18 held from the first window, 20 once more
    assert got.refused == 2 and got.refused_at == [_key(36), _key(29)]
    assert got.taken == 20 - 2 + 2  # 20..39
    for k in range(10, 40):
        sp = _answer(buf, k)
        if k in (29, 36):
            assert sp is REFUSED
        else:
            assert sp.pose.tobytes() == traj.setpoint(k * PERIOD).pose.tobytes()


@pytest.mark.parametrize("sizes", [(9, 6, 6), (6, 9, 6), (6, 6, 7)])
def test_a_malformed_window_is_refused_whole(sizes):
    with pytest.raises(SetpointWindowError, match="malformed setpoint window"):
        window_arrays(2, *(np.zeros(n) for n in sizes))

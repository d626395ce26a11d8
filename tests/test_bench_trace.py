"""bench/bench_cell_vs_floor.py's trace breakdown: the simulator's and the controller's event
traces (rrr3_common.loop_profile.EventTrace) lined up per step; a synthetic run whose controller
answers one sample late is missed there and blamed on the controller, one whose simulator is
busy in its own step when the answer comes is blamed on the way back."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import bench_cell_vs_floor as bench  # noqa: E402  (bench/ is not a package)

from rrr3_common.loop_profile import EventTrace  # noqa: E402

DT = 0.001
MS = 1e-3


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _traces(n: int, slow_controller: int | None = None, busy_simulator: int | None = None):
    """Simulator and controller traces of n steps: tick k (publishing sample k) starts at
    k dt + 0.05 ms, the sample goes out 0.1 ms later, the controller takes it 0.2 ms after that
    and answers 0.1 ms later, the simulator takes the answer 0.2 ms after that (k dt + 0.65 ms),
    in time for tick k + 1; the one slow controller answers 0.6 ms later, the one busy simulator
    step runs 1.2 ms so that it takes its answer after the next tick began."""
    sc, cc = _Clock(), _Clock()
    sim, ctl = EventTrace(clock=sc), EventTrace(clock=cc)

    def at(trace, clock, t, kind, topic="", step=-1):
        clock.t = t
        trace.note(bench_kind(kind), topic, step)

    events_sim, events_ctl = [], []
    for k in range(n):
        a = k * DT + 0.05 * MS
        p = a + 0.1 * MS
        end = a + (1.2 * MS if k == busy_simulator else 0.2 * MS)
        take = p + 0.2 * MS
        answer = take + (0.7 * MS if k == slow_controller else 0.1 * MS)
        back = max(answer + 0.2 * MS, end)
        events_sim += [(a, "compute_start", "", -1), (p, "publish", "/actuators/state", k),
                       (end, "compute_end", "", -1), (back, "take", "/actuators/command", k)]
        events_ctl += [(take, "take", "/actuators/state", k),
                       (answer, "publish", "/actuators/command", k)]
    for trace, clock, events in ((sim, sc, events_sim), (ctl, cc, events_ctl)):
        for t, kind, topic, step in sorted(events):
            at(trace, clock, t, kind, topic, step)
    return sim.arrays(), ctl.arrays()


def bench_kind(name: str) -> int:
    from rrr3_common.loop_profile import EVENTS

    return EVENTS.index(name)


def test_a_late_controller_answer_is_missed_and_blamed_on_the_controller():
    sim, ctl = _traces(50, slow_controller=20)
    r = bench.trace_breakdown(sim, ctl, DT)
    assert r["steps"] == 49 and r["missed"] == 1
    assert r["blame"] == {"controller": 1}
    assert r["missed_published_after_next_step"] == 0 and r["missed_published_in_time"] == 1
    for seg, ms in (("sim_to_publish", 0.1), ("to_controller", 0.2), ("controller", 0.1),
                    ("to_simulator", 0.2), ("slack", 0.4)):
        assert r["all"][seg]["p50"] == pytest.approx(ms, abs=1e-6), seg
    assert r["missed_steps"]["controller"]["p50"] == pytest.approx(0.7, abs=1e-6)
    assert r["missed_with_gc"] == {"simulator": 0, "controller": 0}


def test_an_answer_taken_after_the_simulators_long_step_is_blamed_on_the_way_back():
    sim, ctl = _traces(50, busy_simulator=30)
    r = bench.trace_breakdown(sim, ctl, DT)
    assert r["missed"] == 1 and r["blame"] == {"to_simulator": 1}
    assert r["missed_steps"]["sim_after_publish"]["p50"] == pytest.approx(1.1, abs=1e-6)


def test_every_step_in_time_is_no_miss():
    sim, ctl = _traces(30)
    r = bench.trace_breakdown(sim, ctl, DT)
    assert r["missed"] == 0 and r["blame"] == {}

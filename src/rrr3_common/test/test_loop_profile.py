"""rrr3_common.loop_profile: sections timed on the given clock, compute less the takes and
publishes inside it, deliveries from the cached matched count (asked again at most every
refresh_s), the per-period division; no rclpy (a fake clock, fake publishers)."""
from __future__ import annotations

import pytest

from rrr3_common.loop_profile import ENV, LoopProfile, enabled, per_period


class FakeClock:
    """A clock the test advances (``t`` [s])."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class FakePublisher:
    """publish advances the clock by ``cost``; get_subscription_count returns ``matched``."""

    def __init__(self, clock, topic, cost, matched):
        self.clock, self.topic_name, self.cost, self.matched = clock, topic, cost, matched
        self.sent, self.asked = [], 0

    def publish(self, msg):
        self.clock.t += self.cost
        self.sent.append(msg)

    def get_subscription_count(self):
        self.asked += 1
        return self.matched


def test_enabled_only_for_1():
    assert enabled({ENV: "1"}) and not enabled({}) and not enabled({ENV: "0"})
    assert not enabled({ENV: ""})


def test_take_compute_publish_are_measured_apart_and_deliveries_counted():
    clock = FakeClock()
    prof = LoopProfile(clock=clock, refresh_s=1.0, cpu_clock=clock)
    pub = FakePublisher(clock, "cmd", cost=0.002, matched=3)
    prof.wrap(pub)
    prof.wrap(pub)  # once only

    queue = ["m1", "m2"]

    def take():
        clock.t += 0.001
        return queue.pop(0) if queue else None

    def empty():
        clock.t += 0.001

    def handler(msg):
        clock.t += 0.010  # the law
        pub.publish(msg)
        clock.t += 0.005
        prof.take(empty, "state")  # a take inside the handler (newest-sample policy): empty

    while (got := prof.take(take, "state")) is not None:
        prof.compute(handler, got)
    t = prof.totals()
    assert pub.sent == ["m1", "m2"]
    assert t["take_calls"] == 5 and t["take_s"] == pytest.approx(0.005)
    assert t["compute_calls"] == 2 and t["compute_s"] == pytest.approx(0.030)
    assert t["publish_calls"] == 2 and t["publish_s"] == pytest.approx(0.004)
    assert t["taken"] == {"state": 2} and t["deliveries_received"] == 2
    assert t["published"] == {"cmd": 2} and t["deliveries_made"] == 6
    assert pub.asked == 1  # both publishes within refresh_s: one count
    assert clock.t == pytest.approx(t["take_s"] + t["compute_s"] + t["publish_s"])
    assert t["compute_cpu_s"] == pytest.approx(0.030) and t["take_cpu_s"] == pytest.approx(0.005)


def test_matched_count_is_asked_again_after_refresh_s():
    clock = FakeClock()
    prof = LoopProfile(clock=clock, refresh_s=1.0, cpu_clock=clock)
    pub = FakePublisher(clock, "clock", cost=0.0, matched=1)
    prof.wrap(pub)
    pub.publish(0)
    pub.matched = 4
    clock.t += 0.5
    pub.publish(1)  # cached: still 1
    clock.t += 0.6
    pub.publish(2)  # 1.1 s after the first ask: 4
    assert pub.asked == 2 and prof.totals()["deliveries_made"] == 1 + 1 + 4


def test_serve_less_publishes_and_per_period():
    clock = FakeClock()
    prof = LoopProfile(clock=clock, cpu_clock=clock)
    pub = FakePublisher(clock, "diag", cost=0.001, matched=2)
    prof.wrap(pub)

    def turn(_timeout):
        clock.t += 0.003
        pub.publish("d")

    prof.serve(turn, 0.0)
    t = prof.totals()
    assert t["serve_s"] == pytest.approx(0.003) and t["publish_s"] == pytest.approx(0.001)
    p = per_period(t, 4)
    assert p["serve_us"] == pytest.approx(750.0) and p["publish_us"] == pytest.approx(250.0)
    assert p["deliveries_made"] == 0.5 and p["published"] == 0.25
    assert p["take_us"] == 0.0 and p["deliveries_received"] == 0.0
    assert p["serve_cpu_us"] == pytest.approx(750.0) and p["publish_cpu_us"] == pytest.approx(250.0)


def test_compute_counts_its_time_when_the_function_raises():
    clock = FakeClock()
    prof = LoopProfile(clock=clock, cpu_clock=clock)

    def boom():
        clock.t += 0.002
        raise ValueError("law")

    with pytest.raises(ValueError):
        prof.compute(boom)
    assert prof.totals()["compute_s"] == pytest.approx(0.002)


def test_the_totals_start_at_the_first_message_taken():
    clock = FakeClock()
    prof = LoopProfile(clock=clock, cpu_clock=clock)
    pub = FakePublisher(clock, "state", cost=0.001, matched=1)
    prof.wrap(pub)
    queue = [None, None, "m"]

    def take():
        clock.t += 0.001
        return queue.pop(0)

    pub.publish("resend")  # start-up: before the stream flows
    prof.serve(lambda _t: None, 0.0)
    assert prof.take(take, "cmd") is None and prof.take(take, "cmd") is None
    assert not prof.flowing and prof.totals()["take_calls"] == 2
    assert prof.take(take, "cmd") == "m" and prof.flowing
    t = prof.totals()
    assert t["take_calls"] == 1 and t["take_s"] == pytest.approx(0.001)
    assert t["publish_calls"] == 0 and t["serve_calls"] == 0 and t["deliveries_made"] == 0
    assert t["taken"] == {"cmd": 1}
    pub.publish("sample")
    assert prof.totals()["published"] == {"state": 1}


def test_cpu_is_on_its_own_clock():
    wall, cpu = FakeClock(), FakeClock()
    prof = LoopProfile(clock=wall, cpu_clock=cpu)

    def preempted():
        wall.t += 0.010  # 10 ms wall of which 2 ms on the CPU
        cpu.t += 0.002

    prof.compute(preempted)
    t = prof.totals()
    assert t["compute_s"] == pytest.approx(0.010) and t["compute_cpu_s"] == pytest.approx(0.002)


def test_collections_are_timed_from_the_first_message_on():
    import gc

    clock = FakeClock()
    prof = LoopProfile(clock=clock, cpu_clock=clock)
    try:
        gc.collect()  # before the stream flows: dropped with the start-up
        prof.take(lambda: ("m", None), "state")
        gc.collect(1)
        t = prof.totals()
        assert t["gc_1_calls"] == 1 and t["gc_2_calls"] == 0
        assert t["gc_1_s"] >= 0.0 and t["gc_max_s"] >= 0.0
    finally:
        prof.close()
    gc.collect(1)  # closed: no longer timed
    assert prof.totals()["gc_1_calls"] == 1


def test_event_trace_records_takes_publishes_computes_and_collections(tmp_path):
    import gc
    from types import SimpleNamespace

    import numpy as np

    from rrr3_common.loop_profile import EVENTS, TRACE_ENV, EventTrace, trace_dir

    assert trace_dir({TRACE_ENV: str(tmp_path)}) == tmp_path and trace_dir({}) is None
    clock = FakeClock()
    trace = EventTrace(capacity=8, clock=clock)
    prof = LoopProfile(clock=clock, cpu_clock=clock, trace=trace)
    pub = FakePublisher(clock, "cmd", cost=0.001, matched=1)
    prof.wrap(pub)
    try:
        clock.t = 1.0
        prof.take(lambda: (SimpleNamespace(step=7), None), "state")
        clock.t = 1.5
        prof.compute(lambda: pub.publish(SimpleNamespace(step=7)))
        gc.collect(0)
    finally:
        prof.close()
    a = np.load(trace.save(tmp_path / "node.npz"))
    kinds = [str(a["events"][k]) for k in a["kind"]]
    assert kinds[:4] == ["take", "compute_start", "publish", "compute_end"]
    assert kinds[4:] == ["gc_start", "gc_end"]
    topics = [str(a["topics"][c]) for c in a["topic"][:4]]
    assert topics[0] == "state" and topics[2] == "cmd"
    assert a["step"][:4].tolist() == [7, -1, 7, -1]
    assert a["t"][:2].tolist() == [1.0, 1.5]
    assert tuple(str(e) for e in a["events"]) == EVENTS
    for _ in range(5):  # beyond the capacity: counted, not kept
        trace.note(0)
    assert trace.n == 8 and trace.dropped == 3

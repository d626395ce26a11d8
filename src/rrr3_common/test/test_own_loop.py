"""rrr3_common.own_loop: the wait set holds only the chosen subscriptions, messages are taken in
the entries' order and handed to their handlers (one per take for a ``once`` entry), the executor
gets a turn only when one is due. One private context (a DDS domain of this test process),
real rclpy publishers and subscriptions, bounded waits."""
from __future__ import annotations

import os
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Int32

from rrr3_common.loop_profile import ENV
from rrr3_common.own_loop import SERVICE_PERIOD_S, OwnLoop, log_profile, profile_of

DOMAIN = 1 + (os.getpid() + 29) % 100
QOS = 10


@pytest.fixture
def node():
    c = rclpy.Context()
    rclpy.init(context=c, domain_id=DOMAIN)
    n = rclpy.create_node("own_loop_test", context=c, use_global_arguments=False)
    yield n
    n.destroy_node()
    rclpy.try_shutdown(context=c)


def _wait_matched(pubs, bound_s=10.0):
    end = time.monotonic() + bound_s
    while any(p.get_subscription_count() == 0 for p in pubs):
        assert time.monotonic() < end, "publishers not matched within the bound"
        time.sleep(0.01)


def _take_all(loop, want, bound_s=10.0):
    """Wait and take until ``want()`` holds (bounded); returns the take counts."""
    end, counts = time.monotonic() + bound_s, []
    while not want():
        assert time.monotonic() < end, "messages not taken within the bound"
        loop.wait(0.05)
        counts.append(loop.take())
    return counts


def test_messages_are_taken_in_entry_order_by_their_handlers_and_once_takes_one(node):
    got = []
    sub_a = node.create_subscription(Int32, "a", lambda m: got.append(("exe", m.data)), QOS)
    sub_b = node.create_subscription(Int32, "b", lambda m: got.append(("exe", m.data)), QOS)
    pub_a, pub_b = node.create_publisher(Int32, "a", QOS), node.create_publisher(Int32, "b", QOS)
    _wait_matched([pub_a, pub_b])
    loop = OwnLoop(node, [(sub_b, lambda m: got.append(("b", m.data)), True),
                          (sub_a, lambda m: got.append(("a", m.data)), False)])
    for i in range(3):
        pub_a.publish(Int32(data=i))
        pub_b.publish(Int32(data=10 + i))
    time.sleep(0.3)  # all six delivered to the readers (same process, shared memory)
    loop.wait(1.0)
    assert loop.take() == 4  # one of b (once), then all three of a
    assert got == [("b", 10), ("a", 0), ("a", 1), ("a", 2)]
    _take_all(loop, lambda: len(got) == 6)
    assert got[4:] == [("b", 11), ("b", 12)]
    assert all(who != "exe" for who, _ in got)  # never through the executor's callbacks
    assert loop.take() == 0


def test_stop_ends_a_take_and_leaves_the_rest_queued(node):
    got = []
    sub = node.create_subscription(Int32, "c", lambda _m: None, QOS)
    pub = node.create_publisher(Int32, "c", QOS)
    _wait_matched([pub])
    loop = OwnLoop(node, [(sub, lambda m: got.append(m.data), False)])
    for i in range(5):
        pub.publish(Int32(data=i))
    time.sleep(0.3)
    loop.wait(1.0)
    assert loop.take(stop=lambda: len(got) >= 2) == 2
    assert loop.take() == 3 and got == [0, 1, 2, 3, 4]


def test_the_executor_gets_a_turn_only_when_one_is_due(node):
    fired = []
    node.create_timer(0.001, lambda: fired.append(time.monotonic()))
    exe = SingleThreadedExecutor(context=node.context)
    exe.add_node(node)
    loop = OwnLoop(node, [], service_period=0.2)
    t0 = time.monotonic()
    assert loop.serve(exe, now=t0)  # the first turn is due at once
    assert loop.next_service == pytest.approx(t0 + 0.2)
    time.sleep(0.01)
    assert not loop.serve(exe)  # 10 ms later: not due, the timer does not run
    n = len(fired)
    time.sleep(0.01)
    assert not loop.serve(exe) and len(fired) == n
    assert loop.serve(exe, now=t0 + 0.2)  # due again
    assert OwnLoop(node, []).service_period == SERVICE_PERIOD_S
    t1 = time.monotonic()
    loop.wait(0.02)  # no subscriptions: sleeps the timeout (rcl refuses an empty wait set)
    assert time.monotonic() - t1 >= 0.02
    exe.shutdown()


def test_profile_is_off_by_default_and_with_rrr3_loop_profile_counts_takes_and_publishes(
        node, monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    sub = node.create_subscription(Int32, "d", lambda _m: None, QOS)
    pub_in = node.create_publisher(Int32, "d", QOS)
    assert OwnLoop(node, [(sub, lambda _m: None, False)]).profile is None
    assert profile_of(node) is None and log_profile(node) is None
    monkeypatch.setenv(ENV, "1")
    echo = node.create_publisher(Int32, "e", QOS)
    listener = node.create_subscription(Int32, "e", lambda _m: None, QOS)
    _wait_matched([pub_in, echo])
    loop = OwnLoop(node, [(sub, lambda m: echo.publish(Int32(data=m.data)), False)])
    assert loop.profile is profile_of(node) is not None
    assert OwnLoop(node, []).profile is loop.profile  # one profile per node
    for i in range(3):
        pub_in.publish(Int32(data=i))  # before the first take: not in the totals
    time.sleep(0.3)
    loop.wait(1.0)
    assert loop.take() == 3
    assert loop.compute(lambda: 7) == 7
    pub_in.publish(Int32(data=3))  # pub_in is wrapped too: every publisher of the node
    t = log_profile(node)
    assert t is not None
    assert t["taken"] == {"/d": 3} and t["deliveries_received"] == 3
    assert t["published"] == {"/d": 1, "/e": 3}
    assert t["deliveries_made"] == 4  # one matched reader each
    assert t["take_calls"] == 4 and t["compute_calls"] == 4 and t["publish_calls"] == 4
    assert all(t[f"{s}_s"] > 0.0 for s in ("take", "compute", "publish"))
    node.destroy_subscription(listener)

"""rrr3_common.unique_name: a node of the same fully qualified name is found on the graph, the
start-up wait refuses with a clear message, the monitor warns when one appears and says when it is
gone. Two nodes of one private context (a DDS domain of this test process), bounded waits."""
from __future__ import annotations

import os
import time

import pytest
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor

from rrr3_common.errors import DuplicateNodeNameError
from rrr3_common.unique_name import (
    SameNameMonitor,
    fully_qualified_name,
    same_name_count,
    wait_for_unique_name,
)

DOMAIN = 1 + (os.getpid() + 17) % 100


@pytest.fixture
def ctx():
    c = rclpy.Context()
    rclpy.init(context=c, domain_id=DOMAIN)
    yield c
    rclpy.try_shutdown(context=c)


def _node(ctx, name, ns=None):
    kw = {} if ns is None else {"namespace": ns}
    return rclpy.create_node(name, context=ctx, use_global_arguments=False, **kw)


def test_a_same_name_node_is_counted_and_refused_at_start_up(ctx):
    a = _node(ctx, "controller")
    other_ns = _node(ctx, "controller", "/cell2")  # another namespace: not the same name
    try:
        assert fully_qualified_name(a) == "/controller"
        assert fully_qualified_name(other_ns) == "/cell2/controller"
        t0 = time.monotonic()
        wait_for_unique_name(a, 0.3)  # alone under its name: waits the whole time, no error
        assert 0.3 <= time.monotonic() - t0 < 5.0
        b = _node(ctx, "controller")
        try:
            deadline = time.monotonic() + 10.0
            while same_name_count(a) == 0 and time.monotonic() < deadline:
                time.sleep(0.02)
            assert same_name_count(a) == 1 and same_name_count(b) == 1
            assert same_name_count(other_ns) == 0
            with pytest.raises(DuplicateNodeNameError,
                               match=r"another node named /controller is already on the graph"):
                wait_for_unique_name(b, 10.0)
        finally:
            b.destroy_node()
        deadline = time.monotonic() + 10.0
        while same_name_count(a) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert same_name_count(a) == 0
        t0 = time.monotonic()
        wait_for_unique_name(a, 5.0, stop=lambda: time.monotonic() - t0 > 0.1)  # a stop ends it
        assert time.monotonic() - t0 < 2.0
    finally:
        a.destroy_node()
        other_ns.destroy_node()


def test_the_monitor_warns_when_a_same_name_node_appears_and_notes_when_it_is_gone(ctx):
    a = _node(ctx, "trajectory")
    logged = []

    class _Logger:
        def warning(self, msg, **_):
            logged.append(("warning", msg))

        def info(self, msg, **_):
            logged.append(("info", msg))

    a.get_logger = lambda: _Logger()  # capture the node's log lines
    mon = SameNameMonitor(a, 0.05, Clock(clock_type=ClockType.STEADY_TIME))
    exe = SingleThreadedExecutor(context=ctx)
    exe.add_node(a)

    def spin_until(cond, bound=10.0):
        end = time.monotonic() + bound
        while not cond() and time.monotonic() < end:
            exe.spin_once(timeout_sec=0.02)
        assert cond()

    try:
        spin_until(lambda: mon.timer.timer_period_ns and len(logged) == 0 and mon.count == 0, 1.0)
        b = _node(ctx, "trajectory")
        spin_until(lambda: mon.count == 1)
        assert mon.appearances == 1
        assert [lvl for lvl, _ in logged] == ["warning"]
        assert "another node named /trajectory is on the graph (1 besides this one" in logged[0][1]
        b.destroy_node()
        spin_until(lambda: mon.count == 0)
        assert logged[-1] == ("info", "the other node named /trajectory is gone")
    finally:
        exe.shutdown(timeout_sec=1.0)
        a.destroy_node()


def test_a_node_whose_constructor_fails_leaves_the_graph_at_once(ctx):
    import gc

    from rclpy.node import Node

    from rrr3_common.unique_name import leave_graph_on_failure

    class Refusing(Node):
        @leave_graph_on_failure
        def __init__(self):
            super().__init__("refusing", context=ctx)
            raise ValueError("refused parameter")

    watcher = _node(ctx, "watcher")
    gc.disable()  # the half-made node must go without the garbage collector's help
    try:
        with pytest.raises(ValueError, match="refused parameter"):
            Refusing()
        time.sleep(0.3)
        assert ("refusing", "/") not in watcher.get_node_names_and_namespaces()
    finally:
        gc.enable()
        watcher.destroy_node()

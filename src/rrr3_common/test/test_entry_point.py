"""run_node: a refused construction exits 2 with 'refused to start', an error raised while spinning
exits 1 with 'stopped at run time', a finished node its own code, an undeclared override is refused;
'ready' is logged only for a node that started. (rclpy's default context, one run per test.)"""
from __future__ import annotations

from typing import Any

import pytest
from rclpy.node import Node

from rrr3_common.entry_point import EXIT_FAILED, EXIT_REFUSED, run_node
from rrr3_common.errors import CommonError, ParameterSpecError


class _Ticker(Node):
    """Counts timer ticks; raises ``fail_at`` (an exception) at tick 3 if given."""

    def __init__(self, fail_at=None):
        super().__init__("ticker")
        self.declare_parameter("gain", 1.0)
        self.ticks = 0
        self.fail_at = fail_at
        self.create_timer(0.001, self._tick)

    def _tick(self):
        self.ticks += 1
        if self.fail_at is not None and self.ticks == 3:
            raise self.fail_at


def test_a_node_that_finishes_returns_its_exit_code_after_ready(capfd):
    code = run_node(_Ticker, "ticker", ["ticker"], finished=lambda n: n.ticks >= 5,
                    exit_code=lambda _n: 7)
    assert code == 7
    assert capfd.readouterr().err.rstrip().endswith("[ticker]: ready")


def test_a_refused_construction_exits_2_without_ready(capfd):
    def factory():
        raise ParameterSpecError("bad parameter gain: 11.0 is outside [0.0, 10.0]")

    assert run_node(factory, "ticker", ["ticker"]) == EXIT_REFUSED
    err = capfd.readouterr().err
    assert "[ticker]: refused to start: bad parameter gain" in err and "ready" not in err


def test_an_undeclared_override_is_refused(capfd):
    args = ["ticker", "--ros-args", "-p", "Gain:=2.0"]
    assert run_node(_Ticker, "ticker", args, finished=lambda _n: True) == EXIT_REFUSED
    assert "unknown parameter(s) ['Gain']" in capfd.readouterr().err
    assert run_node(_Ticker, "ticker", ["ticker", "--ros-args", "-p", "gain:=2.0"],
                    finished=lambda n: n.get_parameter("gain").value == 2.0) == 0


class _PackageError(CommonError):
    pass


def test_an_error_while_spinning_exits_1_as_a_run_time_error(capfd):
    code = run_node(lambda: _Ticker(_PackageError("plant diverged")), "ticker", ["ticker"],
                    runtime_errors=(_PackageError,), finished=lambda n: n.ticks >= 100)
    assert code == EXIT_FAILED
    err = capfd.readouterr().err
    assert "stopped at run time: plant diverged" in err and "refused" not in err


def test_an_unexpected_error_is_not_swallowed():
    with pytest.raises(ZeroDivisionError):
        run_node(lambda: _Ticker(ZeroDivisionError("bug")), "ticker", ["ticker"],
                 finished=lambda n: n.ticks >= 100)


class _Publisher(_Ticker):
    """A ticker that publishes on every tick and sends itself ``signum`` at tick 3 (from inside a
    callback, the moment that used to fail: rclpy's handler shut the context down under it)."""

    def __init__(self, signum):
        super().__init__()
        from std_msgs.msg import UInt32

        self.msg = UInt32()
        self.pub = self.create_publisher(UInt32, "ticks", 10)
        self.signum = signum
        self.after_signal = 0

    def _tick(self):
        super()._tick()
        self.msg.data = self.ticks
        self.pub.publish(self.msg)
        if self.ticks == 3:
            import os

            os.kill(os.getpid(), self.signum)
            self.pub.publish(self.msg)  # the callback goes on after the signal: context valid
            self.after_signal += 1


@pytest.mark.parametrize("signum", ["SIGINT", "SIGTERM"])
def test_a_signal_inside_a_callback_stops_cleanly_with_on_exit_before_teardown(capfd, signum):
    import signal

    sig = getattr(signal, signum)
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    seen = {}

    def on_exit(node, reason):
        seen["reason"] = reason
        node.pub.publish(node.msg)  # node and context still valid
        seen["context_ok"] = node.context.ok()

    made = []

    def make():
        made.append(_Publisher(sig))
        return made[-1]

    code = run_node(make, "ticker", ["ticker"],
                    finished=lambda n: n.ticks >= 10_000, on_exit=on_exit)
    assert code == 0
    assert seen == {"reason": "signal", "context_ok": True}
    assert made[0].after_signal == 1 and made[0].ticks < 10_000
    assert {s: signal.getsignal(s) for s in before} == before  # explicit args: handlers restored
    assert "Traceback" not in capfd.readouterr().err


def test_before_ready_may_refuse_and_on_exit_sees_the_finish(capfd):
    from rrr3_common.errors import DuplicateNodeNameError

    def refuse(_node, stop):
        assert not stop()
        raise DuplicateNodeNameError("another node named /ticker is already on the graph")

    assert run_node(_Ticker, "ticker", ["ticker"], before_ready=refuse) == EXIT_REFUSED
    err = capfd.readouterr().err
    assert "refused to start: another node named /ticker" in err and ": ready" not in err
    reasons = []
    code = run_node(_Ticker, "ticker", ["ticker"], finished=lambda n: n.ticks >= 3,
                    exit_code=lambda _n: 4, on_exit=lambda _n, r: reasons.append(r))
    assert (code, reasons) == (4, ["finished"])


class _OutputExists(Exception):
    pass


def test_a_start_failure_exits_1_and_finalise_runs_on_every_way_out(capfd):
    def fails():
        raise _OutputExists("output exists already")

    assert run_node(fails, "ticker", ["ticker"], start_failures=(_OutputExists,)) == EXIT_FAILED
    err = capfd.readouterr().err
    assert "[ticker]: could not start: output exists already" in err and ": ready" not in err
    order: list[object] = []  # the callbacks' records: tuples, then names
    code = run_node(lambda: _Ticker(_PackageError("disk full")), "ticker", ["ticker"],
                    runtime_errors=(_PackageError,), finished=lambda n: n.ticks >= 100,
                    on_exit=lambda _n, r: order.append(("on_exit", r)),
                    finalise=lambda n: order.append(("finalise", n.context.ok())))
    assert code == EXIT_FAILED
    assert order == [("on_exit", "failed"), ("finalise", True)]  # before the context goes
    order.clear()
    with pytest.raises(ZeroDivisionError):  # an unexpected error: finalise all the same
        run_node(lambda: _Ticker(ZeroDivisionError("bug")), "ticker", ["ticker"],
                 finished=lambda n: n.ticks >= 100, finalise=lambda _n: order.append("finalise"))
    assert order == ["finalise"]
    order.clear()
    assert run_node(fails, "ticker", ["ticker"], start_failures=(_OutputExists,),
                    finalise=lambda _n: order.append("finalise")) == EXIT_FAILED
    assert order == []  # no node was made: nothing to finalise


def test_an_executable_ignores_a_late_signal_after_run_node_returned():
    """keep_signal_handlers (the default for args=None, an executable): after the run, SIGINT and
    SIGTERM are ignored (SIG_IGN survives Python's finalisation, a Python handler does not)."""
    import os
    import signal

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        assert run_node(_Ticker, "ticker", ["ticker"], finished=lambda n: n.ticks >= 2,
                        keep_signal_handlers=True) == 0
        assert all(signal.getsignal(s) is signal.SIG_IGN for s in before)
        os.kill(os.getpid(), signal.SIGTERM)  # would end this test process otherwise
    finally:
        for s, h in before.items():
            signal.signal(s, h)


def test_the_start_up_objects_are_frozen_before_the_node_spins():
    """gc.freeze before 'ready': the node (made before) is out of the collector's generations
    while it spins, so a full collection does not walk the start-up heap; an object made while
    spinning is not frozen."""
    import gc

    seen: dict[str, Any] = {}

    def spin_once(node, _executor):
        made_now = [object()]
        tracked = {id(o) for o in gc.get_objects()}
        seen.update(frozen=gc.get_freeze_count(), node_tracked=id(node) in tracked,
                    new_tracked=id(made_now) in tracked)
        node.ticks = 99

    gc.unfreeze()
    try:
        assert run_node(_Ticker, "ticker", ["ticker"], finished=lambda n: n.ticks >= 99,
                        spin_once=spin_once) == 0
    finally:
        gc.unfreeze()
    assert seen["frozen"] > 1000, seen
    assert not seen["node_tracked"] and seen["new_tracked"], seen


_STUCK_TEARDOWN = """
import sys, threading
from rclpy.node import Node
from rrr3_common.entry_point import run_node

class Stuck(Node):
    def __init__(self):
        super().__init__("stuck_teardown")

    def destroy_node(self):  # a teardown that never ends (as DDS once did, docs/processes.md)
        print("destroying", flush=True)
        if sys.argv[1] == "hang":  # waits without the GIL: the Python watchdog ends it
            threading.Event().wait()
        if sys.argv[1] == "hang_holding_gil":  # as a C call of rclpy would: only the backstop
            import ctypes
            ctypes.PyDLL(None).sleep(60)
        return super().destroy_node()

sys.exit(run_node(Stuck, "stuck", finished=lambda n: True, exit_code=lambda n: 3,
                  teardown_timeout=float(sys.argv[2])))
"""


@pytest.mark.parametrize("case", ["hang", "hang_holding_gil", "normal"])
def test_an_executable_whose_teardown_hangs_ends_with_its_code_after_the_bound(case):
    """A separate process (an executable: run_node with args None) whose node's destroy_node
    never returns ends, teardown_timeout after the teardown began, with the run's exit code, a
    warning and the threads' stacks; one whose hang holds the GIL (a C call: the Python watchdog
    cannot run) is ended by faulthandler's backstop 1 s later, code 1, with the stacks; a
    teardown that ends normally (a bound far above its time) gives the run's code and neither."""
    import subprocess
    import sys

    bound = "30" if case == "normal" else "1.5"
    proc = subprocess.Popen([sys.executable, "-c", _STUCK_TEARDOWN, case, bound],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=50)  # < the GIL-holding sleep's 60 s
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert "destroying" in out, (out, err)
    expected = {"hang": 3, "hang_holding_gil": 1, "normal": 3}[case]
    assert proc.returncode == expected, (proc.returncode, err)
    assert ("teardown did not end within 1.5 s" in err) == (case == "hang"), err
    assert ("Timeout (0:00:02.500000)!" in err) == (case == "hang_holding_gil"), err
    assert ("in destroy_node" in err) == (case != "normal"), err  # the threads' stacks


@pytest.mark.parametrize("name", ["events", "single_threaded", ""])
def test_the_executor_is_the_one_rrr3_executor_names(monkeypatch, name):
    """Every executable spins the executor RRR3_EXECUTOR names (unset or empty: events) and
    runs its node on it the same way."""
    import rrr3_common.entry_point as ep

    monkeypatch.setenv(ep.EXECUTOR_ENV, name)
    seen: list[Any] = []
    real = ep.make_executor

    def spy(environ=None):
        seen.append(real(environ))
        return seen[-1]

    monkeypatch.setattr(ep, "make_executor", spy)
    code = run_node(_Ticker, "ticker", ["ticker"], finished=lambda n: n.ticks >= 5,
                    exit_code=lambda _n: 0)
    assert code == 0
    # rclpy.experimental.EventsExecutor is a factory of the C++ class of that name
    want = "SingleThreadedExecutor" if name == "single_threaded" else "EventsExecutor"
    assert len(seen) == 1 and type(seen[0]).__name__ == want


def test_an_unknown_executor_is_refused_with_the_choices(monkeypatch, capfd):
    from rrr3_common.entry_point import EXECUTOR_ENV

    monkeypatch.setenv(EXECUTOR_ENV, "multi")
    assert run_node(_Ticker, "ticker", ["ticker"], finished=lambda _n: True) == EXIT_REFUSED
    err = capfd.readouterr().err
    assert "RRR3_EXECUTOR='multi' is not an executor; choose one of ['events', " in err
    assert "ready" not in err

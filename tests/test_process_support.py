"""tests/process_support.py itself, on tiny Python children (no ROS): a child runs in a process
group of its own, ``close()`` kills that whole group (a grandchild included) and nothing else,
the waits give up at their bounds, a line that never comes fails with the output, and ``stop``
escalates from SIGINT to SIGKILL only when the child outlives its bound."""
from __future__ import annotations

import os
import signal
import sys
import time

import pytest
from process_support import Processes, finish, start_in_group, stop, wait_until

#: A child that starts a grandchild (its PID printed) in the same group, then waits.
PARENT = ("import subprocess, sys, time\n"
          "g = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])\n"
          "print('grandchild', g.pid, flush=True)\n"
          "time.sleep(600)\n")
#: A child that exits 0 on SIGINT.
POLITE = ("import time\nprint('ready', flush=True)\ntry:\n    time.sleep(600)\n"
          "except KeyboardInterrupt:\n    pass\n")
#: A child that ignores SIGINT.
STUBBORN = ("import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
            "print('ready', flush=True)\ntime.sleep(600)\n")


def _gone(pid: int, bound_s: float = 5.0) -> bool:
    """The process ``pid`` has ended (or is a zombie) within ``bound_s``."""
    def ended() -> bool:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                return fh.read().split(")")[-1].split()[0] == "Z"
        except OSError:
            return True
    return wait_until(ended, bound_s)


def test_close_kills_the_whole_group_of_each_child_and_only_it():
    bystander = start_in_group([sys.executable, "-c", "import time; time.sleep(600)"])
    try:
        with Processes() as procs:
            p = procs.start("parent", [sys.executable, "-c", PARENT])
            line = procs.wait_line("parent", "grandchild", 30.0)
            grandchild = int(line.split()[1])
            assert os.getpgid(p.pid) == p.pid != os.getpgid(0)  # a group of its own
            assert os.getpgid(grandchild) == p.pid
        assert p.returncode == -signal.SIGKILL
        assert _gone(grandchild), "the grandchild outlived its group's SIGKILL"
        assert bystander.poll() is None  # a group not started by this Processes is untouched
    finally:
        bystander.kill()
        bystander.wait(timeout=10)


def test_finish_kills_the_group_of_a_child_that_outlives_the_deadline():
    import subprocess

    done = start_in_group([sys.executable, "-c", "pass"])
    slow = start_in_group([sys.executable, "-c", "import time; time.sleep(600)"])
    assert finish([done], 30.0) == [0]
    with pytest.raises(subprocess.TimeoutExpired):
        finish([slow], 0.5)
    assert slow.returncode == -signal.SIGKILL


def test_waits_are_bounded_and_a_missing_line_fails_with_the_output():
    with Processes() as procs:
        procs.start("quiet", [sys.executable, "-c", "print('hello', flush=True); "
                                                    "import time; time.sleep(600)"])
        t0 = time.monotonic()
        with pytest.raises(AssertionError, match=r"(?s)no line with 'ready' from quiet.*hello"):
            procs.wait_line("quiet", "ready", 1.0)
        assert procs.wait_exit("quiet", 0.5) is None
        assert not procs.wait_until(lambda: False, 0.3)
        assert time.monotonic() - t0 < 10.0
        # a line can never come once the output has ended: no wait for the whole bound
        procs.start("short", [sys.executable, "-c", "print('bye')"])
        t1 = time.monotonic()
        with pytest.raises(AssertionError, match="from short"):
            procs.wait_line("short", "ready", 60.0)
        assert time.monotonic() - t1 < 30.0 and procs.wait_exit("short", 10.0) == 0


def test_stop_sends_sigint_then_kills_the_group_of_a_child_that_ignores_it():
    with Processes() as procs:
        polite = procs.start("polite", [sys.executable, "-c", POLITE])
        procs.wait_line("polite", "ready", 30.0)
        assert stop(polite, 10.0) == 0  # its own clean exit on SIGINT
        stubborn = procs.start("stubborn", [sys.executable, "-c", STUBBORN])
        procs.wait_line("stubborn", "ready", 30.0)
        assert stop(stubborn, 0.5) is None  # it had to be killed
        assert stubborn.returncode == -signal.SIGKILL

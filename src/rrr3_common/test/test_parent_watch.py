"""rrr3_common.parent_watch: a child started with ``ParentDeathSignal`` carries the parent-death
signal through its exec, ends when its parent is SIGKILLed (or when the thread that started it
ends), and exits before its exec when its parent was already gone. Real processes (a bare
``sleep`` or ``python -c``), every wait bounded, each killed by PID in the end."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from rrr3_common.parent_watch import EXIT_PARENT_GONE, ParentDeathSignal, parent_death_signal

pytestmark = pytest.mark.skipif(not ParentDeathSignal().supported, reason="Linux only")

BOUND_S = 10.0


def _gone(pid: int) -> bool:
    """No such process, or a zombie (ended, not yet reaped by its new parent)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def _wait_gone(pid: int, bound_s: float = BOUND_S) -> bool:
    deadline = time.monotonic() + bound_s
    while not _gone(pid) and time.monotonic() < deadline:
        time.sleep(0.02)
    return _gone(pid)


def _kill(pid: int) -> None:
    if not _gone(pid):
        os.kill(pid, signal.SIGKILL)


def test_the_signal_survives_the_exec():
    out = subprocess.run(
        [sys.executable, "-c", "from rrr3_common.parent_watch import parent_death_signal as p; "
         "print(p())"], preexec_fn=ParentDeathSignal(signal.SIGTERM), capture_output=True,
        text=True, timeout=60, check=True)
    assert out.stdout.strip() == str(int(signal.SIGTERM))
    assert parent_death_signal() == 0  # this process has none


def test_a_child_whose_parent_is_already_gone_exits_before_its_exec():
    arm = ParentDeathSignal(signal.SIGTERM)
    arm.parent = -1  # as if the parent had died between the fork and the prctl call
    proc = subprocess.Popen(["sleep", "30"], preexec_fn=arm)
    try:
        assert proc.wait(timeout=BOUND_S) == EXIT_PARENT_GONE
    finally:
        _kill(proc.pid)


_PARENT = """
import signal, subprocess, sys, threading, time
from rrr3_common.parent_watch import ParentDeathSignal
def start():
    p = subprocess.Popen(["sleep", "60"], preexec_fn=ParentDeathSignal(signal.SIGTERM))
    print(p.pid, flush=True)
if sys.argv[1] == "thread":  # started from a thread that ends now; the process lives on
    t = threading.Thread(target=start)
    t.start()
    t.join()
else:
    start()
time.sleep(60)
"""


@pytest.mark.parametrize("how", ["parent SIGKILLed", "starting thread ended"])
def test_the_child_ends_with_its_parent(how):
    mode = "thread" if how == "starting thread ended" else "main"
    parent = subprocess.Popen([sys.executable, "-c", _PARENT, mode], stdout=subprocess.PIPE,
                              text=True)
    child = 0
    try:
        assert parent.stdout is not None
        child = int(parent.stdout.readline())
        if mode == "main":
            time.sleep(0.2)
            assert not _gone(child), "the child ended while its parent lived"
            parent.kill()  # SIGKILL: the parent can do nothing about its children
            parent.wait(timeout=BOUND_S)
        assert _wait_gone(child), f"{how}: child {child} still running after {BOUND_S} s"
        if mode == "thread":
            assert parent.poll() is None, "the parent process itself lives on"
    finally:
        if child:
            _kill(child)
        parent.kill()
        parent.wait(timeout=BOUND_S)

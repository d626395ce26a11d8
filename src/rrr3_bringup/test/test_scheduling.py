"""rrr3_bringup.scheduling: the priorities per node, and SCHED_FIFO set on (and read from) a real
child process started here (``sleep``; killed by PID at the end)."""
from __future__ import annotations

import os
import subprocess

import pytest

from rrr3_bringup.scheduling import PRIORITY_OFFSETS, child_priorities, describe_policy, set_fifo


def test_priorities_per_node_and_zero_is_normal_scheduling():
    names = ["trajectory", "controller", "recorder", "simulator", "viewer"]
    assert child_priorities(40, names) == {"trajectory": 39, "controller": 40, "recorder": 38,
                                           "simulator": 40}
    assert child_priorities(0, names) == {}
    assert child_priorities(1, names) == {"trajectory": 1, "controller": 1, "recorder": 1,
                                          "simulator": 1}  # never below 1
    assert set(PRIORITY_OFFSETS) == {"simulator", "controller", "trajectory", "recorder"}


@pytest.fixture
def child():
    proc = subprocess.Popen(["sleep", "30"])
    yield proc
    proc.kill()
    proc.wait(timeout=10)


def test_sched_fifo_is_set_on_the_child_or_the_refusal_is_said(child):
    assert describe_policy(child.pid) == "SCHED_OTHER"
    why = set_fifo(child.pid, 7)
    if why:  # not permitted here (no CAP_SYS_NICE, no rtprio limit): said, nothing changed
        assert why.startswith("SCHED_FIFO 7 refused: ")
        assert describe_policy(child.pid) == "SCHED_OTHER"
    else:
        assert describe_policy(child.pid) == "SCHED_FIFO 7"
        assert os.sched_getscheduler(os.getpid()) == os.SCHED_OTHER  # only the child
    assert set_fifo(child.pid, 1000).startswith("SCHED_FIFO 1000 refused: ")  # out of range
    child.kill()
    child.wait(timeout=10)
    assert describe_policy(child.pid) == ""  # gone


def test_every_thread_of_a_running_child_is_raised():
    """set_fifo after start-up (cell_processes: once the child is ready) reaches the threads the
    child already made (a node's DDS threads), not only its main thread."""
    import sys

    code = ("import threading, time, sys\n"
            "for _ in range(3): threading.Thread(target=time.sleep, args=(30,), "
            "daemon=True).start()\n"
            "print('ready', flush=True); time.sleep(30)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        tids = [int(t) for t in os.listdir(f"/proc/{proc.pid}/task")]
        assert len(tids) >= 4
        why = set_fifo(proc.pid, 5)
        policies = {os.sched_getscheduler(t) for t in tids}
        if why:
            assert why.startswith("SCHED_FIFO 5 refused: ") and policies == {os.SCHED_OTHER}
        else:
            assert policies == {os.SCHED_FIFO}, policies
            assert {os.sched_getparam(t).sched_priority for t in tids} == {5}
    finally:
        proc.kill()
        proc.wait(timeout=10)

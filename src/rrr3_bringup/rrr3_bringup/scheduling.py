"""Real-time scheduling of the cell's processes (pure: no ROS).

In real time on a shared machine the step-critical processes (simulator, controller) compete
for the cores with everything else (the trajectory, the recorder, other jobs): a step is late
whenever the scheduler lets another process finish its time slice first. ``cell_processes``
can run its children under ``SCHED_FIFO`` when the timing is real time (opt-in,
``realtime_priority`` P > 0; 0, the default, leaves normal scheduling): P for the simulator and
the controller, P - 1 for the trajectory and P - 2 for the recorder (``PRIORITY_OFFSETS``: they
have slack, the setpoint lookahead and the recorder's queues). The policy is set once a child
has logged ``ready`` (its imports, numba cache loads and DDS start-up run with normal
scheduling, so they cannot starve the machine), on every thread it has then (``/proc/<pid>/
task``); threads it makes later inherit it. Unlike ros2_control, whose controller manager puts
only its update thread under SCHED_FIFO (``thread_priority``), the whole process is raised here
(its DDS threads deliver the step's messages). Most loops block on a wait set; a late simulator
runs its overdue steps back to back (at most MAX_CATCH_UP per turn) without blocking, and
Linux's real-time throttling (``sched_rt_runtime_us``, 95 % by default) keeps 5 % of each
second for normal tasks. Where the OS refuses (no ``CAP_SYS_NICE`` and no ``rtprio`` limit), the
child keeps normal scheduling and the refusal is reported (run.json ``scheduling``). Whether it
helps here is not established: docs/nodes.md, "The floor on this machine".

By hand: ``chrt -f 40 ros2 run rrr3_sim simulator ...`` (from the start, the whole process).
"""

from __future__ import annotations

import os
from collections.abc import Mapping

__all__ = ["PRIORITY_OFFSETS", "child_priorities", "set_fifo", "describe_policy"]

#: realtime_priority minus this, per node name (absent: normal scheduling)
PRIORITY_OFFSETS: Mapping[str, int] = {
    "simulator": 0,
    "controller": 0,
    "trajectory": 1,
    "recorder": 2,
}


def child_priorities(priority: int, names) -> dict[str, int]:
    """SCHED_FIFO priority per node of ``names`` for ``realtime_priority`` = priority (0: {});
    every priority at least 1."""
    if priority <= 0:
        return {}
    return {n: max(1, priority - PRIORITY_OFFSETS[n]) for n in names if n in PRIORITY_OFFSETS}


def set_fifo(pid: int, priority: int) -> str:
    """Put every thread of process ``pid`` (``/proc/<pid>/task``; the main thread alone where
    that is not readable) under SCHED_FIFO at ``priority``; returns '' or why it was refused
    (the OS error; a thread that ended meanwhile is skipped)."""
    try:
        threads = sorted(int(t) for t in os.listdir(f"/proc/{pid}/task"))
    except OSError:
        threads = [pid]
    for tid in threads:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except ProcessLookupError:
            continue
        except OSError as exc:
            return f"SCHED_FIFO {priority} refused: {exc.strerror or exc}"
    return ""


def describe_policy(pid: int) -> str:
    """'SCHED_FIFO 40', 'SCHED_OTHER' ... of ``pid`` now ('' if it is gone)."""
    try:
        policy = os.sched_getscheduler(pid)
        prio = os.sched_getparam(pid).sched_priority
    except OSError:
        return ""
    names = {
        os.SCHED_OTHER: "SCHED_OTHER",
        os.SCHED_FIFO: "SCHED_FIFO",
        os.SCHED_RR: "SCHED_RR",
        getattr(os, "SCHED_BATCH", -1): "SCHED_BATCH",
        getattr(os, "SCHED_IDLE", -2): "SCHED_IDLE",
    }
    name = names.get(policy, str(policy))
    return f"{name} {prio}" if policy in (os.SCHED_FIFO, os.SCHED_RR) else name

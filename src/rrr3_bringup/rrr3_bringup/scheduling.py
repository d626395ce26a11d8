"""Real-time scheduling of the cell's processes (pure: no ROS).

In real time on a shared machine the step-critical processes (simulator, controller) compete
for the cores with everything else (the trajectory, the recorder, other jobs): a step is late
whenever the scheduler lets another process finish its time slice first. A real cell runs its
control loop under ``SCHED_FIFO`` (ros2_control's controller manager: ``thread_priority``, 50 by
default, via realtime_tools); ``cell_processes`` does the same for its children when the timing
is real time: ``realtime_priority`` P for the simulator and the controller, P - 1 for the
trajectory and P - 2 for the recorder (they have slack: the setpoint lookahead, the recorder's
1000-sample histories), set on the child's main thread right after it is started (it is still
importing, so the DDS threads it creates later inherit the policy). Linux keeps 5 % of each
second for other tasks (``sched_rt_runtime_us``), and every loop of the nodes blocks on a wait
set, so nothing spins. Where the OS refuses (no ``CAP_SYS_NICE`` and no ``rtprio`` limit), the
child runs with normal scheduling and the refusal is reported (run.json ``scheduling``).

By hand: ``chrt -f 40 ros2 run rrr3_sim simulator ...`` does the same for one process.
"""

from __future__ import annotations

import os
from typing import Dict, Mapping

__all__ = ["PRIORITY_OFFSETS", "child_priorities", "set_fifo", "describe_policy"]

#: realtime_priority minus this, per node name (absent: normal scheduling)
PRIORITY_OFFSETS: Mapping[str, int] = {
    "simulator": 0,
    "controller": 0,
    "trajectory": 1,
    "recorder": 2,
}


def child_priorities(priority: int, names) -> Dict[str, int]:
    """SCHED_FIFO priority per node of ``names`` for ``realtime_priority`` = priority (0: {});
    every priority at least 1."""
    if priority <= 0:
        return {}
    return {n: max(1, priority - PRIORITY_OFFSETS[n]) for n in names if n in PRIORITY_OFFSETS}


def set_fifo(pid: int, priority: int) -> str:
    """Put process ``pid``'s main thread under SCHED_FIFO at ``priority``; returns '' or why it
    was refused (the OS error)."""
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as exc:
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

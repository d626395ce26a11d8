"""A child process that ends with its parent: Linux's parent-death signal (core: no rclpy).

A process started by a supervisor (``rrr3_bringup.cell_processes``) in a session of its own gets
no SIGHUP and no terminal's Ctrl-C when the supervisor dies; killed by SIGKILL or the OOM killer,
the supervisor cannot forward anything either, and its children would run on (seen: a
trajectory, a controller and a recorder for 35 minutes; the next run then refused to start, their
names being taken). ``ParentDeathSignal`` is the ``preexec_fn`` of ``subprocess.Popen`` that
prevents it: in the child, between fork and exec, it asks the kernel (``prctl(PR_SET_PDEATHSIG,
signum)``) to send ``signum`` to the child when its parent dies. The setting survives exec (not of
a set-user-ID binary), so it covers the child's whole life, its Python imports too. A node
executable (``rrr3_common.entry_point.run_node``) takes SIGTERM as a stop request: it ends its run
as after Ctrl-C (the recorder drains and closes its bag), within its own bounds.

Two details of the kernel's rule:

* "parent" is the thread that forked: the signal comes when that thread ends, even while the rest
  of the parent process runs on. Start the children from the thread that outlives them (the
  supervisor's main thread, which stops and reaps them before it returns).
* The parent may die between the fork and the ``prctl`` call; the child then has a new parent
  already and would never get the signal. So the child compares ``getppid()`` with the parent's
  PID, noted before the fork, after the call, and exits at once (``EXIT_PARENT_GONE``, before its
  exec) when they differ.

Off Linux (no ``prctl``) it does nothing (``supported`` is False). Only the preexec function runs
in the child before exec: no imports, no allocation beyond what Python needs for the calls, no
lock (a ``preexec_fn`` runs after a fork of a process with threads).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from collections.abc import Callable

__all__ = ["PR_SET_PDEATHSIG", "PR_GET_PDEATHSIG", "EXIT_PARENT_GONE", "ParentDeathSignal",
           "parent_death_signal"]

#: prctl option: the signal sent to the calling process when its parent (thread) dies.
PR_SET_PDEATHSIG = 1
#: PR_GET_PDEATHSIG: reads it back (tests).
PR_GET_PDEATHSIG = 2
#: The child's exit code when its parent was gone before the signal was armed (before exec).
EXIT_PARENT_GONE = 1


def _libc_prctl() -> Callable[..., int] | None:
    """libc's ``prctl`` (ctypes), or None where there is none (not Linux)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong,
                      ctypes.c_ulong]
    prctl.restype = ctypes.c_int
    return prctl


class ParentDeathSignal:
    """``preexec_fn`` of ``subprocess.Popen``: the child gets ``signum`` when the thread that
    started it (in this process) ends, however it ends (module docstring).

    Make it in the parent (it notes ``os.getpid()`` and loads ``prctl`` there, not in the child);
    one instance serves any number of children.
    """

    def __init__(self, signum: int = signal.SIGTERM) -> None:
        self.signum = int(signum)
        self.parent = os.getpid()
        self._prctl = _libc_prctl()

    @property
    def supported(self) -> bool:
        """Whether the platform has the parent-death signal (Linux)."""
        return self._prctl is not None

    def __call__(self) -> None:
        """In the child, after fork, before exec: arm the signal; exit if the parent is gone."""
        if self._prctl is None:
            return
        if self._prctl(PR_SET_PDEATHSIG, self.signum, 0, 0, 0) != 0:
            return  # not armed (cannot happen for a valid signal): the child runs as without it
        if os.getppid() != self.parent:  # the parent died before the call: no signal will come
            os._exit(EXIT_PARENT_GONE)


def parent_death_signal() -> int:
    """The calling process's parent-death signal (0: none; also off Linux)."""
    if _libc_prctl() is None:
        return 0
    prctl = ctypes.CDLL(None, use_errno=True).prctl  # its own function object: other argtypes
    prctl.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_ulong, ctypes.c_ulong,
                      ctypes.c_ulong]
    prctl.restype = ctypes.c_int
    value = ctypes.c_int(0)
    if prctl(PR_GET_PDEATHSIG, ctypes.addressof(value), 0, 0, 0) != 0:
        return 0
    return value.value

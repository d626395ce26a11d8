"""The recorder's two bounded spins (no ROS: the executor is duck-typed: ``spin_once``).

``spin_until_ready`` spins until nothing of the producers can be missed any more (the start of a
run), ``drain`` until the recorder's queues are empty (the end of one). Both end by a wall-clock
bound with a RecorderError that says what is missing or still arriving.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from .errors import RecorderError

__all__ = ["spin_until_ready", "drain"]


def spin_until_ready(executor: Any, problems: Callable[[], list[str]],
                     error: Callable[[], str | None], closed: Callable[[], bool],
                     timeout: float = 10.0, stop: Callable[[], bool] | None = None,
                     clock: Callable[[], float] = time.monotonic) -> float:
    """Spin ``executor`` until ``problems()`` is empty; returns the wall time taken [s].

    Raises RecorderError naming the problems after ``timeout`` s (``clock``), or when the
    recorder is ``closed()`` (with its ``error()``). Returns early (not ready) once ``stop()``.
    """
    t0 = clock()
    deadline = t0 + timeout
    while True:
        found = problems()
        if not found or (stop is not None and stop()):
            return clock() - t0
        if closed():
            raise RecorderError(f"recorder: stopped before the run started: {error() or 'closed'}")
        if clock() > deadline:
            raise RecorderError(
                f"recorder: not ready to record without loss within {timeout:g} s "
                f"(DDS discovery / late-joiner delivery): {'; '.join(found)}")
        executor.spin_once(timeout_sec=0.01)


def drain(executor: Any, written: Callable[[], int], closed: Callable[[], bool],
          timeout: float = 10.0, patience: int = 20, idle_wait: float = 0.01,
          clock: Callable[[], float] = time.monotonic) -> int:
    """Spin ``executor`` until ``patience`` spins in a row (each waiting up to ``idle_wait`` s)
    changed ``written()`` (messages written so far) no more, or ``closed()``; returns the
    messages written meanwhile. Raises RecorderError beyond ``timeout`` s (``clock``)."""
    start = written()
    deadline = clock() + timeout
    idle = 0
    while idle < patience and not closed():
        if clock() > deadline:
            raise RecorderError(f"recorder: messages still arriving after {timeout:g} s of "
                                f"draining ({written() - start} taken)")
        before = written()
        executor.spin_once(timeout_sec=idle_wait)
        idle = idle + 1 if written() == before else 0
    return written() - start

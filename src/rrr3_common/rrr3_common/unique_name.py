"""One node per fully qualified name on the ROS graph (two controllers at once are refused).

ROS 2 does not stop a second node from taking a name that is in use: two controllers named
``/controller`` both answer every sample (seen: 6,133 of 11,971 steps got two commands) and a
parameter set reaches only one of them. Two pieces, usable by any node (duck-typed: anything with
``get_name``, ``get_namespace``, ``get_node_names_and_namespaces``, ``get_logger`` and
``create_timer``; no rclpy import):

* ``wait_for_unique_name(node, wait_s)``: at start-up, before the node does anything, watch the
  graph for ``wait_s`` wall seconds and raise ``DuplicateNodeNameError`` as soon as another node
  of the same fully qualified name shows up. The wait is needed because discovery is not instant:
  across processes Fast DDS took up to ~2.5 s here to list a peer's node (a second process saw the
  first one's node 1.5 s after creating its own, on an idle 2-core machine), so a check without a
  wait would miss the duplicate. ``rrr3_common.entry_point.run_node(before_ready=...)`` runs it,
  so a refused start is logged ``refused to start: ...`` and exits 2.
* ``SameNameMonitor(node, period_s)``: afterwards, every ``period_s`` wall seconds, count the
  nodes of the same name and log a warning (with the count) when one appears, again every
  ``REPEAT_S`` while it stays, and an info line when it is gone. A node that was killed
  (SIGKILL) stays on the graph until its DDS participant lease expires (tens of seconds).
* ``leave_graph_on_failure``: a decorator for a node class's ``__init__``: when the constructor
  raises after ``Node.__init__`` (a refused parameter, a refused path), the half-made node is
  destroyed before the error goes on. Without it the node stayed on the graph under its name until
  the garbage collector ran (seen: a test's refused ``/controller`` made a later controller
  executable on the same domain refuse to start).
"""

from __future__ import annotations

import contextlib
import functools
import time
from collections.abc import Callable
from typing import Any

from .errors import DuplicateNodeNameError

__all__ = ["fully_qualified_name", "same_name_count", "wait_for_unique_name", "SameNameMonitor",
           "leave_graph_on_failure"]

#: Poll interval of the start-up wait [s wall].
POLL_S = 0.05
#: While a same-name node stays on the graph, the monitor repeats its warning this often [s wall].
REPEAT_S = 10.0


def fully_qualified_name(node: Any) -> str:
    """``/namespace/name`` of ``node`` (``/name`` in the root namespace)."""
    ns = node.get_namespace().rstrip("/")
    return f"{ns}/{node.get_name()}"


def same_name_count(node: Any) -> int:
    """Nodes on the graph, besides ``node`` itself, with its fully qualified name (>= 0)."""
    me = (node.get_name(), node.get_namespace())
    return max(0, node.get_node_names_and_namespaces().count(me) - 1)


def _advice(node: Any) -> str:
    return (f"stop the other one, or give this one another name or namespace (--ros-args -r "
            f"__node:={node.get_name()}_2, or -r __ns:=/cell2); a node that was killed stays on "
            f"the graph until its DDS lease expires")


def wait_for_unique_name(node: Any, wait_s: float, *, stop: Callable[[], bool] | None = None,
                         poll_s: float = POLL_S) -> None:
    """Watch the graph for ``wait_s`` [s wall] (at least one look); DuplicateNodeNameError as soon
    as another node named like ``node`` is seen. Returns early when ``stop()`` becomes true (a
    signal asked the executable to stop)."""
    end = time.monotonic() + max(0.0, float(wait_s))
    while True:
        n = same_name_count(node)
        if n:
            raise DuplicateNodeNameError(
                f"another node named {fully_qualified_name(node)} is already on the graph ({n} "
                f"besides this one): two of them would both act on every message; "
                f"{_advice(node)}")
        if time.monotonic() >= end or (stop is not None and stop()):
            return
        time.sleep(min(poll_s, max(0.0, end - time.monotonic())))


class SameNameMonitor:
    """Periodic check for a node of the same fully qualified name (module docstring).

    node: the node to watch for; period_s [s wall] (> 0); clock: the clock of the timer (pass a
    steady clock so that sim time does not stop it; None: the node's clock). Attributes:
    ``count`` (same-name nodes at the last check), ``appearances`` (times one appeared).
    """

    def __init__(self, node: Any, period_s: float, clock: Any = None):
        self.node = node
        self.count = 0
        self.appearances = 0
        self._warned_at: float | None = None
        kw = {} if clock is None else {"clock": clock}
        self.timer = node.create_timer(float(period_s), self.check, **kw)

    def check(self) -> int:
        """Look once; log on a change (and every REPEAT_S while a duplicate stays); the count."""
        n = same_name_count(self.node)
        now = time.monotonic()
        log = self.node.get_logger()
        if n and (not self.count or self._warned_at is None or now - self._warned_at >= REPEAT_S):
            if not self.count:
                self.appearances += 1
            self._warned_at = now
            log.warning(f"another node named {fully_qualified_name(self.node)} is on the graph "
                        f"({n} besides this one, appeared {self.appearances} time(s)): both act "
                        f"on every message; {_advice(self.node)}")
        elif not n and self.count:
            self._warned_at = None
            log.info(f"the other node named {fully_qualified_name(self.node)} is gone")
        self.count = n
        return n


def leave_graph_on_failure(init: Callable[..., None]) -> Callable[..., None]:
    """Decorate a node class's ``__init__``: if it raises, ``self.destroy_node()`` (when the node
    got that far), then re-raise the same exception."""

    @functools.wraps(init)
    def wrapper(self: Any, *args: Any, **kwargs: Any) -> None:
        try:
            init(self, *args, **kwargs)
        except BaseException:
            # Node.__init__ itself may have failed: then there is nothing to destroy
            with contextlib.suppress(Exception):
                self.destroy_node()
            raise

    return wrapper

"""A node's own spin loop for real time across processes: wait on chosen subscriptions only.

rclpy's ``SingleThreadedExecutor.spin_once`` rebuilds a wait set of every entity of the node
(its timers, the six or seven parameter and type-description services, the guard conditions) and
runs the callback through its task machinery: about 0.1 ms per callback on this machine
(docs/nodes.md, "Real time across processes"), paid on every message of a 1 kHz stream. A node
that steps in real time (the simulator, the controller, the trajectory) instead waits on a wait
set holding only the subscriptions of its stream, takes their messages directly and hands them to
the same handlers the executor would call; the executor still gets a non-blocking turn every
``service_period`` for everything else (timers, parameter services, graph checks), so nothing
the node offers is lost, only served at that granularity.

    loop = OwnLoop(node, [(node.sub_a, node.on_a, False), (node.sub_b, node.on_b, True)])
    def spin_once(executor):                     # rrr3_common.entry_point.run_node's spin_once
        loop.serve(executor)                     # the executor's turn, when due
        loop.wait(loop.next_service - time.monotonic())
        loop.take()                              # handlers in the entries' order

An entry's third field ``once``: take at most one message of that subscription per ``take``
(its handler takes the rest itself through ``take_message``, e.g. the controller's newest-sample
policy).

Profile (rrr3_common.loop_profile): with ``RRR3_LOOP_PROFILE=1`` in the environment the node's
loops share one ``LoopProfile`` (``profile_of(node)``): the take calls are timed apart from the
handlers, the handlers (and what the node runs through ``compute``, the simulator's step) as
compute, the executor's turns as serve, and every publisher the node has when its loop is made
is wrapped so that each publish is timed and its deliveries counted. ``run_node`` logs the totals
as one line ``loop profile: {json}`` at exit (``log_profile``), and with ``RRR3_LOOP_TRACE`` set
writes the event trace to ``<RRR3_LOOP_TRACE>/<node name>.npz`` (rrr3_common.loop_profile).
Without it no profile is made: one ``is None`` test per ``take``, ``serve`` and ``compute``.
"""

from __future__ import annotations

import json
import time
import weakref
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from .loop_profile import EventTrace, LoopProfile, enabled, trace_dir

__all__ = ["OwnLoop", "SERVICE_PERIOD_S", "log_profile", "profile_of"]

#: The executor's non-blocking turn this often [s wall] (timers, services, graph checks).
SERVICE_PERIOD_S = 0.01

#: (subscription, handler(message), once)
Entry = tuple[Any, Callable[[Any], None], bool]

#: node -> its loops' profile (RRR3_LOOP_PROFILE=1 only)
_PROFILES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def profile_of(node: Any) -> LoopProfile | None:
    """The ``LoopProfile`` of ``node``'s own loops, or None (profiling off, or no loop made)."""
    return _PROFILES.get(node)


def log_profile(node: Any) -> dict | None:
    """Log ``node``'s profile totals as one line ``loop profile: {json}`` (info); returns them,
    or None without a profile."""
    profile = profile_of(node)
    if profile is None:
        return None
    totals = profile.totals()
    node.get_logger().info("loop profile: " + json.dumps(totals, sort_keys=True))
    folder = trace_dir()
    if profile.trace is not None and folder is not None:
        path = profile.trace.save(folder / f"{node.get_name()}.npz")
        node.get_logger().info(f"loop trace: {profile.trace.n} events in {path}")
    return totals


class OwnLoop:
    """The wait set and service schedule of one node's own loop (module docstring).

    node: the rclpy Node (its context makes the wait set); entries: (subscription, handler,
    once) in take order; service_period [s wall] between the executor's turns."""

    def __init__(self, node: Any, entries: Sequence[Entry],
                 service_period: float = SERVICE_PERIOD_S):
        self._node = node
        self._entries = tuple(entries)
        self.service_period = float(service_period)
        #: monotonic time [s] of the executor's next turn
        self.next_service = 0.0
        self._wait_set: Any | None = None
        #: the node's LoopProfile (RRR3_LOOP_PROFILE=1), else None
        self.profile: LoopProfile | None = None
        if enabled():
            self.profile = _PROFILES.get(node)
            if self.profile is None:
                trace = EventTrace() if trace_dir() is not None else None
                self.profile = _PROFILES[node] = LoopProfile(trace=trace)
            for pub in node.publishers:
                self.profile.wrap(pub)

    def serve(self, executor: Any, now: float | None = None) -> bool:
        """Give ``executor`` a non-blocking turn (``spin_once(timeout_sec=0)``) when one is due;
        True if it had one. now: time.monotonic() if None."""
        now = time.monotonic() if now is None else now
        if now < self.next_service:
            return False
        self.next_service = now + self.service_period
        if self.profile is None:
            executor.spin_once(timeout_sec=0.0)
        else:
            self.profile.serve(executor.spin_once, 0.0)
        return True

    def compute(self, fn: Callable[[], Any]) -> Any:
        """``fn()``, timed as compute when profiling (the simulator's step)."""
        if self.profile is None:
            return fn()
        return self.profile.compute(fn)

    def take_message(self, sub: Any) -> Any:
        """One ``take_message`` of ``sub`` (a handler taking more itself): the (message, info)
        pair or None; timed and counted when profiling."""
        if self.profile is None:
            return sub.handle.take_message(sub.msg_type, sub.raw)
        return self.profile.take(partial(sub.handle.take_message, sub.msg_type, sub.raw),
                                 sub.topic_name)

    def wait(self, timeout: float) -> None:
        """Wait up to ``timeout`` [s wall] (<= 0: do not block) until a subscription has data
        (no subscriptions: sleep ``timeout``; rcl refuses an empty wait set)."""
        if not self._entries:
            time.sleep(max(0.0, timeout))
            return
        if self._wait_set is None:
            self._wait_set = _rclpy.WaitSet(len(self._entries), 0, 0, 0, 0, 0,
                                            self._node.context.handle)
        ws = self._wait_set
        ws.clear_entities()
        for sub, _, _ in self._entries:
            ws.add_subscription(sub.handle)
        ws.wait(int(max(0.0, timeout) * 1e9))

    def take(self, stop: Callable[[], bool] = lambda: False) -> int:
        """Take every queued message of each subscription in turn (one only for a ``once``
        entry) and hand it to its handler, until ``stop()`` is true; returns how many."""
        if self.profile is not None:
            return self._take_profiled(stop, self.profile)
        taken_count = 0
        for sub, handler, once in self._entries:
            while not stop():
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                handler(taken[0])
                taken_count += 1
                if once:
                    break
        return taken_count

    def _take_profiled(self, stop: Callable[[], bool], profile: LoopProfile) -> int:
        """``take`` with the take calls and the handlers timed apart (``LoopProfile``)."""
        taken_count = 0
        for sub, handler, once in self._entries:
            topic = sub.topic_name
            take_one = partial(sub.handle.take_message, sub.msg_type, sub.raw)
            while not stop():
                taken = profile.take(take_one, topic)
                if taken is None:
                    break
                profile.compute(handler, taken[0])
                taken_count += 1
                if once:
                    break
        return taken_count

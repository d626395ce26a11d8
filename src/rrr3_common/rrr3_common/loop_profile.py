"""Where a node's own loop spends its time: take, compute, publish and the executor's turn.

``LoopProfile`` accumulates, on one clock (``time.perf_counter``: wall time, preemption
included), the count and total seconds of each section of a node's own loop
(rrr3_common.own_loop), and on a second (``time.thread_time``) the CPU time the loop's thread
spent in it:

* ``take``: the rclpy take calls (``take_message``), the empty ones included;
* ``compute``: the handlers and the simulator's step, less the takes and publishes inside them
  (each measured directly around its own call, on the same clock);
* ``publish``: every ``publish`` of the node's publishers;
* ``serve``: the executor's non-blocking turns (timers, parameter services, graph checks).

The totals cover the run from the first message taken on (``take``: what came before, the
start-up wait of a node whose loop runs long before the stream flows, is dropped then), to the
exit. Besides the seconds it counts the messages taken per topic, the messages published per
topic and the deliveries made: a publish counts its writer's matched subscriptions
(``publisher.get_subscription_count()``, cached and asked again at most every ``refresh_s``).

Off unless the environment variable ``RRR3_LOOP_PROFILE`` is ``1`` (``enabled``): an own loop
then makes no profile and calls nothing of this module. ``per_period(totals, periods)`` divides the
totals by a run's control periods (microseconds per period). No ROS import: the publishers are any
object with ``publish`` and ``get_subscription_count`` and ``topic_name``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["ENV", "SECTIONS", "LoopProfile", "enabled", "per_period"]

#: the environment variable that turns profiling on (``1``)
ENV = "RRR3_LOOP_PROFILE"
#: the timed sections
SECTIONS = ("take", "compute", "publish", "serve")
#: seconds between two ``get_subscription_count`` of one writer
REFRESH_S = 1.0


def enabled(environ: Mapping[str, str] | None = None) -> bool:
    """True when ``RRR3_LOOP_PROFILE`` is ``1`` in ``environ`` (os.environ if None)."""
    return (os.environ if environ is None else environ).get(ENV, "").strip() == "1"


class _Writer:
    """One wrapped publisher: its original ``publish`` and its cached matched count."""

    __slots__ = ("topic", "publish", "count", "matched", "asked_at")

    def __init__(self, topic: str, publish: Callable[[Any], None], count: Callable[[], int]):
        self.topic, self.publish, self.count = topic, publish, count
        self.matched = 0
        self.asked_at = float("-inf")


class LoopProfile:
    """Counts and total seconds per section, messages per topic, deliveries (module docstring).

    clock: seconds (``time.perf_counter``); cpu_clock: the thread's CPU seconds
    (``time.thread_time``); refresh_s: the matched-count cache's age bound."""

    def __init__(self, clock: Callable[[], float] = time.perf_counter,
                 refresh_s: float = REFRESH_S,
                 cpu_clock: Callable[[], float] = time.thread_time):
        self.clock = clock
        self.cpu_clock = cpu_clock
        self.refresh_s = float(refresh_s)
        self._wrapped: set[int] = set()
        #: seconds of take and publish so far: a section timed around them subtracts them
        self.inner_s = self.inner_cpu_s = 0.0
        self._reset()
        #: False until the first message is taken (the totals start there)
        self.flowing = False

    def _reset(self) -> None:
        self.seconds = dict.fromkeys(SECTIONS, 0.0)
        self.cpu_seconds = dict.fromkeys(SECTIONS, 0.0)
        self.calls = dict.fromkeys(SECTIONS, 0)
        #: messages taken / published per topic; deliveries made (matched readers per publish)
        self.taken: dict[str, int] = {}
        self.published: dict[str, int] = {}
        self.deliveries_made = 0

    # ---- timed calls ----------------------------------------------------------------------------
    def take(self, take: Callable[[], Any], topic: str) -> Any:
        """``take()`` timed as a take; a result that is not None counts one message of
        ``topic``."""
        t0, c0 = self.clock(), self.cpu_clock()
        got = take()
        dt, dc = self.clock() - t0, self.cpu_clock() - c0
        self.seconds["take"] += dt
        self.cpu_seconds["take"] += dc
        self.calls["take"] += 1
        self.inner_s += dt
        self.inner_cpu_s += dc
        if got is not None:
            if not self.flowing:  # the stream flows: the totals start with this take
                self.flowing = True
                self._reset()
                self.seconds["take"], self.cpu_seconds["take"], self.calls["take"] = dt, dc, 1
            self.taken[topic] = self.taken.get(topic, 0) + 1
        return got

    def compute(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)`` timed as compute: its time less the takes and publishes inside it."""
        return self._outer("compute", fn, args)

    def serve(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)`` timed as the executor's turn (publishes inside it are subtracted)."""
        return self._outer("serve", fn, args)

    def _outer(self, section: str, fn: Callable[..., Any], args: tuple) -> Any:
        inner0, inner_cpu0 = self.inner_s, self.inner_cpu_s
        t0, c0 = self.clock(), self.cpu_clock()
        try:
            return fn(*args)
        finally:
            dt, dc = self.clock() - t0, self.cpu_clock() - c0
            self.seconds[section] += dt - (self.inner_s - inner0)
            self.cpu_seconds[section] += dc - (self.inner_cpu_s - inner_cpu0)
            self.calls[section] += 1

    def wrap(self, publisher: Any) -> None:
        """Time every later ``publisher.publish(msg)`` (its instance attribute shadows the
        method) and count its deliveries; once per publisher."""
        if id(publisher) in self._wrapped:
            return
        self._wrapped.add(id(publisher))
        w = _Writer(str(publisher.topic_name), publisher.publish, publisher.get_subscription_count)
        publisher.publish = lambda msg: self._publish(w, msg)

    def _publish(self, w: _Writer, msg: Any) -> None:
        now = self.clock()
        if now - w.asked_at >= self.refresh_s:  # outside the timed call
            w.matched, w.asked_at = int(w.count()), now
        t0, c0 = self.clock(), self.cpu_clock()
        try:
            w.publish(msg)
        finally:
            dt, dc = self.clock() - t0, self.cpu_clock() - c0
            self.seconds["publish"] += dt
            self.cpu_seconds["publish"] += dc
            self.calls["publish"] += 1
            self.inner_s += dt
            self.inner_cpu_s += dc
        self.published[w.topic] = self.published.get(w.topic, 0) + 1
        self.deliveries_made += w.matched

    # ---- results --------------------------------------------------------------------------------
    def totals(self) -> dict[str, Any]:
        """The totals as JSON-ready values: ``<section>_s`` (wall), ``<section>_cpu_s`` (the
        thread's CPU) and ``<section>_calls`` per section,
        ``taken`` and ``published`` per topic, ``deliveries_received`` (messages taken),
        ``deliveries_made``."""
        out: dict[str, Any] = {}
        for s in SECTIONS:
            out[f"{s}_s"] = self.seconds[s]
            out[f"{s}_cpu_s"] = self.cpu_seconds[s]
            out[f"{s}_calls"] = self.calls[s]
        out["taken"] = dict(self.taken)
        out["published"] = dict(self.published)
        out["deliveries_received"] = sum(self.taken.values())
        out["deliveries_made"] = self.deliveries_made
        return out


def per_period(totals: Mapping[str, Any], periods: int) -> dict[str, float]:
    """``totals`` (``LoopProfile.totals``) per control period: ``<section>_us`` [us wall],
    ``<section>_cpu_us`` [us of the thread's CPU],
    ``deliveries_made``, ``deliveries_received``, ``published`` (messages) per period."""
    n = max(1, int(periods))
    out = {f"{s}_us": totals[f"{s}_s"] * 1e6 / n for s in SECTIONS}
    out.update({f"{s}_cpu_us": totals[f"{s}_cpu_s"] * 1e6 / n for s in SECTIONS})
    out["deliveries_made"] = totals["deliveries_made"] / n
    out["deliveries_received"] = totals["deliveries_received"] / n
    out["published"] = sum(totals["published"].values()) / n
    return out

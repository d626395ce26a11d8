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

Garbage collection: while a profile exists it times every collection of the process
(``gc.callbacks``): ``gc_<generation>_calls``, ``gc_<generation>_s`` and ``gc_max_s`` in the totals,
so that a collector's pause in a real-time loop is seen, not guessed.

The event trace (``EventTrace``): with ``RRR3_LOOP_TRACE`` naming a directory (and the profile
on), the loop also records each message taken, each publish, each compute's start and end and
each collection's start and end as (kind, topic, step, ``time.monotonic``) events (the
message's ``step`` field, -1 without one), in preallocated arrays (no allocation per event);
``save`` writes them as ``<dir>/<name>.npz`` at exit. ``time.monotonic`` is the clock the
simulator's schedule runs on and one clock for every process of the machine, so the traces of
the processes of one run line up: where a late command's period went (bench/bench_cell_vs_floor.py
``--trace``).

Off unless the environment variable ``RRR3_LOOP_PROFILE`` is ``1`` (``enabled``): an own loop
then makes no profile and calls nothing of this module. ``per_period(totals, periods)`` divides the
totals by a run's control periods (microseconds per period). No ROS import: the publishers are any
object with ``publish`` and ``get_subscription_count`` and ``topic_name``.
"""

from __future__ import annotations

import gc
import os
import time
import weakref
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ENV", "EVENTS", "SECTIONS", "TRACE_ENV", "EventTrace", "LoopProfile", "enabled",
           "per_period", "trace_dir"]

#: the environment variable that turns profiling on (``1``)
ENV = "RRR3_LOOP_PROFILE"
#: the environment variable naming the directory of the event traces (module docstring)
TRACE_ENV = "RRR3_LOOP_TRACE"
#: the trace's event kinds, in the order of their codes
EVENTS = ("take", "publish", "compute_start", "compute_end", "gc_start", "gc_end")
_TAKE, _PUBLISH, _COMPUTE_START, _COMPUTE_END, _GC_START, _GC_END = range(len(EVENTS))
#: events a trace holds at most (later ones are counted in ``dropped``, not kept)
TRACE_CAPACITY = 400_000
#: the timed sections
SECTIONS = ("take", "compute", "publish", "serve")
#: seconds between two ``get_subscription_count`` of one writer
REFRESH_S = 1.0


def enabled(environ: Mapping[str, str] | None = None) -> bool:
    """True when ``RRR3_LOOP_PROFILE`` is ``1`` in ``environ`` (os.environ if None)."""
    return (os.environ if environ is None else environ).get(ENV, "").strip() == "1"


def trace_dir(environ: Mapping[str, str] | None = None) -> Path | None:
    """The directory ``RRR3_LOOP_TRACE`` names, or None (unset or empty)."""
    value = (os.environ if environ is None else environ).get(TRACE_ENV, "").strip()
    return Path(value) if value else None


class EventTrace:
    """(kind, topic, step, time) events in preallocated arrays (module docstring).

    capacity: events kept (later ones counted in ``dropped``); clock: ``time.monotonic``."""

    def __init__(self, capacity: int = TRACE_CAPACITY,
                 clock: Callable[[], float] = time.monotonic):
        self.clock = clock
        self.t = np.zeros(capacity)
        self.kind = np.zeros(capacity, np.int8)
        self.topic = np.zeros(capacity, np.int16)
        self.step = np.zeros(capacity, np.int64)
        self.n = 0
        self.dropped = 0
        #: topic name -> its code (``topics`` in the saved file, in code order)
        self.topics: dict[str, int] = {}

    def note(self, kind: int, topic: str = "", step: int = -1) -> None:
        """One event of ``kind`` (its code in EVENTS) now."""
        i = self.n
        if i >= len(self.t):
            self.dropped += 1
            return
        code = self.topics.get(topic)
        if code is None:
            code = self.topics[topic] = len(self.topics)
        self.t[i] = self.clock()
        self.kind[i] = kind
        self.topic[i] = code
        self.step[i] = step
        self.n = i + 1

    def arrays(self) -> dict[str, np.ndarray]:
        """The events so far: t [s monotonic], kind, topic, step (codes as in EVENTS and
        ``topics``)."""
        n = self.n
        return {"t": self.t[:n].copy(), "kind": self.kind[:n].copy(),
                "topic": self.topic[:n].copy(), "step": self.step[:n].copy(),
                "topics": np.array(list(self.topics), dtype=str),
                "events": np.array(EVENTS, dtype=str), "dropped": np.array(self.dropped)}

    def save(self, path: Path) -> Path:
        """Write the events as an .npz file at ``path``; returns it."""
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, Any] = self.arrays()
        np.savez(path, **arrays)
        return path


def _step_of(msg: Any) -> int:
    """A message's ``step`` field, -1 without one."""
    step = getattr(msg, "step", -1)
    return step if isinstance(step, int) else -1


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

    #: the longest collection so far [s]
    gc_max_s: float

    def __init__(self, clock: Callable[[], float] = time.perf_counter,
                 refresh_s: float = REFRESH_S,
                 cpu_clock: Callable[[], float] = time.thread_time,
                 trace: EventTrace | None = None):
        self.clock = clock
        self.cpu_clock = cpu_clock
        self.refresh_s = float(refresh_s)
        #: the event trace (RRR3_LOOP_TRACE), or None
        self.trace = trace
        self._wrapped: set[int] = set()
        #: seconds of take and publish so far: a section timed around them subtracts them
        self.inner_s = self.inner_cpu_s = 0.0
        self._gc_t0 = 0.0
        self._reset()
        #: False until the first message is taken (the totals start there)
        self.flowing = False
        ref = weakref.ref(self)

        def on_gc(phase: str, info: Mapping[str, Any]) -> None:
            profile = ref()  # the entry does not keep the profile alive; a dead one does nothing
            if profile is not None:  # (removing it here would skip the next entry of the list)
                profile._on_gc(phase, info)

        self._gc_callback = on_gc
        gc.callbacks.append(on_gc)

    def close(self) -> None:
        """Stop timing the collector (remove the ``gc.callbacks`` entry)."""
        if self._gc_callback in gc.callbacks:
            gc.callbacks.remove(self._gc_callback)

    def _on_gc(self, phase: str, info: Mapping[str, Any]) -> None:
        """``gc.callbacks``: time each collection by generation."""
        gen = int(info.get("generation", 0))
        if phase == "start":
            self._gc_t0 = self.clock()
            if self.trace is not None:
                self.trace.note(_GC_START, "", gen)
            return
        dt = self.clock() - self._gc_t0
        if self.trace is not None:
            self.trace.note(_GC_END, "", gen)
        self.gc_calls[gen] = self.gc_calls.get(gen, 0) + 1
        self.gc_seconds[gen] = self.gc_seconds.get(gen, 0.0) + dt
        self.gc_max_s = max(self.gc_max_s, dt)

    def _reset(self) -> None:
        self.seconds = dict.fromkeys(SECTIONS, 0.0)
        self.cpu_seconds = dict.fromkeys(SECTIONS, 0.0)
        self.calls = dict.fromkeys(SECTIONS, 0)
        #: messages taken / published per topic; deliveries made (matched readers per publish)
        self.taken: dict[str, int] = {}
        self.published: dict[str, int] = {}
        self.deliveries_made = 0
        #: collections per generation: count, seconds; the longest pause [s]
        self.gc_calls: dict[int, int] = {}
        self.gc_seconds: dict[int, float] = {}
        self.gc_max_s = 0.0

    # ---- timed calls ----------------------------------------------------------------------------
    def take(self, take: Callable[[], Any], topic: str) -> Any:
        """``take()`` timed as a take; a result that is not None counts one message of
        ``topic``."""
        t0, c0 = self.clock(), self.cpu_clock()
        got = take()
        dt, dc = self.clock() - t0, self.cpu_clock() - c0
        self._inner("take", dt, dc)
        if got is not None:
            if not self.flowing:  # the stream flows: the totals start with this take
                self.flowing = True
                self._reset()
                self.seconds["take"], self.cpu_seconds["take"], self.calls["take"] = dt, dc, 1
            self.taken[topic] = self.taken.get(topic, 0) + 1
            if self.trace is not None:
                self.trace.note(_TAKE, topic, _step_of(got[0]) if isinstance(got, tuple) else -1)
        return got

    def _inner(self, section: str, dt: float, dc: float) -> None:
        """One take or publish of ``dt`` wall and ``dc`` CPU seconds: counted in ``section`` and
        in the inner time that compute and serve subtract."""
        self.seconds[section] += dt
        self.cpu_seconds[section] += dc
        self.calls[section] += 1
        self.inner_s += dt
        self.inner_cpu_s += dc

    def compute(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)`` timed as compute: its time less the takes and publishes inside it."""
        return self._outer("compute", fn, args)

    def serve(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)`` timed as the executor's turn (publishes inside it are subtracted)."""
        return self._outer("serve", fn, args)

    def _outer(self, section: str, fn: Callable[..., Any], args: tuple) -> Any:
        inner0, inner_cpu0 = self.inner_s, self.inner_cpu_s
        trace = self.trace if section == "compute" else None
        if trace is not None:
            trace.note(_COMPUTE_START)
        t0, c0 = self.clock(), self.cpu_clock()
        try:
            return fn(*args)
        finally:
            dt, dc = self.clock() - t0, self.cpu_clock() - c0
            if trace is not None:
                trace.note(_COMPUTE_END)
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
        if self.trace is not None:
            self.trace.note(_PUBLISH, w.topic, _step_of(msg))
        t0, c0 = self.clock(), self.cpu_clock()
        try:
            w.publish(msg)
        finally:
            self._inner("publish", self.clock() - t0, self.cpu_clock() - c0)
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
        for gen in range(3):
            out[f"gc_{gen}_calls"] = self.gc_calls.get(gen, 0)
            out[f"gc_{gen}_s"] = self.gc_seconds.get(gen, 0.0)
        out["gc_max_s"] = self.gc_max_s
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

"""A batched recording's topic routing (no ROS: rosbags only): what a recorder with ``batches``
subscribes to in place of the per-step topics, and what each received message becomes in the bag.

``BatchRouting`` holds the two expanders of ``batches`` (``BatchExpander`` for
``simulator/batch`` and ``controller/batch``, ``SetpointWindows`` for ``setpoint/window``) and
answers the recorder's questions about them:

    subscribed_instead(wanted, bag)   the topics to subscribe: each batched per-step topic
                                      replaced by its batch topic (the per-step topic added to the
                                      bag for coverage), with ``setpoint`` also its window topic
    discovered(name, recorded, bag)   ``all``: whether a topic found on the graph is subscribed
    route_of(topic)                   PLAIN, BATCH, WINDOW or STREAM (``setpoint`` beside windows)
    messages(route, topic, ...)       the per-step messages one received message gives, with the
                                      notes to log (garbled, lost, each of its own ``Note`` kind)
    summary(), custom_data()          the counters (recorder/status, metadata custom_data)

``recorder.RecorderNode`` is its ROS shell (it holds the lock; these are not thread-safe).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Container, Mapping
from typing import Any, NamedTuple

from .batches import (
    BATCH_KEY,
    SETPOINT_TYPE,
    WINDOW_TYPE,
    BatchError,
    BatchExpander,
    Expanded,
    SetpointWindows,
)
from .recording import BagRecording

__all__ = ["PLAIN", "BATCH", "WINDOW", "STREAM", "GARBLED_BATCH", "LOST_BATCHES",
           "GARBLED_WINDOW", "Note", "BatchRouting"]

#: Routes of a subscribed topic: written as received; a batch topic (expanded); the setpoint
#: windows (expanded); the setpoint stream beside the windows (written unless a stamp repeats).
PLAIN, BATCH, WINDOW, STREAM = "plain", "batch", "window", "stream"
#: Kinds of ``Note`` (each logged throttled on its own).
GARBLED_BATCH, LOST_BATCHES, GARBLED_WINDOW = "garbled batch", "lost batches", "garbled window"


class Note(NamedTuple):
    """Something to log about a received message: its kind and the text."""

    kind: str
    text: str


class BatchRouting:
    """The routing of a recorder with ``batches`` (module docstring).

    typestore: a rosbags typestore that knows rrr3_msgs (bag_io.fallback_typestore); resolve:
    relative topic name -> full name (the recorder's namespace). Raises BatchError when the
    typestore lacks the batch or window types."""

    def __init__(self, typestore: Any, resolve: Callable[[str], str] = lambda t: "/" + t) -> None:
        self.expander = BatchExpander(typestore, resolve)
        self.windows = SetpointWindows(typestore, resolve)

    @property
    def batch_topics(self) -> list[str]:
        """The batch topics (full names)."""
        return list(self.expander.layouts)

    def carried(self) -> dict[str, list[str]]:
        """Batch topic -> the per-step topics it carries (full names)."""
        ex = self.expander
        return {b: [t for t in ex.topics() if ex.batch_of(t) == b] for b in ex.layouts}

    def route_of(self, topic: str) -> str:
        """How a message of the subscribed ``topic`` is written (PLAIN, BATCH, WINDOW, STREAM)."""
        if topic in self.expander.layouts:
            return BATCH
        if topic == self.windows.window_topic:
            return WINDOW
        if topic == self.windows.topic:
            return STREAM
        return PLAIN

    def subscribed_instead(self, wanted: Mapping[str, str | None],
                           bag: BagRecording) -> dict[str, str | None]:
        """``wanted`` (topic -> type or None) with every per-step topic a batch carries replaced
        by its batch topic (the per-step topic added to ``bag``, so its coverage is followed under
        its own name), and with ``setpoint`` the window topic first."""
        ex = self.expander
        out: dict[str, str | None] = {}
        if self.windows.topic in wanted:
            out[self.windows.window_topic] = WINDOW_TYPE
        for topic, msgtype in wanted.items():
            batch_topic = ex.batch_of(topic)
            if batch_topic is None:
                out[topic] = msgtype
                continue
            bag.add_topic(topic, ex.topics()[topic])
            out[batch_topic] = ex.layouts[batch_topic][0]
        return out

    def discovered(self, name: str, recorded: Container[str], bag: BagRecording) -> bool:
        """``all``: False for a per-step topic a batch carries (taken from its batch topic), else
        True; a batch topic's per-step topics, and for the window topic ``setpoint`` (unless
        ``recorded``), are added to ``bag``."""
        ex = self.expander
        if ex.batch_of(name) is not None:
            return False
        if name in ex.layouts:
            self.subscribed_instead({t: v for t, v in ex.topics().items()
                                     if ex.batch_of(t) == name}, bag)
        if name == self.windows.window_topic and self.windows.topic not in recorded:
            bag.add_topic(self.windows.topic, SETPOINT_TYPE)
        return True

    def messages(self, route: str, topic: str, msgtype: str, data: bytes,
                 recv_ns: int) -> tuple[list[Expanded], list[Note]]:
        """The messages to write for ``data`` received on ``topic`` (of ``msgtype``, by
        ``route``) at ``recv_ns``, and the notes to log: a garbled batch or window gives none
        (counted, noted with the running count), a sequence gap notes the batches lost so far,
        a stream message whose stamp was written already gives none."""
        if route == BATCH:
            ex = self.expander
            lost = ex.lost[topic]
            try:
                items = ex.expand(topic, data, recv_ns)
            except BatchError as exc:
                return [], [Note(GARBLED_BATCH, f"{exc} ({ex.garbled[topic]} garbled so far)")]
            notes = ([] if ex.lost[topic] == lost else
                     [Note(LOST_BATCHES, f"{topic}: {ex.lost[topic]} batches lost so far "
                                         "(sequence gap)")])
            return items, notes
        if route == WINDOW:
            win = self.windows
            try:
                return win.expand(data, recv_ns), []
            except BatchError as exc:
                return [], [Note(GARBLED_WINDOW, f"{exc} ({win.garbled} garbled so far)")]
        if route == STREAM and not self.windows.take_stream(data):
            return [], []
        return [Expanded(topic, msgtype, recv_ns, data)], []

    def window_writer_of(self, topic: str) -> str | None:
        """The window topic for ``setpoint`` (its connection takes the window writer's QoS when
        the stream has no publisher), else None."""
        return self.windows.window_topic if topic == self.windows.topic else None

    def summary(self) -> dict[str, dict[str, int]]:
        """Per batch topic: received, garbled, lost, messages; for the window topic also
        ``repeated`` (stamps written already: left out)."""
        out = self.expander.summary()
        out[self.windows.window_topic] = self.windows.summary()
        return out

    def custom_data(self) -> tuple[str, str]:
        """metadata.yaml's custom_data entry of the counters: (BATCH_KEY, JSON)."""
        return BATCH_KEY, json.dumps(self.summary(), separators=(",", ":"))

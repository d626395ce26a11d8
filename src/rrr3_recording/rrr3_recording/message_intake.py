"""What the recorder does with each payload it receives, and when it stops (no ROS).

``MessageIntake.receive`` takes one serialized message of a recorded topic
(``recorded_topic.RecordedTopic``) with its receive stamp: a payload the other subscription of a
QoS switch delivered already is left out; a plain topic's payload is written as it is, a routed
one's (batch_routing: a batch, a setpoint window, the stream beside the windows) as the per-step
messages it gives; a topic's first message first gets its connection (``connect``, the node's:
the publishers' QoS and type hash come from the graph); the bag is flushed when due. What to log
comes back as ``batch_routing.Note``s (the node logs them, each kind throttled:
note_throttle): the coverage gaps a write opened (``GAP``), garbled and lost batches.

Stop and close: a write error (full disk) stops the recording (``fail``): ``error`` holds the
reason, ``on_stop`` (the node's: it destroys its subscriptions and logs the reason) is called once,
and what was written is finalised with the batch counters in custom_data. ``close`` finalises
(idempotent). The intake's ``lock`` (reentrant) guards the bag: the node takes it around its own
changes of the subscriptions.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from .batch_routing import PLAIN, BatchRouting, Note
from .errors import BagWriteError
from .recorded_topic import RecordedTopic
from .recording import BagRecording

__all__ = ["GAP", "MessageIntake"]

#: Note kind: a coverage gap a write opened (recording.BagRecording.write).
GAP = "gap"


class MessageIntake:
    """bag: the recording; routing: the batch routing (None without ``batches``); connect(topic,
    msgtype): make the bag's connection of a topic at its first message (BagWriteError if it
    cannot); on_stop(reason, written): the recording stopped on a write error; error(text): log
    an error (a bag that could not be finalised)."""

    def __init__(self, bag: BagRecording, routing: BatchRouting | None,
                 connect: Callable[[str, str], None],
                 on_stop: Callable[[str, int], None] = lambda _reason, _written: None,
                 error: Callable[[str], None] = lambda _text: None) -> None:
        self.bag = bag
        self.routing = routing
        self.lock = threading.RLock()
        self._connect = connect
        self._on_stop = on_stop
        self._error = error

    def receive(self, rec: RecordedTopic, sub: Any, data: bytes, stamp: int) -> list[Note]:
        """One payload of ``rec``'s topic delivered by ``sub`` at ``stamp`` [ns] (module
        docstring); returns what to log. A write error stops the recording (``fail``)."""
        notes: list[Note] = []
        with self.lock:
            bag = self.bag
            if bag.closed or (rec.dedup is not None and not rec.first_delivery(sub, data)):
                return notes
            try:
                if rec.route == PLAIN:
                    self._write(rec.name, rec.msgtype, stamp, data, notes)
                else:
                    assert self.routing is not None  # a routed topic only with batches
                    items, notes = self.routing.messages(rec.route, rec.name, rec.msgtype, data,
                                                         stamp)
                    for item in items:
                        self._write(item.topic, item.msgtype, item.log_ns, item.data, notes)
                if bag.flush_due():
                    bag.flush()
            except BagWriteError as exc:
                self.fail(str(exc))
        return notes

    def _write(self, topic: str, msgtype: str, stamp: int, data: bytes,
               notes: list[Note]) -> None:
        if not self.bag.connected(topic):
            self._connect(topic, msgtype)
        gaps = self.bag.write(topic, stamp, data)
        if gaps:
            notes.extend(Note(GAP, gap.describe()) for gap in gaps)

    def flush_if_due(self) -> None:
        """Flush the bag when ``flush_period`` has passed (an idle recorder's timer)."""
        with self.lock:
            if not self.bag.closed and self.bag.flush_due():
                try:
                    self.bag.flush()
                except BagWriteError as exc:
                    self.fail(str(exc))

    def fail(self, reason: str) -> None:
        """Stop recording after a write error: ``error`` = reason, ``on_stop``, finalise."""
        with self.lock:
            self.bag.error = reason
            self._on_stop(reason, self.bag.total)
            self.finalise()

    def finalise(self) -> None:
        """Finalise the bag (the batch counters into custom_data); idempotent. A bag that cannot
        be finalised is logged (``error``): its flushed data remain for ``reindex``."""
        with self.lock:
            if self.routing is not None:
                key, value = self.routing.custom_data()
                self.bag.custom_data[key] = value
            why = self.bag.finalise()
        if why is not None:
            self._error(f"recorder: cannot finalise {self.bag.path}: {why}; the flushed data "
                        "remain (`ros2 run rrr3_recording reindex` rebuilds the metadata)")

    def close(self) -> bool:
        """Finalise; True when the bag was open until now."""
        with self.lock:
            was_open = not self.bag.closed
            self.finalise()
        return was_open

"""The recorder node: topics into a rosbag2 bag, as ``ros2 bag record`` (Jazzy) stores it.

    ros2 run rrr3_recording recorder --ros-args -p output_dir:=results/run1 [-p storage:=sqlite3]
        [-p topics:="['setpoint', '/rosout']"] [-p all:=true] [-p overwrite:=true]
        [-p use_sim_time:=true] [-p flush_period:=0.25] [-p status_period:=1.0] [-r __ns:=/cell2]

Parameters: config/recorder.yaml (defaults and descriptors); an unknown one is refused (exit 2).

Topics are resolved against the node's namespace (relative cell topic names by default); a named
topic that is not a cell topic takes its type from the graph (bounded wait, then subscribed
whenever a publisher appears); ``all`` records every topic, also later ones (graph poll).

What is written (rosbags.rosbag2.Writer, metadata format version 9 as Jazzy writes it):
serialized CDR exactly as received (``raw=True`` subscriptions: no deserialisation), per topic the
type, the message definition (the installed .msg text and its dependencies, rosbag2's format), the
RIHS01 type hash and the publishers' offered QoS profiles (queried when the first message of the
topic arrives, so a topic appears in the bag once it has carried a message); in ``custom_data``
the live step coverage (``COVERAGE_KEY``). At most ``flush_period`` of data is in memory (MCAP
chunk closed and flushed, sqlite3 committed), so a SIGKILL loses about that much and
``reindex`` makes the bag readable again.

Timestamps: the receive time on the node's clock, as ``ros2 bag record`` does: simulation time
when ``use_sim_time`` is true (the last /clock the node has seen), else system time. The analysis
(bag_io.read_run) pairs samples by their header stamps, not by these receive times.

Nothing lost: a volatile subscription gets only what is published after it has matched the
publisher, and a transient-local one gets the publisher's kept history only asynchronously
(Fast DDS sends it after a heartbeat/acknack exchange, observed 0.2-0.7 s late on a loaded
machine): a producer must not start before ``ready_problems`` is empty (``cell.run_cell`` waits
for it; a separate lockstep simulator waits through its ``required_subscribers``). The setpoint
topic is subscribed transient local even before its publisher exists (the start window);
subscriptions are re-made when later publishers call for other QoS (no loss, no duplicate).
A per-step topic's skipped step is logged, counted (``coverage()``, ``recorder/status``) and
stored in the bag. ``drain(executor)`` takes everything still queued before ``close()``
finalises (idempotent). ``main`` installs its own SIGINT and SIGTERM handlers (rclpy's default
SIGINT handling is switched off), so every way out closes the writer.
An existing output is refused unless ``overwrite`` (and then only a bag directory is replaced).
An unwritable path raises RecorderError at construction; a write error while recording (full
disk) stops the recorder: it logs why, unsubscribes and finalises what it wrote (``error`` holds
the reason).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rrr3_common.own_loop import OwnLoop

from .bag_io import (
    CELL_TOPICS,
    ROSBAG2_VERSION,
    STAMPED_TYPES,
    STEPPED_TYPES,
    cdr_stamp_step,
    message_class,
    message_definition,
    qos_from_rclpy,
    type_description_hash,
)
from .coverage import GapTracker
from .errors import BagReadError, RecorderError

__all__ = ["RecorderNode", "STORAGES", "QUEUE_DEPTH", "TRANSIENT_LOCAL_CELL_TOPICS", "STATUS_TOPIC",
           "COVERAGE_KEY", "main"]

#: Storage plugins: name -> rosbags StoragePlugin member name.
STORAGES = ("mcap", "sqlite3")
#: Subscription queue depth (keep last, reliable). A reliable reader drops only when its own
#: history is full of untaken messages: the largest burst in the cell is the trajectory's
#: transient-local window (ceil(lookahead / period) + 8 = 58 setpoints by default) arriving at
#: once; in lockstep each topic then carries one message per step and the recorder is served on
#: the same executor, so its backlog stays a few messages (tests/test_reproduction.py measures it).
#: A transient-local topic gets at least twice the publishers' kept depth.
#: Across processes under contention the recorder's executor can fall far behind: a separate
#: recorder (two CPU hogs, load average ~11) lost /clock steps 67..904 of a 2 s lockstep run in
#: alternating gaps, one message surviving every 40-110 steps: the round-robin take of a reader
#: history (1000) that was full and overwritten (the writers acknowledge on receipt, not on take).
#: 10000 = 16 s of a lockstep run at ~600 steps/s behind; memory only (engineer `rt`).
QUEUE_DEPTH = 10000
#: Cell topics (relative names) published transient local by design (the trajectory's start
#: window): subscribed so even when the recorder starts before their publisher.
TRANSIENT_LOCAL_CELL_TOPICS = ("setpoint",)
#: The recorder's own status topic (relative; diagnostic_msgs/DiagnosticStatus), never recorded.
STATUS_TOPIC = "recorder/status"
#: custom_data key of metadata.yaml holding the live coverage (JSON: topic -> GapTracker summary).
COVERAGE_KEY = "rrr3_recorder.coverage"
#: Graph poll period [s wall]: new publishers (QoS adaptation), named topics' types, ``all``.
GRAPH_POLL_S = 0.1

_SETTINGS = None


def _settings() -> Mapping[str, Any]:
    """config/recorder.yaml defaults (the library keywords left None take these)."""
    global _SETTINGS
    if _SETTINGS is None:
        from rrr3_common.params import load_node_settings

        _SETTINGS = load_node_settings("rrr3_recording", "recorder").defaults
    return _SETTINGS


def _is_bag_dir(path: Path) -> bool:
    """True for a directory that holds only what a rosbag2 bag holds (safe to replace)."""
    entries = list(path.iterdir())
    return all(p.is_file() and (p.name == "metadata.yaml" or p.suffix in (".mcap", ".db3", ".zstd")
                                or p.name.endswith((".db3-shm", ".db3-wal", ".db3-journal",
                                                    ".yaml.tmp"))) for p in entries)


def _prepare_output(path: Path, overwrite: bool) -> None:
    if path.exists() or path.is_symlink():
        if not overwrite:
            raise RecorderError(f"recorder: output {path} exists already; not overwriting it "
                                "(choose another output_dir, or set overwrite to true)")
        if not path.is_dir() or not _is_bag_dir(path):
            raise RecorderError(f"recorder: output {path} exists and is not a rosbag2 bag "
                                "directory; "
                                "refusing to delete it even with overwrite")
        shutil.rmtree(path)


def _hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/") if part)


class _Topic:
    """One recorded topic: type, subscription(s), connection, live step coverage."""

    __slots__ = ("name", "msgtype", "sub", "qos", "conn", "tracker", "with_step", "stamped",
                 "old_sub", "seen", "resub_t0", "incompatible")

    def __init__(self, name: str, msgtype: str) -> None:
        self.name = name
        self.msgtype = msgtype
        self.sub: Any = None
        self.qos: QoSProfile | None = None
        self.conn: Any = None
        self.with_step = msgtype in STEPPED_TYPES
        self.stamped = msgtype in STAMPED_TYPES
        self.tracker = GapTracker(0) if (self.with_step or self.stamped) else None
        self.old_sub: Any = None            # the subscription being replaced (QoS adaptation)
        # during a replacement: subscription id -> payloads not yet paired
        self.seen: dict[int, Counter] = {}
        self.resub_t0 = 0.0
        self.incompatible = 0


class RecorderNode(Node):
    """Records topics into a rosbag2 bag at ``output_dir`` (the bag directory itself, as
    ``ros2 bag record -o``; it must not exist unless ``overwrite``).

    topics: None (every cell topic, relative names resolved against the node's namespace), a
    list of topic names (cell topics get their type from bag_io.CELL_TOPICS, any other its type
    from the ROS graph, waiting up to ``discovery_timeout`` s, then subscribed whenever it
    appears) or a mapping topic -> type ('pkg/msg/Type'); record_all: every topic of the graph
    now and later (as ``ros2 bag record -a``: hidden topics and the recorder's own status
    excluded). storage: 'mcap' (default) or 'sqlite3'; flush_period [s wall]: at most this much
    recorded data stays in memory (MCAP chunk closed and flushed, sqlite3 committed);
    status_period [s wall]: diagnostic_msgs/DiagnosticStatus on ``recorder/status`` (0 = none).
    Keywords left None take config/recorder.yaml's defaults. node_kwargs go to rclpy's Node
    (e.g. ``parameter_overrides``, ``context``); ``node_name`` defaults to 'recorder'.
    Raises RecorderError when the output exists (and not overwrite) or cannot be created.
    """

    def __init__(self, output_dir: str | Path, topics=None, storage: str = "mcap",
                 overwrite: bool = False,
                 node_name: str = "recorder", record_all: bool = False,
                 discovery_timeout: float | None = None, flush_period: float | None = None,
                 status_period: float | None = None, **node_kwargs) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

        if storage not in STORAGES:
            raise RecorderError(f"recorder: storage {storage!r} is not one of {STORAGES}")
        cfg = _settings()
        self.discovery_timeout = float(cfg["discovery_timeout"] if discovery_timeout is None
                                       else discovery_timeout)
        self.flush_period = float(cfg["flush_period"] if flush_period is None else flush_period)
        status_period = float(cfg["status_period"] if status_period is None else status_period)
        if isinstance(topics, (list, tuple)) and not topics and not record_all:
            raise RecorderError("recorder: the topic list is empty")
        self.path = Path(output_dir).absolute()
        _prepare_output(self.path, overwrite)
        self._lock = threading.RLock()
        self._writer = Writer(self.path, version=ROSBAG2_VERSION,
                              storage_plugin=StoragePlugin[storage.upper()])
        try:
            self._writer.open()
        except (OSError, WriterError) as exc:
            raise RecorderError(f"recorder: cannot create the bag at {self.path}: {exc}") from exc
        self._closed = False
        try:
            super().__init__(node_name, **node_kwargs)
        except Exception:
            self._abort_open()
            raise
        self.storage = storage
        self.record_all = bool(record_all)
        self.error: str | None = None
        self.counts: dict[str, int] = {}
        self._t: dict[str, _Topic] = {}
        self._pending: list[str] = []          # named topics whose type the graph has not told yet
        self._subs: list[Any] = []
        self._sub_of: dict[str, Any] = {}
        self._flushed_at = time.monotonic()
        self._unflushed = 0
        self.gaps_seen = 0
        self._period_ns: int | None = None
        self._early: list[tuple[_Topic, int]] = []
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.status_topic = self.resolve_topic_name(STATUS_TOPIC)
        #: the QoS each topic is subscribed with (topic -> rclpy QoSProfile)
        self.subscription_qos: dict[str, QoSProfile] = {}
        try:
            self._start(topics)
        except (RecorderError, BagReadError) as exc:
            self._abort_open()
            super().destroy_node()
            why = str(exc) if isinstance(exc, RecorderError) else f"recorder: {exc}"
            raise RecorderError(why) from exc
        self._status_pub = None
        if status_period > 0:
            from diagnostic_msgs.msg import DiagnosticStatus

            self._status_pub = self.create_publisher(DiagnosticStatus, STATUS_TOPIC, 10)
            self.create_timer(status_period, self.publish_status, clock=self._steady)
        self.create_timer(GRAPH_POLL_S, self._poll_graph, clock=self._steady)
        if self.flush_period > 0:
            self.create_timer(0.5 * self.flush_period, self._flush_if_due, clock=self._steady)
        what = "every topic" if self.record_all else f"{len(self._t) + len(self._pending)} topics"
        self.get_logger().info(f"recording {what} to {self.path} ({storage})")

    # -------------------------------------------------------------------------------- internals

    def _start(self, topics) -> None:
        """Resolve the topic list against the namespace; subscribe what has a type."""
        if topics is None and not self.record_all:
            topics = {name.lstrip("/"): typ for name, typ in CELL_TOPICS.items()}
        cell = {}
        for name, typ in CELL_TOPICS.items():
            cell[self.resolve_topic_name(name.lstrip("/"))] = typ
            cell.setdefault(name, typ)
        wanted: dict[str, str | None] = {}
        if isinstance(topics, Mapping):
            for k, v in topics.items():
                wanted[self.resolve_topic_name(str(k))] = str(v)
        elif topics is not None:
            for k in topics:
                full = self.resolve_topic_name(str(k))
                wanted[full] = cell.get(full)
        unknown = [t for t, v in wanted.items() if v is None]
        if unknown:
            found = self._types_from_graph(unknown, self.discovery_timeout)
            for t in unknown:
                wanted[t] = found.get(t)
        for topic, msgtype in wanted.items():
            if msgtype is None:
                self._pending.append(topic)
                self.get_logger().warning(
                    f"{topic}: no publisher within {self.discovery_timeout:g} s to tell its type; "
                    "it is subscribed as soon as one appears")
                continue
            message_class(msgtype)   # BagReadError (-> RecorderError) for a type not installed
            self._subscribe(topic, msgtype, initial=True)
        if self.record_all:
            self._discover_all()

    def _types_from_graph(self, topics: Sequence[str], timeout: float) -> dict[str, str]:
        """topic -> type for those of ``topics`` the graph lists within ``timeout`` s (bounded)."""
        deadline = time.monotonic() + timeout
        found: dict[str, str] = {}
        while True:
            for name, types in self.get_topic_names_and_types():
                if name in topics and types:
                    if len(types) > 1:
                        self.get_logger().warning(
                            f"{name}: several types {types}; recording {types[0]}")
                    found[name] = types[0]
            if len(found) == len(topics) or time.monotonic() >= deadline:
                return found
            time.sleep(0.05)

    def _abort_open(self) -> None:
        try:
            self._writer.close()
        except Exception:  # noqa: BLE001 - best effort on a failed start
            self._writer.abort()
        self._closed = True

    def _desired_qos(self, topic: str, initial: bool) -> QoSProfile:
        """Reliable and volatile, deep queue; adapted as rosbag2 does to the publishers that exist:
        best effort if any publisher is best effort, transient local if all are. Without any
        publisher a cell topic published transient local by design is subscribed so."""
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=QUEUE_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        pubs = self.get_publishers_info_by_topic(topic)
        if pubs:
            if any(p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for p in pubs):
                qos.reliability = ReliabilityPolicy.BEST_EFFORT
            if all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs):
                qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
                kept = sum(int(p.qos_profile.depth) for p in pubs)
                qos.depth = max(QUEUE_DEPTH, 2 * kept)
        elif initial and topic in {self.resolve_topic_name(t) for t in TRANSIENT_LOCAL_CELL_TOPICS}:
            qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
        return qos

    def _create_sub(self, rec: _Topic, qos: QoSProfile):
        events = SubscriptionEventCallbacks(
            incompatible_qos=partial(self._on_incompatible, rec.name))
        holder: list[object] = []

        def on_data(data: bytes) -> None:  # raw=True: the serialized message
            self._on_message(rec, holder[0], data)

        sub = self.create_subscription(message_class(rec.msgtype), rec.name, on_data, qos,
                                       raw=True, event_callbacks=events)
        holder.append(sub)
        return sub

    def _subscribe(self, topic: str, msgtype: str, initial: bool = False) -> None:
        rec = self._t[topic] = _Topic(topic, msgtype)
        rec.qos = self.subscription_qos[topic] = self._desired_qos(topic, initial)
        rec.sub = self._create_sub(rec, rec.qos)
        self._subs.append(rec.sub)
        self._sub_of[topic] = rec.sub

    def _on_incompatible(self, topic: str, _status) -> None:
        rec = self._t.get(topic)
        if rec is not None:
            rec.incompatible += 1
        self.get_logger().warning(f"{topic}: a publisher's QoS is incompatible with the recorder's "
                                  "subscription; re-subscribing adapted to the publishers")

    def _poll_graph(self) -> None:
        """Adapt subscriptions to publishers that appeared, type the pending named topics,
        discover new topics for ``all``."""
        if self._closed:
            return
        if self._pending:
            found = self._types_from_graph(self._pending, 0.0)
            for topic, msgtype in found.items():
                self._pending.remove(topic)
                try:
                    message_class(msgtype)
                except BagReadError as exc:
                    self.get_logger().error(f"{topic}: {exc}; not recorded")
                    continue
                self.get_logger().info(f"{topic}: publisher found ({msgtype}); subscribing")
                self._subscribe(topic, msgtype)
        if self.record_all:
            self._discover_all()
        for rec in list(self._t.values()):
            self._adapt(rec)

    def _discover_all(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self._t or name == self.status_topic or _hidden(name) or not types:
                continue
            try:
                message_class(types[0])
            except BagReadError as exc:
                self._t[name] = _Topic(name, types[0])   # remembered: not retried every poll
                self.get_logger().warning(f"{name}: {exc}; not recorded")
                continue
            self._subscribe(name, types[0])

    def _adapt(self, rec: _Topic) -> None:
        """rosbag2's QoS adaptation, also for publishers that appear after the subscription: when
        the publishers' offers call for another durability or reliability, a new subscription is
        made; the old one stays until the new one has matched every publisher (messages both
        deliver are written once), so nothing is lost in the switch."""
        if rec.sub is None:
            return
        if rec.old_sub is not None:
            pubs = self.count_publishers(rec.name)
            if rec.sub.get_publisher_count() >= pubs or time.monotonic() - rec.resub_t0 > 5.0:
                with self._lock:
                    old, rec.old_sub = rec.old_sub, None
                self.destroy_subscription(old)
                if old in self._subs:
                    self._subs.remove(old)
                # payloads still unpaired came from one subscription only: nothing to drop later
                rec.seen = {}
            return
        if not self.count_publishers(rec.name):
            return
        want = self._desired_qos(rec.name, initial=False)
        have = rec.qos
        assert have is not None  # set with the subscription (_subscribe)
        if (want.durability, want.reliability) == (have.durability, have.reliability):
            return
        self.get_logger().info(
            f"{rec.name}: publishers offer {want.reliability.name.lower()}/"
            f"{want.durability.name.lower()}; re-subscribing (was "
            f"{have.reliability.name.lower()}/"
            f"{have.durability.name.lower()})")
        with self._lock:
            rec.old_sub = rec.sub
            rec.seen = {id(rec.old_sub): Counter()}
            rec.qos = self.subscription_qos[rec.name] = want
            rec.sub = self._create_sub(rec, want)
            rec.seen[id(rec.sub)] = Counter()
            rec.resub_t0 = time.monotonic()
            self._subs.append(rec.sub)
            self._sub_of[rec.name] = rec.sub

    def _add_connection(self, rec: _Topic):
        topic, msgtype = rec.name, rec.msgtype
        pubs = self.get_publishers_info_by_topic(topic)
        offered = [qos_from_rclpy(p.qos_profile) for p in pubs]
        rihs01 = str(pubs[0].topic_type_hash) if pubs and str(pubs[0].topic_type_hash).startswith(
            "RIHS01_") \
            else type_description_hash(msgtype)
        conn = self._writer.add_connection(topic, msgtype, msgdef=message_definition(msgtype),
                                           rihs01=rihs01,
                                           serialization_format="cdr", offered_qos_profiles=offered)
        rec.conn = conn
        self.counts[topic] = 0
        self.get_logger().info(f"first message on {topic} ({msgtype}): recording it")
        return conn

    def _on_message(self, rec: _Topic, sub, data: bytes) -> None:
        stamp = self.get_clock().now().nanoseconds
        with self._lock:
            if self._closed:
                return
            if rec.seen and id(sub) in rec.seen:   # a subscription switch in progress
                for key, other in rec.seen.items():
                    if key != id(sub) and other[data] > 0:
                        other[data] -= 1        # the other subscription wrote it already
                        return
                rec.seen[id(sub)][data] += 1
            try:
                conn = rec.conn or self._add_connection(rec)
                self._writer.write(conn, stamp, data)
            except OSError as exc:
                self._fail(f"cannot write to {self.path}: {exc}")
                return
            except (BagReadError, ValueError) as exc:
                self._fail(f"cannot add {rec.name} to the bag: {exc}")
                return
            self.counts[rec.name] += 1
            self._unflushed += 1
            if rec.tracker is not None:
                self._track(rec, data)
            if self.flush_period > 0 and time.monotonic() - self._flushed_at >= self.flush_period:
                self._flush()

    def _track(self, rec: _Topic, data: bytes) -> None:
        """Live coverage from the step number (field, or stamp on the dt grid; dt learnt from
        the first stepped message with step > 0: stamp / step). Stamped messages that arrive
        before dt is known wait in a bounded buffer."""
        try:
            stamp, step = cdr_stamp_step(data, rec.with_step)
        except ValueError:
            return
        if step is None:
            if self._period_ns is None:
                if len(self._early) < 100_000:
                    self._early.append((rec, stamp))
                return
            step = (stamp + self._period_ns // 2) // self._period_ns
        elif self._period_ns is None and step > 0:
            self._period_ns = int(round(stamp / step))
            early, self._early = self._early, []
            for r, st in early:
                self._add_step(r, (st + self._period_ns // 2) // self._period_ns)
        self._add_step(rec, step)

    def _add_step(self, rec: _Topic, step: int) -> None:
        tracker = rec.tracker
        assert tracker is not None  # _track runs for the tracked topics only
        gap = tracker.add(step)
        if gap is not None:
            self.gaps_seen += 1
            self.get_logger().warning(
                f"{rec.name}: steps {gap[0]}..{gap[1]} missing ({gap[1] - gap[0] + 1} messages; "
                f"{tracker.gap_count} gaps, {tracker.missing} steps missing on this topic; "
                f"{self.gaps_seen} gaps in all)", throttle_duration_sec=1.0)

    def _flush(self) -> None:
        """Put what is recorded on disk (lock held): MCAP chunk closed and written, sqlite3
        committed. After this a SIGKILL loses nothing already flushed (``reindex`` recovers it)."""
        self._flushed_at = time.monotonic()
        if not self._unflushed:
            return
        storage: Any = getattr(self._writer, "storage", None)
        try:
            if hasattr(storage, "close_chunk"):          # rosbags McapWriter
                if storage.chunk.bio.tell():
                    storage.close_chunk()
                storage.bio.flush()
            elif hasattr(storage, "conn"):               # rosbags Sqlite3Writer
                storage.conn.commit()
        except OSError as exc:
            self._fail(f"cannot write to {self.path}: {exc}")
            return
        self._unflushed = 0

    def _flush_if_due(self) -> None:
        with self._lock:
            if not self._closed and time.monotonic() - self._flushed_at >= self.flush_period:
                self._flush()

    def _fail(self, reason: str) -> None:
        """Stop recording after a write error; finalise what was written (lock held)."""
        self.error = reason
        self.get_logger().error(f"recorder stopped: {reason}; {sum(self.counts.values())} messages "
                                "were written "
                                "before the error and are kept")
        for sub in self._subs:
            self.destroy_subscription(sub)
        self._subs = []
        self._finalise()

    def _finalise(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.set_custom_data(COVERAGE_KEY,
                                         json.dumps(self.coverage(), separators=(",", ":")))
            self._writer.close()
        except OSError as exc:
            self.error = self.error or f"cannot finalise {self.path}: {exc}"
            self.get_logger().error(f"recorder: cannot finalise {self.path}: {exc}; the flushed "
                                    "data remain (`ros2 run rrr3_recording reindex` rebuilds the "
                                    "metadata)")
            self._writer.abort()

    # ----------------------------------------------------------------------------------- public

    @property
    def topics(self) -> dict[str, str]:
        """The recorded topics (absolute names) -> type ('pkg/msg/Type'); topics still waiting
        for a publisher to tell their type are in ``pending_topics``."""
        return {t: r.msgtype for t, r in self._t.items() if r.sub is not None}

    @property
    def pending_topics(self) -> list[str]:
        """Named topics not yet subscribed: no publisher has told their type yet."""
        return list(self._pending)

    def coverage(self) -> dict[str, Any]:
        """Live coverage per per-step topic (coverage.GapTracker summaries: highest step,
        count, missing, gaps, repeats), plus the dt [ns] learnt (None before any step > 0)."""
        with self._lock:
            topics = {t: r.tracker.summary() for t, r in sorted(self._t.items())
                      if r.tracker is not None and r.tracker.count}
            return {"period_ns": self._period_ns,
                    "gaps": sum(v["gap_count"] for v in topics.values()),
                    "missing": sum(v["missing"] for v in topics.values()), "topics": topics}

    def publish_status(self) -> None:
        """One diagnostic_msgs/DiagnosticStatus on ``recorder/status``: level WARN once a step is
        missing on a per-step topic; values per topic ``count missing gaps``."""
        if self._status_pub is None or self._closed:
            return
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        cov = self.coverage()
        msg = DiagnosticStatus()
        msg.name = self.get_fully_qualified_name()
        msg.hardware_id = str(self.path)
        msg.level = DiagnosticStatus.WARN if cov["missing"] else DiagnosticStatus.OK
        msg.message = (f"{sum(self.counts.values())} messages, {len(self.counts)} topics, "
                       f"{cov['gaps']} gaps, {cov['missing']} steps missing")
        msg.values = [KeyValue(key=t, value=f"count={v['count']} missing={v['missing']} "
                                            f"gaps={v['gap_count']}")
                      for t, v in cov["topics"].items()]
        self._status_pub.publish(msg)

    def stream_subscriptions(self) -> list[Any]:
        """The subscriptions recording now (a copy; two for a topic during a QoS switch)."""
        return list(self._subs)

    def matched_publishers(self, topic: str) -> int:
        """How many publishers the recorder's subscription on ``topic`` has matched (DDS matching,
        not the graph cache); 0 once the recorder stopped."""
        sub = self._sub_of.get(topic)
        return int(sub.get_publisher_count()) if sub is not None and not self._closed else 0

    def ready_problems(self, publishers: Sequence[Any], subscriptions: Sequence[Any] = (),
                       published: Mapping[str, int] | None = None) -> list[str]:
        """Why the recorder could still miss a message of ``publishers`` ([] = it cannot).

        publishers: the rclpy Publishers of the producers (any topic; only recorded topics count);
        subscriptions: every other rclpy Subscription of those producers (their publishers must
        also have matched them, so that nothing is sent before the whole graph listens);
        published: topic -> messages published so far (e.g. a transient-local history sent before
        the recorder existed): the recorder must have written that many. For each recorded topic:
        the recorder's subscription has matched every publisher, and each publisher has matched
        the recorder and every given subscription of its topic.
        """
        problems = []
        published = dict(published or {})
        for topic in self.topics:
            pubs = [p for p in publishers if p.topic_name == topic]
            n_subs = 1 + sum(1 for s in subscriptions if s.topic_name == topic)
            matched = self.matched_publishers(topic)
            if matched < len(pubs):
                problems.append(f"{topic}: the recorder matched {matched} of {len(pubs)} "
                                "publishers")
            for p in pubs:
                got = p.get_subscription_count()
                if got < n_subs:
                    problems.append(f"{topic}: a publisher matched {got} of {n_subs} subscriptions")
            want = published.get(topic, 0)
            if self.counts.get(topic, 0) < want:
                problems.append(f"{topic}: {self.counts.get(topic, 0)} of the {want} messages "
                                "published so far "
                                "recorded")
        return problems

    def wait_until_ready(self, executor, publishers: Sequence[Any],
                         subscriptions: Sequence[Any] = (),
                         published: Mapping[str, int] | None = None, timeout: float = 10.0,
                         stop: Callable[[], bool] | None = None) -> float:
        """Spin ``executor`` until ``ready_problems(...)`` is empty; returns the wall time taken
        [s].

        Bounded: raises RecorderError naming what is missing after ``timeout`` s (wall), or when
        the recorder stopped (write error). Returns early (not ready) once ``stop()`` is true.
        """
        t0 = time.monotonic()
        deadline = t0 + timeout
        while True:
            problems = self.ready_problems(publishers, subscriptions, published)
            if not problems or (stop is not None and stop()):
                return time.monotonic() - t0
            if self._closed:
                raise RecorderError("recorder: stopped before the run started: "
                                    f"{self.error or 'closed'}")
            if time.monotonic() > deadline:
                raise RecorderError("recorder: not ready to record without loss within "
                                    f"{timeout:g} s "
                                    "(DDS discovery / late-joiner delivery): "
                                    f"{'; '.join(problems)}")
            executor.spin_once(timeout_sec=0.01)

    def drain(self, executor, timeout: float = 10.0, patience: int = 20,
              idle_wait: float = 0.01) -> int:
        """Take what is still queued for the recorder before ``close()``: spin ``executor`` until
        ``patience`` spins in a row (each waiting up to ``idle_wait`` s) wrote nothing, bounded by
        ``timeout`` s wall (RecorderError beyond it). Returns the messages written meanwhile."""
        start = sum(self.counts.values())
        deadline = time.monotonic() + timeout
        idle = 0
        while idle < patience and not self._closed:
            if time.monotonic() > deadline:
                raise RecorderError(f"recorder: messages still arriving after {timeout:g} s "
                                    "of draining "
                                    f"({sum(self.counts.values()) - start} taken)")
            before = sum(self.counts.values())
            executor.spin_once(timeout_sec=idle_wait)
            idle = idle + 1 if sum(self.counts.values()) == before else 0
        return sum(self.counts.values()) - start

    @property
    def closed(self) -> bool:
        """True once the bag is finalised (by ``close()`` or after a write error)."""
        return self._closed

    def close(self) -> None:
        """Finalise the bag (metadata.yaml, MCAP summary / sqlite3 commit). Idempotent."""
        with self._lock:
            was_open = not self._closed
            self._finalise()
        if was_open:
            self.get_logger().info(f"bag finalised: {self.path} ({sum(self.counts.values())} "
                                   "messages, "
                                   f"{len(self.counts)} topics)")

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close()
        super().destroy_node()


# ------------------------------------------------------------------------------------ executable


def main(argv: list[str] | None = None) -> int:
    """Entry point: parameters of config/recorder.yaml (output_dir, storage, topics, all,
    overwrite, discovery_timeout, flush_period, status_period, smoke_test; declared with
    descriptors, validated, an unknown name refused) and use_sim_time.

    Exit code 0 after SIGINT/SIGTERM with the bag finalised; 1 when the recorder could not start
    or stopped on a write error; 2 for a bad or unknown parameter. Errors go to the ROS log.
    """
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from rrr3_common.entry_point import (
        EXIT_FAILED,
        EXIT_REFUSED,
        TEARDOWN_TIMEOUT_S,
        teardown_bound,
    )
    from rrr3_common.errors import CommonError
    from rrr3_common.params import declare_settings, load_node_settings

    executable = argv is None
    argv = sys.argv if argv is None else argv
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    logger = rclpy.logging.get_logger("recorder")
    stop = threading.Event()
    guard = None

    def on_signal(_signum, _frame):
        stop.set()
        if guard is not None:
            guard.trigger()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    tmp = None
    rc = 0
    try:
        params = rclpy.create_node("recorder")  # reads and checks the parameters, then goes
        try:
            p = declare_settings(params, load_node_settings("rrr3_recording", "recorder"))
            use_sim_time = bool(params.get_parameter("use_sim_time").value)
        except (CommonError, ValueError, ParameterException) as exc:
            logger.error(f"refused to start: {exc}")
            rc = EXIT_REFUSED
            return rc
        finally:
            params.destroy_node()
        tmp = tempfile.mkdtemp(prefix="rrr3_recorder_smoke_") if p["smoke_test"] else None
        output_dir = p["output_dir"] or (os.path.join(tmp, "bag") if tmp else time_named_output())
        topics = [t for t in p["topics"] if t] or None
        node = RecorderNode(output_dir, topics=topics, storage=p["storage"],
                            overwrite=p["overwrite"],
                            record_all=p["all"], discovery_timeout=p["discovery_timeout"],
                            flush_period=p["flush_period"], status_period=p["status_period"],
                            parameter_overrides=[Parameter("use_sim_time", value=use_sim_time)])
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        guard = node.create_guard_condition(lambda: None)
        node.get_logger().info("ready")
        if p["own_loop"]:
            _own_loop(node, executor, stop)
        while not stop.is_set() and not node.closed and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        try:   # what is already queued; a producer that never stops must not keep us here
            node.drain(executor, timeout=5.0, patience=20, idle_wait=0.0)
        except RecorderError as exc:
            node.get_logger().warning(f"{exc}; finalising anyway")
        if node.error:
            rc = EXIT_FAILED
    except RecorderError as exc:
        logger.error(str(exc))
        rc = EXIT_FAILED
    except BaseException:
        rc = EXIT_FAILED  # the code the teardown's bound exits with, should it have to
        raise
    finally:
        if node is not None:
            node.close()
        # the bag is closed: the rest is DDS's teardown, bounded for the executable (entry_point)
        with teardown_bound("recorder", rc, TEARDOWN_TIMEOUT_S if executable else math.inf):
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
        for s, h in previous.items():
            signal.signal(s, h)
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
    return rc


def _own_loop(node: RecorderNode, executor, stop: threading.Event) -> None:
    """``own_loop``: until ``stop``, the node closes or the context goes: wait on the recorded
    topics' subscriptions only and take their messages directly (rrr3_common.own_loop; the
    subscription set is re-read when it changes: a late topic, a QoS switch)."""
    subs: tuple[Any, ...] = ()
    loop = OwnLoop(node, ())
    while not stop.is_set() and not node.closed and node.context.ok():
        loop.serve(executor)  # may subscribe or destroy a subscription (a QoS switch ending)
        if tuple(node.stream_subscriptions()) != subs:
            subs = tuple(node.stream_subscriptions())
            loop = OwnLoop(node, [(sub, sub.callback, False) for sub in subs])
            loop.next_service = time.monotonic() + loop.service_period
        loop.wait(loop.next_service - time.monotonic())
        loop.take(stop=stop.is_set)


def time_named_output() -> str:
    """rosbag2's default output name: rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory."""
    return time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


if __name__ == "__main__":
    sys.exit(main())

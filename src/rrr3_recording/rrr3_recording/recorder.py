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
finalises (idempotent). ``main`` runs the node through ``rrr3_common.entry_point.run_node``:
SIGINT and SIGTERM only ask its spin loop to stop (rclpy's own signal handling is off), the
recorder then drains (``on_exit``) and finalises the bag (``finalise``, on every way out) before
the node and the context go. With ``exit_on_done`` (default true) the executable ends the same way
once the run is over: the recorded topics had a publisher and none is left (``run_over``; with
``all``, any other node keeps it up: every node publishes /rosout); false keeps it recording.
The bag itself (writing, counts, live coverage, flushing, finalising) is the ROS-free
``recording.BagRecording``; this node is its ROS shell.
An existing output is refused unless ``overwrite`` (and then only a bag directory is replaced).
An unwritable path raises RecorderError at construction; a write error while recording (full
disk) stops the recorder: it logs why, unsubscribes and finalises what it wrote (``error`` holds
the reason).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rrr3_common.entry_point import EXIT_FAILED, EXIT_OK, run_node
from rrr3_common.own_loop import OwnLoop
from rrr3_common.params import NodeParameters, load_node_settings
from rrr3_common.peer_departure import PeerDeparture

from .bag_io import CELL_TOPICS, fallback_typestore, message_class, qos_from_rclpy
from .batches import (
    BATCH_KEY,
    SETPOINT_TYPE,
    WINDOW_TYPE,
    BatchError,
    BatchExpander,
    SetpointWindows,
)
from .errors import BagReadError, BagWriteError, RecorderError
from .recording import (
    COVERAGE_KEY,
    STORAGES,
    BagRecording,
    SwitchDedup,
    adapted_qos,
    ready_problems,
    status_summary,
    wanted_topics,
)

__all__ = ["RecorderNode", "STORAGES", "QUEUE_DEPTH", "TRANSIENT_LOCAL_CELL_TOPICS", "STATUS_TOPIC",
           "COVERAGE_KEY", "main"]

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
#: 10000 = 16 s of a lockstep run at ~600 steps/s behind; memory only.
QUEUE_DEPTH = 10000
#: Cell topics (relative names) published transient local by design (the trajectory's start
#: window and its setpoint windows, the simulator's robot description): subscribed so even when
#: the recorder starts before their publisher.
TRANSIENT_LOCAL_CELL_TOPICS = ("setpoint", "setpoint/window", "robot_description")
#: The recorder's own status topic (relative; diagnostic_msgs/DiagnosticStatus), never recorded.
STATUS_TOPIC = "recorder/status"
#: Graph poll period [s wall]: new publishers (QoS adaptation), named topics' types, ``all``.
GRAPH_POLL_S = 0.1
#: batches: how long a batch topic may lack a publisher while its per-step topics have one before
#: the recorder warns [s wall] (discovery can show a node's writers one by one).
UNBATCHED_GRACE_S = 3.0
#: The executable's spin turn without own_loop [s wall]: the longest an idle recorder takes to
#: notice a stop request.
SPIN_TIMEOUT_S = 0.1


def _keyword_settings(output_dir, topics, storage, overwrite, record_all, discovery_timeout,
                      flush_period, status_period, batches) -> dict[str, Any]:
    """The library keywords as config/recorder.yaml's settings (None: the file's default)."""
    if output_dir is None:
        raise RecorderError("recorder: no output_dir given")
    cfg = load_node_settings("rrr3_recording", "recorder").defaults
    given = {"discovery_timeout": discovery_timeout, "flush_period": flush_period,
             "status_period": status_period}
    return {**{k: cfg[k] if v is None else v for k, v in given.items()},
            "output_dir": output_dir, "topics": topics, "storage": storage,
            "overwrite": overwrite, "all": record_all, "own_loop": False, "exit_on_done": False,
            "batches": cfg["batches"] if batches is None else bool(batches)}


def parameter_settings(node: Node) -> dict[str, Any]:
    """The executable's settings: config/recorder.yaml's entries as the ROS parameters of
    ``node`` (rrr3_common.params.NodeParameters: declared with descriptors, validated, an
    undeclared override refused). With ``smoke_test`` a temporary folder (``smoke_dir``, None
    otherwise) holds the bag unless ``output_dir`` is given; output_dir '' is rosbag2's
    time-named default; topics [''] is every cell topic."""
    params = NodeParameters(node)
    params.declare_schema("settings", load_node_settings("rrr3_recording", "recorder"))
    params.start()
    p = params.read("settings")
    p["smoke_dir"] = tempfile.mkdtemp(prefix="rrr3_recorder_smoke_") if p["smoke_test"] else None
    p["output_dir"] = p["output_dir"] or (os.path.join(p["smoke_dir"], "bag") if p["smoke_dir"]
                                          else time_named_output())
    p["topics"] = [t for t in p["topics"] if t] or None
    return p


def _hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/") if part)


class _Topic:
    """One recorded topic: type, subscription(s) (two during a QoS switch)."""

    __slots__ = ("name", "msgtype", "sub", "qos", "old_sub", "dedup", "resub_t0", "incompatible",
                 "batch", "window", "stream")

    def __init__(self, name: str, msgtype: str, batch: bool = False, window: bool = False,
                 stream: bool = False) -> None:
        self.name = name
        #: a batch topic: its messages are expanded into the per-step topics (batches)
        self.batch = batch
        #: batches: the trajectory's setpoint windows, expanded into per-step setpoints
        self.window = window
        #: batches: the trajectory's setpoint stream, written unless a window had the stamp
        self.stream = stream
        self.msgtype = msgtype
        self.sub = None
        self.qos: QoSProfile | None = None
        self.old_sub = None                 # the subscription being replaced (QoS adaptation)
        #: during a replacement: what both subscriptions deliver, written once
        self.dedup: SwitchDedup | None = None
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
    batches: take the per-step topics the simulator and the controller batch
    (batches.BATCHED_TOPICS) from their batch topics instead, and with ``setpoint`` also the
    trajectory's setpoint windows (``setpoint/window``: each setpoint written as a ``setpoint``
    message, once per stamp with the stream's; batches.SetpointWindows) (docs/recording.md,
    "Batches"); the bag is the same.
    Keywords left None take config/recorder.yaml's defaults. node_kwargs go to rclpy's Node
    (e.g. ``parameter_overrides``, ``context``); ``node_name`` defaults to 'recorder'.
    from_parameters (the executable): the settings are the node's own ROS parameters instead
    (``parameter_settings``; the keywords are not used).
    Raises RecorderError when the output exists (and not overwrite) or cannot be created.
    """

    def __init__(self, output_dir: str | Path | None = None, topics=None,
                 storage: str = "mcap", overwrite: bool = False, node_name: str = "recorder",
                 record_all: bool = False, discovery_timeout: float | None = None,
                 flush_period: float | None = None, status_period: float | None = None,
                 batches: bool | None = None, *,
                 from_parameters: bool = False, **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        self._bag: BagRecording  # _start opens it
        #: the smoke test's temporary folder (from_parameters with smoke_test), else None
        self.smoke_dir: str | None = None
        try:
            if from_parameters:
                settings = parameter_settings(self)
                self.smoke_dir = settings["smoke_dir"]
            else:
                settings = _keyword_settings(output_dir, topics, storage, overwrite, record_all,
                                             discovery_timeout, flush_period, status_period,
                                             batches)
            self._start(settings)
        except BaseException as exc:
            bag = getattr(self, "_bag", None)
            if bag is not None:
                bag.abort()
            super().destroy_node()
            self.remove_smoke_dir()
            if isinstance(exc, BagReadError):
                raise RecorderError(f"recorder: {exc}") from exc
            raise

    def _start(self, s: Mapping[str, Any]) -> None:
        """Open the bag, subscribe what has a type, make the status publisher and the timers."""
        topics = s["topics"]
        self.record_all = bool(s["all"])
        self.discovery_timeout = float(s["discovery_timeout"])
        self.flush_period = float(s["flush_period"])
        #: the executable's spin: a wait set of the recorded topics only (_SpinTurn)
        self.own_loop = bool(s["own_loop"])
        #: the executable: end once no writer of the recorded topics is left (``run_over``)
        self.exit_on_done = bool(s["exit_on_done"])
        self._producers = PeerDeparture(on_gone=lambda: self.get_logger().info(
            "the run is over (no publisher of the recorded topics left): closing the bag "
            "(exit_on_done)"))
        if isinstance(topics, (list, tuple)) and not topics and not self.record_all:
            raise RecorderError("recorder: the topic list is empty")
        self._bag = BagRecording(Path(s["output_dir"]), s["storage"], bool(s["overwrite"]),
                                 self.flush_period)
        #: the rosbags Writer (``_bag.writer``)
        self._writer = self._bag.writer
        self.path = self._bag.path
        self.storage = self._bag.storage
        self._lock = threading.RLock()
        #: batches: the expander of the batch topics (None: per-step topics subscribed)
        self._expander: BatchExpander | None = None
        if s["batches"]:
            try:
                self._expander = BatchExpander(fallback_typestore(), self.resolve_topic_name)
            except BatchError as exc:
                raise RecorderError(f"recorder: batches: {exc}") from exc
        #: batches: the expander of the trajectory's setpoint windows (None without batches)
        self._windows: SetpointWindows | None = None
        if s["batches"]:
            try:
                self._windows = SetpointWindows(fallback_typestore(), self.resolve_topic_name)
            except BatchError as exc:
                raise RecorderError(f"recorder: batches: {exc}") from exc
        self._t: dict[str, _Topic] = {}
        #: batches: the batch topics not yet seen with a publisher (``_warn_unbatched``)
        self._unbatched = set(self._expander.layouts) if self._expander is not None else set()
        self._unbatched_since: dict[str, float] = {}
        self._pending: list[str] = []          # named topics whose type the graph has not told yet
        self._subs: list[Any] = []
        self._sub_of: dict[str, Any] = {}
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.status_topic = self.resolve_topic_name(STATUS_TOPIC)
        #: the QoS each topic is subscribed with (topic -> rclpy QoSProfile)
        self.subscription_qos: dict[str, QoSProfile] = {}
        self._subscribe_wanted(topics)
        self._status_pub = None
        status_period = float(s["status_period"])
        if status_period > 0:
            from diagnostic_msgs.msg import DiagnosticStatus

            self._status_pub = self.create_publisher(DiagnosticStatus, STATUS_TOPIC, 10)
            self.create_timer(status_period, self.publish_status, clock=self._steady)
        self.create_timer(GRAPH_POLL_S, self._poll_graph, clock=self._steady)
        if self.flush_period > 0:
            self.create_timer(0.5 * self.flush_period, self._flush_if_due, clock=self._steady)
        what = "every topic" if self.record_all else f"{len(self._t) + len(self._pending)} topics"
        self.get_logger().info(f"recording {what} to {self.path} ({self.storage})")

    def remove_smoke_dir(self) -> None:
        """Remove the smoke test's temporary folder (if any)."""
        if self.smoke_dir:
            shutil.rmtree(self.smoke_dir, ignore_errors=True)
            self.smoke_dir = None

    @property
    def error(self) -> str | None:
        """Why the recorder stopped early (a write error), None while it did not."""
        return self._bag.error

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic (absolute name; a topic appears with its first message)."""
        return self._bag.counts

    # -------------------------------------------------------------------------------- internals

    def _subscribe_wanted(self, topics) -> None:
        """Resolve the topic list against the namespace; subscribe what has a type."""
        wanted = ({} if topics is None and self.record_all else
                  wanted_topics(topics, self.resolve_topic_name, CELL_TOPICS))
        unknown = [t for t, v in wanted.items() if v is None]
        if unknown:
            found = self._types_from_graph(unknown, self.discovery_timeout)
            for t in unknown:
                wanted[t] = found.get(t)
        wanted = self._batch_topics_for(wanted)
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

    def _batch_topics_for(self, wanted: dict[str, str | None]) -> dict[str, str | None]:
        """With batches: ``wanted`` with every per-step topic a batch carries replaced by its
        batch topic (each followed for coverage under its own name), and with ``setpoint``
        ``setpoint/window`` too (its windows' setpoints written as ``setpoint``); as it is
        without."""
        ex = self._expander
        if ex is None:
            return wanted
        out: dict[str, str | None] = {}
        win = self._windows
        if win is not None and win.topic in wanted:
            out[win.window_topic] = WINDOW_TYPE
        for topic, msgtype in wanted.items():
            batch_topic = ex.batch_of(topic)
            if batch_topic is None:
                out[topic] = msgtype
                continue
            self._bag.add_topic(topic, ex.topics()[topic])
            out[batch_topic] = ex.layouts[batch_topic][0]
        return out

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

    def _desired_qos(self, topic: str, initial: bool) -> QoSProfile:
        """Reliable and volatile, deep queue; adapted as rosbag2 does to the publishers that exist:
        best effort if any publisher is best effort, transient local if all are. Without any
        publisher a cell topic published transient local by design is subscribed so."""
        offers = [(q.reliability == ReliabilityPolicy.BEST_EFFORT,
                   q.durability == DurabilityPolicy.TRANSIENT_LOCAL, int(q.depth))
                  for q in (p.qos_profile for p in self.get_publishers_info_by_topic(topic))]
        # the batch writers are transient local (rrr3_common.qos.BATCH_QOS): subscribed so from
        # the start, no QoS switch when they appear (a switch could write a batch twice)
        by_design = initial and (topic in {self.resolve_topic_name(t)
                                           for t in TRANSIENT_LOCAL_CELL_TOPICS}
                                 or (self._expander is not None
                                     and topic in self._expander.layouts))
        best_effort, transient, depth = adapted_qos(offers, by_design, QUEUE_DEPTH)
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                          reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                                       else ReliabilityPolicy.RELIABLE),
                          durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient
                                      else DurabilityPolicy.VOLATILE))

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
        batch = self._expander is not None and topic in self._expander.layouts
        win = self._windows
        rec = self._t[topic] = _Topic(topic, msgtype, batch,
                                      window=win is not None and topic == win.window_topic,
                                      stream=win is not None and topic == win.topic)
        self._bag.add_topic(topic, msgtype)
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
        if self._bag.closed:
            return
        if self._unbatched:
            self._warn_unbatched()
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

    def _warn_unbatched(self) -> None:
        """batches: warn once per batch topic whose per-step topics have a publisher while it has
        none (a simulator without record_batch_steps, a controller without
        status_batch_samples: the recorder would write none of their messages)."""
        ex = self._expander
        assert ex is not None
        for batch_topic in list(self._unbatched):
            if batch_topic not in self._t or self.count_publishers(batch_topic):
                self._unbatched.discard(batch_topic)
                continue
            carried = [t for t in ex.topics() if ex.batch_of(t) == batch_topic]
            live = [t for t in carried if self.count_publishers(t)]
            if not live:
                continue
            # discovery may show a node's per-step writers before its batch writer: a grace
            since = self._unbatched_since.setdefault(batch_topic, time.monotonic())
            if time.monotonic() - since >= UNBATCHED_GRACE_S:
                self._unbatched.discard(batch_topic)
                self.get_logger().warning(
                    f"batches: {', '.join(live)} have publishers but {batch_topic} has none: "
                    "their messages are taken from the batches only (give the simulator "
                    "record_batch_steps, the controller status_batch_samples, or record "
                    "without batches)")

    def _discover_all(self) -> None:
        ex = self._expander
        for name, types in self.get_topic_names_and_types():
            if name in self._t or name == self.status_topic or _hidden(name) or not types:
                continue
            if ex is not None and ex.batch_of(name) is not None:
                continue   # batches: taken from its batch topic
            if ex is not None and name in ex.layouts:
                self._batch_topics_for({t: v for t, v in ex.topics().items()
                                        if ex.batch_of(t) == name})
            if (self._windows is not None and name == self._windows.window_topic
                    and self._windows.topic not in self._t):
                self._bag.add_topic(self._windows.topic, SETPOINT_TYPE)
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
                rec.dedup = None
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
            rec.qos = self.subscription_qos[rec.name] = want
            rec.sub = self._create_sub(rec, want)
            rec.dedup = SwitchDedup(id(rec.old_sub), id(rec.sub))
            rec.resub_t0 = time.monotonic()
            self._subs.append(rec.sub)
            self._sub_of[rec.name] = rec.sub

    def _connect(self, topic: str, msgtype: str) -> None:
        """The bag's connection of ``topic`` at its first message: the publishers' offered QoS
        and type hash from the graph (BagWriteError if it cannot be added). A batched topic's
        are those of its live publishers; ``setpoint`` without a publisher (the trajectory's
        windows only) takes the window writer's QoS and the installed type's hash."""
        pubs = self.get_publishers_info_by_topic(topic)
        win = self._windows
        if not pubs and win is not None and topic == win.topic:
            qos = [qos_from_rclpy(p.qos_profile)
                   for p in self.get_publishers_info_by_topic(win.window_topic)]
            self._bag.connect(topic, msgtype, qos, "")
        else:
            self._bag.connect(topic, msgtype, [qos_from_rclpy(p.qos_profile) for p in pubs],
                              str(pubs[0].topic_type_hash) if pubs else "")
        self.get_logger().info(f"first message on {topic} ({msgtype}): recording it")

    def _write(self, topic: str, msgtype: str, stamp: int, data: bytes) -> None:
        bag = self._bag
        if not bag.connected(topic):
            self._connect(topic, msgtype)
        for gap in bag.write(topic, stamp, data):
            self.get_logger().warning(gap.describe(), throttle_duration_sec=1.0)

    def _on_message(self, rec: _Topic, sub, data: bytes) -> None:
        stamp = self.get_clock().now().nanoseconds
        with self._lock:
            bag = self._bag
            if bag.closed or (rec.dedup is not None and
                              not rec.dedup.first_delivery(id(sub), data)):
                return
            try:
                if rec.batch:
                    self._expand(rec, stamp, data)
                elif rec.window:
                    self._expand_window(stamp, data)
                elif rec.stream:
                    assert self._windows is not None  # a stream topic only with windows
                    if self._windows.take_stream(data):
                        self._write(rec.name, rec.msgtype, stamp, data)
                else:
                    self._write(rec.name, rec.msgtype, stamp, data)
                if bag.flush_due():
                    bag.flush()
            except BagWriteError as exc:
                self._fail(str(exc))

    def _expand(self, rec: _Topic, stamp: int, data: bytes) -> None:
        """A batch: its per-step messages written on their topics; a garbled one logged
        (throttled, with the running count) and dropped; a lost one (sequence gap) logged."""
        ex = self._expander
        assert ex is not None  # a batch topic is subscribed only with batches
        lost = ex.lost[rec.name]
        try:
            items = ex.expand(rec.name, data, stamp)
        except BatchError as exc:
            self.get_logger().warning(f"{exc} ({ex.garbled[rec.name]} garbled so far)",
                                      throttle_duration_sec=1.0)
            return
        if ex.lost[rec.name] != lost:
            self.get_logger().warning(f"{rec.name}: {ex.lost[rec.name]} batches lost so far "
                                      "(sequence gap)", throttle_duration_sec=1.0)
        for item in items:
            self._write(item.topic, item.msgtype, item.log_ns, item.data)

    def _expand_window(self, stamp: int, data: bytes) -> None:
        """A setpoint window: its setpoints written as per-step ``setpoint`` messages (stamps
        written already left out); a garbled one logged (throttled, with the count) and
        dropped."""
        win = self._windows
        assert win is not None  # the window topic is subscribed so only with batches
        try:
            items = win.expand(data, stamp)
        except BatchError as exc:
            self.get_logger().warning(f"{exc} ({win.garbled} garbled so far)",
                                      throttle_duration_sec=1.0)
            return
        for item in items:
            self._write(item.topic, item.msgtype, item.log_ns, item.data)

    def _flush_if_due(self) -> None:
        with self._lock:
            if not self._bag.closed and self._bag.flush_due():
                try:
                    self._bag.flush()
                except BagWriteError as exc:
                    self._fail(str(exc))

    def _fail(self, reason: str) -> None:
        """Stop recording after a write error; finalise what was written (lock held)."""
        self._bag.error = reason
        self.get_logger().error(f"recorder stopped: {reason}; {self._bag.total} messages were "
                                "written before the error and are kept")
        for sub in self._subs:
            self.destroy_subscription(sub)
        self._subs = []
        self._finalise()

    def _finalise(self) -> None:
        if self._expander is not None:
            self._bag.custom_data[BATCH_KEY] = json.dumps(self._batch_counts(),
                                                          separators=(",", ":"))
        why = self._bag.finalise()
        if why is not None:
            self.get_logger().error(f"recorder: cannot finalise {self.path}: {why}; the flushed "
                                    "data remain (`ros2 run rrr3_recording reindex` rebuilds the "
                                    "metadata)")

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
            return self._bag.coverage.summary()

    def publish_status(self) -> None:
        """One diagnostic_msgs/DiagnosticStatus on ``recorder/status``: level WARN once a step is
        missing on a per-step topic; values per topic ``count missing gaps``."""
        if self._status_pub is None or self._bag.closed:
            return
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        warn, message, values = status_summary(self.coverage(), self.counts)
        for topic, b in self.batch_summary().items():
            warn = warn or bool(b["garbled"] or b["lost"])
            values.append((topic, f"{b['received']} batches {b['garbled']} garbled "
                                  f"{b['lost']} lost"))
        self._status_pub.publish(DiagnosticStatus(
            name=self.get_fully_qualified_name(), hardware_id=str(self.path), message=message,
            level=DiagnosticStatus.WARN if warn else DiagnosticStatus.OK,
            values=[KeyValue(key=k, value=v) for k, v in values]))

    def batch_summary(self) -> dict[str, dict[str, int]]:
        """batches: per batch topic, batches received, garbled, lost (sequence gaps) and the
        messages written from them, and for the setpoint windows (the trajectory's
        ``setpoint/window``) also ``repeated`` (stamps written already, from a window or the
        stream: left out); {} without batches."""
        with self._lock:
            return self._batch_counts()

    def _batch_counts(self) -> dict[str, dict[str, int]]:
        out = {} if self._expander is None else self._expander.summary()
        if self._windows is not None:
            out[self._windows.window_topic] = self._windows.summary()
        return out

    def stream_subscriptions(self) -> list[Any]:
        """The subscriptions recording now (a copy; two for a topic during a QoS switch)."""
        return list(self._subs)

    def matched_publishers(self, topic: str) -> int:
        """How many publishers the recorder's subscription on ``topic`` has matched (DDS matching,
        not the graph cache); 0 once the recorder stopped."""
        sub = self._sub_of.get(topic)
        return int(sub.get_publisher_count()) if sub is not None and not self.closed else 0

    def ready_problems(self, publishers: Sequence[object], subscriptions: Sequence[object] = (),
                       published: Mapping[str, int] | None = None) -> list[str]:
        """Why the recorder could still miss a message of ``publishers`` ([] = it cannot):
        recording.ready_problems for the recorded topics (rclpy Publishers and Subscriptions)."""
        return ready_problems(list(self.topics), self.counts, self.matched_publishers,
                              publishers, subscriptions, published)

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
            if self.closed:
                raise RecorderError(
                    f"recorder: stopped before the run started: {self.error or 'closed'}")
            if time.monotonic() > deadline:
                raise RecorderError(
                    "recorder: not ready to record without loss within "
                    f"{timeout:g} s "
                    "(DDS discovery / late-joiner delivery): "
                    f"{'; '.join(problems)}"
                )
            executor.spin_once(timeout_sec=0.01)

    def drain(
        self, executor, timeout: float = 10.0, patience: int = 20, idle_wait: float = 0.01
    ) -> int:
        """Take what is still queued for the recorder before ``close()``: spin ``executor`` until
        ``patience`` spins in a row (each waiting up to ``idle_wait`` s) wrote nothing, bounded by
        ``timeout`` s wall (RecorderError beyond it). Returns the messages written meanwhile."""
        start = sum(self.counts.values())
        deadline = time.monotonic() + timeout
        idle = 0
        while idle < patience and not self.closed:
            if time.monotonic() > deadline:
                raise RecorderError(
                    f"recorder: messages still arriving after {timeout:g} s "
                    "of draining "
                    f"({sum(self.counts.values()) - start} taken)"
                )
            before = sum(self.counts.values())
            executor.spin_once(timeout_sec=idle_wait)
            idle = idle + 1 if sum(self.counts.values()) == before else 0
        return sum(self.counts.values()) - start

    @property
    def closed(self) -> bool:
        """True once the bag is finalised (by ``close()`` or after a write error)."""
        return self._bag.closed

    def producer_count(self) -> int:
        """Publishers on the graph of the recorded topics (and of those still waiting for a
        type), the recorder's own excepted (it publishes /rosout and /parameter_events too)."""
        me = (self.get_name(), self.get_namespace())
        return sum(1 for topic in [*self._t, *self._pending]
                   for info in self.get_publishers_info_by_topic(topic)
                   if (info.node_name, info.node_namespace) != me)

    def run_over(self) -> bool:
        """``exit_on_done``: true once the recorded topics had a publisher and none is left (the
        simulator, the trajectory and the controller have ended, each after its readers
        acknowledged its last samples); looks at most every PeerDeparture.PERIOD_S. False
        without ``exit_on_done`` (and for the library's recorder)."""
        if not self.exit_on_done or self._bag.closed:
            return False
        return self._producers.check(time.monotonic(), self.producer_count)

    def close(self) -> None:
        """Finalise the bag (metadata.yaml, MCAP summary / sqlite3 commit). Idempotent."""
        with self._lock:
            was_open = not self._bag.closed
            self._finalise()
        if was_open:
            self.get_logger().info(
                f"bag finalised: {self.path} ({sum(self.counts.values())} "
                "messages, "
                f"{len(self.counts)} topics)"
            )

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close()
        super().destroy_node()


# ------------------------------------------------------------------------------------ executable


class _SpinTurn:
    """The executable's spin loop turn (run_node's ``spin_once``). Without ``own_loop``:
    ``executor.spin_once`` (turns of SPIN_TIMEOUT_S, the longest an idle recorder takes to see a
    stop). With it: wait on the recorded topics' subscriptions only and take their messages
    directly, until the stop request (rrr3_common.own_loop; the subscription set is re-read when
    it changes: a late topic, a QoS switch); the executor (timers, graph polls, status, /clock)
    gets a non-blocking turn every SERVICE_PERIOD_S."""

    def __init__(self) -> None:
        self.stop: Callable[[], bool] = lambda: False
        self._subs: tuple[Any, ...] = ()
        self._loop: OwnLoop | None = None

    def before_ready(self, _node: RecorderNode, stop: Callable[[], bool]) -> None:
        """run_node's before_ready: keep its stop request (the own loop's take ends on it)."""
        self.stop = stop

    def __call__(self, node: RecorderNode, executor) -> None:
        if not node.own_loop:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            return
        loop = self._loop = self._loop or OwnLoop(node, ())
        loop.serve(executor)  # may subscribe or destroy a subscription (a QoS switch ending)
        if tuple(node.stream_subscriptions()) != self._subs:
            self._subs = tuple(node.stream_subscriptions())
            loop = self._loop = OwnLoop(node, [(sub, sub.callback, False) for sub in self._subs])
            loop.next_service = time.monotonic() + loop.service_period
        loop.wait(loop.next_service - time.monotonic())
        loop.take(stop=self.stop)


def _on_exit(node: RecorderNode, _reason: str) -> None:
    """run_node's on_exit: take what is already queued (bounded: a producer that never stops
    must not keep the recorder here); a write error meanwhile ends the run with exit 1. The bag
    is finalised next (run_node's ``finalise``: ``close``), whatever the way out."""
    failed_before = node.error is not None
    try:
        node.drain(node.executor, timeout=5.0, patience=20, idle_wait=0.0)
    except RecorderError as exc:
        node.get_logger().warning(f"{exc}; finalising anyway")
    if node.error is not None and not failed_before:
        raise RecorderError(f"recorder stopped while draining: {node.error}")


def main(args: list[str] | None = None) -> int:
    """Entry point (rrr3_common.entry_point.run_node): parameters of config/recorder.yaml
    (output_dir, storage, topics, all, overwrite, discovery_timeout, flush_period,
    status_period, own_loop, exit_on_done, smoke_test; declared with descriptors, validated, an
    unknown name refused) and use_sim_time.

    Exit code 0 after SIGINT/SIGTERM, or with ``exit_on_done`` once the run is over
    (``run_over``), with the bag finalised; 1 when the recorder could not start
    (the output exists, cannot be created) or stopped on a write error; 2 for a bad or unknown
    parameter. Errors go to the ROS log.
    """
    made: list[RecorderNode] = []

    def make() -> RecorderNode:
        made.append(RecorderNode(from_parameters=True))
        return made[-1]

    turn = _SpinTurn()
    try:
        return run_node(
            make,
            "recorder",
            args,
            start_failures=(RecorderError,),
            runtime_errors=(RecorderError,),
            finished=lambda node: node.closed or node.run_over(),
            exit_code=lambda node: EXIT_OK if node.error is None else EXIT_FAILED,
            before_ready=turn.before_ready,
            on_exit=_on_exit,
            finalise=lambda node: node.close(),
            spin_once=turn,
        )
    finally:
        for node in made:
            node.remove_smoke_dir()


def time_named_output() -> str:
    """rosbag2's default output name: rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory."""
    return time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


if __name__ == "__main__":
    raise SystemExit(main())

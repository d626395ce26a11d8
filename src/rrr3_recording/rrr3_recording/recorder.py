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
The node is the ROS shell of plain cores (no rclpy, tested without it): the bag itself (writing,
counts, live coverage, flushing, finalising) is ``recording.BagRecording``; ``message_intake``
takes each payload into it and stops on a write error; ``batch_routing`` says what a batched
recording subscribes to and what each batch or window becomes; ``topic_table`` and
``recorded_topic`` hold the topics, subscriptions and QoS switches; ``unbatched_watch``,
``note_throttle``, ``graph_lookup``, ``bounded_spin`` and ``recorder_settings`` do what their
names say.
An existing output is refused unless ``overwrite`` (and then only a bag directory is replaced).
An unwritable path raises RecorderError at construction; a write error while recording (full
disk) stops the recorder: it logs why, unsubscribes and finalises what it wrote (``error`` holds
the reason).
"""

from __future__ import annotations

import os
import shutil
import tempfile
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
from .batch_routing import PLAIN, BatchRouting
from .batches import BatchError
from .bounded_spin import drain, spin_until_ready
from .errors import BagReadError, RecorderError
from .graph_lookup import discoverable, foreign_publishers, types_from_graph
from .message_intake import MessageIntake
from .note_throttle import NoteThrottle
from .recorded_topic import RecordedTopic
from .recorder_settings import RecorderSettings
from .recording import (
    COVERAGE_KEY,
    STORAGES,
    BagRecording,
    adapted_qos,
    ready_problems,
    status_summary,
    wanted_topics,
)
from .topic_table import TopicTable
from .unbatched_watch import UnbatchedWatch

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


class RecorderNode(Node):
    """Records topics into a rosbag2 bag at ``output_dir`` (the bag directory itself, as
    ``ros2 bag record -o``; it must not exist unless ``overwrite``).

    The keywords are recorder_settings.RecorderSettings' (None: config/recorder.yaml's
    default): topics, record_all, storage, flush_period, status_period, batches (the per-step
    topics and the setpoints from their batch and window topics; the bag is the same).
    node_kwargs go to rclpy's Node (e.g. ``parameter_overrides``, ``context``); ``node_name``
    defaults to 'recorder'.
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
                p = parameter_settings(self)
                self.smoke_dir = p["smoke_dir"]
                settings = RecorderSettings.from_mapping(p)
            else:
                settings = RecorderSettings.from_keywords(
                    output_dir, topics, storage, overwrite, record_all, discovery_timeout,
                    flush_period, status_period, batches)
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

    def _start(self, s: RecorderSettings) -> None:
        """Open the bag, subscribe what has a type, make the status publisher and the timers."""
        self.settings = s
        self.record_all, self.discovery_timeout, self.flush_period = (
            s.record_all, s.discovery_timeout, s.flush_period)
        #: own_loop: the executable's spin: a wait set of the recorded topics only (_SpinTurn);
        #: exit_on_done: the executable ends once no writer of the recorded topics is left
        self.own_loop, self.exit_on_done = s.own_loop, s.exit_on_done
        self._producers = PeerDeparture(on_gone=lambda: self.get_logger().info(
            "the run is over (no publisher of the recorded topics left): closing the bag "
            "(exit_on_done)"))
        self._bag = BagRecording(s.output_dir, s.storage, s.overwrite, self.flush_period)
        self._writer = self._bag.writer  #: the rosbags Writer (``_bag.writer``)
        self.path, self.storage = self._bag.path, self._bag.storage
        #: batches: the routing of batch and window topics (None: per-step topics subscribed)
        self._routing: BatchRouting | None = None
        if s.batches:
            try:
                self._routing = BatchRouting(fallback_typestore(), self.resolve_topic_name)
            except BatchError as exc:
                raise RecorderError(f"recorder: batches: {exc}") from exc
        self._unbatched = UnbatchedWatch(  # read here: a test shortens UNBATCHED_GRACE_S
            self._routing.carried() if self._routing is not None else {}, UNBATCHED_GRACE_S)
        self._intake = MessageIntake(self._bag, self._routing, self._connect, self._stopped,
                                     self.get_logger().error)
        self._lock = self._intake.lock
        self._throttle = NoteThrottle(1.0)
        self._t = TopicTable()
        #: the QoS each topic is subscribed with (topic -> rclpy QoSProfile)
        self.subscription_qos: dict[str, QoSProfile] = self._t.qos
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.status_topic = self.resolve_topic_name(STATUS_TOPIC)
        # the batch writers are transient local (rrr3_common.qos.BATCH_QOS): subscribed so from
        # the start, no QoS switch when they appear (a switch could write a batch twice)
        self._transient_by_design = {self.resolve_topic_name(t) for t in
                                     TRANSIENT_LOCAL_CELL_TOPICS}
        self._transient_by_design.update(self._routing.batch_topics if self._routing else ())
        self._subscribe_wanted(s.topics)
        self._status_pub = None
        if s.status_period > 0:
            from diagnostic_msgs.msg import DiagnosticStatus

            self._status_pub = self.create_publisher(DiagnosticStatus, STATUS_TOPIC, 10)
            self.create_timer(s.status_period, self.publish_status, clock=self._steady)
        self.create_timer(GRAPH_POLL_S, self._poll_graph, clock=self._steady)
        if self.flush_period > 0:
            self.create_timer(0.5 * self.flush_period, self._intake.flush_if_due,
                              clock=self._steady)
        what = "every topic" if self.record_all else f"{len(self._t.waiting())} topics"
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
        found = self._types_from_graph([t for t, v in wanted.items() if v is None],
                                       self.discovery_timeout)
        wanted = {t: found.get(t) if v is None else v for t, v in wanted.items()}
        if self._routing is not None:
            wanted = self._routing.subscribed_instead(wanted, self._bag)
        for topic, msgtype in wanted.items():
            if msgtype is None:
                self._t.pending.append(topic)
                self.get_logger().warning(
                    f"{topic}: no publisher within {self.discovery_timeout:g} s to tell its type; "
                    "it is subscribed as soon as one appears")
                continue
            message_class(msgtype)   # BagReadError (-> RecorderError) for a type not installed
            self._subscribe(topic, msgtype, initial=True)
        if self.record_all:
            self._discover_all()

    def _types_from_graph(self, topics: Sequence[str], timeout: float) -> dict[str, str]:
        return types_from_graph(self.get_topic_names_and_types, topics, timeout,
                                warn=self.get_logger().warning)

    def _desired_qos(self, topic: str, initial: bool) -> QoSProfile:
        """Reliable and volatile, deep queue; adapted as rosbag2 does to the publishers that exist:
        best effort if any publisher is best effort, transient local if all are. Without any
        publisher a cell topic published transient local by design is subscribed so."""
        offers = [(q.reliability == ReliabilityPolicy.BEST_EFFORT,
                   q.durability == DurabilityPolicy.TRANSIENT_LOCAL, int(q.depth))
                  for q in (p.qos_profile for p in self.get_publishers_info_by_topic(topic))]
        best_effort, transient, depth = adapted_qos(
            offers, initial and topic in self._transient_by_design, QUEUE_DEPTH)
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                          reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                                       else ReliabilityPolicy.RELIABLE),
                          durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient
                                      else DurabilityPolicy.VOLATILE))

    def _create_sub(self, rec: RecordedTopic, qos: QoSProfile):
        events = SubscriptionEventCallbacks(
            incompatible_qos=partial(self._on_incompatible, rec.name))
        holder: list[object] = []

        def on_data(data: bytes) -> None:  # raw=True: the serialized message
            self._on_message(rec, holder[0], data)

        sub = self.create_subscription(message_class(rec.msgtype), rec.name, on_data, qos,
                                       raw=True, event_callbacks=events)
        holder.append(sub)
        self._t.subscribed(rec, sub, qos)
        return sub

    def _subscribe(self, topic: str, msgtype: str, initial: bool = False) -> None:
        route = self._routing.route_of(topic) if self._routing is not None else PLAIN
        rec = self._t.add(RecordedTopic(topic, msgtype, route))
        self._bag.add_topic(topic, msgtype)
        rec.qos = self._desired_qos(topic, initial)
        rec.sub = self._create_sub(rec, rec.qos)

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
        if self._unbatched.watching:
            for warning in self._unbatched.check(self._t, self.count_publishers):
                self.get_logger().warning(warning)
        for topic, msgtype in self._types_from_graph(self._t.pending, 0.0).items():
            self._t.pending.remove(topic)
            try:
                message_class(msgtype)
            except BagReadError as exc:
                self.get_logger().error(f"{topic}: {exc}; not recorded")
                continue
            self.get_logger().info(f"{topic}: publisher found ({msgtype}); subscribing")
            self._subscribe(topic, msgtype)
        if self.record_all:
            self._discover_all()
        for rec in list(self._t.records.values()):
            self._adapt(rec)

    def _discover_all(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if not discoverable(name, types, self._t, (self.status_topic,)) or (
                    self._routing is not None
                    and not self._routing.discovered(name, self._t, self._bag)):
                continue
            try:
                message_class(types[0])
            except BagReadError as exc:
                self._t.add(RecordedTopic(name, types[0]))   # remembered: not retried
                self.get_logger().warning(f"{name}: {exc}; not recorded")
                continue
            self._subscribe(name, types[0])

    def _adapt(self, rec: RecordedTopic) -> None:
        """rosbag2's QoS adaptation to publishers that appear after the subscription
        (recorded_topic: a new subscription, the old one kept until it has matched them all)."""
        if rec.sub is None:
            return
        if rec.old_sub is not None:
            if rec.switch_over(rec.sub.get_publisher_count(), self.count_publishers(rec.name),
                               time.monotonic()):
                with self._lock:
                    old = rec.take_old()
                self.destroy_subscription(old)
                self._t.unsubscribed(old)
                rec.end_switch()
            return
        if not self.count_publishers(rec.name):
            return
        want, have = self._desired_qos(rec.name, initial=False), rec.qos
        if not rec.calls_for_switch(want, have):
            return
        self.get_logger().info(
            f"{rec.name}: publishers offer {want.reliability.name.lower()}/"
            f"{want.durability.name.lower()}; re-subscribing (was "
            f"{have.reliability.name.lower()}/{have.durability.name.lower()})")
        with self._lock:
            rec.begin_switch(want, self._create_sub(rec, want), time.monotonic())

    def _connect(self, topic: str, msgtype: str) -> None:
        """The bag's connection of ``topic`` at its first message: the publishers' offered QoS
        and type hash from the graph (BagWriteError if it cannot be added). A batched topic's
        are those of its live publishers; ``setpoint`` without a publisher (the trajectory's
        windows only) takes the window writer's QoS and the installed type's hash."""
        pubs = self.get_publishers_info_by_topic(topic)
        rihs01 = str(pubs[0].topic_type_hash) if pubs else ""
        writer = self._routing.window_writer_of(topic) if self._routing is not None else None
        if not pubs and writer is not None:
            pubs = self.get_publishers_info_by_topic(writer)
        self._bag.connect(topic, msgtype, [qos_from_rclpy(p.qos_profile) for p in pubs], rihs01)
        self.get_logger().info(f"first message on {topic} ({msgtype}): recording it")

    def _on_message(self, rec: RecordedTopic, sub, data: bytes) -> None:
        notes = self._intake.receive(rec, sub, data, self.get_clock().now().nanoseconds)
        if notes:
            for note in self._throttle.passed(notes):  # gaps, garbled, lost: each kind 1/s
                self.get_logger().warning(note.text)

    def _stopped(self, reason: str, written: int) -> None:
        """A write error stopped the recording (the intake finalises next): unsubscribe."""
        self.get_logger().error(f"recorder stopped: {reason}; {written} messages were "
                                "written before the error and are kept")
        for sub in self._t.take_subscriptions():
            self.destroy_subscription(sub)

    # ----------------------------------------------------------------------------------- public

    @property
    def topics(self) -> dict[str, str]:
        """The recorded topics (absolute names) -> type ('pkg/msg/Type'); topics still waiting
        for a publisher to tell their type are in ``pending_topics``."""
        return self._t.types()

    @property
    def pending_topics(self) -> list[str]:
        """Named topics not yet subscribed: no publisher has told their type yet."""
        return list(self._t.pending)

    def coverage(self) -> dict[str, Any]:
        """Live coverage per per-step topic (coverage.GapTracker summaries: highest step,
        count, missing, gaps, repeats), plus the dt [ns] learnt (None before any step > 0)."""
        with self._lock:
            return self._bag.coverage.summary()

    def publish_status(self) -> None:
        """One diagnostic_msgs/DiagnosticStatus on ``recorder/status``: level WARN once a step is
        missing on a per-step topic, or a batch was garbled or lost; values per topic
        ``count missing gaps``, per batch topic ``received garbled lost``."""
        if self._status_pub is None or self._bag.closed:
            return
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        warn, message, values = status_summary(self.coverage(), self.counts, self.batch_summary())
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
            return {} if self._routing is None else self._routing.summary()

    def stream_subscriptions(self) -> list[Any]:
        """The subscriptions recording now (a copy; two for a topic during a QoS switch)."""
        return self._t.subscriptions()

    def matched_publishers(self, topic: str) -> int:
        """How many publishers the recorder's subscription on ``topic`` has matched (DDS matching,
        not the graph cache); 0 once the recorder stopped."""
        sub = self._t.subscription_of(topic)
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
        [s]. Bounded (bounded_spin.spin_until_ready): RecorderError naming what is missing after
        ``timeout`` s (wall), or when the recorder stopped (write error). Returns early (not
        ready) once ``stop()`` is true."""
        return spin_until_ready(
            executor, lambda: self.ready_problems(publishers, subscriptions, published),
            lambda: self.error, lambda: self.closed, timeout, stop)

    def drain(
        self, executor, timeout: float = 10.0, patience: int = 20, idle_wait: float = 0.01
    ) -> int:
        """Take what is still queued for the recorder before ``close()``: spin ``executor`` until
        ``patience`` spins in a row (each waiting up to ``idle_wait`` s) wrote nothing, bounded by
        ``timeout`` s wall (RecorderError beyond it; bounded_spin.drain). Returns the messages
        written meanwhile."""
        return drain(executor, lambda: sum(self.counts.values()), lambda: self.closed, timeout,
                     patience, idle_wait)

    @property
    def closed(self) -> bool:
        """True once the bag is finalised (by ``close()`` or after a write error)."""
        return self._bag.closed

    def producer_count(self) -> int:
        """Publishers on the graph of the recorded topics (and of those still waiting for a
        type), the recorder's own excepted (it publishes /rosout and /parameter_events too)."""
        return foreign_publishers(self._t.waiting(), self.get_publishers_info_by_topic,
                                  (self.get_name(), self.get_namespace()))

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
        if self._intake.close():
            self.get_logger().info(f"bag finalised: {self.path} ({sum(self.counts.values())} "
                                   f"messages, {len(self.counts)} topics)")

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

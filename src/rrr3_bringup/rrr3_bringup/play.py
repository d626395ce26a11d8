"""The ``play`` executable: a rosbag2 bag republished into the graph, with /clock, as ``ros2 bag
play --clock`` does (ROS shell of ``rrr3_recording.playback``).

    ros2 run rrr3_bringup play BAG [--ros-args -p rate:=1.0 -p clock:=true -p clock_rate:=100.0
        -p "topics:=['/setpoint', '/platform/pose']" -p start_offset:=0.0 -p loop:=false
        -p delay:=0.0]
    ros2 run rrr3_bringup play --ros-args -p bag:=results/demo/bag

Parameters: config/play.yaml (declared with descriptors; an unknown or bad one exits 2). The bag
is the one command-line argument before ``--ros-args``, or the ``bag`` parameter (both given and
different: refused).

What is published: every topic of the bag (or those of ``topics``) on its recorded name, the
serialized CDR exactly as stored (``publisher.publish(bytes)``: no deserialisation, so header
stamps and payloads are the recorded ones), paced by the recorded receive timestamps divided by
``rate``, with the QoS recorded in the bag's ``offered_qos_profiles`` (playback.qos_spec: a
transient-local topic such as /robot_description or /setpoint stays transient local). With
``clock`` (default) /clock (rosgraph_msgs/Clock, reliable, volatile) carries the bag time
``clock_rate`` times per wall second, from the first message on; the bag's own /clock, if it has
one, is then not played (two clocks would make time jump; ``clock:=false`` plays it like any
topic: for the cell's bags that is the simulation time the header stamps use).

Checked before anything is published (exit 2, ``refused to start: ...``, nothing half-done): the
bag exists and is readable, every topic named is in it (and is not /clock with ``clock``), every
type is installed (its Python message class) and, when the bag records a type hash, equals the
installed type's.
Runs until the last message is published (then waits, bounded, for reliable readers to
acknowledge it, and exits 0), or, with ``loop``, until stopped; SIGINT/SIGTERM exit 0 at any
moment (rrr3_common.entry_point.run_node). On a terminal (stderr a tty) one progress line is
rewritten in place; otherwise nothing but the ROS log.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from rrr3_common.entry_point import run_node
from rrr3_common.params import NodeParameters, load_node_settings
from rrr3_common.qos import wait_for_acks_on_exit
from rrr3_recording.bag_io import message_class, type_description_hash
from rrr3_recording.errors import BagReadError, RecordingError
from rrr3_recording.playback import Due, Playback, QosSpec, normalise_topic, write_tiny_bag

__all__ = ["PlayerNode", "qos_profile", "CLOCK_TOPIC", "CLOCK_QOS", "main"]

CLOCK_TOPIC = "/clock"
#: The player's /clock: reliable (a reliable writer matches reliable and best-effort readers: the
#: cell's nodes subscribe reliable), volatile, the last 100 ticks.
CLOCK_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
#: The longest wait of one spin turn [s wall] (how late an idle player sees a stop request).
SPIN_S = 0.1
#: How often the progress line is rewritten [s wall].
PROGRESS_PERIOD_S = 0.2
#: The bound of the wait for the readers' acknowledgements at the end [s wall].
ACK_TIMEOUT_S = 5.0

_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}
_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE,
                "best_effort": ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {"volatile": DurabilityPolicy.VOLATILE,
               "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}
_LIVELINESS = {"automatic": LivelinessPolicy.AUTOMATIC,
               "manual_by_topic": LivelinessPolicy.MANUAL_BY_TOPIC,
               "system_default": LivelinessPolicy.SYSTEM_DEFAULT}


def qos_profile(spec: QosSpec) -> QoSProfile:
    """The rclpy QoSProfile of a playback.QosSpec (None durations: the middleware's default)."""
    kw: dict[str, Any] = {}
    for field in ("deadline", "lifespan"):
        ns = getattr(spec, f"{field}_ns")
        if ns is not None:
            kw[field] = Duration(nanoseconds=ns)
    if spec.liveliness_lease_ns is not None:
        kw["liveliness_lease_duration"] = Duration(nanoseconds=spec.liveliness_lease_ns)
    return QoSProfile(history=_HISTORY[spec.history], depth=max(1, int(spec.depth)),
                      reliability=_RELIABILITY[spec.reliability],
                      durability=_DURABILITY[spec.durability],
                      liveliness=_LIVELINESS[spec.liveliness],
                      avoid_ros_namespace_conventions=spec.avoid_ros_namespace_conventions, **kw)


def _settings_from_parameters(node: Node, argument: str | None) -> dict[str, Any]:
    """config/play.yaml's entries as ``node``'s ROS parameters (NodeParameters), the bag from
    the command-line ``argument`` or the ``bag`` parameter; with ``smoke_test`` and no bag, a
    tiny bag in a temporary folder (``smoke_dir``)."""
    params = NodeParameters(node)
    params.declare_schema("settings", load_node_settings("rrr3_bringup", "play"))
    params.start()
    s = params.read("settings")
    if argument and s["bag"] and Path(argument) != Path(s["bag"]):
        raise BagReadError(f"play: two bags given: {argument!r} (argument) and {s['bag']!r} "
                           "(parameter bag); give one")
    s["bag"] = argument or s["bag"]
    s["smoke_dir"] = None
    if not s["bag"] and s["smoke_test"]:
        s["smoke_dir"] = tempfile.mkdtemp(prefix="rrr3_play_smoke_")
        s["bag"] = str(write_tiny_bag(Path(s["smoke_dir"]) / "bag"))
    if not s["bag"]:
        raise BagReadError("play: no bag given (ros2 run rrr3_bringup play BAG, or -p bag:=BAG)")
    return s


class PlayerNode(Node):
    """Publishes the messages of a bag on their recorded topics with their recorded QoS, on time
    (module docstring).

    Library use (the keywords are config/play.yaml's; left out: its defaults):
    ``PlayerNode(bag, rate=1.0, clock=True, topics=None, start_offset=0.0, loop=False,
    **node_kwargs)``; then call ``turn(executor)`` until ``done``: each turn publishes what is
    due and spins the executor until the next message or clock tick is due (at most SPIN_S).
    Playback starts at the first turn (plus ``delay``), so a caller can first wait for its
    subscribers to match ``publishers``. from_parameters (the executable): the settings are the
    node's ROS parameters and ``argument`` the command-line bag.
    Raises BagReadError (nothing published, no publisher left) for a bag that cannot be played.
    """

    def __init__(self, bag: str | Path | None = None, *, node_name: str = "play",
                 from_parameters: bool = False, argument: str | None = None,
                 progress: TextIO | None = None, **kwargs: Any) -> None:
        settings_keys = set(load_node_settings("rrr3_bringup", "play").defaults)
        own = {k: kwargs.pop(k) for k in list(kwargs) if k in settings_keys}
        super().__init__(node_name, **kwargs)
        self.smoke_dir: str | None = None
        self._playback: Playback | None = None
        try:
            if from_parameters:
                s = _settings_from_parameters(self, argument)
                self.smoke_dir = s["smoke_dir"]
            else:
                s = {**load_node_settings("rrr3_bringup", "play").defaults, **own,
                     "bag": str(bag) if bag is not None else own.get("bag", "")}
                if not s["bag"]:
                    raise BagReadError("play: no bag given")
            self._start(s, progress)
        except BaseException:
            if self._playback is not None:
                self._playback.close()
            super().destroy_node()
            self.remove_smoke_dir()
            raise

    def _start(self, s: Mapping[str, Any], progress: TextIO | None) -> None:
        self.settings = dict(s)
        self.with_clock = bool(s["clock"])
        topics = [t for t in (s["topics"] or ()) if t]
        if self.with_clock and CLOCK_TOPIC in {normalise_topic(t) for t in topics}:
            raise BagReadError("play: topics names /clock, which clock:=true publishes itself "
                               "(the bag time); -p clock:=false plays the recorded /clock")
        pb = self._playback = Playback(s["bag"], topics, float(s["start_offset"]),
                                       float(s["rate"]), bool(s["loop"]),
                                       exclude=[CLOCK_TOPIC] if self.with_clock else [])
        classes = {}
        for name, info in pb.topics.items():    # every check before the first publisher
            classes[name] = message_class(info.msgtype)
            if info.type_hash.startswith("RIHS01_"):
                try:
                    installed = type_description_hash(info.msgtype)
                except BagReadError:     # no installed type description: nothing to compare
                    installed = info.type_hash
                if installed != info.type_hash:
                    raise BagReadError(f"play: {name} was recorded as {info.msgtype} of another "
                                       f"definition (type hash {info.type_hash}, installed "
                                       f"{installed}); its bytes would not decode")
        #: topic -> rclpy Publisher, one per played topic (and /clock with ``clock``)
        self.publishers_by_topic: dict[str, Any] = {
            name: self.create_publisher(classes[name], name, qos_profile(info.qos))
            for name, info in pb.topics.items()}
        self._clock_pub = None
        if self.with_clock:
            from rosgraph_msgs.msg import Clock

            self._clock_pub = self.publishers_by_topic[CLOCK_TOPIC] = self.create_publisher(
                Clock, CLOCK_TOPIC, CLOCK_QOS)
            self._clock_msg = Clock()
        self._period_ns = round(1e9 / float(s["clock_rate"]))
        self._delay_ns = round(float(s["delay"]) * 1e9)
        self._events = pb.events()
        self._next: Due | None = next(self._events, None)
        self._t0: int | None = None
        self._next_tick = 0
        #: messages published so far (the clock's not counted), and the clock ticks
        self.published = 0
        self.ticks = 0
        self.done = False
        self._progress = progress if progress is not None else (
            sys.stderr if sys.stderr.isatty() else None)
        self._progress_due = 0.0
        log = self.get_logger()
        dropped = " (its /clock is not played: clock:=true publishes the bag time)" if (
            self.with_clock and CLOCK_TOPIC in pb.bag_topics) else ""
        log.info(f"playing {pb.path}: {pb.count} messages on {len(pb.topics)} topics, "
                 f"{pb.span_ns / 1e9:.3f} s of bag time from {float(s['start_offset']):g} s at "
                 f"rate {pb.rate:g}{', looping' if pb.loop else ''}"
                 f"{', with /clock' if self.with_clock else ''}{dropped}")
        for name, info in pb.topics.items():
            n = f"{info.count} message{'' if info.count == 1 else 's'}"
            log.info(f"  {name} ({info.msgtype}, {n}): {info.qos.describe()}"
                     + (" (adapted from differing recorded profiles)"
                        if info.qos.adapted and info.count else ""))

    # --------------------------------------------------------------------------- playing

    @property
    def playback(self) -> Playback:
        """The schedule (rrr3_recording.playback.Playback)."""
        assert self._playback is not None  # made by _start
        return self._playback

    @property
    def play_publishers(self) -> list[Any]:
        """The player's publishers (played topics and /clock), e.g. for a recorder's readiness."""
        return list(self.publishers_by_topic.values())

    def _tick(self, t: int) -> None:
        """Publish /clock at bag time ``t`` [ns] (with ``clock``)."""
        if self._clock_pub is None:
            return
        self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = divmod(t, 1_000_000_000)
        self._clock_pub.publish(self._clock_msg)
        self.ticks += 1

    def publish_due(self, now_ns: int | None = None) -> int:
        """Publish every message and clock tick due by ``now_ns`` (time.monotonic_ns), in time
        order; returns the wall offset [ns] of the next one due (-1 once done)."""
        now = time.monotonic_ns() if now_ns is None else now_ns
        if self._t0 is None:
            self._t0 = now + self._delay_ns
        elapsed = now - self._t0
        while not self.done:
            nxt = self._next
            tick_first = self._clock_pub is not None and (
                nxt is None or self._next_tick <= nxt.offset_ns)
            due = self._next_tick if tick_first else (nxt.offset_ns if nxt else -1)
            if due > elapsed:
                return due
            if tick_first:
                self._tick(self.playback.bag_time(self._next_tick))
                self._next_tick += self._period_ns
                continue
            assert nxt is not None
            self.publishers_by_topic[nxt.topic].publish(nxt.data)
            self.published += 1
            self._next = next(self._events, None)
            if self._next is None:
                self._finish(nxt.bag_ns)
        return -1

    def _finish(self, last_bag_ns: int) -> None:
        """The last message is out: a last clock tick at its bag time, the progress line ends."""
        self._tick(last_bag_ns)
        self.done = True
        self.show_progress(force=True)
        if self._progress is not None:
            self._progress.write("\n")
            self._progress.flush()

    def turn(self, executor: Any) -> None:
        """One turn of the spin loop: publish what is due, show progress, spin ``executor`` until
        the next message or tick is due (at most SPIN_S)."""
        if self.done:
            executor.spin_once(timeout_sec=SPIN_S)
            return
        due = self.publish_due()
        self.show_progress()
        if self.done or self._t0 is None:
            return
        wait = (self._t0 + due - time.monotonic_ns()) / 1e9
        executor.spin_once(timeout_sec=min(SPIN_S, max(0.0, wait)))

    def show_progress(self, force: bool = False) -> None:
        """Rewrite the progress line (a terminal only), at most every PROGRESS_PERIOD_S."""
        out = self._progress
        if out is None or self._t0 is None:
            return
        now = time.monotonic()
        if not force and now < self._progress_due:
            return
        self._progress_due = now + PROGRESS_PERIOD_S
        pb = self.playback
        elapsed = max(0, time.monotonic_ns() - self._t0)
        bag_s = (pb.bag_time(elapsed) - pb.start_ns) / 1e9 if not self.done else pb.span_ns / 1e9
        rnd = f", round {elapsed // max(1, pb.round_ns) + 1}" if pb.loop else ""
        out.write(f"\r[play] {bag_s:9.3f} / {pb.span_ns / 1e9:.3f} s of bag time, "
                  f"{self.published} messages{rnd}  ")
        out.flush()

    def wait_for_acks(self, timeout: float = ACK_TIMEOUT_S) -> list[str]:
        """Wait (bounded) until the reliable readers acknowledged everything published; returns
        the topics still not acknowledged (rrr3_common.qos.wait_for_acks_on_exit)."""
        return wait_for_acks_on_exit(self, self.play_publishers, timeout)

    def remove_smoke_dir(self) -> None:
        """Remove the smoke test's temporary folder (if any)."""
        if self.smoke_dir:
            shutil.rmtree(self.smoke_dir, ignore_errors=True)
            self.smoke_dir = None

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        if self._playback is not None:
            self._playback.close()
        super().destroy_node()


# ------------------------------------------------------------------------------------ executable


def _argument(args: Sequence[str] | None) -> str | None:
    """The one command-line bag (before ``--ros-args``); BagReadError for more than one."""
    from rclpy.utilities import remove_ros_args

    own = remove_ros_args(list(sys.argv if args is None else args))[1:]
    if len(own) > 1:
        raise BagReadError(f"play: one bag expected, got {own}")
    return own[0] if own else None


def _on_exit(node: PlayerNode, reason: str) -> None:
    """run_node's on_exit: after the last message, the readers' acknowledgements (bounded);
    a progress line left open ends."""
    if reason == "finished":
        node.wait_for_acks()
    elif node._progress is not None and node._t0 is not None:
        node._progress.write("\n")
        node._progress.flush()
    node.get_logger().info(f"{reason}: {node.published} messages published"
                           + (f", {node.ticks} clock ticks" if node.with_clock else ""))


def main(args: list[str] | None = None) -> int:
    """Entry point (rrr3_common.entry_point.run_node): exit 0 at the bag's end and on
    SIGINT/SIGTERM; 2 for a bad or unknown parameter or a bag that cannot be played (missing,
    unknown topic or type); errors go to the ROS log."""
    made: list[PlayerNode] = []

    def make() -> PlayerNode:
        made.append(PlayerNode(from_parameters=True, argument=_argument(args)))
        return made[-1]

    try:
        return run_node(make, "play", args, startup_errors=(RecordingError, OSError),
                        finished=lambda node: node.done,
                        on_exit=_on_exit,
                        spin_once=lambda node, executor: node.turn(executor))
    finally:
        for node in made:
            node.remove_smoke_dir()


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())

"""Replaying a rosbag2 bag without ROS: what is published when, and with which QoS.

``Playback(bag, topics, start_offset, rate, loop)`` opens a bag (MCAP or sqlite3, ours or any
rosbag2 bag: rosbags' ``AnyReader`` with ``bag_io.fallback_typestore`` for bags without message
definitions) and gives

* ``topics``: the topics to play (name -> ``PlayTopic``: type, recorded type hash, message count,
  the QoS to publish with as a plain ``QosSpec``, from the recorded ``offered_qos_profiles``);
* ``events()``: the messages in recorded order, each a ``Due``: its wall offset from the start of
  playback [ns], topic, the serialized CDR exactly as stored, its bag time (receive timestamp)
  and the loop round; endless with ``loop``;
* ``bag_time(offset_ns)``: the bag time at a wall offset (what /clock carries, as ``ros2 bag play
  --clock`` publishes it).

The schedule: playback starts at bag time ``start = bag start + start_offset``; a message
recorded at bag time t is due at wall offset ``(t - start) / rate``. With ``loop`` round k starts
``k * span / rate`` after the first, ``span`` being the played stretch of the bag (from ``start``
to the bag's end, at least ``MIN_LOOP_SPAN_NS``: a one-message bag does not loop in place).

``qos_spec(profiles)`` is the QoS mapping: one recorded profile (or several that agree on
reliability and durability) is replayed as recorded (history, depth, deadline, lifespan,
liveliness); profiles that disagree are adapted as the recorder adapts its subscriptions (best
effort if any is, transient local only if all are, the largest depth); a topic without recorded
profiles gets reliable, volatile, keep last ``DEFAULT_DEPTH``. A depth the middleware reported as
unknown (0; Fast DDS does so for a remote publisher) becomes ``DEFAULT_DEPTH``.

``write_tiny_bag(path)`` writes a small bag of two topics (a transient-local one among them) for
the executable's smoke test.

Errors are ``BagReadError``, raised before anything is played: no bag, a topic not in the bag, a
start offset past the bag's end, nothing left to play.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .bag_io import ROSBAG2_VERSION, fallback_typestore
from .errors import BagReadError

__all__ = ["QosSpec", "PlayTopic", "Due", "Playback", "qos_spec", "normalise_topic",
           "DEFAULT_DEPTH", "MIN_LOOP_SPAN_NS", "write_tiny_bag"]

#: Keep-last depth of a topic without a usable recorded depth [messages]: the cell's per-step
#: publishers' depth (rrr3_common.qos.STREAM_DEPTH), so a replay burst is not overwritten before a
#: slow reliable reader took it.
DEFAULT_DEPTH = 1000
#: The shortest loop round [ns of bag time] (a bag of one message, or a start offset at its end).
MIN_LOOP_SPAN_NS = 1_000_000
#: rmw's RMW_DURATION_INFINITE as rosbag2 stores it: (sec, nsec) = (9223372036, 854775807).
_INFINITE_SEC = 9223372036


@dataclass(frozen=True)
class QosSpec:
    """A publisher QoS as plain values (the ROS shell builds the rclpy QoSProfile from it).

    history: 'keep_last' | 'keep_all'; depth (keep_last) >= 1; reliability: 'reliable' |
    'best_effort'; durability: 'volatile' | 'transient_local'; deadline_ns, lifespan_ns,
    liveliness_lease_ns: None = the middleware's default (infinite); liveliness: 'automatic' |
    'manual_by_topic' | 'system_default'; adapted: the recorded profiles disagreed (or there were
    none) and this one was derived from them.
    """

    history: str = "keep_last"
    depth: int = DEFAULT_DEPTH
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int | None = None
    lifespan_ns: int | None = None
    liveliness: str = "system_default"
    liveliness_lease_ns: int | None = None
    avoid_ros_namespace_conventions: bool = False
    adapted: bool = False

    def describe(self) -> str:
        """'reliable/transient_local, keep_last 1' (for logs)."""
        keep = self.history if self.history == "keep_all" else f"{self.history} {self.depth}"
        return f"{self.reliability}/{self.durability}, {keep}"


@dataclass(frozen=True)
class PlayTopic:
    """One topic to play: name, type ('pkg/msg/Type'), the recorded type hash ('' if none),
    messages in the bag, and the QoS to publish with."""

    name: str
    msgtype: str
    type_hash: str
    count: int
    qos: QosSpec


@dataclass(frozen=True)
class Due:
    """One message to publish: at ``offset_ns`` [ns wall] after playback started, on ``topic``,
    the serialized ``data`` as stored, recorded at ``bag_ns`` (bag time), in loop round ``round``
    (0 without loop)."""

    offset_ns: int
    topic: str
    data: bytes
    bag_ns: int
    round: int = 0


def _duration_ns(t: Any) -> int | None:
    """A rosbags QosTime as ns; None for 0 (unspecified) and for the infinite duration."""
    sec, nsec = int(t.sec), int(t.nsec)
    if sec >= _INFINITE_SEC or (sec == 0 and nsec == 0):
        return None
    return sec * 1_000_000_000 + nsec


def _name(member: Any) -> str:
    return str(getattr(member, "name", member)).lower()


def qos_spec(profiles: Sequence[Any]) -> QosSpec:
    """The QoS to replay a topic with, from its recorded offered profiles (rosbags ``Qos``
    tuples, or anything with their fields); see the module docstring."""
    if not profiles:
        return QosSpec(adapted=True)
    rel = {_name(p.reliability) for p in profiles}
    dur = {_name(p.durability) for p in profiles}
    depths = [int(p.depth) for p in profiles]
    keep_all = all(_name(p.history) == "keep_all" for p in profiles)
    depth = max(depths) if max(depths) > 0 else DEFAULT_DEPTH
    consistent = len(rel) == 1 and len(dur) == 1
    if consistent:
        first = profiles[0]
        reliability = "best_effort" if rel == {"best_effort"} else "reliable"
        durability = "transient_local" if dur == {"transient_local"} else "volatile"
        same = all(p[4:] == first[4:] for p in profiles) if isinstance(first, tuple) else True
        live = _name(first.liveliness)
        return QosSpec(history="keep_all" if keep_all else "keep_last", depth=depth,
                       reliability=reliability, durability=durability,
                       deadline_ns=_duration_ns(first.deadline) if same else None,
                       lifespan_ns=_duration_ns(first.lifespan) if same else None,
                       liveliness=(live if same and live in ("automatic", "manual_by_topic")
                                   else "system_default"),
                       liveliness_lease_ns=(_duration_ns(first.liveliness_lease_duration)
                                            if same else None),
                       avoid_ros_namespace_conventions=bool(
                           first.avoid_ros_namespace_conventions))
    return QosSpec(history="keep_all" if keep_all else "keep_last", depth=depth,
                   reliability="best_effort" if "best_effort" in rel else "reliable",
                   durability="transient_local" if dur == {"transient_local"} else "volatile",
                   adapted=True)


def normalise_topic(name: str) -> str:
    """A topic name as stored in bags: absolute ('setpoint' -> '/setpoint')."""
    name = name.strip()
    return name if name.startswith("/") else "/" + name


def _check_number(name: str, value: float, lo: float, lo_open: bool) -> float:
    v = float(value)
    if not math.isfinite(v) or v < lo or (lo_open and v == lo):
        bound = f"> {lo:g}" if lo_open else f">= {lo:g}"
        raise BagReadError(f"playback: {name} must be finite and {bound}, got {value!r}")
    return v


class Playback:
    """The schedule of a bag's replay (module docstring). Holds the bag open until ``close()``
    (a context manager too).

    bag: the rosbag2 directory; topics: names to play (None or empty: every topic of the bag;
    relative names are taken as absolute); exclude: names not to play even when the bag has them
    (e.g. the recorded /clock when the player publishes its own); start_offset [s of bag time,
    >= 0] from the bag's start; rate (> 0): 2.0 plays twice as fast; loop: start again after the
    end, endlessly.
    """

    def __init__(self, bag: str | Path, topics: Iterable[str] | None = None,
                 start_offset: float = 0.0, rate: float = 1.0, loop: bool = False,
                 exclude: Iterable[str] = ()) -> None:
        from rosbags.highlevel import AnyReader, AnyReaderError

        self.rate = _check_number("rate", rate, 0.0, True)
        offset = _check_number("start_offset", start_offset, 0.0, False)
        self.loop = bool(loop)
        self.path = Path(bag)
        if not self.path.is_dir() or not (self.path / "metadata.yaml").is_file():
            raise BagReadError(f"playback: {self.path} is not a rosbag2 bag (no such directory, "
                               "or no metadata.yaml: `ros2 run rrr3_recording reindex` rebuilds "
                               "the metadata of an interrupted recording)")
        self._reader: Any = None
        try:
            self._reader = AnyReader([self.path], default_typestore=fallback_typestore())
            self._reader.open()
        except AnyReaderError as exc:
            raise BagReadError(f"playback: cannot read {self.path}: {exc}") from exc
        try:
            self._select(topics, exclude, offset)
        except BaseException:
            self._reader.close()
            raise

    def _select(self, topics: Iterable[str] | None, exclude: Iterable[str],
                offset: float) -> None:
        reader = self._reader
        conns = list(reader.connections)
        in_bag = sorted({c.topic for c in conns})
        #: every topic of the bag (played or not)
        self.bag_topics: list[str] = in_bag
        wanted = [normalise_topic(t) for t in (topics or ()) if t.strip()]
        missing = [t for t in wanted if t not in in_bag]
        if missing:
            raise BagReadError(f"playback: {missing} not in {self.path}; its topics: "
                               f"{', '.join(in_bag) or 'none'}")
        dropped = {normalise_topic(t) for t in exclude}
        chosen = [c for c in conns if (not wanted or c.topic in wanted) and c.topic not in dropped]
        by_topic: dict[str, list[Any]] = {}
        for c in chosen:
            by_topic.setdefault(c.topic, []).append(c)
        infos = {}
        for topic, cs in by_topic.items():
            types = sorted({c.msgtype for c in cs})
            if len(types) > 1:
                raise BagReadError(f"playback: {topic} has several types in the bag {types}; "
                                   "a publisher has one")
            profiles = [q for c in cs for q in getattr(c.ext, "offered_qos_profiles", []) or []]
            infos[topic] = PlayTopic(topic, types[0], next((c.digest for c in cs if c.digest), ""),
                                     sum(int(c.msgcount) for c in cs), qos_spec(profiles))
        self.topics: dict[str, PlayTopic] = infos
        self._conns = chosen
        self.bag_start_ns = int(reader.start_time)
        #: the bag's last receive time (rosbags' end_time is one past it)
        self.bag_end_ns = max(int(reader.end_time) - 1, self.bag_start_ns)
        self.start_ns = self.bag_start_ns + round(offset * 1e9)
        if self.start_ns > self.bag_end_ns:
            raise BagReadError(f"playback: start_offset {offset:g} s is past the end of "
                               f"{self.path} ({(self.bag_end_ns - self.bag_start_ns) / 1e9:g} s "
                               "long)")
        self.span_ns = max(self.bag_end_ns - self.start_ns, MIN_LOOP_SPAN_NS)
        #: messages of one round (the chosen topics from start_offset on)
        self.count = (sum(int(c.msgcount) for c in chosen) if self.start_ns == self.bag_start_ns
                      else sum(1 for _ in self._raw()))
        if not self.count:
            raise BagReadError(f"playback: nothing to play in {self.path} from "
                               f"{offset:g} s on (topics {sorted(infos) or 'none'})")

    def _raw(self) -> Iterator[tuple[str, int, bytes]]:
        for conn, t, data in self._reader.messages(connections=self._conns, start=self.start_ns):
            yield conn.topic, int(t), bytes(data)

    def wall_offset_ns(self, bag_ns: int, round_: int = 0) -> int:
        """The wall offset [ns] at which a message of bag time ``bag_ns`` is due in round
        ``round_``."""
        return round((round_ * self.span_ns + (bag_ns - self.start_ns)) / self.rate)

    @property
    def round_ns(self) -> int:
        """Wall length of one round [ns] (the played span divided by the rate)."""
        return round(self.span_ns / self.rate)

    def bag_time(self, offset_ns: int) -> int:
        """The bag time [ns] at wall offset ``offset_ns`` (>= 0) since playback started: start +
        offset x rate, wrapped into the round with ``loop``, held at the end without."""
        t = round(max(0, int(offset_ns)) * self.rate)
        if self.loop:
            return self.start_ns + t % self.span_ns
        return self.start_ns + min(t, self.bag_end_ns - self.start_ns)

    def events(self) -> Iterator[Due]:
        """The messages to publish, in recorded order, each with its due wall offset; once
        (``count`` of them) or, with ``loop``, endlessly."""
        k = 0
        while True:
            for topic, t, data in self._raw():
                yield Due(self.wall_offset_ns(t, k), topic, data, t, k)
            if not self.loop:
                return
            k += 1

    def close(self) -> None:
        """Close the bag (idempotent)."""
        reader, self._reader = getattr(self, "_reader", None), None
        if reader is not None:
            reader.close()

    def __enter__(self) -> Playback:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def write_tiny_bag(path: str | Path, messages: int = 10, period_ns: int = 10_000_000) -> Path:
    """A small MCAP bag at ``path``: ``messages`` std_msgs/String on /smoke every ``period_ns``
    (volatile) and one on /smoke_latched (transient local, keep last 1); returns the path."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    string = store.types["std_msgs/msg/String"]
    inf = QosTime(_INFINITE_SEC, 854775807)

    def qos(durability: QosDurability, depth: int) -> Qos:
        return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, durability, inf, inf,
                   QosLiveliness.AUTOMATIC, inf, False)

    out = Path(path)
    writer = Writer(out, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        latched = writer.add_connection("/smoke_latched", string.__msgtype__, typestore=store,
                                        offered_qos_profiles=[qos(QosDurability.TRANSIENT_LOCAL,
                                                                  1)])
        smoke = writer.add_connection("/smoke", string.__msgtype__, typestore=store,
                                      offered_qos_profiles=[qos(QosDurability.VOLATILE, 10)])
        t0 = 1_000_000_000
        writer.write(latched, t0, store.serialize_cdr(string(data="latched"), string.__msgtype__))
        for k in range(messages):
            writer.write(smoke, t0 + k * period_ns,
                         store.serialize_cdr(string(data=f"m{k}"), string.__msgtype__))
    finally:
        writer.close()
    return out

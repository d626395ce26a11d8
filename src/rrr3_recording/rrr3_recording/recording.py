"""The recorder's core without ROS: one rosbag2 bag being written from serialized messages.

``BagRecording`` opens the bag (rosbags.rosbag2.Writer, metadata format version 9 as Jazzy
writes it) at a path that must not exist (unless ``overwrite``, and then only a bag directory is
replaced), adds one connection per topic (type, message definition, RIHS01 hash, the publishers'
offered QoS), writes the CDR payloads as received with their receive stamps, counts them, follows
the per-step topics' live coverage (``coverage.StepCoverage``: gaps as they open), keeps at most
``flush_period`` of data in memory (MCAP chunk closed and flushed, sqlite3 committed: a SIGKILL
loses about that much, ``reindex`` recovers the rest) and finalises with the coverage in
``custom_data`` (``COVERAGE_KEY``). ``SwitchDedup`` writes once what two subscriptions of one
topic both deliver while the recorder replaces one by the other (a QoS switch). ``wanted_topics``
resolves the topic list, ``ready_problems`` says what the recorder could still miss (the
publishers and subscriptions are duck-typed: ``topic_name``, ``get_subscription_count()``),
``adapted_qos`` is rosbag2's QoS adaptation to the publishers' offers, ``status_summary`` the
content of the recorder's status.

``recorder.RecorderNode`` is its ROS shell (subscriptions, QoS adaptation, graph polls, status,
readiness); the shell holds the lock: these classes are not thread-safe themselves.
"""

from __future__ import annotations

import json
import shutil
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .bag_io import (
    ROSBAG2_VERSION,
    SAMPLE_SOURCE_TYPES,
    SAMPLED_TYPES,
    STAMPED_TYPES,
    STEPPED_TYPES,
    cdr_stamp_step,
    message_definition,
    type_description_hash,
)
from .coverage import Gap, StepCoverage
from .errors import BagReadError, BagWriteError, RecorderError

__all__ = ["BagRecording", "SwitchDedup", "STORAGES", "COVERAGE_KEY", "is_bag_dir",
           "prepare_output", "wanted_topics", "ready_problems", "adapted_qos", "status_summary"]

#: Storage plugins: name -> rosbags StoragePlugin member name.
STORAGES = ("mcap", "sqlite3")
#: custom_data key of metadata.yaml holding the live coverage (JSON: topic -> GapTracker summary).
COVERAGE_KEY = "rrr3_recorder.coverage"


def is_bag_dir(path: Path) -> bool:
    """True for a directory that holds only what a rosbag2 bag holds (safe to replace)."""
    entries = list(path.iterdir())
    return all(p.is_file() and (p.name == "metadata.yaml" or p.suffix in (".mcap", ".db3", ".zstd")
                                or p.name.endswith((".db3-shm", ".db3-wal", ".db3-journal",
                                                    ".yaml.tmp"))) for p in entries)


def prepare_output(path: Path, overwrite: bool) -> None:
    """Make room for a bag at ``path``: RecorderError if something is there, unless
    ``overwrite`` and it is a bag directory (then it is removed)."""
    if path.exists() or path.is_symlink():
        if not overwrite:
            raise RecorderError(f"recorder: output {path} exists already; not overwriting it "
                                "(choose another output_dir, or set overwrite to true)")
        if not path.is_dir() or not is_bag_dir(path):
            raise RecorderError(f"recorder: output {path} exists and is not a rosbag2 bag "
                                "directory; refusing to delete it even with overwrite")
        shutil.rmtree(path)


class BagRecording:
    """A bag being written at ``path`` (module docstring). Raises RecorderError when the storage
    is unknown, the output exists (and not ``overwrite``) or cannot be created.

    flush_period [s wall]: at most this much recorded data stays in memory (0: rosbags' own
    chunking, everything on disk at ``finalise``); clock: the wall clock of the flush schedule.
    ``write`` and ``flush`` raise BagWriteError on a write error (full disk); the caller then
    stops and ``finalise``s what was written.
    """

    def __init__(self, path: Path, storage: str = "mcap", overwrite: bool = False,
                 flush_period: float = 0.25, clock: Callable[[], float] = time.monotonic) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

        if storage not in STORAGES:
            raise RecorderError(f"recorder: storage {storage!r} is not one of {STORAGES}")
        self.path = Path(path).absolute()
        self.storage = storage
        self.flush_period = float(flush_period)
        self._clock = clock
        prepare_output(self.path, overwrite)
        #: the rosbags Writer
        self.writer = Writer(self.path, version=ROSBAG2_VERSION,
                             storage_plugin=StoragePlugin[storage.upper()])
        try:
            self.writer.open()
        except (OSError, WriterError) as exc:
            raise RecorderError(f"recorder: cannot create the bag at {self.path}: {exc}") from exc
        self.closed = False
        #: why the recording stopped early (None: it did not)
        self.error: str | None = None
        #: messages written per topic (a topic appears with its first message)
        self.counts: dict[str, int] = {}
        self.coverage = StepCoverage()
        #: further custom_data entries written at ``finalise`` (key -> string)
        self.custom_data: dict[str, str] = {}
        self._connections: dict[str, Any] = {}
        self._with_step: dict[str, bool] = {}
        self._flushed_at = clock()
        self._unflushed = 0

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Announce ``topic`` ('pkg/msg/Type'): a per-step type's coverage is followed from step 0
        (the step field of STEPPED_TYPES, the stamp on the dt grid for STAMPED_TYPES), a
        per-sample type's (SAMPLED_TYPES) against the samples, whose stride the
        SAMPLE_SOURCE_TYPES' steps tell (coverage.StepCoverage)."""
        if msgtype in STEPPED_TYPES or msgtype in STAMPED_TYPES:
            self._with_step[topic] = msgtype in STEPPED_TYPES
            self.coverage.watch(topic, sampled=msgtype in SAMPLED_TYPES,
                                source=msgtype in SAMPLE_SOURCE_TYPES)

    def connected(self, topic: str) -> bool:
        """True once ``topic`` has its connection (its first message came)."""
        return topic in self._connections

    def connect(self, topic: str, msgtype: str, offered_qos_profiles: Sequence[Any] = (),
                rihs01: str = "") -> None:
        """Add ``topic``'s connection: its message definition (the installed .msg text),
        ``rihs01`` (the publisher's type hash; '' or not RIHS01: the installed type description's)
        and the publishers' offered QoS (rosbags Qos). BagWriteError when it cannot be added."""
        try:
            if not rihs01.startswith("RIHS01_"):
                rihs01 = type_description_hash(msgtype)
            conn = self.writer.add_connection(
                topic, msgtype, msgdef=message_definition(msgtype), rihs01=rihs01,
                serialization_format="cdr", offered_qos_profiles=list(offered_qos_profiles))
        except OSError as exc:
            raise BagWriteError(f"cannot write to {self.path}: {exc}") from exc
        except (BagReadError, ValueError) as exc:
            raise BagWriteError(f"cannot add {topic} to the bag: {exc}") from exc
        self._connections[topic] = conn
        self.counts[topic] = 0

    def write(self, topic: str, stamp_ns: int, data: bytes) -> list[Gap]:
        """Write one serialized message of the connected ``topic``, received at ``stamp_ns``;
        returns the coverage gaps it opened. BagWriteError on a write error."""
        try:
            self.writer.write(self._connections[topic], stamp_ns, data)
        except OSError as exc:
            raise BagWriteError(f"cannot write to {self.path}: {exc}") from exc
        self.counts[topic] += 1
        self._unflushed += 1
        if topic not in self._with_step:
            return []
        try:
            stamp, step = cdr_stamp_step(data, self._with_step[topic])
        except ValueError:
            return []
        return self.coverage.add(topic, stamp, step)

    def flush_due(self) -> bool:
        """True when ``flush_period`` (> 0) has passed since the last flush."""
        return self.flush_period > 0 and self._clock() - self._flushed_at >= self.flush_period

    def flush(self) -> None:
        """Put what is written on disk: MCAP chunk closed and written, sqlite3 committed. After
        this a SIGKILL loses nothing already written (``reindex`` recovers it). BagWriteError
        on a write error."""
        self._flushed_at = self._clock()
        if not self._unflushed:
            return
        storage: Any = getattr(self.writer, "storage", None)
        try:
            if hasattr(storage, "close_chunk"):          # rosbags McapWriter
                if storage.chunk.bio.tell():
                    storage.close_chunk()
                storage.bio.flush()
            elif hasattr(storage, "conn"):               # rosbags Sqlite3Writer
                storage.conn.commit()
        except OSError as exc:
            raise BagWriteError(f"cannot write to {self.path}: {exc}") from exc
        self._unflushed = 0

    def finalise(self) -> str | None:
        """Close the bag (metadata.yaml with the coverage in custom_data, MCAP summary, sqlite3
        commit); idempotent. Returns why finalising failed (the writer is then aborted and the
        flushed data remain for ``reindex``; ``error`` says so unless it held a reason already),
        None when it did not."""
        if self.closed:
            return None
        self.closed = True
        try:
            self.writer.set_custom_data(COVERAGE_KEY, json.dumps(self.coverage.summary(),
                                                                 separators=(",", ":")))
            for key, value in self.custom_data.items():
                self.writer.set_custom_data(key, value)
            self.writer.close()
        except OSError as exc:
            self.error = self.error or f"cannot finalise {self.path}: {exc}"
            self.writer.abort()
            return str(exc)
        return None

    def abort(self) -> None:
        """End a recording that never started (its node could not be made): close the writer,
        or abort it when even that fails."""
        try:
            self.writer.close()
        except Exception:  # noqa: BLE001 - best effort on a failed start
            self.writer.abort()
        self.closed = True

    @property
    def total(self) -> int:
        """Messages written, every topic."""
        return sum(self.counts.values())


class SwitchDedup:
    """While two subscriptions of one topic both deliver (the recorder replaces one by another
    with other QoS), write each message once: a delivery that the other subscription has already
    delivered (same payload, counted) is dropped. ``subscriptions``: their ids."""

    def __init__(self, *subscriptions: int) -> None:
        self._seen: dict[int, Counter] = {s: Counter() for s in subscriptions}

    def first_delivery(self, subscription: int, data: bytes) -> bool:
        """True when this delivery of ``data`` by ``subscription`` is to be written (counted);
        False when the other subscription wrote it already (its count taken back). A
        subscription the switch does not know always writes."""
        if subscription not in self._seen:
            return True
        for key, other in self._seen.items():
            if key != subscription and other[data] > 0:
                other[data] -= 1
                return False
        self._seen[subscription][data] += 1
        return True


def wanted_topics(topics: None | Sequence[str] | Mapping[str, str],
                  resolve: Callable[[str], str],
                  cell_topics: Mapping[str, str]) -> dict[str, str | None]:
    """The topics to record, full names (``resolve``: the node's name resolution) -> type
    ('pkg/msg/Type'; None: not a cell topic, its type is to be read from the graph).

    topics: None (every cell topic, relative names), a list of names, or a mapping name -> type.
    cell_topics: absolute cell topic names -> type; a listed name matches a cell topic by its
    resolved name (in the node's namespace) or by the absolute name itself."""
    if topics is None:
        topics = {name.lstrip("/"): typ for name, typ in cell_topics.items()}
    cell: dict[str, str] = {}
    for name, typ in cell_topics.items():
        cell[resolve(name.lstrip("/"))] = typ
        cell.setdefault(name, typ)
    if isinstance(topics, Mapping):
        return {resolve(str(k)): str(v) for k, v in topics.items()}
    return {full: cell.get(full) for full in (resolve(str(k)) for k in topics)}


def ready_problems(topics: Sequence[str], counts: Mapping[str, int],
                   matched: Callable[[str], int], publishers: Sequence[Any],
                   subscriptions: Sequence[Any] = (),
                   published: Mapping[str, int] | None = None) -> list[str]:
    """Why the recorder could still miss a message of ``publishers`` ([] = it cannot).

    topics: the recorded topics; counts: messages written per topic; matched(topic): how many
    publishers the recorder's subscription on ``topic`` has matched. publishers: the producers'
    publishers (any topic; only recorded topics count); subscriptions: every other subscription
    of those producers (their publishers must also have matched them, so that nothing is sent
    before the whole graph listens); published: topic -> messages published so far (e.g. a
    transient-local history sent before the recorder existed): the recorder must have written
    that many. For each recorded topic: the recorder's subscription has matched every publisher,
    and each publisher has matched the recorder and every given subscription of its topic.
    """
    problems = []
    published = dict(published or {})
    for topic in topics:
        pubs = [p for p in publishers if p.topic_name == topic]
        n_subs = 1 + sum(1 for s in subscriptions if s.topic_name == topic)
        got_pubs = matched(topic)
        if got_pubs < len(pubs):
            problems.append(f"{topic}: the recorder matched {got_pubs} of {len(pubs)} publishers")
        for p in pubs:
            got = p.get_subscription_count()
            if got < n_subs:
                problems.append(f"{topic}: a publisher matched {got} of {n_subs} subscriptions")
        want = published.get(topic, 0)
        if counts.get(topic, 0) < want:
            problems.append(f"{topic}: {counts.get(topic, 0)} of the {want} messages published "
                            "so far recorded")
    return problems


def adapted_qos(offers: Sequence[tuple[bool, bool, int]], transient_by_design: bool,
                depth: int) -> tuple[bool, bool, int]:
    """rosbag2's adaptation of a recording subscription to the publishers there are, each offer
    (best effort, transient local, kept depth): reliable unless a publisher is best effort;
    transient local if every publisher is (then at least twice their kept depth), volatile
    otherwise; without a publisher transient local when the topic is published so by design.
    depth: the subscription's own queue depth. Returns (best effort, transient local, depth)."""
    if not offers:
        return False, bool(transient_by_design), depth
    best_effort = any(o[0] for o in offers)
    if all(o[1] for o in offers):
        return best_effort, True, max(depth, 2 * sum(int(o[2]) for o in offers))
    return best_effort, False, depth


def status_summary(coverage: Mapping[str, Any], counts: Mapping[str, int],
                   batches: Mapping[str, Mapping[str, int]] | None = None,
                   ) -> tuple[bool, str, list[tuple[str, str]]]:
    """The recorder's status from its ``coverage`` (BagRecording.coverage.summary()),
    ``counts`` and ``batches`` (its batch counters, batch_routing.BatchRouting.summary()):
    (warn: a step is missing on a per-step topic or a batch was garbled or lost, the message,
    per topic (topic, 'count=.. missing=.. gaps=..') and per batch topic (topic,
    '.. batches .. garbled .. lost'))."""
    message = (f"{sum(counts.values())} messages, {len(counts)} topics, "
               f"{coverage['gaps']} gaps, {coverage['missing']} steps missing")
    values = [(t, f"count={v['count']} missing={v['missing']} gaps={v['gap_count']}")
              for t, v in coverage["topics"].items()]
    batches = batches or {}
    values += [(t, f"{b['received']} batches {b['garbled']} garbled {b['lost']} lost")
               for t, b in batches.items()]
    warn = bool(coverage["missing"]) or any(b["garbled"] or b["lost"] for b in batches.values())
    return warn, message, values

"""Batches of per-step messages into the bag's per-step messages (no ROS: rosbags only).

A simulator with ``record_batch_steps`` publishes its data topics' messages of a span of steps
as one rrr3_msgs/SimulatorBatch on ``simulator/batch``, a controller with
``status_batch_samples`` its statuses as one rrr3_msgs/ControllerStatusBatch on
``controller/batch`` (docs/recording.md, "Batches"). A recorder with ``batches`` subscribes to
those instead of the per-step topics and writes each batch's messages into the bag one by one,
on their own topics with their own types: the bag then holds what a recorder of the per-step
topics writes (the same messages in the same order per topic, the same field values; the
padding bytes of the CDR are zeros here, where rclpy leaves whatever its buffer held).

    BATCH_TOPICS       batch topic (relative) -> batch type
    BATCH_FIELDS       batch type -> ((field, per-step topic (relative), element type), ...)
    BATCHED_TOPICS     per-step topic (relative) -> (its batch topic, its type)
    BatchExpander      expand(batch topic, CDR, receive stamp) -> [Expanded(topic, ...)]

``BatchExpander.expand`` cuts each message's CDR out of the batch's without deserialising
(``cdr_split.CdrSplitter``: the bytes rosbags' serialisation of the message gives, checked as
rosbags' deserialiser checks the batch; SimulatorBatch's clock, state, platform and disturbance
come as columns, each row made into its message's CDR at once, ``column_rows``), numbers it
(``sequence``: a gap counts the batches lost, ``lost``) and gives each message a log time: the
batch's receive time moved back by the distance of its stamp to the batch's last stamp (in real
time about when it was published), and later than the topic's previous message, so the
per-topic order is the publishing order. A batch it cannot read
raises ``BatchError`` (counted in ``garbled``); the caller logs it and goes on.

The trajectory's setpoints ahead of need come the same way: ``SetpointWindows`` expands each
rrr3_msgs/CartesianSetpointWindow of ``setpoint/window`` (flat arrays, 3 values per stamp) into
the per-step rrr3_msgs/CartesianSetpoint messages the trajectory's stream (``setpoint``) carries
for the same stamps (header stamp, empty frame_id, pose, velocity, acceleration: the same values).
The stream's own messages pass the same filter (``take_stream``): a stamp at or before the last
one written (from either) is not written again, only counted (``repeated``), so that a
trajectory publishing both gives one ``setpoint`` per stamp. A window it cannot read raises
``BatchError`` (counted in ``garbled``).

    WINDOW_TOPIC, WINDOW_TYPE, SETPOINT_TOPIC, SETPOINT_TYPE
    SetpointWindows    expand(CDR, receive stamp) -> [Expanded(setpoint topic, ...)]
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np

from .cdr_split import CdrSplitter

__all__ = ["BATCH_KEY", "BATCH_TOPICS", "BATCH_FIELDS", "BATCHED_TOPICS", "BATCH_TYPE_NAMES",
           "BatchError", "Expanded", "BatchExpander", "WINDOW_TOPIC", "WINDOW_TYPE",
           "SETPOINT_TOPIC", "SETPOINT_TYPE", "SetpointWindows", "ROW_LAYOUTS", "column_rows"]

#: custom_data key of metadata.yaml holding a batched recording's counts (JSON: batch topic ->
#: received, garbled, lost, messages).
BATCH_KEY = "rrr3_recorder.batches"
#: Batch topics (relative names) -> their type.
BATCH_TOPICS: Mapping[str, str] = {
    "simulator/batch": "rrr3_msgs/msg/SimulatorBatch",
    "controller/batch": "rrr3_msgs/msg/ControllerStatusBatch",
}
#: The rrr3_msgs batch types' names (the typestore registers them).
BATCH_TYPE_NAMES = ("SimulatorBatch", "ControllerStatusBatch")
#: Each batch type's array fields: (field, per-step topic (relative), element type).
BATCH_FIELDS: Mapping[str, tuple[tuple[str, str, str], ...]] = {
    "rrr3_msgs/msg/SimulatorBatch": (
        ("clock", "clock", "rosgraph_msgs/msg/Clock"),
        ("state", "actuators/state", "rrr3_msgs/msg/ActuatorState"),
        ("platform", "platform/state", "rrr3_msgs/msg/PlatformState"),
        ("disturbance", "disturbance", "rrr3_msgs/msg/Disturbance"),
        ("commands", "actuators/command", "rrr3_msgs/msg/TorqueCommand"),
        ("joint_states", "joint_states", "sensor_msgs/msg/JointState"),
        ("status", "simulator/status", "rrr3_msgs/msg/SimulatorStatus"),
    ),
    "rrr3_msgs/msg/ControllerStatusBatch": (
        ("status", "controller/status", "rrr3_msgs/msg/ControllerStatus"),
    ),
}
#: Per-step topic (relative) -> (the batch topic that carries it, its type).
BATCHED_TOPICS: Mapping[str, tuple[str, str]] = {
    topic: (batch_topic, typ)
    for batch_topic, batch_type in BATCH_TOPICS.items()
    for _field, topic, typ in BATCH_FIELDS[batch_type]
}


#: The trajectory's window topic (relative) and type.
WINDOW_TOPIC = "setpoint/window"
WINDOW_TYPE = "rrr3_msgs/msg/CartesianSetpointWindow"
#: The per-step topic (relative) a window's setpoints are written on, and its type.
SETPOINT_TOPIC = "setpoint"
SETPOINT_TYPE = "rrr3_msgs/msg/CartesianSetpoint"
_NS = 1_000_000_000
#: the stamp (builtin_interfaces/Time) at the start of a per-step message's CDR body
_STAMP = struct.Struct("<iI")


class BatchError(ValueError):
    """A batch that cannot be expanded (garbled CDR, a wrong type)."""


class Expanded(NamedTuple):
    """One per-step message of a batch: topic (full name), type, log time [ns], CDR."""

    topic: str
    msgtype: str
    log_ns: int
    data: bytes


def _stamp_ns(msg: Any) -> int:
    stamp = msg.clock if hasattr(msg, "clock") else msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


#: Column groups: SimulatorBatch's clock, state, platform and disturbance rows, and a setpoint
#: window's setpoints. Each row becomes the CDR (little endian) of one message of a fixed form,
#: built for all rows at once as a packed numpy record: encapsulation, header stamp (sec,
#: nanosec), frame_id (length 1, its NUL and 3 bytes of padding to the 8-byte alignment that
#: follows), then the fields in order (BatchExpander and SetpointWindows check their groups'
#: layouts against rosbags' serialisation at construction).
_HEAD = [("enc", "<u4"), ("sec", "<i4"), ("nanosec", "<u4"), ("frame_id", "<u4"), ("nul", "<u4")]
_V3 = ("<f8", (3,))
_MOTION = np.dtype(_HEAD + [("pose", *_V3), ("velocity", *_V3), ("acceleration", *_V3)])
ROW_LAYOUTS: Mapping[str, np.dtype] = {
    "clock": np.dtype([("enc", "<u4"), ("sec", "<i4"), ("nanosec", "<u4")]),
    "state": np.dtype(_HEAD + [("step", "<u8"), ("session", "<u8"), ("position", *_V3),
                               ("velocity", *_V3), ("acceleration", *_V3), ("effort", *_V3)]),
    "platform": _MOTION,
    "disturbance": np.dtype(_HEAD + [("effort", *_V3), ("model", "<u4")]),
    "setpoint": _MOTION,
}
#: column group -> its stamp column and (record field, column) of its other columns
_COLUMNS: Mapping[str, tuple[str, tuple[tuple[str, str], ...]]] = {
    "clock": ("clock_ns", ()),
    "state": ("state_ns", (("step", "state_step"), ("position", "state_position"),
                           ("velocity", "state_velocity"),
                           ("acceleration", "state_acceleration"),
                           ("effort", "state_effort"))),
    "platform": ("platform_ns", (("pose", "platform_pose"), ("velocity", "platform_velocity"),
                                 ("acceleration", "platform_acceleration"))),
    "disturbance": ("disturbance_ns", (("effort", "disturbance_effort"),)),
    "setpoint": ("stamp_ns", (("pose", "pose"), ("velocity", "velocity"),
                              ("acceleration", "acceleration"))),
}
_LE_ENCAPSULATION = 0x100  # b"\x00\x01\x00\x00" as a little-endian uint32


def column_rows(group: str, values: Mapping[str, Any]) -> list[bytes]:
    """The CDR of each row of column group ``group`` ('clock', 'state', 'platform',
    'disturbance' of a split SimulatorBatch's ``values``, cdr_split: field -> value, the columns
    as numpy arrays; 'setpoint' of a CartesianSetpointWindow's stamp_ns, pose, velocity,
    acceleration); ValueError when the columns' lengths disagree."""
    layout = ROW_LAYOUTS[group]
    stamp_column, columns = _COLUMNS[group]
    ns = np.asarray(values[stamp_column], dtype=np.int64)
    n = len(ns)
    rows = np.zeros(n, layout)
    rows["enc"] = _LE_ENCAPSULATION
    rows["sec"], rows["nanosec"] = np.divmod(ns, _NS)
    if "frame_id" in (layout.names or ()):
        rows["frame_id"] = 1
    for field, column in columns:
        col = values[column]
        shape = layout[field].shape
        if len(col) != n * (shape[0] if shape else 1):
            raise ValueError(f"{column} holds {len(col)} values for {n} rows of {group}")
        rows[field] = np.asarray(col).reshape((n, *shape))
    suffix = b""
    if group == "state":
        rows["session"] = values["session"]
    elif group == "disturbance":
        suffix = str(values["disturbance_model"]).encode() + b"\x00"
        rows["model"] = len(suffix)
    data, size = rows.tobytes(), layout.itemsize
    return [data[i * size:(i + 1) * size] + suffix for i in range(n)]


def _check_row_layouts(typestore: Any, groups: tuple[str, ...]) -> None:
    """BatchError unless ``column_rows`` gives rosbags' serialisation of the message of each of
    ``groups``."""
    t = typestore.types
    stamp = t["builtin_interfaces/msg/Time"](sec=12, nanosec=345_000_000)
    header = t["std_msgs/msg/Header"](stamp=stamp, frame_id="")
    v = np.array([0.5, -1.25, 2.0])
    ns = [12_345_000_000]
    cases: dict[str, tuple[Any, str, dict[str, Any]]] = {
        "clock": (t["rosgraph_msgs/msg/Clock"](clock=stamp), "rosgraph_msgs/msg/Clock",
                  {"clock_ns": ns}),
        "state": (t["rrr3_msgs/msg/ActuatorState"](header=header, step=7, session=99, position=v,
                                                   velocity=v + 1, acceleration=v + 2,
                                                   effort=v + 3),
                  "rrr3_msgs/msg/ActuatorState",
                  {"state_ns": ns, "state_step": [7], "session": 99, "state_position": v,
                   "state_velocity": v + 1, "state_acceleration": v + 2, "state_effort": v + 3}),
        "platform": (t["rrr3_msgs/msg/PlatformState"](header=header, pose=v, velocity=v + 1,
                                                      acceleration=v + 2),
                     "rrr3_msgs/msg/PlatformState",
                     {"platform_ns": ns, "platform_pose": v, "platform_velocity": v + 1,
                      "platform_acceleration": v + 2}),
        "disturbance": (t["rrr3_msgs/msg/Disturbance"](header=header, effort=v,
                                                       model="harmonic"),
                        "rrr3_msgs/msg/Disturbance",
                        {"disturbance_ns": ns, "disturbance_effort": v,
                         "disturbance_model": "harmonic"}),
        "setpoint": (t[SETPOINT_TYPE](header=header, pose=v, velocity=v + 1, acceleration=v + 2),
                     SETPOINT_TYPE, {"stamp_ns": ns, "pose": v, "velocity": v + 1,
                                     "acceleration": v + 2}),
    }
    for group in groups:
        msg, msgtype, values = cases[group]
        if column_rows(group, values) != [bytes(typestore.serialize_cdr(msg, msgtype))]:
            raise BatchError(f"the {group} row layout is not rosbags' CDR of {msgtype}")


class BatchExpander:
    """Expands the batches of the batch topics (module docstring).

    typestore: a rosbags typestore that knows the batch types and their elements
    (bag_io.fallback_typestore); resolve: relative topic name -> full name (the recorder's
    namespace). ``received``, ``garbled``, ``lost`` and ``messages`` count per batch topic (full
    name): batches expanded, batches refused, batches missing by their sequence numbers,
    messages given out."""

    def __init__(self, typestore: Any, resolve: Callable[[str], str] = lambda t: "/" + t) -> None:
        self._store = typestore
        #: batch topic (full) -> (batch type, ((field, per-step topic (full), type), ...))
        self.layouts: dict[str, tuple[str, tuple[tuple[str, str, str], ...]]] = {
            resolve(t): (typ, tuple((f, resolve(topic), et) for f, topic, et in BATCH_FIELDS[typ]))
            for t, typ in BATCH_TOPICS.items()}
        missing = [typ for typ, _ in self.layouts.values() if typ not in typestore.types]
        if missing:
            raise BatchError(f"the typestore does not know {missing} (rrr3_msgs not installed "
                             "or older than the recorder?)")
        #: batch type -> its CDR splitter (cdr_split: the elements' CDR without deserialising)
        self._splitters = {typ: CdrSplitter(typestore, typ) for typ, _ in self.layouts.values()}
        _check_row_layouts(typestore, ("clock", "state", "platform", "disturbance"))
        self.received: dict[str, int] = dict.fromkeys(self.layouts, 0)
        self.garbled: dict[str, int] = dict.fromkeys(self.layouts, 0)
        self.lost: dict[str, int] = dict.fromkeys(self.layouts, 0)
        self.messages: dict[str, int] = dict.fromkeys(self.layouts, 0)
        self._next: dict[str, int] = {}
        self._last_log: dict[str, int] = {}

    def topics(self) -> dict[str, str]:
        """Per-step topic (full) -> type, of every batch topic."""
        return {topic: typ for _bt, fields in self.layouts.values() for _f, topic, typ in fields}

    def batch_of(self, topic: str) -> str | None:
        """The batch topic (full) carrying the per-step ``topic`` (full), or None."""
        for batch_topic, (_typ, fields) in self.layouts.items():
            if any(t == topic for _f, t, _et in fields):
                return batch_topic
        return None

    def expand(self, batch_topic: str, data: bytes, recv_ns: int) -> list[Expanded]:
        """The per-step messages of one batch received on ``batch_topic`` at ``recv_ns``, in
        publishing order per topic. BatchError (counted in ``garbled``) when it cannot be read;
        a jump of its sequence number is counted in ``lost``."""
        if batch_topic not in self.layouts:
            raise BatchError(f"{batch_topic} is not a batch topic ({sorted(self.layouts)})")
        batch_type, fields = self.layouts[batch_topic]
        try:
            values, elements = self._splitters[batch_type].split(data)
            parts = []
            for field, topic, msgtype in fields:
                payloads = (elements[field] if field in elements
                            else column_rows(field, values))
                for payload in payloads:
                    sec, nanosec = _STAMP.unpack_from(payload, 4)  # Clock.clock, header.stamp
                    parts.append((topic, msgtype, sec * _NS + nanosec, payload))
        except Exception as exc:  # noqa: BLE001 - CdrError, or a fault of the walk itself
            self.garbled[batch_topic] += 1
            raise BatchError(f"{batch_topic}: a garbled batch ({len(data)} bytes) is dropped: "
                             f"{type(exc).__name__}: {exc}") from exc
        seq = int(values["sequence"])
        expected = self._next.get(batch_topic)
        if expected is not None and seq > expected:
            self.lost[batch_topic] += seq - expected
        self._next[batch_topic] = seq + 1
        self.received[batch_topic] += 1
        self.messages[batch_topic] += len(parts)
        last_stamp = max((p[2] for p in parts), default=0)
        out = []
        for topic, msgtype, stamp, payload in parts:
            log = max(recv_ns - max(0, last_stamp - stamp), self._last_log.get(topic, -1) + 1)
            self._last_log[topic] = log
            out.append(Expanded(topic, msgtype, log, payload))
        return out

    def summary(self) -> dict[str, dict[str, int]]:
        """Per batch topic (full): received, garbled, lost, messages."""
        return {t: {"received": self.received[t], "garbled": self.garbled[t],
                    "lost": self.lost[t], "messages": self.messages[t]} for t in self.layouts}


class SetpointWindows:
    """Expands the trajectory's setpoint windows into per-step setpoints (module docstring).

    typestore: a rosbags typestore that knows rrr3_msgs (bag_io.fallback_typestore); resolve:
    relative topic name -> full name. ``window_topic`` and ``topic`` are the full names of
    ``setpoint/window`` and ``setpoint``. Counters: ``received`` (windows expanded), ``garbled``
    (windows refused), ``messages`` (setpoints given out, from windows), ``repeated`` (stamps at
    or before the last one written, from windows or the stream: not written)."""

    def __init__(self, typestore: Any, resolve: Callable[[str], str] = lambda t: "/" + t) -> None:
        missing = [t for t in (WINDOW_TYPE, SETPOINT_TYPE) if t not in typestore.types]
        if missing:
            raise BatchError(f"the typestore does not know {missing} (rrr3_msgs not installed "
                             "or older than the recorder?)")
        self._store = typestore
        self.window_topic = resolve(WINDOW_TOPIC)
        self.topic = resolve(SETPOINT_TOPIC)
        _check_row_layouts(typestore, ("setpoint",))
        self.received = 0
        self.garbled = 0
        self.messages = 0
        self.repeated = 0
        #: the last stamp written [ns] (None before the first)
        self.last_stamp: int | None = None
        self._last_log = -1

    def _fresh(self, stamp: int) -> bool:
        """True (and marks it written) for a stamp after the last one written, else counts it."""
        if self.last_stamp is not None and stamp <= self.last_stamp:
            self.repeated += 1
            return False
        self.last_stamp = stamp
        return True

    def take_stream(self, data: bytes) -> bool:
        """A stream message (CDR of a CartesianSetpoint): True when it is to be written (its
        stamp is new), False when its stamp was written already (counted in ``repeated``) or it
        cannot be read (then written as it is: True)."""
        try:
            msg = self._store.deserialize_cdr(bytes(data), SETPOINT_TYPE)
        except Exception:  # noqa: BLE001 - not ours to judge: the stream's message is recorded
            return True
        return self._fresh(_stamp_ns(msg))

    def expand(self, data: bytes, recv_ns: int) -> list[Expanded]:
        """The per-step setpoints of one window received at ``recv_ns``, in stamp order, each
        logged at the receive time (1 ns apart, after the previous one); stamps written already
        are left out (``repeated``). BatchError (counted in ``garbled``) when it cannot be read:
        garbled CDR, arrays whose lengths are not 3 per stamp, stamps not increasing."""
        try:
            win = self._store.deserialize_cdr(bytes(data), WINDOW_TYPE)
            stamps = [int(v) for v in win.stamp_ns]
            n = len(stamps)
            columns: dict[str, Any] = {"stamp_ns": stamps}
            for name in ("pose", "velocity", "acceleration"):
                a = np.asarray(getattr(win, name), dtype=np.float64)
                if a.shape != (3 * n,):
                    raise BatchError(f"{n} stamps but {a.size} {name} values (3 per stamp)")
                columns[name] = a
            if (any(b <= a for a, b in zip(stamps, stamps[1:], strict=False))
                    or (stamps and stamps[0] < 0)):
                raise BatchError("stamps not increasing (or negative)")
        except BatchError as exc:
            self.garbled += 1
            raise BatchError(f"{self.window_topic}: a garbled window ({len(data)} bytes) is "
                             f"dropped: {exc}") from exc
        except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds on bad CDR
            self.garbled += 1
            raise BatchError(f"{self.window_topic}: a garbled window ({len(data)} bytes) is "
                             f"dropped: {type(exc).__name__}: {exc}") from exc
        self.received += 1
        out = []
        for stamp, payload in zip(stamps, column_rows("setpoint", columns), strict=True):
            if not self._fresh(stamp):
                continue
            log = max(recv_ns, self._last_log + 1)
            self._last_log = log
            out.append(Expanded(self.topic, SETPOINT_TYPE, log, payload))
        self.messages += len(out)
        return out

    def summary(self) -> dict[str, int]:
        """received, garbled, lost (always 0: windows carry no sequence number), messages,
        repeated."""
        return {"received": self.received, "garbled": self.garbled, "lost": 0,
                "messages": self.messages, "repeated": self.repeated}

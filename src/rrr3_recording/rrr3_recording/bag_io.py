"""rosbag2 I/O shared by the recorder and the report: what ``ros2 bag record`` (Jazzy) stores
besides the serialized CDR, and reading a bag of the cell back into aligned numpy arrays.

Writing side (the recorder):

* ``CELL_TOPICS``: the cell's topics and types (docs/architecture.md).
* ``message_definition(msgtype)``: the message definition text exactly as rosbag2's
  ``LocalMessageDefinitionSource`` builds it (the installed ``share/<pkg>/msg/<Type>.msg`` file,
  then every dependency, each after a line of 80 '=' and ``MSG: <pkg>/<Type>``).
* ``type_description_hash(msgtype)``: the RIHS01 hash from the installed ``<Type>.json`` type
  description (the value rclpy reports as the publisher's ``topic_type_hash``).
* ``qos_from_rclpy(profile)``: an rclpy QoSProfile as a rosbags ``Qos`` (offered_qos_profiles).

Reading side (the report): ``read_run(bag)`` -> ``RunData``, using only what a standard bag
carries (topics, CDR, message definitions), so that a plain ``ros2 bag record`` of the same topics
serves as well. Samples are paired by ``header.stamp`` (simulation time), never by receive time.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import (
    TYPE_CHECKING,
    Any,
    Final,
    Literal,
)

import numpy as np

from rrr3_common.stamps import msg_stamp_ns
from rrr3_study.run_data import RunData

from .errors import BagReadError

if TYPE_CHECKING:
    from rosbags.interfaces import Qos, QosTime

__all__ = [
    "CELL_TOPICS",
    "ROSBAG2_VERSION",
    "message_definition",
    "type_description_hash",
    "message_class",
    "qos_from_rclpy",
    "STEPPED_TYPES",
    "STAMPED_TYPES",
    "SAMPLED_TYPES",
    "SAMPLE_SOURCE_TYPES",
    "cdr_stamp_step",
    "RunData",
    "fallback_typestore",
    "read_messages",
    "read_run",
    "bag_topics",
    "run_namespace",
    "run_coverage",
    "PER_STEP_TOPICS",
    "SAMPLED_TOPICS",
    "SAMPLE_SOURCE_TOPICS",
]

#: The cell's topics and their types (docs/architecture.md, "Topics").
CELL_TOPICS: Mapping[str, str] = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/actuators/state": "rrr3_msgs/msg/ActuatorState",
    "/actuators/command": "rrr3_msgs/msg/TorqueCommand",
    "/platform/state": "rrr3_msgs/msg/PlatformState",
    "/disturbance": "rrr3_msgs/msg/Disturbance",
    "/setpoint": "rrr3_msgs/msg/CartesianSetpoint",
    "/controller/status": "rrr3_msgs/msg/ControllerStatus",
    "/simulator/status": "rrr3_msgs/msg/SimulatorStatus",
    # standard types for viewers (RViz/Foxglove, fixed frame world; a diagnostics panel)
    "/robot_markers": "visualization_msgs/msg/MarkerArray",
    "/platform/pose": "geometry_msgs/msg/PoseStamped",
    "/setpoint/pose": "geometry_msgs/msg/PoseStamped",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    # the URDF (rrr3_model.urdf), once per run, transient local (robot_state_publisher)
    "/robot_description": "std_msgs/msg/String",
}

#: Per-step message types that carry the step index as ``uint64 step`` right after their
#: std_msgs/Header (one message per simulator step; SimulatorStatus is decimated, so not here).
STEPPED_TYPES = frozenset({"rrr3_msgs/msg/ActuatorState", "rrr3_msgs/msg/TorqueCommand",
                           "rrr3_msgs/msg/ControllerStatus"})
#: Per-step message types whose step is their stamp on the dt grid: a std_msgs/Header first
#: (or, for Clock, a builtin_interfaces/Time first). Not JointState (decimated for viewers by
#: default) nor SimulatorStatus (decimated and on change).
STAMPED_TYPES = frozenset({"rrr3_msgs/msg/CartesianSetpoint", "rrr3_msgs/msg/PlatformState",
                           "rrr3_msgs/msg/Disturbance", "rosgraph_msgs/msg/Clock"})
#: Of those, the per-sample types: one message per sample (every plant rate / control rate
#: plant steps: the simulator's control_rate_hz), the others one per plant step (coverage.py).
SAMPLED_TYPES = frozenset({"rrr3_msgs/msg/ActuatorState", "rrr3_msgs/msg/TorqueCommand",
                           "rrr3_msgs/msg/ControllerStatus", "rrr3_msgs/msg/CartesianSetpoint"})
#: The samples' own types, whose steps tell the plant steps per sample (coverage.sample_every):
#: the simulator's samples and the controller's statuses of them; not TorqueCommand, whose step
#: is whatever its publisher wrote (a stray publisher's garbage among them).
SAMPLE_SOURCE_TYPES = frozenset({"rrr3_msgs/msg/ActuatorState", "rrr3_msgs/msg/ControllerStatus"})

#: rosbag2 metadata format written by ``ros2 bag record`` of Jazzy (rosbag2 0.26): version 9
#: (QoS profiles as a YAML list with policy names, type_description_hash, ros_distro).
ROSBAG2_VERSION: Final = 9

_SEPARATOR = "=" * 80 + "\n"
# rosbag2 local_message_definition_source.cpp: field types at the start of a line
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
               "int32", "uint32", "int64", "uint64", "string"}


def _split_type(msgtype: str) -> tuple[str, str, str]:
    parts = msgtype.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise BagReadError(f"message type {msgtype!r} is not of the form pkg/msg/Type or pkg/Type")


def _share_file(msgtype: str, ext: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    pkg, ns, name = _split_type(msgtype)
    try:
        share = get_package_share_directory(pkg)
    except PackageNotFoundError as exc:
        raise BagReadError(f"package {pkg!r} of {msgtype} is not in the ament index "
                           "(source tools/env.sh or the workspace's install/setup.bash)") from exc
    path = Path(share) / ns / f"{name}{ext}"
    if not path.is_file():
        raise BagReadError(f"no {ext} file for {msgtype}: {path} does not exist")
    return path


def _dependencies(text: str, package: str) -> set[str]:
    deps = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        typ = match.group(1)
        if typ in _PRIMITIVES:
            continue
        deps.add(typ if "/" in typ else f"{package}/{typ}")
    return deps


def message_definition(msgtype: str) -> str:
    """Full ``ros2msg`` definition of ``msgtype`` ('pkg/msg/Type') as ``ros2 bag record`` stores it.

    The installed .msg text (comments included), then each dependency not yet seen, depth first
    in sorted order, as ``\\n`` + 80 '=' + ``\\nMSG: pkg/Type\\n`` + its text (rosbag2's
    LocalMessageDefinitionSource::get_full_text).
    """
    seen: set[str] = set()

    def text_of(typ: str, depth: int) -> str:
        if depth <= 0:
            raise BagReadError(f"recursion too deep resolving the definition of {msgtype}")
        pkg = _split_type(typ)[0]
        text = _share_file(typ, ".msg").read_text()
        out = text
        for dep in sorted(_dependencies(text, pkg)):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + _SEPARATOR + f"MSG: {dep}\n" + text_of(dep, depth - 1)
        return out

    return text_of(msgtype, 50)


def type_description_hash(msgtype: str) -> str:
    """RIHS01 hash of ``msgtype`` ('pkg/msg/Type') from its installed type description (.json)."""
    data = json.loads(_share_file(msgtype, ".json").read_text())
    full = "/".join(_split_type(msgtype))
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry["hash_string"])
    raise BagReadError(f"no type hash for {full} in its type description")


def message_class(msgtype: str):
    """The rosidl Python class of ``msgtype`` ('pkg/msg/Type'), e.g. for a raw subscription."""
    pkg, ns, name = _split_type(msgtype)
    try:
        return getattr(importlib.import_module(f"{pkg}.{ns}"), name)
    except (ImportError, AttributeError) as exc:
        raise BagReadError(f"cannot import the message class of {msgtype}: {exc}") from exc


def _qos_time(duration: Any) -> QosTime:
    from rosbags.interfaces import QosTime

    ns = int(duration.nanoseconds)
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def qos_from_rclpy(profile: Any) -> Qos:
    """An rclpy ``QoSProfile`` (e.g. a publisher's offered profile) as a rosbags ``Qos``.

    Policies map by name (KEEP_LAST -> keep_last ...), anything else to UNKNOWN; durations as
    (sec, nsec), the infinite duration as (9223372036, 854775807) like rmw's RMW_DURATION_INFINITE.
    """
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability

    def policy(enum, value):
        name = getattr(value, "name", None)
        if name is None:
            try:
                return enum(int(value))
            except ValueError:
                return enum.UNKNOWN
        return enum.__members__.get(name.upper(), enum.UNKNOWN)

    return Qos(policy(QosHistory, profile.history), int(profile.depth),
               policy(QosReliability, profile.reliability),
               policy(QosDurability, profile.durability),
               _qos_time(profile.deadline), _qos_time(profile.lifespan),
               policy(QosLiveliness, profile.liveliness),
               _qos_time(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def cdr_stamp_step(data: bytes, with_step: bool) -> tuple[int, int | None]:
    """(stamp [ns], step or None) read straight from serialized CDR without deserialising.

    For a message that starts with a std_msgs/Header (or a builtin_interfaces/Time): int32 sec,
    uint32 nanosec, then (Header) the frame_id string; with ``with_step`` the uint64 that follows
    the header, 8-aligned (STEPPED_TYPES). Plain CDR, either byte order. Raises ValueError on a
    buffer too short for that layout.
    """
    if len(data) < 12:
        raise ValueError(f"CDR buffer of {len(data)} bytes is too short for a stamp")
    order: Literal["little", "big"] = "little" if data[1] & 1 else "big"
    body = memoryview(data)[4:]
    sec = int.from_bytes(body[0:4], order, signed=True)
    stamp = sec * 1_000_000_000 + int.from_bytes(body[4:8], order)
    if not with_step:
        return stamp, None
    n = int.from_bytes(body[8:12], order)
    off = 12 + n
    off += -off % 8
    if len(body) < off + 8:
        raise ValueError(f"CDR buffer of {len(data)} bytes is too short for header + step")
    return stamp, int.from_bytes(body[off:off + 8], order)


# ------------------------------------------------------------------------------------- reading


def fallback_typestore():
    """Jazzy's standard types plus the installed rrr3_msgs (for bags without definitions)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    # the batch types last: their elements are registered by then
    for name in ("ActuatorState", "CartesianSetpoint", "CartesianSetpointWindow",
                 "ControllerStatus", "Disturbance", "PlatformState", "SimulatorStatus",
                 "TorqueCommand", "SimulatorBatch", "ControllerStatusBatch"):
        typ = f"rrr3_msgs/msg/{name}"
        with contextlib.suppress(BagReadError):
            types.update(get_types_from_msg(_share_file(typ, ".msg").read_text(), typ))
    store.register(types)
    return store


def read_messages(bag: str | Path, topics: Iterable[str] | None = None,
                  resent: dict[str, int] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """Decoded messages of ``bag`` (a rosbag2 directory, MCAP or sqlite3): topic -> [(log time ns,
    msg)].

    Types come from the bag's own message definitions (``rosbags.highlevel.AnyReader``); a bag
    without definitions falls back to Jazzy's standard types plus the installed rrr3_msgs.
    resent: when given, a message byte for byte equal to the previous one of its topic (a lockstep
    re-send) is left out and counted there per topic.
    """
    wanted = None if topics is None else set(topics)
    return _read_selected(bag, lambda _all: wanted, resent)


def _not_a_bag(path: Path) -> BagReadError:
    return BagReadError(f"{path} is not a rosbag2 bag (no metadata.yaml); was it finalised? "
                        "(`ros2 run rrr3_recording reindex` rebuilds the metadata of an "
                        "interrupted bag)")


def _read_selected(bag: str | Path, select: Callable[[set[str]], set[str] | None],
                   resent: dict[str, int] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """The messages of the topics ``select(every topic of the bag)`` names (None: all), read
    with the bag opened once (opening parses metadata.yaml and every QoS profile in it).

    resent: when given, a message whose serialized bytes equal the previous message of its topic
    (a lockstep re-send: the simulator publishes an unanswered sample again, with its /clock, and
    the controller answers it again) is left out and counted there per topic."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    path = Path(bag)
    if not (path / "metadata.yaml").is_file():
        raise _not_a_bag(path)
    out: dict[str, list[tuple[int, Any]]] = {}
    try:
        with AnyReader([path], default_typestore=fallback_typestore()) as reader:
            wanted = select({c.topic for c in reader.connections})
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            last: dict[str, bytes] = {}
            for conn, timestamp, raw in reader.messages(connections=conns):
                if resent is not None:
                    if last.get(conn.topic) == raw:
                        resent[conn.topic] = resent.get(conn.topic, 0) + 1
                        continue
                    last[conn.topic] = bytes(raw)
                out.setdefault(conn.topic,
                               []).append((timestamp, reader.deserialize(raw, conn.msgtype)))
    except AnyReaderError as exc:
        raise BagReadError(f"cannot read {path}: {exc}") from exc
    return out


def _by_stamp(msgs: Sequence[tuple[int, Any]]) -> dict[int, Any]:
    """stamp ns -> message (the last one wins if a stamp repeats)."""
    return {msg_stamp_ns(m.header.stamp): m for _, m in msgs}


def _plant_saturation(status_msgs: Sequence[tuple[int, Any]], t: np.ndarray) -> np.ndarray:
    """Whether the plant clipped the step that starts at each t[k] (N,) bool, from SimulatorStatus.

    A status is published (decimated) and on every change of ``saturated``, which refers to the
    step that ended at its stamp; so the step [t_k, t_k+1] has the value of the latest status
    stamped at or before t_k+1 (False before the first status, and for the last sample).
    """
    out = np.zeros(t.shape[0], dtype=bool)
    if not status_msgs or t.shape[0] < 2:
        return out
    items = sorted((msg_stamp_ns(m.header.stamp), bool(m.saturated)) for _, m in status_msgs)
    st = np.array([a for a, _ in items], dtype=np.int64)
    val = np.array([b for _, b in items], dtype=bool)
    idx = np.searchsorted(st, t[1:], side="right") - 1
    out[:-1] = np.where(idx >= 0, val[np.clip(idx, 0, None)], False)
    return out


#: Topics of a run (relative to its namespace) that carry one message per step or per sample.
PER_STEP_TOPICS = ("actuators/state", "actuators/command", "controller/status", "platform/state",
                   "disturbance", "setpoint", "clock")
#: Of those, the per-sample ones (SAMPLED_TYPES) and the samples' own (SAMPLE_SOURCE_TYPES).
SAMPLED_TOPICS = ("actuators/state", "actuators/command", "controller/status", "setpoint")
SAMPLE_SOURCE_TOPICS = ("actuators/state", "controller/status")
_RUN_TOPICS = PER_STEP_TOPICS + ("simulator/status",)


def bag_topics(bag: str | Path) -> dict[str, str]:
    """topic -> type of a bag (metadata only, no message read)."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    path = Path(bag)
    if not (path / "metadata.yaml").is_file():
        raise _not_a_bag(path)
    try:
        with AnyReader([path], default_typestore=fallback_typestore()) as reader:
            return {c.topic: c.msgtype for c in reader.connections}
    except AnyReaderError as exc:
        raise BagReadError(f"cannot read {path}: {exc}") from exc


def run_namespace(topics: Iterable[str]) -> str:
    """The namespace of the cell recorded in a bag: '' when /setpoint is there, else the one
    prefix P with P/setpoint; BagReadError when several cells are in the bag."""
    topics = set(topics)
    if "/setpoint" in topics:
        return ""
    prefixes = sorted(t[: -len("/setpoint")] for t in topics if t.endswith("/setpoint"))
    if len(prefixes) > 1:
        raise BagReadError(f"several cells in one bag ({prefixes}); not supported")
    return prefixes[0] if prefixes else ""


def _step_of(topic: str, msg: Any) -> tuple[int, int | None]:
    if topic.endswith("clock"):
        return msg_stamp_ns(msg.clock), None
    step = getattr(msg, "step", None)
    return msg_stamp_ns(msg.header.stamp), (None if step is None else int(step))


def run_coverage(msgs: Mapping[str, Sequence[tuple[int, Any]]],
                 namespace: str = "") -> dict[str, Any]:
    """coverage.coverage_section of the per-step topics of ``msgs`` (topic -> [(t, msg)]):
    stepped topics by their step field, the others by stamp / dt (dt from the stepped ones); the
    per-sample topics (SAMPLED_TOPICS) against the samples, every ``sample_every`` plant steps
    (coverage.sample_every of the SAMPLE_SOURCE_TOPICS' steps; 1 without them), the others
    against every step; expected steps: 0 .. the last step of /actuators/state (else of any
    stepped topic). The section adds period_ns, sample_every and untracked (stamped topics
    without a dt)."""
    from .coverage import coverage_section, infer_period_ns, sample_every

    stepped: dict[str, list[int]] = {}
    stamped: dict[str, list[int]] = {}
    pairs: list[tuple[int, int]] = []
    for rel in PER_STEP_TOPICS:
        topic = f"{namespace}/{rel}"
        if not msgs.get(topic):
            continue
        for _, m in msgs[topic]:
            stamp, step = _step_of(topic, m)
            if step is None:
                stamped.setdefault(topic, []).append(stamp)
            else:
                stepped.setdefault(topic, []).append(step)
                pairs.append((stamp, step))
    period = infer_period_ns(pairs)
    per_topic = dict(stepped)
    if period:
        for topic, stamps in stamped.items():
            per_topic[topic] = [int((s + period // 2) // period) for s in stamps]
    every = sample_every(k for rel in SAMPLE_SOURCE_TOPICS
                         for k in stepped.get(f"{namespace}/{rel}", ())) or 1
    ref = stepped.get(f"{namespace}/actuators/state") or [k for v in stepped.values() for k in v]
    last = max(ref) if ref else None
    section = coverage_section(per_topic, 0, last,
                               {f"{namespace}/{rel}": every for rel in SAMPLED_TOPICS})
    section["period_ns"] = period
    section["sample_every"] = every
    section["untracked"] = sorted(set(stamped) - set(per_topic))
    return section


def _segments(modes: Sequence[str]) -> list[tuple[str, int, int]]:
    out: list[tuple[str, int, int]] = []
    for k, m in enumerate(modes):
        if out and out[-1][0] == m:
            out[-1] = (m, out[-1][1], k + 1)
        else:
            out.append((m, k, k + 1))
    return out


def read_run(bag: str | Path) -> RunData:
    """Read a bag of the cell into a ``RunData`` (see its docstring for the pairing rules)."""
    found: list[str] = []

    def select(every: set[str]) -> set[str]:
        found.append(run_namespace(every))
        return {f"{found[0]}/{t}" for t in _RUN_TOPICS}

    resent: dict[str, int] = {}
    msgs = _read_selected(bag, select, resent)
    ns = found[0]
    if ns:   # analyse under the root names
        msgs = {k[len(ns):]: v for k, v in msgs.items()}
        resent = {k[len(ns):]: v for k, v in resent.items()}
    missing = [t for t in ("/setpoint", "/platform/state") if not msgs.get(t)]
    if missing:
        raise BagReadError(f"{bag}: no messages on {[ns + t for t in missing]}; "
                           f"found {sorted(msgs)}")
    sp, gt = _by_stamp(msgs["/setpoint"]), _by_stamp(msgs["/platform/state"])
    status = _by_stamp(msgs.get("/controller/status", []))
    command = _by_stamp(msgs.get("/actuators/command", []))
    torque_src = status or command
    if not torque_src:
        raise BagReadError(f"{bag}: neither /controller/status nor /actuators/command has messages")
    stamps = sorted(set(sp) & set(gt) & set(torque_src))
    if not stamps:
        raise BagReadError(f"{bag}: no header stamp is common to /setpoint, /platform/state and "
                           "the torque topic")
    dist = _by_stamp(msgs.get("/disturbance", []))
    t = np.array(stamps, dtype=np.int64)
    ctl_sat = np.array([bool(getattr(status.get(s), "saturated", False)) for s in stamps],
                       dtype=bool)
    run = RunData(
        t=t * 1e-9,
        desired_pose=np.array([sp[s].pose for s in stamps], dtype=float),
        actual_pose=np.array([gt[s].pose for s in stamps], dtype=float),
        torque=np.array([torque_src[s].effort for s in stamps], dtype=float),
        saturated=ctl_sat | _plant_saturation(msgs.get("/simulator/status", []), t),
        source=str(bag),
        topics={ns + k: len(v) for k, v in msgs.items()},
        coverage=dict(run_coverage(msgs), resent=resent),
        namespace=ns,
    )
    if dist:
        run.disturbance = np.array([dist[s].effort if s in dist else np.zeros(3) for s in stamps],
                                   dtype=float)
        run.disturbance_model = str(next(iter(dist.values())).model)
    if status:
        run.disturbance_estimate = np.array([status[s].disturbance_estimate for s in stamps],
                                            dtype=float)
        # the online IN (nan in a bag recorded before ControllerStatus had the field)
        run.inertia_estimate = np.array(
            [getattr(status[s], "inertia_estimate", (np.nan,) * 3) for s in stamps], dtype=float)
        run.mode = str(status[stamps[-1]].mode)
        per_sample = [str(status[s].mode) for s in stamps]
        run.segments = _segments(per_sample)
        run.modes = list(dict.fromkeys(per_sample))
    return run

"""rrr3_recording.cdr_split: the per-step messages cut out of a batch's CDR are, byte for byte,
rosbags' serialisation of each deserialised element (what the recorder wrote before), and rclpy
reads them back as the messages the batch was made of. The batches are made as the simulator and
the controller make them (rrr3_msgs classes, serialised by rclpy), with frame_ids and strings of
every length mod 8 so that each element starts at every alignment, empty and long sequences of
strings; a garbled batch raises CdrError at every cut. A batch holding empty sequences of numbers
(a TorqueCommand with an empty effort, a JointState without velocities) ends, as rclpy serialises
it, with the alignment bytes Fast CDR's size estimate counts for them: the splitter accepts
exactly that length (its elements open in rosbags and in rclpy, and a bag written from them reads
back) and still refuses every cut, a byte more and garbage beyond it."""
from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from rrr3_msgs.msg import (
    ActuatorState,
    ControllerStatus,
    ControllerStatusBatch,
    Disturbance,
    PlatformState,
    SimulatorBatch,
    SimulatorStatus,
    TorqueCommand,
)
from rrr3_recording.bag_io import fallback_typestore, message_class
from rrr3_recording.batches import BATCH_FIELDS, BatchExpander, column_rows
from rrr3_recording.cdr_split import CdrError, CdrSplitter

STORE = fallback_typestore()
SIM, CTL = "rrr3_msgs/msg/SimulatorBatch", "rrr3_msgs/msg/ControllerStatusBatch"
RNG = np.random.default_rng(7)


def _header(k: int) -> Header:
    return Header(stamp=Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000),
                  frame_id="f" * (k % 9))        # 0..8 characters: every alignment after it


def _v3() -> np.ndarray:
    return RNG.standard_normal(3)


#: SimulatorBatch's column groups: their rows are built, not cut (batches.column_rows)
GROUPS = ("clock", "state", "platform", "disturbance")


def _ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _sim_batch(steps: range) -> SimulatorBatch:
    b = SimulatorBatch(session=3, sequence=41, first_step=steps[0], last_step=steps[-1],
                       disturbance_model="harmonic"[: len(steps) % 9])
    cols: dict[str, list] = {}

    def put(name, *values):
        cols.setdefault(name, []).extend(values)

    for k in steps:
        put("clock_ns", _ns(_header(k).stamp))
        put("state_ns", _ns(_header(k).stamp))
        put("state_step", k)
        for f in ("position", "velocity", "acceleration", "effort"):
            put(f"state_{f}", *_v3())
        put("platform_ns", _ns(_header(k + 1).stamp))
        for f in ("pose", "velocity", "acceleration"):
            put(f"platform_{f}", *_v3())
        put("disturbance_ns", _ns(_header(k + 2).stamp))
        put("disturbance_effort", *_v3())
        b.commands.append(TorqueCommand(header=_header(k + 3), step=k, session=3,
                                        effort=list(RNG.standard_normal(1 + k % 4))))
        if k % 2 == 0:
            b.joint_states.append(JointState(
                header=_header(k + 4), name=[f"joint_{i}" * (i % 3) for i in range(9)],
                position=list(np.arange(9.0) * k), velocity=[0.25], effort=[0.5] * 9))
        if k % 3 == 0:
            b.status.append(SimulatorStatus(
                header=_header(k + 5), step=k, timing="realtime"[: k % 9], rejected_commands=k,
                session=3, clock_running=bool(k % 2), command_publishers=["/ctl"] * (k % 3),
                intruders=["é/x"] if k % 4 == 0 else [], saturated=True,
                singularity_margin=0.25 * k, message="step é ü" if k == 0 else ""))
    for name, values in cols.items():
        setattr(b, name, values)
    return b


def _rows(batch: SimulatorBatch, group: str) -> list:
    """The rclpy messages of a column group of ``batch`` (what the simulator publishes live)."""
    def stamp(ns):
        return Time(sec=int(ns) // 1_000_000_000, nanosec=int(ns) % 1_000_000_000)

    def v3(name, i):
        return np.asarray(getattr(batch, name)[3 * i:3 * i + 3])

    if group == "clock":
        return [Clock(clock=stamp(ns)) for ns in batch.clock_ns]
    if group == "state":
        return [ActuatorState(header=Header(stamp=stamp(ns)), step=int(batch.state_step[i]),
                              session=batch.session, position=v3("state_position", i),
                              velocity=v3("state_velocity", i),
                              acceleration=v3("state_acceleration", i),
                              effort=v3("state_effort", i))
                for i, ns in enumerate(batch.state_ns)]
    if group == "platform":
        return [PlatformState(header=Header(stamp=stamp(ns)), pose=v3("platform_pose", i),
                              velocity=v3("platform_velocity", i),
                              acceleration=v3("platform_acceleration", i))
                for i, ns in enumerate(batch.platform_ns)]
    return [Disturbance(header=Header(stamp=stamp(ns)), effort=v3("disturbance_effort", i),
                        model=batch.disturbance_model)
            for i, ns in enumerate(batch.disturbance_ns)]


def _ctl_batch(steps: range) -> ControllerStatusBatch:
    return ControllerStatusBatch(sequence=9, status=[ControllerStatus(
        header=_header(k), step=k, mode="flrac_afc"[: k % 10], pose_error=_v3(),
        velocity_error=_v3(), disturbance_estimate=_v3(), effort=_v3(), saturated=bool(k % 2),
        singularity_margin=0.5, rejected_inputs=k, message="m" * (k % 5), rejected_samples=1,
        stale_setpoints=2, setpoint_held=True, inertia_estimate=_v3()) for k in steps])


@pytest.mark.parametrize("batch_type, make", [(SIM, _sim_batch), (CTL, _ctl_batch)])
def test_the_cut_elements_are_rosbags_bytes_and_rclpys_messages(batch_type, make):
    for steps in (range(0, 1), range(5, 15), range(100, 137)):
        batch = make(steps)
        data = bytes(serialize_message(batch))
        values, elements = CdrSplitter(STORE, batch_type).split(data)
        assert values["sequence"] == batch.sequence
        reference = STORE.deserialize_cdr(data, batch_type)
        for field, _topic, msgtype in BATCH_FIELDS[batch_type]:
            cls = message_class(msgtype)
            if field in GROUPS:  # built from the columns: rclpy's messages, rosbags' bytes
                ours = column_rows(field, values)
                assert [deserialize_message(b, cls) for b in ours] == _rows(batch, field)
                assert [bytes(STORE.serialize_cdr(STORE.deserialize_cdr(b, msgtype), msgtype))
                        for b in ours] == ours, field
                assert len(ours) == len(steps), field
                continue
            ours = elements[field]
            theirs = [bytes(STORE.serialize_cdr(m, msgtype)) for m in getattr(reference, field)]
            assert ours == theirs, (field, steps)
            assert len(ours) == len(getattr(batch, field))
            assert [deserialize_message(b, cls) for b in ours] == list(getattr(batch, field))


def test_every_cut_of_a_batch_is_refused():
    data = bytes(serialize_message(_sim_batch(range(3))))
    splitter = CdrSplitter(STORE, SIM)
    refused = 0
    for cut in range(0, len(data) - 8):      # beyond: only the trailing padding is missing
        with pytest.raises(CdrError):
            splitter.split(data[:cut])
        refused += 1
    assert refused > 500
    with pytest.raises(CdrError, match="after"):
        splitter.split(data + bytes(8))
    with pytest.raises(CdrError, match="encapsulation"):
        splitter.split(b"\x00\x00" + data[2:])          # big endian: not written by this cell
    with pytest.raises(CdrError):
        splitter.split(bytes(serialize_message(_ctl_batch(range(3)))))  # another type


def _batch_with_empty_sequences() -> SimulatorBatch:
    """A batch whose rclpy CDR ends with Fast CDR's alignment bytes for its empty effort (a
    stray publisher's garbage command the simulator received) and empty joint velocities."""
    b = _sim_batch(range(2, 4))
    b.commands.insert(1, TorqueCommand(header=_header(3), step=3, session=99, effort=[]))
    b.joint_states.append(JointState(header=_header(4), name=["j"], position=[0.5]))
    return b


def test_a_batch_with_empty_number_sequences_splits_and_opens_in_rosbags(tmp_path):
    batch = _batch_with_empty_sequences()
    data = bytes(serialize_message(batch))
    splitter = CdrSplitter(STORE, SIM)
    with pytest.raises(Exception, match="size mismatch"):   # rosbags refuses the batch itself
        STORE.deserialize_cdr(data, SIM)
    assert splitter.fastcdr_size(data) == len(data)
    values, elements = splitter.split(data)
    assert values["sequence"] == batch.sequence
    for field, _topic, msgtype in BATCH_FIELDS[SIM]:
        if field in GROUPS:
            continue
        ours = elements[field]
        cls = message_class(msgtype)
        assert [deserialize_message(b, cls) for b in ours] == list(getattr(batch, field)), field
        # each element is rosbags' own serialisation of what rosbags reads from it
        assert [bytes(STORE.serialize_cdr(STORE.deserialize_cdr(b, msgtype), msgtype))
                for b in ours] == ours, field
    empty = STORE.deserialize_cdr(elements["commands"][1], "rrr3_msgs/msg/TorqueCommand")
    assert empty.session == 99 and len(empty.effort) == 0
    # written into a bag through the recorder's expansion, read back by rosbags
    from rrr3_recording.bag_io import read_messages
    from rrr3_recording.recording import BagRecording

    bag = BagRecording(tmp_path / "bag", flush_period=0.0)
    for item in BatchExpander(STORE).expand("/simulator/batch", data, 1):
        if not bag.connected(item.topic):
            bag.connect(item.topic, item.msgtype)
        bag.write(item.topic, item.log_ns, item.data)
    assert bag.finalise() is None
    cmds = [m for _t, m in read_messages(tmp_path / "bag")["/actuators/command"]]
    assert [c.session for c in cmds] == [3, 99, 3] and len(cmds[1].effort) == 0


def test_only_fast_cdrs_own_ending_is_accepted_beyond_rosbags():
    """The lengths accepted: the data's last field and up to 3 bytes more (as rosbags), and
    exactly Fast CDR's estimate (the alignment bytes, never written: of any value); every other
    cut and anything appended is refused."""
    data = bytes(serialize_message(_batch_with_empty_sequences()))
    splitter = CdrSplitter(STORE, SIM)
    accepted = []
    for cut in range(len(data) + 1):
        try:
            splitter.split(data[:cut])
        except CdrError:
            continue
        accepted.append(cut)
    stop = accepted[0]                       # where the last field ends
    assert accepted == [stop, stop + 1, stop + 2, stop + 3, len(data)]
    assert len(data) - stop >= 8             # the alignment bytes: beyond rosbags' 3
    cut_values, cut_elements = splitter.split(data[:stop])
    values, elements = splitter.split(data)
    assert cut_elements == elements and cut_values.keys() == values.keys()
    assert all(np.array_equal(cut_values[k], values[k]) for k in values)
    for extra in (b"\x00", bytes(4), bytes(8), b"\xff" * 4):
        with pytest.raises(CdrError, match="after"):
            splitter.split(data + extra)
    # a batch without empty sequences of numbers gets no such allowance
    plain = bytes(serialize_message(_sim_batch(range(2, 4))))
    assert splitter.fastcdr_size(plain) == len(plain)
    with pytest.raises(CdrError, match="after"):
        splitter.split(plain + bytes(4))

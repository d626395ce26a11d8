"""The live view (rrr3_sim.live_view) against a running one-process cell, with a real WebSocket
client (the ``websockets`` library) speaking the Foxglove WebSocket protocol.

* The client connects (subprotocol ``foxglove.sdk.v1``), reads the advertised channels (every
  ``TOPICS`` entry, its schema), subscribes to all, and decodes every message it gets: JSON, and
  protobuf by the schema the server advertised (a FileDescriptorSet, read with the minimal
  wire-format reader below, no protobuf library). What it got is checked against the run: the
  platform pose (``/platform/pose`` and ``/platform/state``) equals the simulator's at the same
  stamp, exactly; the joints are the kinematics' joint angles of that pose; the scene's platform
  is the kinematics' platform triangle; the torques are the applied ones; the tracking error's
  desired pose is the trajectory's; the diagnostics are the simulator's groups.
* Lockstep results are bit-identical with the server off, on with a client reading, with one
  that leaves after 20 messages, and with one that subscribes to everything (every step
  sampled) and never reads.
* The core without a cell: the quaternion angle, the decimation, a taken port.

The run is paused (bounded) at its first executor turn until the client has subscribed, so the
checks do not depend on how fast the client connects; a pause changes no lockstep result.
"""

from __future__ import annotations

import base64
import json
import math
import socket
import struct
import threading
import time
from typing import Any

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect
from websockets.typing import Subprotocol

from rrr3_bringup.cell import run_cell
from rrr3_common.visualization import MECHANISM_NAMESPACES, planar_quaternion
from rrr3_model import kinematics as kin
from rrr3_model.params import load_robot_params
from rrr3_sim.live_view import PHASES, TOPICS, LiveView, LiveViewError, every_steps, planar_angle
from rrr3_sim.simulator_node import JOINT_NAMES
from rrr3_study.closed_loop import HARMONIC
from rrr3_study.scenario import make_scenario

#: the module fixture's cell run (four tests read it) is made once: one worker takes the module
pytestmark = pytest.mark.xdist_group("live_view")

PARAMS = load_robot_params()
DT = 1e-3
WAIT_S = 30.0           # every wait of the client and of the paused run
SUBPROTOCOL = Subprotocol("foxglove.sdk.v1")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _scenario(duration: float):
    return make_scenario(mode="flrac_afc", disturbance=dict(HARMONIC), duration=duration,
                         name="test_live_view")


# ---- a minimal protobuf reader, driven by the advertised FileDescriptorSet --------------------

def _varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


def _fields(buf: bytes) -> list[tuple[int, int, Any]]:
    """(field number, wire type, raw value) of every field of a protobuf message."""
    out, i = [], 0
    while i < len(buf):
        key, i = _varint(buf, i)
        num, wt = key >> 3, key & 7
        v: int | bytes
        if wt == 0:
            v, i = _varint(buf, i)
        elif wt == 1:
            v, i = buf[i:i + 8], i + 8
        elif wt == 2:
            n, i = _varint(buf, i)
            v, i = buf[i:i + n], i + n
        elif wt == 5:
            v, i = buf[i:i + 4], i + 4
        else:
            raise ValueError(f"wire type {wt} not handled")
        out.append((num, wt, v))
    return out


def _descriptors(fds: bytes) -> dict[str, dict[int, tuple[str, int, int, str]]]:
    """'.pkg.Message' -> {number: (name, label, type, type_name)} of a FileDescriptorSet."""
    types: dict[str, dict[int, tuple[str, int, int, str]]] = {}

    def message(buf: bytes, prefix: str) -> None:
        name, fields, nested = "", {}, []
        for num, _wt, v in _fields(buf):
            if num == 1:
                name = v.decode()
            elif num == 2:
                f = {n: val for n, _w, val in _fields(v)}
                fields[f[3]] = (f[1].decode(), f.get(4, 1), f[5], f.get(6, b"").decode())
            elif num == 3:
                nested.append(v)
        types[f"{prefix}.{name}"] = fields
        for n in nested:
            message(n, f"{prefix}.{name}")

    for num, _wt, file in _fields(fds):
        if num != 1:
            continue
        parts = _fields(file)
        package = next((v.decode() for n, _w, v in parts if n == 2), "")
        for n, _w, v in parts:
            if n == 4:
                message(v, "." + package if package else "")
    return types


_SCALAR = {1: "<d", 2: "<f", 6: "<Q", 7: "<I", 15: "<i", 16: "<q"}


def _decode(types, type_name: str, buf: bytes) -> dict[str, Any]:
    """A protobuf message of type_name as a dict (repeated fields as lists, packed or not)."""
    spec = types[type_name]
    out: dict[str, Any] = {}
    for num, wt, v in _fields(buf):
        if num not in spec:
            continue
        name, label, typ, tname = spec[num]
        vals: list[Any]
        if typ == 11:
            vals = [_decode(types, tname, v)]
        elif typ in (9, 12):
            vals = [v.decode() if typ == 9 else v]
        elif typ in _SCALAR:
            fmt = _SCALAR[typ]
            vals = list(struct.unpack(f"<{len(v) // struct.calcsize(fmt)}{fmt[1]}", v))
        elif wt == 2:  # packed varints
            i = 0
            vals = []
            while i < len(v):
                x, i = _varint(v, i)
                vals.append(x)
        else:
            vals = [v]
        if label == 3:
            out.setdefault(name, []).extend(vals)
        else:
            out[name] = vals[-1]
    return out


# ---- the client -------------------------------------------------------------------------------

class Client(threading.Thread):
    """A Foxglove WebSocket client: connects (retrying up to WAIT_S), waits for every TOPICS
    channel to be advertised, subscribes to all, then reads binary message data until the
    server closes (read=True; with leave_after, until that many messages came, then it closes
    the connection) or holds the connection without reading (read=False: the library's receive
    queue of 16 frames fills, then it reads no more from the socket) until ``stop`` is set.
    ``subscribed`` is set once the subscribe request went out."""

    def __init__(self, port: int, read: bool = True, leave_after: int = 0):
        super().__init__(daemon=True)
        self.port, self.read, self.leave_after = port, read, leave_after
        self.subscribed, self.stop = threading.Event(), threading.Event()
        self.channels: dict[int, dict[str, Any]] = {}
        self.subprotocol: str | None = None
        self.messages: list[tuple[str, int, bytes]] = []   # (topic, log time [ns], payload)
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            self._run()
        except BaseException as exc:  # reported by the test
            self.error = exc

    def _connect(self):
        deadline = time.monotonic() + WAIT_S
        while True:
            try:
                return connect(f"ws://127.0.0.1:{self.port}", subprotocols=[SUBPROTOCOL],
                               open_timeout=WAIT_S, max_size=None)
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)

    def _run(self) -> None:
        with self._connect() as ws:
            self.subprotocol = ws.subprotocol
            deadline = time.monotonic() + WAIT_S
            while {c["topic"] for c in self.channels.values()} < set(TOPICS):
                msg = ws.recv(timeout=max(0.0, deadline - time.monotonic()))
                if isinstance(msg, str) and json.loads(msg)["op"] == "advertise":
                    for c in json.loads(msg)["channels"]:
                        self.channels[c["id"]] = c
            subs = [{"id": cid, "channelId": cid} for cid in self.channels]
            ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            self.subscribed.set()
            if not self.read:
                self.stop.wait(WAIT_S * 4)
                return
            while True:
                try:
                    msg = ws.recv(timeout=WAIT_S)
                except (ConnectionClosed, TimeoutError):
                    return
                if isinstance(msg, bytes) and msg[0] == 0x01:  # message data
                    sub, log_time = struct.unpack_from("<IQ", msg, 1)
                    self.messages.append((self.channels[sub]["topic"], log_time, msg[13:]))
                    if self.leave_after and len(self.messages) >= self.leave_after:
                        return  # the context manager closes the connection

    def decoded(self) -> dict[str, list[tuple[int, dict[str, Any]]]]:
        """topic -> [(log time, message as a dict)] in arrival order."""
        by_topic = {c["topic"]: c for c in self.channels.values()}
        types = {t: _descriptors(base64.b64decode(c["schema"])) for t, c in by_topic.items()
                 if c["encoding"] == "protobuf"}
        out: dict[str, list[tuple[int, dict[str, Any]]]] = {t: [] for t in by_topic}
        for topic, log_time, payload in self.messages:
            c = by_topic[topic]
            if c["encoding"] == "json":
                out[topic].append((log_time, json.loads(payload)))
            else:
                out[topic].append((log_time, _decode(types[topic], "." + c["schemaName"],
                                                     payload)))
        return out


def _paused_until(client: Client):
    """run_cell's on_step: at the first turn (the server is up), start the client and wait
    (bounded) until it subscribed and the simulator's live view sees a subscriber on every
    topic."""
    state = {"done": False}

    def on_step(nodes, _executor) -> None:
        if state["done"]:
            return
        state["done"] = True
        live = nodes["simulator"].live_view
        assert live.port == client.port
        client.start()
        assert client.subscribed.wait(WAIT_S), f"client error: {client.error!r}"
        deadline = time.monotonic() + WAIT_S
        while live.subscribed() != list(TOPICS) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert live.subscribed() == list(TOPICS), live.subscribed()

    return on_step


def _run_with_client(duration: float, read: bool = True, rate: float = 30.0,
                     leave_after: int = 0, **sim: Any):
    port = _free_port()
    client = Client(port, read=read, leave_after=leave_after)
    try:
        res = run_cell(_scenario(duration), on_step=_paused_until(client), wall_timeout=300.0,
                       simulator_parameters={"foxglove_port": port, "foxglove_rate_hz": rate,
                                             **sim})
    finally:
        client.stop.set()
        if client.ident is not None:
            client.join(WAIT_S)
    assert not client.is_alive(), "the client did not end after the server stopped"
    assert client.error is None, repr(client.error)
    return res, client


@pytest.fixture(scope="module")
def live_run():
    return _run_with_client(0.5, diagnostics_rate=10.0)


def _step_of(log_time: int) -> int:
    k = int(round(log_time * 1e-9 / DT))
    assert log_time == int(round(k * DT * 1e9)), f"stamp {log_time} is not a step's"
    return k


def test_the_client_sees_every_channel_with_its_schema(live_run):
    _res, client = live_run
    assert client.subprotocol == SUBPROTOCOL
    by_topic = {c["topic"]: c for c in client.channels.values()}
    assert set(by_topic) == set(TOPICS)
    assert by_topic["/scene"]["schemaName"] == "foxglove.SceneUpdate"
    assert by_topic["/platform/pose"]["schemaName"] == "foxglove.PoseInFrame"
    assert by_topic["/joint_states"]["schemaName"] == "foxglove.JointStates"
    assert by_topic["/diagnostics"]["schemaName"] == "diagnostic_msgs/DiagnosticArray"
    for t in ("/platform/state", "/tracking_error", "/torques", "/diagnostics"):
        assert by_topic[t]["encoding"] == "json" and json.loads(by_topic[t]["schema"])


def test_the_platform_pose_is_the_simulators_at_the_same_stamp(live_run):
    res, client = live_run
    got = client.decoded()
    pose = res.trace.actual_pose
    n = len(res.trace.t)
    every = every_steps(30.0, DT)
    for topic, phase in (("/platform/pose", "pose"), ("/platform/state", "state")):
        steps = [_step_of(t) for t, _m in got[topic]]
        assert len(steps) >= 10, (topic, steps)
        assert all(k % every == PHASES[phase] for k in steps), steps
        assert steps == sorted(steps)
    compared = 0
    for log_time, m in got["/platform/pose"]:
        k = _step_of(log_time)
        assert m["frame_id"] == "world"
        ts = m["timestamp"]  # google.protobuf.Timestamp
        assert ts.get("seconds", 0) * 10**9 + ts.get("nanos", 0) == log_time
        if k >= n:  # the final sample (after the last step of the trace)
            continue
        p, q = m["pose"]["position"], m["pose"]["orientation"]
        assert (p.get("x", 0.0), p.get("y", 0.0)) == (pose[k, 0], pose[k, 1]), k
        assert planar_angle(q.get("z", 0.0), q.get("w", 0.0)) == pytest.approx(pose[k, 2],
                                                                               abs=1e-12)
        compared += 1
    for log_time, m in got["/platform/state"]:
        k = _step_of(log_time)
        assert m["step"] == k and m["t"] == pytest.approx(k * DT, abs=1e-12)
        if k < n:
            assert m["pose"] == pose[k].tolist(), k      # exact: JSON keeps every double
            assert m["velocity"] == res.trace.actual_velocity[k].tolist(), k
    assert compared >= 10


def test_joints_torques_and_scene_are_those_of_the_run(live_run):
    res, client = live_run
    got = client.decoded()
    n = len(res.trace.t)
    pose = res.trace.actual_pose
    checked = 0
    for log_time, m in got["/joint_states"]:
        k = _step_of(log_time)
        if not 0 < k < n:
            continue
        names = [j["name"] for j in m["joints"]]
        assert names == list(JOINT_NAMES)
        position = np.array([j.get("position", 0.0) for j in m["joints"]])
        assert np.max(np.abs(position - kin.joint_angles(PARAMS, pose[k]))) < 1e-9, k
        effort = [j.get("effort", 0.0) for j in m["joints"][:3]]
        assert effort == res.trace.applied_torque[k - 1].tolist(), k  # held over the last step
        checked += 1
    for log_time, m in got["/torques"]:
        k = _step_of(log_time)
        if 0 < k < n:
            assert m["applied"] == res.trace.applied_torque[k - 1].tolist(), k
            assert m["disturbance"] == res.trace.disturbance[k].tolist(), k
    assert np.max(np.abs(res.trace.disturbance)) > 1.0  # the disturbance acted: a real check
    every = every_steps(30.0, DT)
    scenes = [(log_time, {e["id"]: e for e in m["entities"]}) for log_time, m in got["/scene"]]
    mechanism = [(t, e) for t, e in scenes if set(e) == set(MECHANISM_NAMESPACES)]
    trails = [(t, e) for t, e in scenes if set(e) == {"actual_path", "desired_path"}]
    assert len(mechanism) + len(trails) == len(scenes)  # nothing else
    assert len(mechanism) >= 10 and len(trails) >= 3
    assert all(_step_of(t) % every == PHASES["mechanism"] for t, _e in mechanism)
    assert all(_step_of(t) % every == PHASES["trails"] for t, _e in trails)
    for log_time, ents in mechanism:
        k = _step_of(log_time)
        assert all(e["frame_id"] == "world" for e in ents.values())
        if k >= n:
            continue
        pts = np.array([[p.get("x", 0.0), p.get("y", 0.0)]
                        for p in ents["platform"]["lines"][0]["points"]])
        tri = kin.platform_joints(PARAMS, pose[k])
        assert np.max(np.abs(pts - np.vstack([tri, tri[:1]]))) < 1e-12, k
        assert len(ents["motors"]["spheres"]) == 3
        checked += 1
    # the last trails: the actual path's points are the run's poses at mechanism samples
    last = trails[-1][1]
    pts = np.array([[p.get("x", 0.0), p.get("y", 0.0)]
                    for p in last["actual_path"]["lines"][0]["points"]])
    assert len(pts) >= 3
    sampled = pose[:n:every, :2]
    for p in pts:
        assert np.min(np.max(np.abs(sampled - p), axis=1)) == 0.0, p  # exactly one of them
    desired = last["desired_path"]["lines"][0]["points"]
    assert len(desired) >= 3
    assert checked >= 20


def test_tracking_error_and_diagnostics(live_run):
    res, client = live_run
    got = client.decoded()
    n = len(res.trace.t)
    errors = [(k, m) for k, m in ((_step_of(t), m) for t, m in got["/tracking_error"]) if k < n]
    assert len(errors) >= 5, got["/tracking_error"]
    for k, m in errors:
        assert m["actual"] == res.trace.actual_pose[k].tolist(), k
        assert np.max(np.abs(np.array(m["desired"]) - res.trace.desired_pose[k])) < 1e-12, k
        assert m["error"] == (np.array(m["desired"]) - np.array(m["actual"])).tolist()
    diags = got["/diagnostics"]
    assert len(diags) >= 3
    names = [s["name"] for s in diags[-1][1]["status"]]
    assert names == [f"simulator: {g}" for g in ("timing", "inputs", "saturation",
                                                  "singularity", "run")]
    assert all(s["level"] in (0, 1, 2, 3) for _t, m in diags for s in m["status"])


def test_lockstep_results_do_not_depend_on_the_live_view():
    """Off, on with a client reading, on with a client that leaves after 20 messages, on with a
    client that subscribed to every channel at the viewer rate of every step and never reads:
    the same trace and counters, bit for bit."""
    duration = 0.3
    off = run_cell(_scenario(duration))
    reading, c1 = _run_with_client(duration)
    stalled, c2 = _run_with_client(duration, read=False, rate=1000.0)
    left, c3 = _run_with_client(duration, rate=1000.0, leave_after=20)
    assert len(c1.messages) > 50 and not c2.messages and len(c3.messages) == 20
    for other in (reading, stalled, left):
        for f in ("t", "actual_pose", "actual_velocity", "pose_error", "torque",
                  "applied_torque", "disturbance", "disturbance_estimate", "desired_pose"):
            assert np.array_equal(getattr(off.trace, f), getattr(other.trace, f)), f
        assert other.metrics == off.metrics
        assert other.steps == off.steps == 300
        # the counters; 'resends' counts wall-clock re-sends of a pending sample (the paused
        # start may add one): not a result
        for k in ("rejected_commands", "saturated_steps", "missed_commands", "diverged"):
            assert other.simulator_status[k] == off.simulator_status[k], k
        assert other.controller["rejected_inputs"] == off.controller["rejected_inputs"] == 0


# ---- the core without a cell ------------------------------------------------------------------

@pytest.mark.parametrize("phi", [0.0, 0.3, -1.2, math.pi - 1e-9, -math.pi + 1e-9, 3.0])
def test_planar_angle_inverts_planar_quaternion(phi):
    _x, _y, z, w = planar_quaternion(phi)
    assert planar_angle(z, w) == pytest.approx(phi, abs=1e-15)


def test_decimation_and_a_taken_port():
    assert every_steps(30.0, 1e-3) == 33 and every_steps(1000.0, 1e-3) == 1
    assert every_steps(5000.0, 1e-3) == 1
    with pytest.raises(LiveViewError):
        every_steps(0.0, 1e-3)

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        with pytest.raises(LiveViewError, match="cannot start"):
            LiveView(port=s.getsockname()[1], host="127.0.0.1", rate_hz=30.0, dt=1e-3,
                     joint_names=JOINT_NAMES, joint_rates=lambda _s: [0.0] * 9,
                     scene=lambda _s: [], path=lambda _ns, _p: None)


# ---- the layout the package ships ---------------------------------------------------------------

def _panels(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def _schema_has(schema: dict[str, Any], path: str) -> bool:
    """path 'a.b[1]' is a field of the JSON schema (arrays: an index below maxItems)."""
    node = schema
    for part in path.split("."):
        name, _, index = part.partition("[")
        node = node.get("properties", {}).get(name)
        if node is None:
            return False
        if index:
            if node.get("type") != "array" or int(index.rstrip("]")) >= node.get("maxItems", 0):
                return False
            node = node["items"]
    return True


def test_the_shipped_layout_shows_the_live_views_channels():
    from ament_index_python.packages import get_package_share_directory

    from rrr3_sim.live_view import JSON_SCHEMAS

    path = f"{get_package_share_directory('rrr3_bringup')}/config/foxglove_layout.json"
    with open(path) as f:
        layout = json.load(f)
    panels = _panels(layout["layout"])
    assert sorted(panels) == sorted(layout["configById"])
    kinds = {p.split("!")[0] for p in panels}
    assert {"3D", "Plot", "DiagnosticSummary"} <= kinds
    plotted = []
    for pid in panels:
        cfg = layout["configById"][pid]
        kind = pid.split("!")[0]
        if kind == "3D":
            assert "/scene" in cfg["topics"] and set(cfg["topics"]) <= set(TOPICS)
            assert cfg["followTf"] == "world"
        elif kind == "Plot":
            for series in cfg["paths"]:
                topic = next(t for t in TOPICS if series["value"].startswith(t + "."))
                field_path = series["value"][len(topic) + 1:]
                assert _schema_has(JSON_SCHEMAS[topic], field_path), series["value"]
                plotted.append(topic)
        elif kind == "DiagnosticSummary":
            assert cfg["topicToRender"] == "/diagnostics"
        elif kind == "RawMessages":
            assert cfg["topicPath"].split(".")[0] in TOPICS
    assert {"/tracking_error", "/torques"} <= set(plotted)

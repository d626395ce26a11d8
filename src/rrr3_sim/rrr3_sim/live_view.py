"""The live view: the running simulator served to the Foxglove app over a WebSocket.

``LiveView`` starts the WebSocket server of the Foxglove SDK (foxglove-sdk; its own threads, in
the SDK's Rust core) on a port of its own and logs a decimated sample of the run to these
channels, every message stamped (log time) with the sample's simulation time [ns]:

* ``/scene`` (foxglove.SceneUpdate, protobuf): the mechanism as the ``/robot_markers``
  namespaces (base, motors, active_links, passive_links, joints, platform: one entity each,
  frame ``world``) and the ``actual_path`` and ``desired_path`` trails;
* ``/platform/pose`` (foxglove.PoseInFrame, protobuf): the platform pose (z = 0, rotation phi
  about z);
* ``/joint_states`` (foxglove.JointStates, protobuf): the nine joints as ``/joint_states`` has
  them;
* ``/platform/state`` (JSON, ``rrr3.PlatformState``): step, t [s], pose [m, m, rad], velocity;
* ``/tracking_error`` (JSON, ``rrr3.TrackingError``): desired, actual and error = desired -
  actual [m, m, rad] at each desired pose's stamp, error_norm_mm;
* ``/torques`` (JSON, ``rrr3.Torques``): the applied torque and the disturbance [N m];
* ``/diagnostics`` (JSON, ``diagnostic_msgs/DiagnosticArray``): the simulator's ``/diagnostics``,
  field for field (level as a number).

It never feeds back into the run: the caller hands it what the run already computed (the sensors
of each step, the desired poses the trajectory publishes for viewers, the diagnostics message),
and the payloads are built only for channels a client subscribed (``has_sinks``). The work of a
sample is spread over the first steps of its period (``PHASES``: the mechanism, the pose, the
state, the torques, the joints, then the trails when they grew, one step each), each message with
the sensors and stamp of its own step, so that no single step carries all of it; the other steps
cost a dict entry (the pose of the step, for the tracking error) and a modulo. The trails keep
their points as scene points (built once per point). A client that stalls loses the oldest
messages of its queue (the SDK's ``message_backlog_size``), it never blocks a ``log``.

ROS-free (numpy and foxglove only): the scene is built by the caller's functions, the ones
``/robot_markers`` is built with: ``scene(s)`` the mechanism's marker rows at sensors s and
``path(ns, points)`` a path's row (duck-typed ``rrr3_common.visualization.MarkerSpec``: ns, kind,
points (n, 2), colour, scale: the trails are drawn in its style), the joints' rates come from
``joint_rates(s)``, the diagnostics as a duck-typed DiagnosticArray (``status``: level, name,
message, hardware_id, values of key/value).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import foxglove
import numpy as np
from foxglove.channels import JointStatesChannel, PoseInFrameChannel, SceneUpdateChannel
from foxglove.messages import (
    Color,
    JointState,
    JointStates,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from .errors import SimError

__all__ = ["LiveView", "LiveViewError", "TOPICS", "JSON_SCHEMAS", "FRAME_ID", "PHASES",
           "every_steps", "timestamp", "planar_angle", "scene_update", "pose_in_frame",
           "joint_states", "diagnostics_json"]

#: The frame of every scene entity and pose (the plane of the base, z = 0), as /robot_markers.
FRAME_ID = "world"
#: The channels' topics (module docstring).
TOPICS = ("/scene", "/platform/pose", "/joint_states", "/platform/state", "/tracking_error",
          "/torques", "/diagnostics")
#: The step of each part of a sample within the sample's period (``every`` steps; a shorter
#: period takes the parts from its last step on): the mechanism's scene, the pose, the state, the
#: torques, the joints, the trails (only when a point was added since their last update).
PHASES = {"mechanism": 0, "pose": 1, "state": 2, "torques": 3, "joints": 4, "trails": 5}
#: The actual poses kept by step for the tracking error (a desired pose older than this many
#: steps finds no actual pose and is drawn, not compared).
POSE_RING = 4096

_LINE_TYPES = {"line_strip": LinePrimitiveLineType.LineStrip,
               "line_list": LinePrimitiveLineType.LineList}
_NO_ROTATION = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
_IDENTITY = Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=_NO_ROTATION)

_VEC3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
_STAMP = {"type": "object", "properties": {"sec": {"type": "integer"},
                                           "nsec": {"type": "integer"}}}
#: The JSON channels' schemas (JSON Schema; the title is the schema name the app shows).
JSON_SCHEMAS: dict[str, dict[str, Any]] = {
    "/platform/state": {"title": "rrr3.PlatformState", "type": "object", "properties": {
        "timestamp": _STAMP, "step": {"type": "integer"}, "t": {"type": "number"},
        "pose": _VEC3, "velocity": _VEC3}},
    "/tracking_error": {"title": "rrr3.TrackingError", "type": "object", "properties": {
        "timestamp": _STAMP, "step": {"type": "integer"}, "t": {"type": "number"},
        "desired": _VEC3, "actual": _VEC3, "error": _VEC3,
        "error_norm_mm": {"type": "number"}}},
    "/torques": {"title": "rrr3.Torques", "type": "object", "properties": {
        "timestamp": _STAMP, "step": {"type": "integer"}, "t": {"type": "number"},
        "applied": _VEC3, "disturbance": _VEC3}},
    "/diagnostics": {"title": "diagnostic_msgs/DiagnosticArray", "type": "object", "properties": {
        "header": {"type": "object", "properties": {"stamp": _STAMP,
                                                    "frame_id": {"type": "string"}}},
        "status": {"type": "array", "items": {"type": "object", "properties": {
            "level": {"type": "integer"}, "name": {"type": "string"},
            "message": {"type": "string"}, "hardware_id": {"type": "string"},
            "values": {"type": "array", "items": {"type": "object", "properties": {
                "key": {"type": "string"}, "value": {"type": "string"}}}}}}}}},
}


class LiveViewError(SimError):
    """The live view's server could not start (port taken, bad host...) or a bad setting."""


def every_steps(rate_hz: float, dt: float) -> int:
    """The decimation of a viewer rate [Hz of simulation time] at step dt [s]: a sample every
    round(1 / (rate dt)) steps, at least 1. Raises LiveViewError for a rate <= 0."""
    if not rate_hz > 0.0:
        raise LiveViewError(f"foxglove_rate_hz must be > 0, got {rate_hz}")
    return max(1, int(round(1.0 / (float(rate_hz) * float(dt)))))


def timestamp(stamp_ns: int) -> Timestamp:
    """The foxglove Timestamp of stamp_ns [ns]."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return Timestamp(sec=sec, nsec=nsec)


def planar_angle(qz: float, qw: float) -> float:
    """phi [rad] in (-pi, pi] of the rotation about z with quaternion (0, 0, qz, qw) (the inverse
    of rrr3_common.visualization.planar_quaternion)."""
    phi = 2.0 * math.atan2(float(qz), float(qw))
    return phi - 2.0 * math.pi if phi > math.pi else (phi + 2.0 * math.pi if phi <= -math.pi
                                                      else phi)


def _stamp_json(stamp_ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _colour(rgba: Sequence[float]) -> Color:
    r, g, b, a = (float(c) for c in rgba)
    return Color(r=r, g=g, b=b, a=a)


def _xy(points: Any) -> list[list[float]]:
    return np.asarray(points, dtype=float).reshape(-1, 2).tolist()


def _entity(spec: Any, ts: Timestamp) -> SceneEntity:
    """One marker row (ns, kind, points (n, 2), colour, scale) as a scene entity of id ns: a
    line strip or line list of width scale, or one sphere of diameter scale per point."""
    colour = _colour(spec.colour)
    if spec.kind == "sphere_list":
        size = Vector3(x=float(spec.scale), y=float(spec.scale), z=float(spec.scale))
        spheres = [SpherePrimitive(pose=Pose(position=Vector3(x=x, y=y, z=0.0),
                                             orientation=_NO_ROTATION),
                                   size=size, color=colour) for x, y in _xy(spec.points)]
        return SceneEntity(timestamp=ts, frame_id=FRAME_ID, id=spec.ns, spheres=spheres)
    if spec.kind not in _LINE_TYPES:
        raise LiveViewError(f"live view: no scene primitive for marker kind {spec.kind!r}")
    line = LinePrimitive(type=_LINE_TYPES[spec.kind], pose=_IDENTITY,
                         thickness=float(spec.scale),
                         points=[Point3(x=x, y=y, z=0.0) for x, y in _xy(spec.points)],
                         color=colour)
    return SceneEntity(timestamp=ts, frame_id=FRAME_ID, id=spec.ns, lines=[line])


def scene_update(specs: Sequence[Any], stamp_ns: int) -> SceneUpdate:
    """The SceneUpdate of marker rows ``specs`` (one entity per row, id = its namespace)."""
    ts = timestamp(stamp_ns)
    return SceneUpdate(entities=[_entity(spec, ts) for spec in specs])


def pose_in_frame(pose: Sequence[float], stamp_ns: int) -> PoseInFrame:
    """The planar pose (x [m], y [m], phi [rad]) as a PoseInFrame in FRAME_ID."""
    x, y, phi = (float(v) for v in pose)
    q = Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * phi), w=math.cos(0.5 * phi))
    return PoseInFrame(timestamp=timestamp(stamp_ns), frame_id=FRAME_ID,
                       pose=Pose(position=Vector3(x=x, y=y, z=0.0), orientation=q))


def joint_states(names: Sequence[str], position: Sequence[float], velocity: Sequence[float],
                 effort: Sequence[float], stamp_ns: int) -> JointStates:
    """JointStates of the joints ``names`` (positions [rad], rates [rad/s], efforts [N m])."""
    joints = [JointState(name=n, position=float(p), velocity=float(v), effort=float(e))
              for n, p, v, e in zip(names, position, velocity, effort, strict=True)]
    return JointStates(timestamp=timestamp(stamp_ns), joints=joints)


def diagnostics_json(array: Any) -> dict[str, Any]:
    """A DiagnosticArray (duck-typed: header.stamp sec/nanosec, status of level (a byte or an
    int), name, message, hardware_id, values of key/value) as JSON shaped like the message."""
    st = array.header.stamp
    status = []
    for s in array.status:
        level = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
        status.append({"level": level, "name": s.name, "message": s.message,
                       "hardware_id": s.hardware_id,
                       "values": [{"key": kv.key, "value": kv.value} for kv in s.values]})
    return {"header": {"stamp": {"sec": int(st.sec), "nsec": int(st.nanosec)},
                       "frame_id": array.header.frame_id}, "status": status}


def _vec(v: Any) -> list[float]:
    return [float(x) for x in v]


class LiveView:
    """The Foxglove WebSocket server of one simulator and its channels (module docstring).

    port: TCP port (0: any free one, ``port`` tells which); host: the address to bind; rate_hz:
    the viewer rate [Hz of simulation time]; dt: the step [s]; joint_names (9,): the joints of
    joint_angles; joint_rates(s) -> (9,): the joints' rates of sensors s; scene(s) -> marker rows
    of the mechanism at sensors s; path(ns, points (n, 2)) -> the row of a path ('actual_path',
    'desired_path': the trails' style); trail_length: points of each trail; trail_decimation: a
    trail point every N samples (actual) or desired poses (desired); name: the server's name in
    the app; backlog: messages kept per client (the oldest dropped first). Raises
    LiveViewError when the server cannot start.
    """

    def __init__(self, *, port: int, host: str, rate_hz: float, dt: float,
                 joint_names: Sequence[str], joint_rates: Callable[[Any], Sequence[float]],
                 scene: Callable[[Any], list[Any]], path: Callable[[str, Any], Any],
                 trail_length: int = 100, trail_decimation: int = 1, name: str = "rrr3 cell",
                 backlog: int = 1024):
        self.every = every_steps(rate_hz, dt)
        self.dt = float(dt)
        self._names = list(joint_names)
        self._rates, self._scene = joint_rates, scene
        self._trail_every = max(1, int(trail_decimation))
        n = max(1, int(trail_length))
        self._trails: dict[str, deque[Point3]] = {"actual_path": deque(maxlen=n),
                                                  "desired_path": deque(maxlen=n)}
        self._trail_style = {ns: path(ns, np.zeros((0, 2))) for ns in self._trails}
        self._trails_grew = False
        self._n_actual = self._n_desired = 0
        last = self.every - 1
        self._phase = {part: min(p, last) for part, p in PHASES.items()}
        self._phases = set(self._phase.values())
        self._poses: dict[int, np.ndarray] = {}  # step -> pose, the last POSE_RING steps
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(name=name, host=host, port=int(port),
                                                 context=self._context,
                                                 message_backlog_size=int(backlog))
        except Exception as exc:  # the SDK raises RuntimeError, OSError... (no own type)
            raise LiveViewError(f"live view: cannot start the Foxglove server on "
                                f"{host}:{port}: {exc}") from exc
        ctx = self._context
        self._ch_scene = SceneUpdateChannel("/scene", context=ctx)
        self._ch_pose = PoseInFrameChannel("/platform/pose", context=ctx)
        self._ch_joints = JointStatesChannel("/joint_states", context=ctx)
        self._ch_json = {topic: foxglove.Channel(topic, schema=schema, context=ctx)
                         for topic, schema in JSON_SCHEMAS.items()}
        self.samples = 0    # samples taken (every ``every`` steps)
        self.closed = False

    @property
    def port(self) -> int:
        """The TCP port the server listens on."""
        return int(self._server.port)

    def subscribed(self) -> list[str]:
        """The topics (``TOPICS`` order) a client subscribed to."""
        chans: dict[str, Any] = {"/scene": self._ch_scene, "/platform/pose": self._ch_pose,
                                 "/joint_states": self._ch_joints, **self._ch_json}
        return [t for t in TOPICS if chans[t].has_sinks()]

    # ---- what the run hands in ---------------------------------------------------------------
    def step(self, s: Any, stamp_ns: int) -> None:
        """Sensors ``s`` of step s.step, stamped stamp_ns [ns]: kept for the tracking error;
        the parts of the sample due at this step of the period (``PHASES``) are logged."""
        self._poses[s.step] = s.pose
        self._poses.pop(s.step - POSE_RING, None)
        phase = s.step % self.every
        if phase in self._phases and not self.closed:
            self.sample(s, stamp_ns, phase)

    def sample(self, s: Any, ns: int, phase: int | None = None) -> None:
        """Log the parts of a sample of phase ``phase`` (None: every part) of sensors ``s``
        (step, t, pose, pose_dot, joint_angles, joint_velocity, joint_effort, disturbance)
        stamped ns [ns] to the channels a client subscribed; the actual trail grows (with the
        mechanism's part) whether or not one did."""
        due = self._phase if phase is None else {k: v for k, v in self._phase.items()
                                                 if v == phase}
        if "mechanism" in due:
            self.samples += 1
            if self._n_actual % self._trail_every == 0:
                self._trails["actual_path"].append(Point3(x=float(s.pose[0]),
                                                          y=float(s.pose[1]), z=0.0))
                self._trails_grew = True
            self._n_actual += 1
            if self._ch_scene.has_sinks():
                self._ch_scene.log(scene_update(self._scene(s), ns), log_time=ns)
        if "pose" in due and self._ch_pose.has_sinks():
            self._ch_pose.log(pose_in_frame(s.pose, ns), log_time=ns)
        head = {"timestamp": _stamp_json(ns), "step": int(s.step), "t": float(s.t)}
        if "state" in due:
            self._json("/platform/state", lambda: {**head, "pose": _vec(s.pose),
                                                   "velocity": _vec(s.pose_dot)}, ns)
        if "torques" in due:
            self._json("/torques", lambda: {**head, "applied": _vec(s.joint_effort),
                                            "disturbance": _vec(s.disturbance)}, ns)
        if "joints" in due and self._ch_joints.has_sinks():
            rates = self._rates(s)
            effort = list(s.joint_effort) + [0.0] * (len(self._names) - len(s.joint_effort))
            self._ch_joints.log(joint_states(self._names, s.joint_angles, rates, effort, ns),
                                log_time=ns)
        if "trails" in due and self._trails_grew and self._ch_scene.has_sinks():
            self._trails_grew = False
            self._ch_scene.log(self._trail_update(ns), log_time=ns)

    def _trail_update(self, ns: int) -> SceneUpdate:
        """Both trails as entities of their path rows' style (the other entities stay)."""
        ts = timestamp(ns)
        entities = []
        for name, points in self._trails.items():
            style = self._trail_style[name]
            line = LinePrimitive(type=_LINE_TYPES[style.kind], pose=_IDENTITY,
                                 thickness=float(style.scale), points=list(points),
                                 color=_colour(style.colour))
            entities.append(SceneEntity(timestamp=ts, frame_id=FRAME_ID, id=name, lines=[line]))
        return SceneUpdate(entities=entities)

    def desired(self, stamp_ns: int, pose: Sequence[float]) -> None:
        """A desired pose (x, y, phi) at stamp_ns [ns] (the trajectory's viewer pose): the
        desired trail, and the tracking error against the actual pose of that step when it is
        still kept."""
        if self.closed:
            return
        if self._n_desired % self._trail_every == 0:
            self._trails["desired_path"].append(Point3(x=float(pose[0]), y=float(pose[1]),
                                                       z=0.0))
            self._trails_grew = True
        self._n_desired += 1
        ch = self._ch_json["/tracking_error"]
        if not ch.has_sinks():
            return
        k = int(round(stamp_ns * 1e-9 / self.dt))
        actual = self._actual_at(k)
        if actual is None:
            return
        d = np.asarray(pose, dtype=float)
        err = d - actual
        ch.log({"timestamp": _stamp_json(stamp_ns), "step": k, "t": k * self.dt,
                "desired": _vec(d), "actual": _vec(actual), "error": _vec(err),
                "error_norm_mm": float(1e3 * math.hypot(err[0], err[1]))}, log_time=stamp_ns)

    def diagnostics(self, array: Any, stamp_ns: int) -> None:
        """The simulator's DiagnosticArray (published at its own rate) to ``/diagnostics``."""
        ch = self._ch_json["/diagnostics"]
        if not self.closed and ch.has_sinks():
            ch.log(diagnostics_json(array), log_time=stamp_ns)

    def close(self) -> None:
        """Stop the server (its clients are disconnected); nothing is logged afterwards."""
        if self.closed:
            return
        self.closed = True
        self._server.stop()

    # ---- helpers ------------------------------------------------------------------------------
    def _json(self, topic: str, payload: Callable[[], dict[str, Any]], ns: int) -> None:
        ch = self._ch_json[topic]
        if ch.has_sinks():
            ch.log(payload(), log_time=ns)

    def _actual_at(self, k: int) -> np.ndarray | None:
        """The actual pose (3,) of step k if it is still kept."""
        pose = self._poses.get(k)
        return None if pose is None else np.asarray(pose, dtype=float)

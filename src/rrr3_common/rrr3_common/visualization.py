"""The robot as standard visualisation messages: a MarkerArray of the mechanism, paths, poses.

RViz or Foxglove with fixed frame ``world`` draws these without TF (docs/visualization.md).

Pure part (numpy only): ``mechanism_markers`` turns a mechanism geometry (duck-typed: motors,
elbows, platform_joints (3, 2) and centre (2,) in [m], as ``rrr3_model.geometry.MechanismGeometry``
gives them) into ``MarkerSpec`` rows (namespace, id, kind, points (n, 2) [m], colour RGBA, scale
[m]); ``path_marker`` does the same for a polyline (n, 2); ``Trail`` keeps the last poses of a
path; ``planar_quaternion`` is the orientation of a planar pose.

Message part (visualization_msgs, geometry_msgs: message packages, no rclpy):
``fill_marker_array`` writes specs into a MarkerArray, ``fill_pose_stamped`` a planar pose
(x, y, phi) into a PoseStamped (z = 0, rotation phi about z). The nodes only decide when to publish.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np
from geometry_msgs.msg import Point, PoseStamped
from visualization_msgs.msg import Marker, MarkerArray

from .stamps import set_stamp

__all__ = [
    "FRAME_ID", "MarkerSpec", "KINDS", "COLOURS", "MECHANISM_NAMESPACES", "mechanism_markers",
    "path_marker", "Trail", "planar_quaternion", "fill_marker_array", "fill_pose_stamped",
]

#: The fixed frame every marker and pose is expressed in (the plane of the base, z = 0).
FRAME_ID = "world"

#: Marker kinds used here -> visualization_msgs/Marker type constants.
KINDS = {"line_strip": Marker.LINE_STRIP, "line_list": Marker.LINE_LIST,
         "sphere_list": Marker.SPHERE_LIST}

#: RGBA colours [0..1] per namespace.
COLOURS = {
    "base": (0.45, 0.45, 0.45, 1.0),
    "motors": (0.15, 0.15, 0.15, 1.0),
    "active_links": (0.12, 0.47, 0.71, 1.0),
    "passive_links": (1.0, 0.5, 0.05, 1.0),
    "joints": (0.3, 0.3, 0.3, 1.0),
    "platform": (0.17, 0.63, 0.17, 1.0),
    "desired_path": (0.0, 0.0, 0.0, 0.6),
    "actual_path": (0.84, 0.15, 0.16, 1.0),
}

#: The namespaces of ``mechanism_markers`` in order; each marker has id 0 in its namespace.
MECHANISM_NAMESPACES = ("base", "motors", "active_links", "passive_links", "joints", "platform")

_LINE = 0.008      # line width [m]
_MOTOR = 0.04      # motor sphere diameter [m]
_JOINT = 0.02      # passive joint sphere diameter [m]
_PATH = 0.004      # path line width [m]


class MarkerSpec(NamedTuple):
    """One marker, ROS-free: ns and id (its identity for RViz), kind (a ``KINDS`` key),
    points (n, 2) [m] in the world plane, colour (4,) RGBA [0..1], scale [m] (line width or
    sphere diameter)."""

    ns: str
    id: int
    kind: str
    points: np.ndarray
    colour: tuple[float, float, float, float]
    scale: float


def _closed(points: np.ndarray) -> np.ndarray:
    return np.vstack([points, points[:1]])


def _pairs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(2n, 2) rows a_0, b_0, a_1, b_1, ... (a LINE_LIST of the segments a_i -> b_i)."""
    return np.stack([a, b], axis=1).reshape(-1, 2)


def mechanism_markers(geometry) -> list[MarkerSpec]:
    """The mechanism at one instant as ``MarkerSpec`` rows, in ``MECHANISM_NAMESPACES`` order:
    base triangle O1 O2 O3 (closed line strip), motors O_i (spheres), active links O_i -> E_i and
    passive links E_i -> P_i (line lists), joints E_i then P_i (spheres), platform triangle
    P1 P2 P3 (closed line strip). geometry: motors, elbows, platform_joints (3, 2) [m]."""
    o = np.asarray(geometry.motors, dtype=float)
    e = np.asarray(geometry.elbows, dtype=float)
    p = np.asarray(geometry.platform_joints, dtype=float)
    rows = (("base", "line_strip", _closed(o), _LINE),
            ("motors", "sphere_list", o, _MOTOR),
            ("active_links", "line_list", _pairs(o, e), _LINE),
            ("passive_links", "line_list", _pairs(e, p), _LINE),
            ("joints", "sphere_list", np.vstack([e, p]), _JOINT),
            ("platform", "line_strip", _closed(p), _LINE))
    return [MarkerSpec(ns, 0, kind, pts, COLOURS[ns], scale) for ns, kind, pts, scale in rows]


def path_marker(ns: str, points) -> MarkerSpec:
    """A path polyline (n, 2) [m] as a line strip in namespace ns ('desired_path' or
    'actual_path', which pick the colour)."""
    return MarkerSpec(ns, 0, "line_strip", np.asarray(points, dtype=float).reshape(-1, 2),
                      COLOURS[ns], _PATH)


class Trail:
    """The last ``capacity`` points (x, y) [m] of a path (oldest dropped first)."""

    def __init__(self, capacity: int):
        if int(capacity) < 1:
            raise ValueError(f"Trail capacity must be >= 1, got {capacity}")
        self._points: deque = deque(maxlen=int(capacity))

    def append(self, xy: Sequence[float]) -> None:
        """Add one point (2,) [m] (e.g. pose[:2])."""
        self._points.append((float(xy[0]), float(xy[1])))

    def __len__(self) -> int:
        return len(self._points)

    def points(self) -> np.ndarray:
        """(n, 2) the kept points, oldest first."""
        return np.array(self._points, dtype=float).reshape(-1, 2)


def planar_quaternion(phi: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation by phi [rad] about the z axis."""
    return (0.0, 0.0, math.sin(0.5 * phi), math.cos(0.5 * phi))


# ------------------------------------------------------------------------ message part


def _fill_marker(m: Marker, spec: MarkerSpec, stamp_ns: int, frame_id: str, full: bool) -> None:
    set_stamp(m.header.stamp, stamp_ns)
    if full:  # a new Marker, or another marker than last time: every constant field too
        m.header.frame_id = frame_id
        m.ns = spec.ns
        m.id = int(spec.id)
        m.type = KINDS[spec.kind]
        m.action = Marker.ADD
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = float(spec.scale)
        m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in spec.colour)
    m.points = [Point(x=x, y=y, z=0.0) for x, y in np.asarray(spec.points, dtype=float).tolist()]


def fill_marker_array(msg: MarkerArray, specs: Iterable[MarkerSpec], stamp_ns: int,
                      frame_id: str = FRAME_ID) -> MarkerArray:
    """Write ``specs`` into ``msg`` (reusing its Marker objects when the count matches), every
    marker stamped stamp_ns [ns of simulation time] in frame_id, action ADD, lifetime 0 (kept
    until replaced), identity pose (the points are world coordinates, z = 0); returns msg.
    A reused Marker that already shows the same ns, id and frame gets only its stamp and points
    (the constant fields cost more than the points in Python)."""
    specs = list(specs)
    if len(msg.markers) != len(specs):
        msg.markers = [Marker() for _ in specs]
    for m, spec in zip(msg.markers, specs, strict=True):
        same = (m.ns == spec.ns and m.id == spec.id and m.header.frame_id == frame_id
                and m.type == KINDS[spec.kind])
        _fill_marker(m, spec, stamp_ns, frame_id, full=not same)
    return msg


def fill_pose_stamped(msg: PoseStamped, pose, stamp_ns: int,
                      frame_id: str = FRAME_ID) -> PoseStamped:
    """Write the planar pose (3,) = (x [m], y [m], phi [rad]) into msg: position (x, y, 0),
    orientation ``planar_quaternion(phi)``, stamp stamp_ns [ns], frame_id; returns msg."""
    x, y, phi = (float(v) for v in pose)
    set_stamp(msg.header.stamp, stamp_ns)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, 0.0
    q = msg.pose.orientation
    q.x, q.y, q.z, q.w = planar_quaternion(phi)
    return msg

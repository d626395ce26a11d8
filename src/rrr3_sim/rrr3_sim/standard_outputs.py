"""The simulator's standard-type outputs, filled from the plant's ``Sensors``.

* ``robot_markers`` (visualization_msgs/MarkerArray, frame ``world``): the mechanism at the sample
  (rrr3_model.geometry, through rrr3_common.visualization) and a trail of the actual path (the
  current pose is the trail's last point when it was just appended);
* ``platform/pose`` (geometry_msgs/PoseStamped): the actual platform pose;
* ``joint_states`` (sensor_msgs/JointState, frame ``world``): positions, velocities and efforts of
  all nine joints: the three actuated ones as measured (effort = the applied torque of the last
  step [N m]), the passive and platform joints' positions and rates from the kinematics
  (rrr3_model.kinematics.joint_rates) and effort 0 (unactuated, frictionless);
* ``robot_description`` (std_msgs/String): the URDF of the robot (rrr3_model.urdf), whose joint
  names are those of ``joint_states``;
* ``diagnostics`` (diagnostic_msgs/DiagnosticArray): timing, inputs, saturation, singularity margin
  and run state, levels from ``rrr3_common.diagnostics`` with the node's thresholds.

No rclpy: the node owns the publishers and the decimation; this module only fills messages.
Stamps are the sample's simulation time (integer ns).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from rrr3_common.diagnostics import (
    ERROR,
    WARN,
    CountRule,
    DiagnosticsMonitor,
    ErrorTextRule,
    FlagRule,
    TextRule,
    count_rule,
    fill_diagnostic_array,
    margin_rule,
)
from rrr3_common.stamps import set_stamp
from rrr3_common.visualization import (
    FRAME_ID,
    MarkerSpec,
    Trail,
    fill_marker_array,
    fill_pose_stamped,
    mechanism_markers,
    path_marker,
)
from rrr3_model import kinematics as kin
from rrr3_model.geometry import mechanism_geometry
from rrr3_model.params import RobotParams
from rrr3_model.urdf import robot_urdf

from .run_report import DIAGNOSTIC_KEYS

__all__ = ["SimulatorOutputs", "simulator_monitor", "robot_description", "DIAGNOSTIC_KEYS"]


def robot_description(robot: RobotParams) -> String:
    """The std_msgs/String holding the URDF of robot (rrr3_model.urdf.robot_urdf)."""
    return String(data=robot_urdf(robot))


def simulator_monitor(settings: Mapping[str, Any]) -> DiagnosticsMonitor:
    """The simulator's diagnostics groups with the thresholds of its settings
    (``diagnostics_<key>`` = [warn, error]); raises ValueError for inconsistent thresholds."""
    def count(key: str) -> CountRule:
        return count_rule(settings, key)

    return DiagnosticsMonitor({
        "timing": [count("deadline_misses"), count("missed_commands"), count("stale_commands"),
                   FlagRule("watchdog_tripped", ERROR), TextRule("timing")],
        "inputs": [count("rejected_commands"), count("refused_commands"),
                   FlagRule("intruders", WARN)],
        "saturation": [count("saturated_steps")],
        "singularity": [margin_rule(settings, "singularity_margin")],
        "run": [TextRule("state"), ErrorTextRule("error")],
    })


class SimulatorOutputs:
    """Fills the standard messages for one robot (see the module docstring).

    robot: the RobotParams; joint_names (9,); trail_length: points of the actual-path trail,
    one every trail_decimation marker messages (the trail's points dominate the cost of a
    MarkerArray: about 4 us per point to serialise); settings: the node's settings
    (``diagnostics_*`` thresholds); node_name: the diagnostics' status prefix. Reuses its
    message objects (publish them at once).
    """

    def __init__(self, robot: RobotParams, joint_names: Sequence[str], trail_length: int,
                 trail_decimation: int, settings: Mapping[str, Any], node_name: str = "simulator"):
        self.robot = robot
        self.trail = Trail(trail_length)
        self.trail_decimation = max(1, int(trail_decimation))
        self._marker_messages = 0
        self.monitor = simulator_monitor(settings)
        self.node_name = node_name
        self.markers = MarkerArray()
        self.pose = PoseStamped()
        self.joints = JointState()
        self.joints.name = list(joint_names)
        self.joints.header.frame_id = FRAME_ID
        self.diagnostic_array = DiagnosticArray()

    def fill_markers(self, s: Any, stamp_ns: int) -> MarkerArray:
        """The mechanism at sensors s (pose, measured theta) plus the trail (s.pose appended
        every trail_decimation calls, the first one included)."""
        if self._marker_messages % self.trail_decimation == 0:
            self.trail.append(s.pose[:2])
        self._marker_messages += 1
        specs = self.mechanism(s) + [path_marker("actual_path", self.trail.points())]
        return fill_marker_array(self.markers, specs, stamp_ns)

    def mechanism(self, s: Any) -> list[MarkerSpec]:
        """The mechanism at sensors s (pose, measured theta) as marker rows
        (rrr3_common.visualization.mechanism_markers): the scene of ``robot_markers`` and of the
        live view."""
        return mechanism_markers(mechanism_geometry(self.robot, s.pose, s.joint_position))

    def fill_pose(self, s: Any, stamp_ns: int) -> PoseStamped:
        """The actual platform pose of sensors s."""
        return fill_pose_stamped(self.pose, s.pose, stamp_ns)

    def fill_joint_state(self, s: Any, stamp_ns: int) -> JointState:
        """All nine joints of sensors s (positions, rates, efforts; see the module docstring)."""
        m = self.joints
        set_stamp(m.header.stamp, stamp_ns)
        m.position = [float(v) for v in s.joint_angles]
        m.velocity = [float(v) for v in self.joint_rates(s)]
        m.effort = [float(v) for v in s.joint_effort] + [0.0] * (len(m.name) - 3)
        return m

    def joint_rates(self, s: Any) -> Any:
        """(9,) the rates of all nine joints of sensors s: the actuated ones as measured, the
        others from the kinematics (rrr3_model.kinematics.joint_rates)."""
        rates = kin.joint_rates(self.robot, s.pose, s.pose_dot, theta_dot=s.joint_velocity)
        rates[:3] = s.joint_velocity
        return rates

    def fill_diagnostics(self, values: Mapping[str, Any], stamp_ns: int) -> DiagnosticArray:
        """The DiagnosticArray for the node's current values (keys ``DIAGNOSTIC_KEYS``)."""
        return fill_diagnostic_array(self.diagnostic_array, self.monitor.evaluate(values),
                                     stamp_ns, self.node_name)

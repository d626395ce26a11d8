"""Standard-type outputs of the controller and trajectory nodes; no rclpy.

* trajectory: ``setpoint/pose`` (geometry_msgs/PoseStamped, the desired pose at the current sim
  time) and the whole desired path as a ``desired_path`` line strip on ``robot_markers``
  (visualization_msgs/MarkerArray, frame ``world``), the simulator drawing the robot and the actual
  path on the same topic (other namespaces): ``TrajectoryOutputs``;
* controller: ``diagnostics`` (diagnostic_msgs/DiagnosticArray): setpoint timing (stale samples),
  rejected inputs, faults, saturation, singularity margin and mode, levels from
  rrr3_common.diagnostics with the node's thresholds: ``ControllerHealth``.

The nodes own the publishers and decide when; this module fills the messages.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from visualization_msgs.msg import MarkerArray

from rrr3_common.diagnostics import (
    WARN,
    CountRule,
    DiagnosticsMonitor,
    FlagRule,
    TextRule,
    count_rule,
    fill_diagnostic_array,
    margin_rule,
)
from rrr3_common.visualization import fill_marker_array, fill_pose_stamped, path_marker

__all__ = ["TrajectoryOutputs", "ControllerHealth", "controller_monitor", "PATH_MARKER_SAMPLES"]

#: points of the desired-path line strip (whole path)
PATH_MARKER_SAMPLES = 400


class TrajectoryOutputs:
    """The trajectory's pose and path messages for ``trajectory`` (a ButterflyTrajectory: its
    ``setpoint(t)`` and ``params.duration`` [s])."""

    def __init__(self, trajectory: Any) -> None:
        self.trajectory = trajectory
        times = np.linspace(0.0, float(trajectory.params.duration), PATH_MARKER_SAMPLES)
        self.path_points = np.array([trajectory.setpoint(t).pose[:2] for t in times])
        self.markers = MarkerArray()
        self.pose = PoseStamped()

    def fill_pose(self, t: float, stamp_ns: int) -> PoseStamped:
        """The desired pose at t [s] (the same ``setpoint(t)`` as /setpoint), stamped stamp_ns."""
        return fill_pose_stamped(self.pose, self.trajectory.setpoint(t).pose, stamp_ns)

    def fill_path(self, stamp_ns: int) -> MarkerArray:
        """The whole desired path (``PATH_MARKER_SAMPLES`` points over [0, duration])."""
        return fill_marker_array(self.markers, [path_marker("desired_path", self.path_points)],
                                 stamp_ns)


def controller_monitor(settings: Mapping[str, Any]) -> DiagnosticsMonitor:
    """The controller's diagnostics groups with the thresholds of its settings
    (``diagnostics_<key>`` = [warn, error]); raises ValueError for inconsistent thresholds."""
    def count(key: str) -> CountRule:
        return count_rule(settings, key)

    return DiagnosticsMonitor({
        "timing": [count("stale_samples"), FlagRule("setpoint_stale", WARN)],
        "inputs": [count("rejected_inputs"), count("faults")],
        "saturation": [count("saturated_samples")],
        "singularity": [margin_rule(settings, "singularity_margin")],
        "mode": [TextRule("mode")],
    })


class ControllerHealth:
    """Counts what the controller did per sample (``observe``) and reports it (``fill``).

    The singularity margin reported is the smallest since the previous report (not only the
    last sample's); counts are running totals (the monitor levels their increase per report).
    """

    def __init__(self, settings: Mapping[str, Any], node_name: str = "controller"):
        self.monitor = controller_monitor(settings)
        self.node_name = node_name
        self.msg = DiagnosticArray()
        self.stale_samples = self.saturated_samples = self.faults = 0
        self.rejected_inputs = 0
        self._min_margin = float("inf")
        self._last = None

    def observe(self, out: Any, rejected_inputs: int | None = None) -> None:
        """Account one ControlOutput (saturated, fault, setpoint_stale, singularity_margin, mode);
        rejected_inputs: the node's running total of rejected inputs (default: the core's
        ``out.rejected_inputs``)."""
        self.saturated_samples += bool(out.saturated)
        self.faults += bool(out.fault)
        self.stale_samples += bool(out.setpoint_stale)
        self.rejected_inputs = int(out.rejected_inputs if rejected_inputs is None
                                   else rejected_inputs)
        self._min_margin = min(self._min_margin, float(out.singularity_margin))
        self._last = out

    def fill(self, stamp_ns: int) -> DiagnosticArray:
        """The DiagnosticArray for what was observed so far (resets the window's margin)."""
        last = self._last
        values = {"stale_samples": self.stale_samples,
                  "setpoint_stale": bool(last.setpoint_stale) if last is not None else False,
                  "rejected_inputs": self.rejected_inputs, "faults": self.faults,
                  "saturated_samples": self.saturated_samples,
                  "singularity_margin": self._min_margin,
                  "mode": last.mode if last is not None else ""}
        self._min_margin = float("inf")
        return fill_diagnostic_array(self.msg, self.monitor.evaluate(values), stamp_ns,
                                     self.node_name)

"""QoS of the node graph's per-step topics, one definition for every node that uses them.

``GRAPH_QOS``: reliable, keep-last 10, volatile. Used by the simulator (rrr3_sim) and the controller
(rrr3_control) for /clock, /actuators/state, /actuators/command, /platform/state, /disturbance,
/joint_states and the statuses (docs/nodes.md, "Topics and QoS"). Lockstep needs reliable delivery:
a lost sample or command would stall the step pairing until the simulator re-sends.

``setpoint_qos(depth)``: reliable, keep-last ``depth``, **transient local**: the trajectory node
publishes /setpoint with it (depth = its lookahead window) and the controller subscribes with it, so
a controller that joins late still receives the window (a volatile publisher is incompatible).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["GRAPH_QOS", "setpoint_qos"]

GRAPH_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                       durability=DurabilityPolicy.VOLATILE)


def setpoint_qos(depth: int) -> QoSProfile:
    """Reliable, transient-local, keep-last ``depth`` (>= 1): late joiners get the window."""
    return QoSProfile(depth=max(1, int(depth)), reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.TRANSIENT_LOCAL)

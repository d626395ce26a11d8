"""``foreign_pd``: a controller node of one's own that speaks the simulator's command protocol.

    ros2 run rrr3_examples foreign_pd --ros-args -p kp:="[2000.0, 2000.0, 2000.0]"

A template for a node written outside this project: it imports rclpy and the message packages
only. It subscribes ``actuators/state`` (the simulator's samples) and ``setpoint`` (the
trajectory's Cartesian setpoints, transient local), pairs each sample with the setpoint of the same
stamp, and answers with an ``actuators/command`` (rrr3_msgs/TorqueCommand) that echoes the
sample's stamp, ``step`` and ``session``: a joint-space PD on the inverse kinematics of the
setpoint, tau = kp (theta_d - theta) + kd (theta_d' - theta'), clipped to ``torque_limit``.
The protocol (lockstep, real time, what the simulator refuses) is in docs/extending.md.
"""

from __future__ import annotations

import math
import signal

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.signals import SignalHandlerOptions

from rrr3_msgs.msg import ActuatorState, CartesianSetpoint, TorqueCommand

#: name: (default, description, read_only). The geometry must be the simulated robot's (the
#: defaults are the cell's robot; a different robot.* of the simulator needs the same values here).
PARAMETERS = {
    "kp": ([2000.0, 2000.0, 2000.0], "proportional gain per joint [N m/rad]", False),
    "kd": ([60.0, 60.0, 60.0], "derivative gain per joint [N m s/rad]", False),
    "torque_limit": (200.0, "clip each joint torque to +- this [N m]", False),
    "l1": (0.4, "active link length [m]", True),
    "l2": (0.6, "passive link length [m]", True),
    "l3": (0.4, "platform centre to platform joint [m]", True),
    "base_x": ([0.0, 1.0, 0.5], "motor x positions [m]", True),
    "base_y": ([0.0, 0.0, 0.8660254037844386], "motor y positions [m]", True),
    "platform_joint_offsets": ([0.5235987755982988, 2.6179938779914944, -1.5707963267948966],
                               "platform joint angles relative to phi [rad]", True),
    "working_modes": ([1, 1, 1], "elbow sign per leg, theta = alpha + mode psi [-]", True),
    "smoke_test": (False, "accepted (executables contract); the node runs until stopped", True),
}


def joint_setpoint(g: dict, pose, vel) -> tuple[list[float], list[float]]:
    """Motor angles [rad] and rates [rad/s] of the platform pose (x, y, phi) and its velocity:
    theta_i = alpha_i + mode_i psi_i (the direction of P_i - O_i and the elbow angle by the law of
    cosines), theta_i' from d/dt |P_i - E_i|^2 = 0 (O_i the motor, E_i the elbow, P_i the platform
    joint). ValueError when a leg cannot reach its platform joint."""
    l1, l2, l3 = g["l1"], g["l2"], g["l3"]
    theta, rate = [], []
    for i in range(3):
        c, s = math.cos(pose[2] + g["platform_joint_offsets"][i]), \
            math.sin(pose[2] + g["platform_joint_offsets"][i])
        dx, dy = pose[0] - l3 * c - g["base_x"][i], pose[1] - l3 * s - g["base_y"][i]
        d = math.hypot(dx, dy)
        cpsi = (l1 * l1 - l2 * l2 + d * d) / (2.0 * l1 * d)
        if abs(cpsi) > 1.0:
            raise ValueError(f"pose {list(pose)} is out of reach of leg {i + 1}")
        th = math.atan2(dy, dx) + g["working_modes"][i] * math.acos(cpsi)
        ex, ey = dx - l1 * math.cos(th), dy - l1 * math.sin(th)  # P_i - E_i
        px, py = vel[0] + l3 * s * vel[2], vel[1] - l3 * c * vel[2]  # P_i'
        theta.append(th)
        rate.append((ex * px + ey * py) / (l1 * (ey * math.cos(th) - ex * math.sin(th))))
    return theta, rate


def floats(a) -> list[float]:
    """A message's array as Python floats (math on them is several times faster)."""
    return [float(v) for v in a]


def pd_torque(g: dict, sample: ActuatorState, sp: CartesianSetpoint) -> list[float]:
    """The PD torque [N m] of the three joints for a sample and its setpoint."""
    theta_d, theta_d_dot = joint_setpoint(g, floats(sp.pose), floats(sp.velocity))
    theta, theta_dot = floats(sample.position), floats(sample.velocity)
    lim, tau = g["torque_limit"], []
    for i in range(3):
        e = (theta_d[i] - theta[i] + math.pi) % (2.0 * math.pi) - math.pi  # wrapped
        t = g["kp"][i] * e + g["kd"][i] * (theta_d_dot[i] - theta_dot[i])
        tau.append(min(max(t, -lim), lim))
    return tau


def stamp_ns(stamp) -> int:
    """A header stamp as integer nanoseconds (the key that pairs a sample with its setpoint)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class ForeignPD(Node):
    """The node; keyword arguments go to rclpy's Node (context, parameter_overrides...)."""

    def __init__(self, **kwargs) -> None:
        super().__init__("foreign_pd", **kwargs)
        for name, (default, text, read_only) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(
                description=text, read_only=read_only))
        # rclpy ignores an override (-p name:=value) of an undeclared name; it keeps them here
        unknown = [n for n in self._parameter_overrides if not self.has_parameter(n)]
        if unknown:
            raise ValueError(f"unknown parameter(s) {unknown}; declared: {list(PARAMETERS)}")
        self.g = {n: self.get_parameter(n).value for n in PARAMETERS}
        start = self._on_set([self.get_parameter(n) for n in ("kp", "kd", "torque_limit")])
        if not start.successful:
            raise ValueError(start.reason)
        self.add_on_set_parameters_callback(self._on_set)
        self.setpoints: dict[int, CartesianSetpoint] = {}  # by stamp [ns], oldest first
        self.held: CartesianSetpoint | None = None  # the newest setpoint before the sample
        self.torque = [0.0, 0.0, 0.0]
        self.answered = self.held_setpoints = 0
        self.cmd = TorqueCommand()
        # the setpoint window is published ahead and transient local: a late joiner gets it
        self.create_subscription(CartesianSetpoint, "setpoint", self.on_setpoint, QoSProfile(
            depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.pub = self.create_publisher(TorqueCommand, "actuators/command", 10)
        # keep last 1: in real time a late node answers the newest sample, not a queue of old ones
        self.create_subscription(ActuatorState, "actuators/state", self.on_sample, 1)

    def _on_set(self, params) -> SetParametersResult:
        """Gains and limit at run time (ros2 param set): three (one) finite values >= 0."""
        for p in params:
            if p.name not in ("kp", "kd", "torque_limit"):
                continue  # the geometry is read-only: ROS refuses a change itself
            one = p.name == "torque_limit"
            v = [p.value] if one else list(p.value)
            if len(v) != (1 if one else 3) or not all(math.isfinite(x) and x >= 0 for x in v):
                return SetParametersResult(successful=False, reason=(
                    f"{p.name} takes {'one value' if one else '3 values'}, finite and >= 0, "
                    f"got {p.value!r}"))
        self.g.update({p.name: p.value for p in params})
        return SetParametersResult(successful=True)

    def on_setpoint(self, msg: CartesianSetpoint) -> None:
        self.setpoints[stamp_ns(msg.header.stamp)] = msg

    def on_sample(self, msg: ActuatorState) -> None:
        t = stamp_ns(msg.header.stamp)
        while self.setpoints and next(iter(self.setpoints)) < t:  # past ones: the newest is held
            self.held = self.setpoints.pop(next(iter(self.setpoints)))
        sp = self.setpoints.get(t)
        if sp is None:
            if self.held is None:
                return  # no setpoint yet: lockstep re-sends the sample, real time holds still
            sp = self.held
            self.held_setpoints += 1
            self.get_logger().warning(f"no setpoint for step {msg.step}: the last one held "
                                      f"({self.held_setpoints} so far)",
                                      throttle_duration_sec=1.0)
        try:
            self.torque = pd_torque(self.g, msg, sp)
        except ValueError as exc:  # answer anyway (lockstep waits for it): last torque held
            self.get_logger().error(f"step {msg.step}: {exc}; last torque held",
                                    throttle_duration_sec=1.0)
        self.cmd.header.stamp = msg.header.stamp  # echo the sample: stamp, step and session
        self.cmd.step = msg.step
        self.cmd.session = msg.session
        self.cmd.effort = self.torque
        self.pub.publish(self.cmd)
        self.answered += 1


def main(args: list[str] | None = None) -> int:
    """``ros2 run rrr3_examples foreign_pd``: spin until SIGINT or SIGTERM, exit 0; a bad or
    unknown parameter: an error naming it, exit 2."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []  # our own handlers: the context stays valid until the loop has ended
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: stop.append(signum))
    try:
        node = ForeignPD()
    except (ParameterException, ValueError) as exc:
        get_logger("foreign_pd").error(f"refused to start: {exc}")
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    node.get_logger().info("ready")
    try:
        while not stop:
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    finally:
        node.get_logger().info(f"answered {node.answered} samples, held a setpoint "
                               f"{node.held_setpoints} times")
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Translation between rrr3_msgs messages and the control core's types (no control logic here).

Stamps are integer nanoseconds of simulation time (``rrr3_common.stamps``: one rounding rule for the
simulator, the trajectory and the controller, so a sample and the setpoint of the same instant carry
the same stamp and pair exactly by key). Arrays are (3,) float64 in the messages' units;
``TorqueCommand.effort`` is an unbounded ``float64[]`` (an ``array.array('d')`` in rclpy), filled
with exactly 3 values by ``torque_effort``.
"""

from __future__ import annotations

from array import array
from typing import Any

import numpy as np

from rrr3_common.stamps import set_stamp

from .controllers import ActuatorSample, ControlOutput
from .trajectory import Setpoint

__all__ = [
    "sample_from_msg",
    "setpoint_from_msg",
    "fill_setpoint_msg",
    "torque_effort",
    "fill_torque_command",
    "fill_controller_status",
]


def sample_from_msg(msg: Any) -> ActuatorSample:
    """rrr3_msgs/ActuatorState -> ActuatorSample (copies; no validation: the controller
    validates)."""
    return ActuatorSample(
        np.array(msg.position, dtype=float),
        np.array(msg.velocity, dtype=float),
        np.array(msg.acceleration, dtype=float),
        np.array(msg.effort, dtype=float),
    )


def setpoint_from_msg(msg: Any) -> Setpoint:
    """rrr3_msgs/CartesianSetpoint -> Setpoint (copies)."""
    return Setpoint(
        np.array(msg.pose, dtype=float),
        np.array(msg.velocity, dtype=float),
        np.array(msg.acceleration, dtype=float),
    )


def fill_setpoint_msg(msg: Any, sp: Setpoint, ns: int) -> None:
    """Write Setpoint ``sp`` at stamp ns [ns] into a CartesianSetpoint (in place, reusable)."""
    set_stamp(msg.header.stamp, ns)
    msg.pose[:] = sp.pose
    msg.velocity[:] = sp.velocity
    msg.acceleration[:] = sp.acceleration


def torque_effort(tau: Any) -> array:
    """Torque ``tau`` (3,) [N m] as the ``float64[]`` value of TorqueCommand.effort.

    An ``array('d')`` is what rclpy stores for an unbounded float64 sequence (an ndarray is not
    accepted by the generated setter); about 1 us per command here. Raises ValueError unless tau
    holds exactly 3 values."""
    a = np.ascontiguousarray(tau, dtype=np.float64)
    if a.shape != (3,):
        raise ValueError(f"a torque command holds 3 joint torques, got shape {a.shape}")
    return array("d", a.tobytes())


def fill_torque_command(msg: Any, out: ControlOutput, step: int, stamp: Any) -> None:
    """TorqueCommand answering sample ``step`` (stamp echoed) with the torque of ``out``."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp.sec, stamp.nanosec
    msg.step = int(step)
    msg.effort = torque_effort(out.torque)


def _finite_or_zero(a: Any) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return np.where(np.isfinite(a), a, 0.0)


def fill_controller_status(msg: Any, out: ControlOutput, step: int, stamp: Any) -> None:
    """ControllerStatus for sample ``step`` from ``out``. Undefined errors (NaN, after a held
    output) are published as NaN: they are reported, not invented."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp.sec, stamp.nanosec
    msg.step = int(step)
    msg.mode = out.mode
    msg.pose_error[:] = out.pose_error
    msg.velocity_error[:] = out.velocity_error
    msg.disturbance_estimate[:] = _finite_or_zero(out.disturbance_estimate)
    msg.inertia_estimate[:] = _finite_or_zero(out.inertia_estimate)
    msg.effort[:] = out.torque
    msg.saturated = bool(out.saturated)
    msg.near_singularity = bool(out.near_singularity)
    msg.singularity_margin = float(out.singularity_margin)
    msg.setpoint_stale = bool(out.setpoint_stale)
    msg.rejected_inputs = int(out.rejected_inputs)
    msg.message = out.message

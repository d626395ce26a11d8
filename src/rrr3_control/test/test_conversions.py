"""rrr3_control.conversions: the torque command's unbounded effort holds exactly the 3 torques."""
from __future__ import annotations

from array import array

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message

from rrr3_control.controllers import ControlOutput
from rrr3_control.conversions import fill_torque_command, torque_effort
from rrr3_msgs.msg import TorqueCommand


def _out(torque) -> ControlOutput:
    z = np.zeros(3)
    return ControlOutput(mode="rac", torque=np.asarray(torque, dtype=float), pose_estimate=z,
                         velocity_estimate=z,
                         pose_error=z, velocity_error=z, disturbance_estimate=z, theta_ref_dd=z,
                         saturated=False,
                         fault=False, near_singularity=False, singularity_margin=1.0,
                         setpoint_stale=False,
                         rejected_inputs=0)


def test_torque_effort_is_the_three_values_as_array_d():
    tau = np.array([1.0 / 3.0, -2.5e-17, 200.0])
    e = torque_effort(tau)
    assert isinstance(e, array) and e.typecode == "d"
    assert np.array(e).tobytes() == tau.tobytes()
    assert list(torque_effort(np.arange(6.0)[::2])) == [0.0, 2.0, 4.0]  # strided input
    for bad in ([1.0, 2.0], [1.0, 2.0, 3.0, 4.0], [], [[1.0, 2.0, 3.0]]):
        with pytest.raises(ValueError, match="3 joint torques"):
            torque_effort(bad)


def test_fill_torque_command_survives_serialisation_bit_for_bit():
    tau = np.array([np.pi, -np.e, 1e-300])
    stamp = Time(sec=12, nanosec=345_000_000)
    msg = TorqueCommand()
    fill_torque_command(msg, _out(tau), 12345, stamp)
    back = deserialize_message(serialize_message(msg), TorqueCommand)
    assert (back.step, back.header.stamp.sec, back.header.stamp.nanosec) == (12345, 12, 345_000_000)
    assert len(back.effort) == 3 and np.array(back.effort).tobytes() == tau.tobytes()
    # the reused message is overwritten, not appended
    fill_torque_command(msg, _out(-tau), 12346, stamp)
    assert np.array_equal(msg.effort, -tau)

"""In-process graph helpers shared by the tests that drive nodes on a private rclpy context.

* ``spin_until(exe, cond, bound_s, what)``: spin ``exe`` until ``cond()`` holds, bounded.
* ``open_loop_samples(n, session)``: the ActuatorState messages of an open-loop plant run (steps
  0..n-1, 1 ms apart, constant torque) and the butterfly's setpoints of the same stamps: the input
  a controller node gets from the simulator and the trajectory, without either of them.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rrr3_common.stamps import set_stamp, stamp_ns
from rrr3_control.conversions import fill_setpoint_msg
from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params
from rrr3_msgs.msg import ActuatorState, CartesianSetpoint
from rrr3_sim.plant import Plant

__all__ = ["spin_until", "open_loop_samples"]

#: The plant step of the samples [s] (the simulator's default dt).
DT_S = 1e-3
#: The open-loop torque every step [N m].
TORQUE = (1.0, -1.0, 0.5)


def spin_until(exe: Any, cond: Callable[..., Any], bound_s: float = 30.0,
               what: str = "condition") -> None:
    """Spin ``exe`` (anything with ``spin_once(timeout_sec=...)``) until ``cond()`` is true;
    AssertionError naming ``what`` once ``bound_s`` [s] passed."""
    deadline = time.monotonic() + bound_s
    while not cond():
        assert time.monotonic() < deadline, f"{what} not reached within {bound_s} s"
        exe.spin_once(timeout_sec=0.01)


def open_loop_samples(n: int, session: int = 0) -> tuple[list[ActuatorState],
                                                          list[CartesianSetpoint]]:
    """(states, setpoints): ``n`` ActuatorState messages of an open-loop plant run from the
    butterfly's start (step k stamped k * DT_S, ``session`` as the run token) and the butterfly's
    CartesianSetpoint of each stamp."""
    plant = Plant()
    traj = ButterflyTrajectory(load_trajectory_params())
    sp0 = traj.setpoint(0.0)
    plant.reset(sp0.pose, sp0.velocity)
    states, setpoints = [], []
    for k in range(n):
        s = plant.sensors()
        m = ActuatorState()
        set_stamp(m.header.stamp, stamp_ns(k * DT_S))
        m.step = k
        m.session = session
        m.position[:], m.velocity[:] = s.joint_position, s.joint_velocity
        m.acceleration[:], m.effort[:] = s.joint_acceleration, s.joint_effort
        states.append(m)
        sp = CartesianSetpoint()
        fill_setpoint_msg(sp, traj.setpoint(k * DT_S), stamp_ns(k * DT_S))
        setpoints.append(sp)
        plant.step(list(TORQUE))
    return states, setpoints

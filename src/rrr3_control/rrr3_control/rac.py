"""Resolved acceleration control (paper Sec. 3.1, Eq. 7, 17) and the computed-torque step.

    x_ref''     = x_des'' + u_PD,   u_PD = Kp e + Kd e'  (Eq. 17; FLRAC: u_PD from the fuzzy PD)
    theta_ref'' = J x_ref'' + J_dot x'                   (Eq. 7; J x' = theta', Eq. 1)
    tau         = M theta_ref'' + C theta' + G           (computed torque, the controller's own
    model)

with e = x_des - x_act (Eq. 18, phi error wrapped to [-pi, pi)) and x_act, x' estimated from the
joint sensors (direct kinematics seeded by the previous estimate; x' = J^-1 theta').
All functions are pure: arrays in, arrays out.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

from rrr3_model.kinematics import wrap_angle

__all__ = [
    "tracking_errors",
    "linear_pd",
    "resolved_acceleration",
    "joint_reference_acceleration",
    "computed_torque",
]


def tracking_errors(
    pose_des: np.ndarray, vel_des: np.ndarray, pose_act: np.ndarray, vel_act: np.ndarray
) -> Tuple[np.ndarray, np.ndarray]:
    """Eq. 18-19 and 22-27: e = x_des - x_act, e' = x_des' - x_act'; shapes (3,), (3,) [m, m, rad].

    The orientation error is wrapped to [-pi, pi).
    """
    e = np.asarray(pose_des, dtype=float) - np.asarray(pose_act, dtype=float)
    e[2] = wrap_angle(e[2])
    de = np.asarray(vel_des, dtype=float) - np.asarray(vel_act, dtype=float)
    return e, de


def linear_pd(e: np.ndarray, de: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> np.ndarray:
    """Outer loop of the linear RAC (Eq. 17): Kp e + Kd e' (per-axis gains, shapes (3,)) [m/s^2,
    rad/s^2]."""
    return np.asarray(kp) * e + np.asarray(kd) * de


def resolved_acceleration(acc_des: np.ndarray, u_pd: np.ndarray) -> np.ndarray:
    """Eq. 17: x_ref'' = x_des'' + u_PD, shape (3,) [m/s^2, m/s^2, rad/s^2]."""
    return np.asarray(acc_des, dtype=float) + np.asarray(u_pd, dtype=float)


def joint_reference_acceleration(
    jac: np.ndarray, jac_dot: np.ndarray, acc_ref: np.ndarray, vel: np.ndarray
) -> np.ndarray:
    """Eq. 7: theta_ref'' = J x_ref'' + J_dot x'; J, J_dot shape (3, 3); returns (3,) [rad/s^2]."""
    return np.asarray(jac) @ acc_ref + np.asarray(jac_dot) @ vel


def computed_torque(mass: np.ndarray, bias: np.ndarray, theta_ref_dd: np.ndarray) -> np.ndarray:
    """tau = M theta_ref'' + (C theta' + G); M (3, 3) [kg m^2], bias (3,) [N m]; returns (3,) [N
    m]."""
    return np.asarray(mass) @ theta_ref_dd + np.asarray(bias)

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

import numpy as np

from rrr3_model.closed_form import _wrap as wrap_scalar
from rrr3_model.jit import interpreted, njit
from rrr3_model.kinematics import wrap_angle  # the one wrap; wrap_scalar is its compiled twin

__all__ = [
    "tracking_errors",
    "linear_pd",
    "resolved_acceleration",
    "joint_reference_acceleration",
    "computed_torque",
    "tracking_errors_kernel",
    "linear_pd_kernel",
    "resolved_acceleration_kernel",
    "joint_reference_acceleration_kernel",
    "computed_torque_kernel",
    "wrap_angle",
]

# The kernels: the laws themselves, on float arrays (3,), written into outputs element by element
# (no temporaries: the compiled closed loop allocates nothing per step; elementwise arithmetic is
# the same IEEE operations as numpy's, the matrix products are numpy's np.dot). The functions
# below run them interpreted (``rrr3_model.jit.interpreted``: the reference's numbers); the
# compiled closed loop (rrr3_study.fast_loop) calls them compiled. One source for both.


@njit
def tracking_errors_kernel(pose_des: np.ndarray, vel_des: np.ndarray, pose_act: np.ndarray,
                           vel_act: np.ndarray, e: np.ndarray, de: np.ndarray) -> None:
    """``tracking_errors`` on float arrays (3,) into e, de (3,): e (phi wrapped by closed_form's
    scalar wrap, the compiled twin of kinematics.wrap_angle), e'."""
    for j in range(3):
        e[j] = pose_des[j] - pose_act[j]
        de[j] = vel_des[j] - vel_act[j]
    e[2] = wrap_scalar(e[2])


@njit
def linear_pd_kernel(e: np.ndarray, de: np.ndarray, kp: np.ndarray, kd: np.ndarray,
                     out: np.ndarray) -> None:
    """``linear_pd`` on float arrays (3,) into out (3,)."""
    for j in range(3):
        out[j] = kp[j] * e[j] + kd[j] * de[j]


@njit
def resolved_acceleration_kernel(acc_des: np.ndarray, u_pd: np.ndarray, out: np.ndarray) -> None:
    """``resolved_acceleration`` on float arrays (3,) into out (3,)."""
    for j in range(3):
        out[j] = acc_des[j] + u_pd[j]


@njit
def joint_reference_acceleration_kernel(jac: np.ndarray, jac_dot: np.ndarray, acc_ref: np.ndarray,
                                        vel: np.ndarray, out: np.ndarray, work: np.ndarray) -> None:
    """``joint_reference_acceleration`` on float arrays (J, J_dot C-contiguous (3, 3)) into out
    (3,); work (3,) scratch. The products are numpy's (BLAS), as before."""
    np.dot(jac, acc_ref, out)
    np.dot(jac_dot, vel, work)
    for j in range(3):
        out[j] += work[j]


@njit
def computed_torque_kernel(mass: np.ndarray, bias: np.ndarray, theta_ref_dd: np.ndarray,
                           out: np.ndarray) -> None:
    """``computed_torque`` on float arrays (M C-contiguous (3, 3)) into out (3,)."""
    np.dot(mass, theta_ref_dd, out)
    for j in range(3):
        out[j] += bias[j]


_f = np.asarray


def tracking_errors(
    pose_des: np.ndarray, vel_des: np.ndarray, pose_act: np.ndarray, vel_act: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 18-19 and 22-27: e = x_des - x_act, e' = x_des' - x_act'; shapes (3,), (3,) [m, m, rad].

    The orientation error is wrapped to [-pi, pi).
    """
    e, de = np.empty(3), np.empty(3)
    interpreted(tracking_errors_kernel)(
        _f(pose_des, dtype=float), _f(vel_des, dtype=float), _f(pose_act, dtype=float),
        _f(vel_act, dtype=float), e, de,
    )
    return e, de


def linear_pd(e: np.ndarray, de: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> np.ndarray:
    """Outer loop of the linear RAC (Eq. 17): Kp e + Kd e' (per-axis gains, shapes (3,)) [m/s^2,
    rad/s^2]."""
    out = np.empty(3)
    interpreted(linear_pd_kernel)(e, de, np.asarray(kp), np.asarray(kd), out)
    return out


def resolved_acceleration(acc_des: np.ndarray, u_pd: np.ndarray) -> np.ndarray:
    """Eq. 17: x_ref'' = x_des'' + u_PD, shape (3,) [m/s^2, m/s^2, rad/s^2]."""
    out = np.empty(3)
    interpreted(resolved_acceleration_kernel)(_f(acc_des, dtype=float), _f(u_pd, dtype=float), out)
    return out


def joint_reference_acceleration(
    jac: np.ndarray, jac_dot: np.ndarray, acc_ref: np.ndarray, vel: np.ndarray
) -> np.ndarray:
    """Eq. 7: theta_ref'' = J x_ref'' + J_dot x'; J, J_dot shape (3, 3); returns (3,) [rad/s^2]."""
    out = np.empty(3)
    interpreted(joint_reference_acceleration_kernel)(
        np.asarray(jac), np.asarray(jac_dot), acc_ref, vel, out, np.empty(3)
    )
    return out


def computed_torque(mass: np.ndarray, bias: np.ndarray, theta_ref_dd: np.ndarray) -> np.ndarray:
    """tau = M theta_ref'' + (C theta' + G); M (3, 3) [kg m^2], bias (3,) [N m]; returns (3,) [N
    m]."""
    out = np.empty(3)
    interpreted(computed_torque_kernel)(np.asarray(mass), np.asarray(bias), theta_ref_dd, out)
    return out

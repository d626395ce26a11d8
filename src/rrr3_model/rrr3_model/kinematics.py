"""Inverse kinematics, Jacobian and singularity measures of the 3-RRR (A.1-A.10, Eq. 1, Eq. 7).

Conventions (see docs/kinematics.md):

* pose x = (x, y, phi) [m, m, rad]; active angles theta (3,) [rad], absolute from the x axis;
* platform joint i: P_i = (x, y) - l3 (cos phi_i, sin phi_i), phi_i = phi + offset_i (A.4-A.8);
* elbow i: E_i = O_i + l1 (cos theta_i, sin theta_i); passive link vector w_i = P_i - E_i;
* loop closure: |P_i - E_i|^2 = l2^2;  differentiating, A x' = B theta' with
  A_i = (w_x, w_y, l3 (w_x sin phi_i - w_y cos phi_i)),  B_ii = l1 (w_y cos theta_i - w_x sin
  theta_i),
  so J = B^-1 A (Eq. 1, J x' = theta') and J_dot = B^-1 (A_dot - B_dot J) (Eq. 7).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import SingularityError, UnreachablePoseError
from .params import RobotParams

__all__ = [
    "platform_joints",
    "inverse_kinematics",
    "elbows",
    "loop_closure_residual",
    "constraint_matrices",
    "constraint_matrices_dot",
    "jacobian",
    "jacobian_dot",
    "joint_angles",
    "joint_rates",
    "singularity_margins",
    "wrap_angle",
]

#: |sin| of a leg's elbow angle below which J is treated as singular
TYPE1_TOL = 1e-12


def wrap_angle(a: Any) -> np.ndarray:
    """Angle(s) (any shape) [rad] wrapped to [-pi, pi): the one wrap of the workspace (the
    orientation error of rrr3_control.rac, the metrics of rrr3_bringup)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def _platform_angles(params: RobotParams, phi: float) -> np.ndarray:
    return phi + np.asarray(params.platform_joint_offsets)           # A.6-A.8


def platform_joints(params: RobotParams, pose: ArrayLike) -> np.ndarray:
    """(3, 2) platform joint positions P_i [m] at pose (3,) (A.4-A.5)."""
    x, y, phi = np.asarray(pose, dtype=float)
    a = _platform_angles(params, phi)
    return np.column_stack([x - params.l3 * np.cos(a), y - params.l3 * np.sin(a)])


def elbows(params: RobotParams, theta: ArrayLike) -> np.ndarray:
    """(3, 2) elbow positions E_i [m] for active angles theta (3,) [rad]."""
    theta = np.asarray(theta, dtype=float)
    return params.base_positions + params.l1 * np.column_stack([np.cos(theta), np.sin(theta)])


def inverse_kinematics(params: RobotParams, pose: ArrayLike) -> np.ndarray:
    """Active joint angles theta (3,) [rad] for pose (3,), in the configured working modes.

    theta_i = alpha_i + mode_i psi_i (A.1), alpha_i the direction of P_i - O_i (A.2, written
    atan2(y, x) here), psi_i by the law of cosines (A.3); reported in [c_i - pi, c_i + pi) with c_i
    the direction from motor i to the base centroid (``RobotParams.active_angle_centres``).  Raises
    ``UnreachablePoseError`` when a leg
    cannot reach its platform joint (never returns NaN).
    """
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise UnreachablePoseError(f"pose must be 3 finite numbers (x, y, phi), got {pose!r}")
    d = platform_joints(params, pose) - params.base_positions
    dist = np.hypot(d[:, 0], d[:, 1])
    l1, l2 = params.l1, params.l2
    with np.errstate(divide="ignore", invalid="ignore"):
        cpsi = (l1 ** 2 - l2 ** 2 + dist ** 2) / (2.0 * l1 * dist)
    bad = ~(np.abs(cpsi) <= 1.0)
    if np.any(bad):
        legs = [int(i) + 1 for i in np.flatnonzero(bad)]
        raise UnreachablePoseError(
            f"pose {pose.tolist()} is unreachable: leg(s) {legs} need a motor-to-joint distance in "
            f"[{abs(l2 - l1):.3f}, {l1 + l2:.3f}] m, have {dist[bad].round(4).tolist()} m")
    alpha = np.arctan2(d[:, 1], d[:, 0])
    theta = alpha + np.asarray(params.working_modes) * np.arccos(cpsi)
    c = params.active_angle_centres
    return c + wrap_angle(theta - c)          # in [c_i - pi, c_i + pi): continuous in the workspace


def loop_closure_residual(params: RobotParams, pose: ArrayLike, theta: ArrayLike) -> np.ndarray:
    """(3,) residuals |P_i - E_i|^2 - l2^2 [m^2] of the loop-closure equations."""
    w = platform_joints(params, pose) - elbows(params, theta)
    return np.sum(w * w, axis=1) - params.l2 ** 2


def constraint_matrices(params: RobotParams, pose: ArrayLike,
                        theta: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A (3, 3) and the diagonal b (3,) of B in A x' = B theta' (from d/dt |P_i - E_i|^2 = 0).

    A rows [m, m, m^2], b [m^2].  theta defaults to the inverse kinematics of pose.
    """
    pose = np.asarray(pose, dtype=float)
    theta = inverse_kinematics(params, pose) if theta is None else np.asarray(theta, float)
    a = _platform_angles(params, pose[2])
    w = platform_joints(params, pose) - elbows(params, theta)
    A = np.column_stack([w[:, 0], w[:, 1],
                         params.l3 * (w[:, 0] * np.sin(a) - w[:, 1] * np.cos(a))])
    b = params.l1 * (w[:, 1] * np.cos(theta) - w[:, 0] * np.sin(theta))
    return A, b


def _check_type1(params: RobotParams, b: np.ndarray, pose: ArrayLike) -> None:
    s = np.abs(b) / (params.l1 * params.l2)
    if np.any(s < TYPE1_TOL):
        raise SingularityError(
            f"pose {np.asarray(pose).tolist()} is a type-1 (inverse-kinematic) "
            f"singularity: leg(s) {(np.flatnonzero(s < TYPE1_TOL) + 1).tolist()} "
            f"stretched or folded"
        )


def jacobian(params: RobotParams, pose: ArrayLike) -> np.ndarray:
    """J (3, 3) of Eq. 1 (J x' = theta'): J = B^-1 A; rows [1/m, 1/m, 1]."""
    A, b = constraint_matrices(params, pose)
    _check_type1(params, b, pose)
    return A / b[:, None]


def constraint_matrices_dot(params: RobotParams, pose: ArrayLike,
                            pose_dot: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """A_dot (3, 3) and b_dot (3,): time derivatives of A and b along pose_dot (3,)."""
    pose = np.asarray(pose, dtype=float)
    xd = np.asarray(pose_dot, dtype=float)
    theta = inverse_kinematics(params, pose)
    A, b = constraint_matrices(params, pose, theta)
    _check_type1(params, b, pose)
    thd = (A / b[:, None]) @ xd
    a = _platform_angles(params, pose[2])
    ca, sa, ct, st = np.cos(a), np.sin(a), np.cos(theta), np.sin(theta)
    w = A[:, :2]
    pdot = np.column_stack([xd[0] + params.l3 * sa * xd[2], xd[1] - params.l3 * ca * xd[2]])
    edot = params.l1 * thd[:, None] * np.column_stack([-st, ct])
    wd = pdot - edot
    A_dot = np.column_stack(
        [
            wd[:, 0],
            wd[:, 1],
            params.l3 * (wd[:, 0] * sa - wd[:, 1] * ca + xd[2] * (w[:, 0] * ca + w[:, 1] * sa)),
        ]
    )
    b_dot = params.l1 * (wd[:, 1] * ct - wd[:, 0] * st - thd * (w[:, 1] * st + w[:, 0] * ct))
    return A_dot, b_dot


def jacobian_dot(params: RobotParams, pose: ArrayLike, pose_dot: ArrayLike) -> np.ndarray:
    """J_dot (3, 3) along pose_dot (3,) (Eq. 7): J_dot = B^-1 (A_dot - B_dot J)."""
    A, b = constraint_matrices(params, pose)
    _check_type1(params, b, pose)
    J = A / b[:, None]
    A_dot, b_dot = constraint_matrices_dot(params, pose, pose_dot)
    return (A_dot - b_dot[:, None] * J) / b[:, None]


def joint_angles(params: RobotParams, pose: ArrayLike) -> np.ndarray:
    """All nine joint angles (9,) [rad] at pose (3,).

    [theta_1..3] active, absolute from the x axis; [beta_1..3] passive (elbow) joints, the angle of
    link 2 (E_i -> P_i) relative to link 1; [gamma_1..3] platform joints, the angle of the platform
    ray P_i -> C (direction phi_i) relative to link 2.  Relative angles wrapped to [-pi, pi).
    """
    pose = np.asarray(pose, dtype=float)
    theta = inverse_kinematics(params, pose)
    w = platform_joints(params, pose) - elbows(params, theta)
    link2 = np.arctan2(w[:, 1], w[:, 0])
    beta = wrap_angle(link2 - theta)
    gamma = wrap_angle(_platform_angles(params, pose[2]) - link2)
    return np.concatenate([theta, beta, gamma])


def joint_rates(params: RobotParams, pose: ArrayLike, pose_dot: ArrayLike,
                theta_dot: ArrayLike | None = None) -> np.ndarray:
    """Rates (9,) of the nine joint angles of ``joint_angles`` [rad/s] at pose (3,), pose_dot (3,).

    theta_dot (3,): the active rates (e.g. measured); default J pose_dot (Eq. 1). The link-2
    direction a_i = atan2(w_iy, w_ix) of w_i = P_i - E_i turns at a_i' = (w_i x w_i') / |w_i|^2,
    with P_i' = (x', y') + l3 phi' (sin phi_i, -cos phi_i) and E_i' = l1 theta_i' (-sin theta_i,
    cos theta_i); then beta_i' = a_i' - theta_i' and gamma_i' = phi' - a_i'.
    """
    pose = np.asarray(pose, dtype=float)
    xd = np.asarray(pose_dot, dtype=float)
    theta = inverse_kinematics(params, pose)
    thd = jacobian(params, pose) @ xd if theta_dot is None else np.asarray(theta_dot, float)
    a = _platform_angles(params, pose[2])
    w = platform_joints(params, pose) - elbows(params, theta)
    pdot = np.column_stack([xd[0] + params.l3 * np.sin(a) * xd[2],
                            xd[1] - params.l3 * np.cos(a) * xd[2]])
    edot = params.l1 * thd[:, None] * np.column_stack([-np.sin(theta), np.cos(theta)])
    wd = pdot - edot
    link2_dot = (w[:, 0] * wd[:, 1] - w[:, 1] * wd[:, 0]) / np.sum(w * w, axis=1)
    return np.concatenate([thd, link2_dot - thd, xd[2] - link2_dot])


def singularity_margins(params: RobotParams, pose: ArrayLike) -> np.ndarray:
    """Normalised distances (2,) to the two singularity kinds, each in [0, 1], ~1 far from them.

    [0] type 1 (inverse kinematic, J singular, leg stretched/folded): min_i |sin(link1, link2)|
        = min_i |B_ii| / (l1 l2).
    [1] type 2 (direct kinematic, A singular): sigma_min / sigma_max of A with rows divided by l2
        and the phi column divided by l3 (dimensionally homogeneous, inverse condition number).
    """
    A, b = constraint_matrices(params, pose)
    Ah = A / params.l2
    Ah[:, 2] /= params.l3
    sv = np.linalg.svd(Ah, compute_uv=False)
    return np.array([np.min(np.abs(b)) / (params.l1 * params.l2), sv[-1] / sv[0]])

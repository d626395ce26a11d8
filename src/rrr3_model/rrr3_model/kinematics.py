"""Inverse kinematics, Jacobian and singularity measures of the 3-RRR (A.1-A.10, Eq. 1, Eq. 7).

Conventions (see docs/kinematics.md):

* pose x = (x, y, phi) [m, m, rad]; active angles theta (3,) [rad], absolute from the x axis;
* platform joint i: P_i = (x, y) - l3 (cos phi_i, sin phi_i), phi_i = phi + offset_i (A.4-A.8);
* elbow i: E_i = O_i + l1 (cos theta_i, sin theta_i); passive link vector w_i = P_i - E_i;
* loop closure: |P_i - E_i|^2 = l2^2;  differentiating, A x' = B theta' with
  A_i = (w_x, w_y, l3 (w_x sin phi_i - w_y cos phi_i)),  B_ii = l1 (w_y cos theta_i - w_x sin
  theta_i),
  so J = B^-1 A (Eq. 1, J x' = theta') and J_dot = B^-1 (A_dot - B_dot J) (Eq. 7).

The formulas are those of the compiled kernels (``closed_form``: one source): these functions
check their inputs, compute the pose's legs once (``closed_form.leg_rows``), raise
``UnreachablePoseError`` / ``SingularityError`` with the reason, and return numpy arrays.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import closed_form as cf
from .errors import SingularityError, UnreachablePoseError
from .jit import interpreted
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
    "pose_legs",
]

#: |sin| of a leg's elbow angle below which J is treated as singular (the kernels' tolerance)
TYPE1_TOL = cf._SING_TOL


def wrap_angle(a: Any) -> np.ndarray:
    """Angle(s) (any shape) [rad] wrapped to [-pi, pi): the one wrap of the workspace (the
    orientation error of rrr3_control.rac, the metrics of rrr3_study), the kernels' own
    (``closed_form._wrap``) run on arrays."""
    return interpreted(cf._wrap)(np.asarray(a, dtype=float))


def _vector3(v: ArrayLike) -> np.ndarray:
    """v as a contiguous float array (3,) (the kernels' argument)."""
    return np.ascontiguousarray(v, dtype=float).reshape(3)


def _pose(pose: ArrayLike) -> np.ndarray:
    """pose as a float array (3,); UnreachablePoseError unless it is 3 finite numbers."""
    x = np.asarray(pose, dtype=float)
    if x.shape != (3,) or not np.all(np.isfinite(x)):
        raise UnreachablePoseError(f"pose must be 3 finite numbers (x, y, phi), got {pose!r}")
    return np.ascontiguousarray(x)


def pose_legs(params: RobotParams, pose: ArrayLike, type1: bool
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(pose (3,), p, LT (3, LEG_SIZE), B (3,)): the legs of ``closed_form.leg_rows`` at pose
    (p = ``closed_form.packed_params(params)``), for the kernels that take a pose's legs.

    Raises UnreachablePoseError when a leg cannot reach its platform joint and, if type1,
    SingularityError when a leg is stretched or folded (J undefined)."""
    x = _pose(pose)
    p = cf.packed_params(params)
    LT = np.empty((3, cf.LEG_SIZE))
    B = np.empty(3)
    ST = np.empty(3, dtype=np.int64)
    cf.leg_rows(x[0], x[1], x[2], p, LT, B, ST)
    bad = ST == cf.UNREACHABLE
    if np.any(bad):
        d = platform_joints(params, x) - params.base_positions
        dist = np.hypot(d[:, 0], d[:, 1])
        l1, l2 = params.l1, params.l2
        raise UnreachablePoseError(
            f"pose {x.tolist()} is unreachable: leg(s) {(np.flatnonzero(bad) + 1).tolist()} need "
            f"a motor-to-joint distance in [{abs(l2 - l1):.3f}, {l1 + l2:.3f}] m, have "
            f"{dist[bad].round(4).tolist()} m")
    if type1 and np.any(ST == cf.SINGULAR):
        raise SingularityError(
            f"pose {x.tolist()} is a type-1 (inverse-kinematic) singularity: leg(s) "
            f"{(np.flatnonzero(ST == cf.SINGULAR) + 1).tolist()} stretched or folded"
        )
    return x, p, LT, B


def platform_joints(params: RobotParams, pose: ArrayLike) -> np.ndarray:
    """(3, 2) platform joint positions P_i [m] at pose (3,) (A.4-A.5)."""
    P = np.empty((3, 2))
    cf.platform_joint_terms(_vector3(pose), cf.packed_params(params), P)
    return P


def elbows(params: RobotParams, theta: ArrayLike) -> np.ndarray:
    """(3, 2) elbow positions E_i [m] for active angles theta (3,) [rad]."""
    E = np.empty((3, 2))
    cf.elbow_terms(_vector3(theta), cf.packed_params(params), E)
    return E


def inverse_kinematics(params: RobotParams, pose: ArrayLike) -> np.ndarray:
    """Active joint angles theta (3,) [rad] for pose (3,), in the configured working modes.

    theta_i = alpha_i + mode_i psi_i (A.1), alpha_i the direction of P_i - O_i (A.2, written
    atan2(y, x) here), psi_i by the law of cosines (A.3); reported in [c_i - pi, c_i + pi) with c_i
    the direction from motor i to the base centroid (``RobotParams.active_angle_centres``).  Raises
    ``UnreachablePoseError`` when a leg
    cannot reach its platform joint (never returns NaN).
    """
    _, _, LT, _ = pose_legs(params, pose, type1=False)
    return LT[:, 0].copy()


def loop_closure_residual(params: RobotParams, pose: ArrayLike, theta: ArrayLike) -> np.ndarray:
    """(3,) residuals |P_i - E_i|^2 - l2^2 [m^2] of the loop-closure equations."""
    F = np.empty(3)
    cf.loop_closure_terms(_vector3(pose), _vector3(theta), cf.packed_params(params), F)
    return F


def constraint_matrices(params: RobotParams, pose: ArrayLike,
                        theta: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A (3, 3) and the diagonal b (3,) of B in A x' = B theta' (from d/dt |P_i - E_i|^2 = 0).

    A rows [m, m, m^2], b [m^2].  theta defaults to the inverse kinematics of pose.
    """
    if theta is None:
        _, _, LT, B = pose_legs(params, pose, type1=False)
        return LT[:, 7:10].copy(), B
    A, b = np.empty((3, 3)), np.empty(3)
    cf.constraint_terms(_vector3(pose), _vector3(theta), cf.packed_params(params), A, b)
    return A, b


def jacobian(params: RobotParams, pose: ArrayLike) -> np.ndarray:
    """J (3, 3) of Eq. 1 (J x' = theta'): J = B^-1 A; rows [1/m, 1/m, 1]."""
    _, _, LT, B = pose_legs(params, pose, type1=True)
    J = np.empty((3, 3))
    cf.legs_jacobian(LT, B, J)
    return J


def constraint_matrices_dot(params: RobotParams, pose: ArrayLike,
                            pose_dot: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """A_dot (3, 3) and b_dot (3,): time derivatives of A and b along pose_dot (3,)."""
    _, p, LT, B = pose_legs(params, pose, type1=True)
    A_dot, b_dot = np.empty((3, 3)), np.empty(3)
    cf.legs_constraint_rates(LT, B, _vector3(pose_dot), p, A_dot, b_dot)
    return A_dot, b_dot


def jacobian_dot(params: RobotParams, pose: ArrayLike, pose_dot: ArrayLike) -> np.ndarray:
    """J_dot (3, 3) along pose_dot (3,) (Eq. 7): J_dot = B^-1 (A_dot - B_dot J)."""
    _, p, LT, B = pose_legs(params, pose, type1=True)
    J, Jd = np.empty((3, 3)), np.empty((3, 3))
    cf.legs_jacobian_dot(LT, B, _vector3(pose_dot), p, J, Jd)
    return Jd


def joint_angles(params: RobotParams, pose: ArrayLike) -> np.ndarray:
    """All nine joint angles (9,) [rad] at pose (3,).

    [theta_1..3] active, absolute from the x axis; [beta_1..3] passive (elbow) joints, the angle of
    link 2 (E_i -> P_i) relative to link 1; [gamma_1..3] platform joints, the angle of the platform
    ray P_i -> C (direction phi_i) relative to link 2.  Relative angles wrapped to [-pi, pi).
    """
    x, p, LT, _ = pose_legs(params, pose, type1=False)
    q9 = np.empty(9)
    cf.legs_joint_angles(LT, x[2], p, q9)
    return q9


def joint_rates(params: RobotParams, pose: ArrayLike, pose_dot: ArrayLike,
                theta_dot: ArrayLike | None = None) -> np.ndarray:
    """Rates (9,) of the nine joint angles of ``joint_angles`` [rad/s] at pose (3,), pose_dot (3,).

    theta_dot (3,): the active rates (e.g. measured); default J pose_dot (Eq. 1). The link-2
    direction a_i = atan2(w_iy, w_ix) of w_i = P_i - E_i turns at a_i' = (w_i x w_i') / |w_i|^2,
    with P_i' = (x', y') + l3 phi' (sin phi_i, -cos phi_i) and E_i' = l1 theta_i' (-sin theta_i,
    cos theta_i); then beta_i' = a_i' - theta_i' and gamma_i' = phi' - a_i'.
    """
    measured = theta_dot is not None
    _, p, LT, B = pose_legs(params, pose, type1=not measured)
    out = np.empty(9)
    cf.legs_joint_rates(LT, B, _vector3(pose_dot),
                        _vector3(theta_dot) if theta_dot is not None else np.zeros(3), measured,
                        p, out)
    return out


def singularity_margins(params: RobotParams, pose: ArrayLike) -> np.ndarray:
    """Normalised distances (2,) to the two singularity kinds, each in [0, 1], ~1 far from them.

    [0] type 1 (inverse kinematic, J singular, leg stretched/folded): min_i |sin(link1, link2)|
        = min_i |B_ii| / (l1 l2).
    [1] type 2 (direct kinematic, A singular): sigma_min / sigma_max of A with rows divided by l2
        and the phi column divided by l3 (dimensionally homogeneous, inverse condition number).
    """
    _, p, LT, B = pose_legs(params, pose, type1=False)
    out = np.empty(cf.N_MARGINS)
    cf.legs_margins(LT, B, p, out)
    return out

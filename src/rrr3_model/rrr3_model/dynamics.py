"""Dynamics of the 3-RRR by the Natural Orthogonal Complement (Eq. 16, A.20-A.26), matrix form.

Seven bodies: active links 1-3, passive links 4-6, platform 7.  Each body k has the planar twist
t_k = [omega_k, v_kx, v_ky] at its centre of mass (links: mid-length; platform: its centre) and the
mass matrix M_k = diag(I_k, m_k, m_k) (centroidal I_k).  Every twist is explicit in the platform
velocity: t = T(x) x' with the twist map T (21, 3).  With theta' = J x' (Eq. 1):

* NOC: N = T J^-1 (21, 3), so t = N theta';
* M = N^T Mtot N (A.24), C theta' = N^T Mtot N_dot theta' (A.25; the term N^T Omega Mtot N
  vanishes in the plane: Omega_k = [[0, 0], [0, omega_k 1x]] acts on the angular momentum I omega
  as omega x (I omega), and omega is parallel to the z axis), G = -N^T W^g (A.26) with
  W^g_k = [0, m_k g_x, m_k g_y];
* Cartesian form: Mx = T^T Mtot T, cx = T^T Mtot (T_dot x'), gx = -T^T W^g, and
  Mx x'' + cx + gx = J^T tau.  Both forms are the same equations (M = J^-T Mx J^-1, ...).

This module builds the 21-row matrices with numpy (readable reference, ~100 us); the plant and the
model class use ``closed_form`` (the same formulas in scalars, compiled), checked against it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .errors import SingularityError
from .kinematics import constraint_matrices, inverse_kinematics, jacobian, jacobian_dot
from .params import RobotParams

__all__ = [
    "body_mass_matrix",
    "gravity_wrench",
    "twist_map",
    "twist_bias",
    "cartesian_dynamics_noc",
    "joint_space_dynamics_noc",
    "BODY_NAMES",
]

#: order of the seven bodies in every 21-row array
BODY_NAMES = ("active_1", "active_2", "active_3", "passive_1", "passive_2", "passive_3", "platform")


def body_mass_matrix(params: RobotParams) -> np.ndarray:
    """Mtot (21, 21) = diag(M_1..M_7), M_k = diag(I_k, m_k, m_k) (A.21)."""
    m = np.concatenate([params.active_link_mass, params.passive_link_mass, [params.platform_mass]])
    inertia = np.concatenate([params.active_link_centroidal_inertia,
                              params.passive_link_centroidal_inertia, [params.platform_inertia]])
    return np.diag(np.column_stack([inertia, m, m]).ravel())


def gravity_wrench(params: RobotParams) -> np.ndarray:
    """W^g (21,) = [0, m_k g] per body (A.23) [N]."""
    m = np.concatenate([params.active_link_mass, params.passive_link_mass, [params.platform_mass]])
    g = np.asarray(params.gravity)
    return np.column_stack([np.zeros(7), m * g[0], m * g[1]]).ravel()


def _legs(
    params: RobotParams, pose: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    pose = np.asarray(pose, dtype=float)
    theta = inverse_kinematics(params, pose)
    A, b = constraint_matrices(params, pose, theta)
    if np.any(np.abs(b) < 1e-12 * params.l1 * params.l2):
        raise SingularityError(f"pose {pose.tolist()} is a type-1 singularity")
    J = A / b[:, None]
    a = pose[2] + np.asarray(params.platform_joint_offsets)
    return pose, theta, J, A[:, :2], np.cos(a), np.sin(a)


def twist_map(params: RobotParams, pose: ArrayLike) -> np.ndarray:
    """T (21, 3): body twists [omega, v_x, v_y] at the centres of mass = T x' (units 1/m, 1, m)."""
    pose, theta, J, w, ca, sa = _legs(params, pose)
    l1, l2, l3 = params.l1, params.l2, params.l3
    T = np.zeros((21, 3))
    for i in range(3):
        ut = np.array([np.cos(theta[i]), np.sin(theta[i])])
        perp = np.array([-ut[1], ut[0]])
        T[3 * i] = J[i]                                        # omega of active link i
        T[3 * i + 1: 3 * i + 3] = 0.5 * l1 * np.outer(perp, J[i])   # its centre of mass
        Q = np.array([[1.0, 0.0, l3 * sa[i]], [0.0, 1.0, -l3 * ca[i]]])   # P_i' = Q x'
        R = l1 * np.outer(perp, J[i])                              # E_i' = R x'
        k = 3 * (3 + i)
        T[k] = (w[i, 0] * (Q[1] - R[1]) - w[i, 1] * (Q[0] - R[0])) / l2 ** 2
        T[k + 1: k + 3] = 0.5 * (Q + R)
    T[18:21] = [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]   # platform [phi', x', y']
    return T


def twist_bias(params: RobotParams, pose: ArrayLike, pose_dot: ArrayLike) -> np.ndarray:
    """T_dot x' (21,): body twist rates when x'' = 0 (velocity-product terms) [1/s^2, m/s^2]."""
    pose, theta, J, w, ca, sa = _legs(params, pose)
    xd = np.asarray(pose_dot, dtype=float)
    l1, l2, l3 = params.l1, params.l2, params.l3
    thd = J @ xd
    thdd = jacobian_dot(params, pose, xd) @ xd
    out = np.zeros(21)
    for i in range(3):
        ut = np.array([np.cos(theta[i]), np.sin(theta[i])])
        perp = np.array([-ut[1], ut[0]])
        e_acc = l1 * (perp * thdd[i] - ut * thd[i] ** 2)          # E_i'' (x'' = 0)
        p_acc = l3 * xd[2] ** 2 * np.array([ca[i], sa[i]])        # P_i'' (x'' = 0)
        out[3 * i] = thdd[i]
        out[3 * i + 1: 3 * i + 3] = 0.5 * e_acc
        dw = p_acc - e_acc
        k = 3 * (3 + i)
        out[k] = (w[i, 0] * dw[1] - w[i, 1] * dw[0]) / l2 ** 2    # d/dt (w x w') / l2^2
        out[k + 1: k + 3] = 0.5 * (p_acc + e_acc)
    return out


def cartesian_dynamics_noc(params: RobotParams, pose: ArrayLike,
                           pose_dot: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Mx (3, 3), cx (3,), gx (3,)) with Mx x'' + cx + gx = J^T tau (NOC in Cartesian form)."""
    T = twist_map(params, pose)
    Mt = body_mass_matrix(params)
    Mx = T.T @ Mt @ T
    cx = T.T @ Mt @ twist_bias(params, pose, pose_dot)
    gx = -T.T @ gravity_wrench(params)
    return Mx, cx, gx


def joint_space_dynamics_noc(params: RobotParams, pose: ArrayLike,
                             pose_dot: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M (3, 3) [kg m^2], c = C theta' (3,) [N m], g = G (3,) [N m]) by A.24-A.26.

    N = T J^-1, N_dot theta' = T_dot x' - T J^-1 J_dot x'.
    """
    xd = np.asarray(pose_dot, dtype=float)
    T = twist_map(params, pose)
    J = jacobian(params, pose)
    Jinv = np.linalg.inv(J)
    N = T @ Jinv
    Ndot_qd = twist_bias(params, pose, xd) - N @ (jacobian_dot(params, pose, xd) @ xd)
    Mt = body_mass_matrix(params)
    return N.T @ Mt @ N, N.T @ Mt @ Ndot_qd, -N.T @ gravity_wrench(params)

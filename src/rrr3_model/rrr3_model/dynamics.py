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

The formulas are the compiled kernels' (``closed_form``: ``twist_terms`` writes T and T_dot x'
row by row, ``dynamics_terms`` sums Mx, cx, gx over the bodies from those rows and
``control_terms`` forms M, c, g); these functions return them as numpy arrays, with the body
data Mtot and W^g, for reading and for tests. The checks are independent of the kernels: a
constrained-multibody formulation (test/test_independent_dynamics.py) and finite differences of the
kinematics (test/test_dynamics.py).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from . import closed_form as cf
from .kinematics import pose_legs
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


def _state(params: RobotParams, pose: ArrayLike,
           pose_dot: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(s (6,), p) at a pose where J is defined (UnreachablePoseError, SingularityError else)."""
    x, p, _, _ = pose_legs(params, pose, type1=True)
    return np.concatenate([x, np.asarray(pose_dot, dtype=float).reshape(3)]), p


def _twists(params: RobotParams, pose: ArrayLike,
            pose_dot: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    s, p = _state(params, pose, pose_dot)
    T, Tb = np.empty((21, 3)), np.empty(21)
    status = cf.twist_terms(s, p, T, Tb)
    if status != cf.OK:
        raise cf.status_error(status, s[:3])
    return T, Tb


def twist_map(params: RobotParams, pose: ArrayLike) -> np.ndarray:
    """T (21, 3): body twists [omega, v_x, v_y] at the centres of mass = T x' (units 1/m, 1, m)."""
    return _twists(params, pose, np.zeros(3))[0]


def twist_bias(params: RobotParams, pose: ArrayLike, pose_dot: ArrayLike) -> np.ndarray:
    """T_dot x' (21,): body twist rates when x'' = 0 (velocity-product terms) [1/s^2, m/s^2]."""
    return _twists(params, pose, pose_dot)[1]


def cartesian_dynamics_noc(params: RobotParams, pose: ArrayLike,
                           pose_dot: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Mx (3, 3), cx (3,), gx (3,)) with Mx x'' + cx + gx = J^T tau (NOC in Cartesian form)."""
    s, p = _state(params, pose, pose_dot)
    J, Mx = np.empty((3, 3)), np.empty((3, 3))
    jdxd, cx, gx, theta, thetad = (np.empty(3) for _ in range(5))
    status = cf.dynamics_terms(s, p, J, jdxd, Mx, cx, gx, theta, thetad)
    if status != cf.OK:
        raise cf.status_error(status, s[:3])
    return Mx, cx, gx


def joint_space_dynamics_noc(params: RobotParams, pose: ArrayLike,
                             pose_dot: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M (3, 3) [kg m^2], c = C theta' (3,) [N m], g = G (3,) [N m]) by A.24-A.26.

    N = T J^-1, N_dot theta' = T_dot x' - T J^-1 J_dot x'; M = N^T Mtot N = J^-T Mx J^-1,
    C theta' = N^T Mtot N_dot theta' = J^-T (cx - Mx J^-1 J_dot x'), G = -N^T W^g = J^-T gx
    (``closed_form.control_terms``; M symmetrised). No margin threshold (see
    ``Rrr3Model.joint_space_dynamics``).
    """
    s, p = _state(params, pose, pose_dot)
    out = tuple(np.empty(shape) for shape in ((3,), (3, 3), (3, 3), (3,), (3, 3), (3,), (3,),
                                              (cf.N_MARGINS,)))
    status = cf.control_terms(s[:3].copy(), s[3:].copy(), False, p, *out)
    if status != cf.OK:
        raise cf.status_error(status, s[:3], singular="is singular (J not invertible)")
    return out[4], out[5], out[6]

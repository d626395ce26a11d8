"""The kinematics and dynamics of the 3-RRR for one state: the one source of their formulas.

Inverse kinematics, J = B^-1 A and J_dot (A.1-A.10, Eq. 1, Eq. 7), the singularity margins, the
nine joint angles and rates, the direct kinematics' Newton, and the NOC dynamics (the twist map T,
Mx = T^T Mtot T, cx = T^T Mtot T_dot x', gx = -T^T W^g, and the joint-space M, C theta', G), written
leg by leg in scalars so that numba compiles them to a few microseconds per evaluation
(``jit.njit``; pure Python if numba is absent or ``RRR3_NO_JIT=1``).  The numpy functions of
``kinematics``, ``dynamics`` and ``direct_kinematics`` and the methods of ``model.Rrr3Model`` call
these kernels (``kinematics`` computes a pose's legs once with ``leg_rows`` and hands them to the
``legs_*`` kernels); the plant (rrr3_sim), the controller (rrr3_control) and the compiled closed
loop (rrr3_study.fast_loop) call them directly. The checks are independent of them: a second
formulation of the dynamics (constrained multibody, ``test/test_independent_dynamics.py``) and
finite differences (``test/test_kinematics.py``, ``test/test_dynamics.py``).

Inputs are float64 arrays; outputs are written into preallocated arrays; functions return a
status code instead of raising (numba-friendly):

* ``OK`` (0): success,
* ``UNREACHABLE`` (1): some leg cannot be assembled (A.3 with |cos psi| > 1),
* ``SINGULAR`` (2): J (type 1, B_ii = 0) or Mx cannot be inverted,
* ``NOT_CONVERGED`` (3), ``ASSEMBLY_JUMP`` (4): direct kinematics failures (``direct_kinematics``),
* ``BAD_INPUT`` (5): a non-finite input.

The parameter vector ``p`` is built by ``pack_params(RobotParams)`` (layout in the ``P_*`` indices).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from .errors import ModelError, SingularityError, UnreachablePoseError
from .jit import njit
from .params import RobotParams

__all__ = [
    "OK", "UNREACHABLE", "SINGULAR", "N_PARAMS", "pack_params",
    "leg_terms", "dynamics_terms", "state_derivative", "solve_sym3", "margin_terms",
    "energy_terms", "potential_energy_terms", "joint_angle_terms",
    "NOT_CONVERGED", "ASSEMBLY_JUMP", "BAD_INPUT", "DK_INFO_SIZE", "N_MARGINS",
    "direct_kinematics_newton", "jacobian_dot_terms", "control_terms", "STATUS_NAMES",
    "status_error", "state_derivative_work", "state_derivative_ws", "direct_kinematics_work",
    "direct_kinematics_newton_ws", "control_terms_work", "control_terms_ws", "packed_params",
    "LEG_SIZE", "leg_rows", "twist_terms", "platform_joint_terms", "elbow_terms",
    "loop_closure_terms", "constraint_terms", "legs_jacobian", "legs_jacobian_dot",
    "legs_constraint_rates", "legs_joint_angles", "legs_joint_rates", "legs_margins",
]

OK = 0
UNREACHABLE = 1
SINGULAR = 2
NOT_CONVERGED = 3    # direct kinematics: Newton did not converge (no assembly near the seed)
ASSEMBLY_JUMP = 4    # direct kinematics: converged, but to another assembly mode than the seed's
BAD_INPUT = 5        # non-finite input

#: What each status code means, in words.
STATUS_NAMES = {OK: "ok", UNREACHABLE: "unreachable", SINGULAR: "singular",
                NOT_CONVERGED: "not converged", ASSEMBLY_JUMP: "assembly mode jump",
                BAD_INPUT: "bad input"}


def status_error(status: int, pose: Any, singular: str = "is singular",
                 bad_input: str = "") -> Exception:
    """The exception a kernel's ``status`` (not ``OK``) means at ``pose`` (3,) [m, m, rad].

    The one status-to-exception mapping (``Rrr3Model`` raises it, the plant chains its own error
    to it): UNREACHABLE -> UnreachablePoseError "pose [..] is unreachable"; SINGULAR ->
    SingularityError "pose [..] <singular>"; BAD_INPUT -> ValueError(bad_input); any other code ->
    ModelError naming it (``OK`` too: callers ask only for a failed status).
    """
    where = f"pose {np.asarray(pose, dtype=float).tolist()}"
    if status == UNREACHABLE:
        return UnreachablePoseError(f"{where} is unreachable")
    if status == SINGULAR:
        return SingularityError(f"{where} {singular}")
    if status == BAD_INPUT:
        return ValueError(bad_input or f"{where}: non-finite input")
    return ModelError(f"{where}: {STATUS_NAMES.get(status, 'unknown')} (status {status})")

# layout of the packed parameter vector
P_L1, P_L2, P_L3 = 0, 1, 2
P_OX, P_OY, P_OFF = 3, 6, 9          # 3 entries each
P_MA, P_IA, P_MP, P_IP = 12, 15, 18, 21  # 3 entries each (centroidal inertias)
P_M7, P_I7, P_GX, P_GY = 24, 25, 26, 27
P_MODE = 28                           # 3 entries
P_CDIR = 31                           # 3 entries: direction motor i -> base centroid [rad]
N_PARAMS = 34

# relative tolerance of the type-1 test |B_ii| / (l1 l2) (|sin| of the leg's elbow angle)
_SING_TOL = 1e-12


def pack_params(params: RobotParams) -> np.ndarray:
    """(N_PARAMS,) float64 vector of ``params`` for the kernels (centroidal inertias)."""
    p = np.zeros(N_PARAMS)
    p[P_L1], p[P_L2], p[P_L3] = params.l1, params.l2, params.l3
    p[P_OX:P_OX + 3] = params.base_x
    p[P_OY:P_OY + 3] = params.base_y
    p[P_OFF:P_OFF + 3] = params.platform_joint_offsets
    p[P_MA:P_MA + 3] = params.active_link_mass
    p[P_IA:P_IA + 3] = params.active_link_centroidal_inertia
    p[P_MP:P_MP + 3] = params.passive_link_mass
    p[P_IP:P_IP + 3] = params.passive_link_centroidal_inertia
    p[P_M7], p[P_I7] = params.platform_mass, params.platform_inertia
    p[P_GX], p[P_GY] = params.gravity
    p[P_MODE:P_MODE + 3] = params.working_modes
    p[P_CDIR:P_CDIR + 3] = params.active_angle_centres
    return p


@functools.lru_cache(maxsize=64)
def packed_params(params: RobotParams) -> np.ndarray:
    """``pack_params(params)``, built once per parameter set (RobotParams is frozen): the vector
    the numpy functions of ``kinematics`` and ``dynamics`` hand to the kernels. Shared between
    callers, so never written to."""
    return pack_params(params)


#: length of a leg's row of ``leg_terms``
LEG_SIZE = 12


@njit
def _wrap(a: Any) -> Any:
    """Angle a [rad] wrapped to [-pi, pi) (floats, or numpy arrays when run interpreted:
    ``kinematics.wrap_angle`` is this function on arrays)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit
def _platform_joint(x: float, y: float, phi: float, p: np.ndarray,
                    i: int) -> tuple[float, float, float, float]:
    """Platform joint i, P_i = (x, y) - l3 (cos phi_i, sin phi_i) (A.4-A.5), and (cos phi_i,
    sin phi_i) of phi_i = phi + offset_i (A.6-A.8): (px, py, cos phi_i, sin phi_i)."""
    cph = math.cos(phi + p[P_OFF + i])
    sph = math.sin(phi + p[P_OFF + i])
    return x - p[P_L3] * cph, y - p[P_L3] * sph, cph, sph


@njit
def _elbow(ct: float, st: float, p: np.ndarray, i: int) -> tuple[float, float]:
    """Elbow i, E_i = O_i + l1 (cos theta_i, sin theta_i), from ct, st = cos, sin theta_i."""
    return p[P_OX + i] + p[P_L1] * ct, p[P_OY + i] + p[P_L1] * st


@njit
def _a_phi(wx: float, wy: float, cph: float, sph: float, l3: float) -> float:
    """A_i2 = l3 (w_x sin phi_i - w_y cos phi_i), the phi entry of row i of A (A_i0, A_i1 =
    w_x, w_y) in A x' = B theta'."""
    return l3 * (wx * sph - wy * cph)


@njit
def _b_diag(wx: float, wy: float, ct: float, st: float, l1: float) -> float:
    """B_ii = l1 (u_theta x w) = l1 (w_y cos theta_i - w_x sin theta_i) (planar cross product,
    u_theta = (cos theta_i, sin theta_i)), the diagonal of B in A x' = B theta'."""
    return l1 * (wy * ct - wx * st)


@njit
def leg_terms(x: float, y: float, phi: float, p: np.ndarray, i: int,
              out: np.ndarray) -> tuple[int, float]:
    """Kinematics of leg i at pose (x, y, phi).

    out (LEG_SIZE,) receives: theta_i, cos/sin theta_i, cos/sin phi_i, w_x, w_y (w = P_i - E_i,
    the passive link vector), A_i0, A_i1, A_i2 (row of A), P_ix, P_iy (the platform joint), and
    returns (status, b_ii) with b_ii = B_ii (``_b_diag``).
    """
    l1 = p[P_L1]
    l2 = p[P_L2]
    px, py, cph, sph = _platform_joint(x, y, phi, p, i)
    dx = px - p[P_OX + i]
    dy = py - p[P_OY + i]
    d = math.sqrt(dx * dx + dy * dy)
    if d < 1e-15 * l1:
        return UNREACHABLE, 0.0
    cpsi = (l1 * l1 - l2 * l2 + d * d) / (2.0 * l1 * d)    # A.3
    if cpsi > 1.0 or cpsi < -1.0:
        return UNREACHABLE, 0.0
    theta = math.atan2(dy, dx) + p[P_MODE + i] * math.acos(cpsi)   # A.1-A.2
    c = p[P_CDIR + i]                      # report theta in [c - pi, c + pi)
    b = _leg_row(px, py, cph, sph, c + _wrap(theta - c), p, i, out)
    if abs(b) < _SING_TOL * l1 * l2:
        return SINGULAR, b
    return OK, b


@njit
def _leg_row(px: float, py: float, cph: float, sph: float, theta: float, p: np.ndarray, i: int,
             out: np.ndarray) -> float:
    """The row out (LEG_SIZE,) of ``leg_terms`` for leg i with platform joint (px, py), (cos, sin)
    phi_i = (cph, sph) and active angle theta (the inverse kinematics', or any); returns b_ii."""
    ct = math.cos(theta)
    st = math.sin(theta)
    ex, ey = _elbow(ct, st, p, i)
    wx = px - ex
    wy = py - ey
    out[0] = theta
    out[1] = ct
    out[2] = st
    out[3] = cph
    out[4] = sph
    out[5] = wx
    out[6] = wy
    out[7] = wx
    out[8] = wy
    out[9] = _a_phi(wx, wy, cph, sph, p[P_L3])
    out[10] = px
    out[11] = py
    return _b_diag(wx, wy, ct, st, p[P_L1])


@njit
def _jacobian_row(lt: np.ndarray, b: float, J: np.ndarray, i: int) -> None:
    """Row i of J = B^-1 A (Eq. 1) from leg i's row lt of ``leg_terms`` and its b_ii."""
    J[i, 0] = lt[7] / b
    J[i, 1] = lt[8] / b
    J[i, 2] = lt[9] / b


@njit
def _row_rate(J: np.ndarray, i: int, xd: float, yd: float, phid: float) -> float:
    """theta_i' = J_i x' (row i of Eq. 1) along x' = (xd, yd, phid)."""
    return J[i, 0] * xd + J[i, 1] * yd + J[i, 2] * phid


@njit
def _leg_rates(lt: np.ndarray, thd: float, xd: float, yd: float, phid: float,
               p: np.ndarray) -> tuple[float, float, float, float]:
    """Time derivatives along x' = (xd, yd, phid) of leg i (row lt of ``leg_terms``) turning at
    theta_i' = thd: (w_x', w_y', A_i2', B_ii') with w' = P_i' - E_i', P_i' = (x', y') + l3 phi'
    (sin phi_i, -cos phi_i), E_i' = l1 theta_i' (-sin theta_i, cos theta_i); A_i0' = w_x',
    A_i1' = w_y'. Eq. 7: A_dot x' - B_dot theta' = B J_dot x'."""
    l1 = p[P_L1]
    l3 = p[P_L3]
    ct, st, cph, sph, wx, wy = lt[1], lt[2], lt[3], lt[4], lt[5], lt[6]
    wdx = xd + l3 * sph * phid + l1 * st * thd
    wdy = yd - l3 * cph * phid - l1 * ct * thd
    ad2 = l3 * (wdx * sph - wdy * cph + phid * (wx * cph + wy * sph))
    bd = l1 * (wdy * ct - wdx * st - thd * (wy * st + wx * ct))
    return wdx, wdy, ad2, bd


@njit
def _add_body(Mx: np.ndarray, cx: np.ndarray, gx: np.ndarray, m: float, inertia: float,
              wr: np.ndarray, vxr: np.ndarray, vyr: np.ndarray, wb: float, vbx: float, vby: float,
              gxg: float, gyg: float) -> None:
    """Accumulate one body: omega = wr.x', v = (vxr.x', vyr.x'); biases wb, (vbx, vby)."""
    for r in range(3):
        for c in range(3):
            Mx[r, c] += inertia * wr[r] * wr[c] + m * (vxr[r] * vxr[c] + vyr[r] * vyr[c])
        cx[r] += inertia * wr[r] * wb + m * (vxr[r] * vbx + vyr[r] * vby)
        gx[r] -= m * (gxg * vxr[r] + gyg * vyr[r])


@njit
def dynamics_terms(s: np.ndarray, p: np.ndarray, J: np.ndarray, jdxd: np.ndarray, Mx: np.ndarray,
                   cx: np.ndarray, gx: np.ndarray, theta: np.ndarray, thetad: np.ndarray) -> int:
    """Cartesian NOC dynamics at state s = (x, y, phi, x', y', phi') (6,).

    Writes J (3,3) [Eq. 1, J x' = theta'], jdxd (3,) = J_dot x' [rad/s^2], Mx (3,3) =
    T^T Mtot T [kg, kg m, kg m^2], cx (3,) = T^T Mtot T_dot x', gx (3,) = -T^T W^g [N, N, N m],
    theta (3,) [rad], thetad (3,) [rad/s].  Returns the status code.
    """
    return _dynamics_terms(s, p, J, jdxd, Mx, cx, gx, theta, thetad, np.empty(LEG_SIZE),
                           np.empty((21, 3)), np.empty(21))


@njit
def leg_rows(x: float, y: float, phi: float, p: np.ndarray, LT: np.ndarray, B: np.ndarray,
             ST: np.ndarray) -> None:
    """``leg_terms`` of the three legs at one pose: LT (3, LEG_SIZE) the rows ``out``, B (3,) the
    b_ii, ST (3,) int64 the statuses (a leg that cannot be assembled leaves its row as it was).
    The margins, J and J_dot of ``control_terms`` read their legs from here, computed once (the
    dynamics compute their own, in the RK4 hot path's loop)."""
    for i in range(3):
        status, b = leg_terms(x, y, phi, p, i, LT[i])
        ST[i] = status
        B[i] = b


@njit
def _first_failure(ST: np.ndarray) -> int:
    """The first status in ST (3,) that is not OK, in leg order (OK if none)."""
    for i in range(3):
        if ST[i] != OK:
            return ST[i]
    return OK


@njit
def _any_unreachable(ST: np.ndarray) -> int:
    """UNREACHABLE if a leg of ST (3,) cannot be assembled, else OK."""
    for i in range(3):
        if ST[i] == UNREACHABLE:
            return UNREACHABLE
    return OK


@njit
def _twists(s: np.ndarray, p: np.ndarray, J: np.ndarray, jdxd: np.ndarray, theta: np.ndarray,
            thetad: np.ndarray, lt: np.ndarray, T: np.ndarray, Tb: np.ndarray) -> int:
    """The NOC twists at state s (6,): the twist map T (21, 3), body twists [omega, v_x, v_y] at
    the centres of mass = T x' (bodies: active links 1-3, passive links 4-6, platform 7; units
    1/m, 1, m), and the bias Tb (21,) = T_dot x' (the twist rates when x'' = 0). Also writes J
    (Eq. 1), jdxd = J_dot x' (Eq. 7), theta, thetad = J x' (3,); lt (LEG_SIZE,) scratch. Returns
    the status code (the first leg that is not OK)."""
    x, y, phi, xd, yd, phid = s[0], s[1], s[2], s[3], s[4], s[5]
    l1 = p[P_L1]
    l2 = p[P_L2]
    l3 = p[P_L3]
    h = 0.5 * l1
    for c in range(3):                     # platform (body 7): omega = phi', v = (x', y')
        T[18, c] = 1.0 if c == 2 else 0.0
        T[19, c] = 1.0 if c == 0 else 0.0
        T[20, c] = 1.0 if c == 1 else 0.0
        Tb[18 + c] = 0.0
    for i in range(3):
        status, b = leg_terms(x, y, phi, p, i, lt)
        if status != OK:
            return status
        ct, st, cph, sph, wx, wy = lt[1], lt[2], lt[3], lt[4], lt[5], lt[6]
        theta[i] = lt[0]
        _jacobian_row(lt, b, J, i)
        thd = _row_rate(J, i, xd, yd, phid)
        thetad[i] = thd
        wdx, wdy, ad2, bd = _leg_rates(lt, thd, xd, yd, phid, p)
        jd = (wdx * xd + wdy * yd + ad2 * phid - bd * thd) / b
        jdxd[i] = jd
        # active link i (body i): omega = theta_i', centre of mass at O_i + (l1/2) u_theta
        k = 3 * i
        for c in range(3):
            T[k, c] = J[i, c]
            T[k + 1, c] = -h * st * J[i, c]
            T[k + 2, c] = h * ct * J[i, c]
        Tb[k] = jd
        Tb[k + 1] = h * (-st * jd - ct * thd * thd)
        Tb[k + 2] = h * (ct * jd - st * thd * thd)
        # passive link i (body 3 + i): P' = Q x', E' = R x'; omega = (w x w') / l2^2
        qx0, qx1, qx2 = 1.0, 0.0, l3 * sph
        qy0, qy1, qy2 = 0.0, 1.0, -l3 * cph
        rx0, rx1, rx2 = -l1 * st * J[i, 0], -l1 * st * J[i, 1], -l1 * st * J[i, 2]
        ry0, ry1, ry2 = l1 * ct * J[i, 0], l1 * ct * J[i, 1], l1 * ct * J[i, 2]
        il22 = 1.0 / (l2 * l2)
        k = 3 * (3 + i)
        T[k, 0] = (wx * (qy0 - ry0) - wy * (qx0 - rx0)) * il22
        T[k, 1] = (wx * (qy1 - ry1) - wy * (qx1 - rx1)) * il22
        T[k, 2] = (wx * (qy2 - ry2) - wy * (qx2 - rx2)) * il22
        T[k + 1, 0] = 0.5 * (qx0 + rx0)
        T[k + 1, 1] = 0.5 * (qx1 + rx1)
        T[k + 1, 2] = 0.5 * (qx2 + rx2)
        T[k + 2, 0] = 0.5 * (qy0 + ry0)
        T[k + 2, 1] = 0.5 * (qy1 + ry1)
        T[k + 2, 2] = 0.5 * (qy2 + ry2)
        # velocity-product accelerations (x'' = 0): P'' = l3 phi'^2 u_phi, E'' = l1 (theta'' perp -
        # theta'^2 u)
        pbx = l3 * phid * phid * cph
        pby = l3 * phid * phid * sph
        ebx = l1 * (-st * jd - ct * thd * thd)
        eby = l1 * (ct * jd - st * thd * thd)
        Tb[k] = (wx * (pby - eby) - wy * (pbx - ebx)) * il22
        Tb[k + 1] = 0.5 * (pbx + ebx)
        Tb[k + 2] = 0.5 * (pby + eby)
    return OK


@njit
def twist_terms(s: np.ndarray, p: np.ndarray, T: np.ndarray, Tb: np.ndarray) -> int:
    """The twist map T (21, 3) and the twist bias Tb (21,) = T_dot x' at state s (6,) (``_twists``;
    the rows of ``dynamics.twist_map`` / ``twist_bias``). Returns the status code."""
    return _twists(s, p, np.empty((3, 3)), np.empty(3), np.empty(3), np.empty(3),
                   np.empty(LEG_SIZE), T, Tb)


@njit
def _dynamics_terms(s: np.ndarray, p: np.ndarray, J: np.ndarray, jdxd: np.ndarray, Mx: np.ndarray,
                    cx: np.ndarray, gx: np.ndarray, theta: np.ndarray, thetad: np.ndarray,
                    lt: np.ndarray, T: np.ndarray, Tb: np.ndarray) -> int:
    """``dynamics_terms`` with its scratch arrays given: lt (LEG_SIZE,), T (21, 3), Tb (21,)
    (fully written before they are read, so reusing them changes no number). Mx = T^T Mtot T,
    cx = T^T Mtot Tb, gx = -T^T W^g, summed body by body (platform first)."""
    status = _twists(s, p, J, jdxd, theta, thetad, lt, T, Tb)
    if status != OK:
        return status
    gxg = p[P_GX]
    gyg = p[P_GY]
    for r in range(3):
        cx[r] = 0.0
        gx[r] = 0.0
        for c in range(3):
            Mx[r, c] = 0.0
    _add_body(Mx, cx, gx, p[P_M7], p[P_I7], T[18], T[19], T[20], Tb[18], Tb[19], Tb[20], gxg,
              gyg)
    for i in range(3):
        k = 3 * i
        _add_body(Mx, cx, gx, p[P_MA + i], p[P_IA + i], T[k], T[k + 1], T[k + 2], Tb[k],
                  Tb[k + 1], Tb[k + 2], gxg, gyg)
        k = 3 * (3 + i)
        _add_body(Mx, cx, gx, p[P_MP + i], p[P_IP + i], T[k], T[k + 1], T[k + 2], Tb[k],
                  Tb[k + 1], Tb[k + 2], gxg, gyg)
    return OK


@njit
def solve_sym3(Mx: np.ndarray, r: np.ndarray, out: np.ndarray) -> int:
    """Solve Mx out = r for a symmetric 3x3 Mx by Cramer's rule (closed form, no allocation).

    Returns the status code (SINGULAR if det(Mx) <= 0 relative to the scale of Mx).
    """
    a, b, c = Mx[0, 0], Mx[0, 1], Mx[0, 2]
    d, e, f = Mx[1, 1], Mx[1, 2], Mx[2, 2]
    c00 = d * f - e * e
    c01 = c * e - b * f
    c02 = b * e - c * d
    det = a * c00 + b * c01 + c * c02
    scale = a * d * f
    if not det > 1e-14 * scale:
        return SINGULAR
    c11 = a * f - c * c
    c12 = b * c - a * e
    c22 = a * d - b * b
    out[0] = (c00 * r[0] + c01 * r[1] + c02 * r[2]) / det
    out[1] = (c01 * r[0] + c11 * r[1] + c12 * r[2]) / det
    out[2] = (c02 * r[0] + c12 * r[1] + c22 * r[2]) / det
    return OK


@njit
def state_derivative_work() -> tuple:
    """A scratch tuple for ``state_derivative_ws`` (allocated once per RK4 step, not per
    evaluation)."""
    return (np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.empty(3), np.empty(3),
            np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(LEG_SIZE),
            np.empty((21, 3)), np.empty(21))


@njit
def state_derivative(s: np.ndarray, tau: np.ndarray, p: np.ndarray, ds: np.ndarray,
                     thetadd: np.ndarray) -> int:
    """ODE right-hand side f(s, tau): ds = (x', y', phi', x'', y'', phi'') (6,).

    tau (3,) is the total active-joint torque (command + disturbance) [N m]; thetadd (3,) receives
    theta'' = J x'' + J_dot x' (Eq. 7).  Forward dynamics: Mx x'' = J^T tau - cx - gx.
    """
    return state_derivative_ws(s, tau, p, ds, thetadd, state_derivative_work())


@njit
def state_derivative_ws(s: np.ndarray, tau: np.ndarray, p: np.ndarray, ds: np.ndarray,
                        thetadd: np.ndarray, w: tuple) -> int:
    """``state_derivative`` with the scratch tuple w (``state_derivative_work``): every scratch
    array is written before it is read, so the numbers do not depend on reusing w."""
    J, Mx, jdxd, cx, gx, th, thd, rhs, acc = w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8]
    status = _dynamics_terms(s, p, J, jdxd, Mx, cx, gx, th, thd, w[9], w[10], w[11])
    if status != OK:
        return status
    for c in range(3):
        rhs[c] = J[0, c] * tau[0] + J[1, c] * tau[1] + J[2, c] * tau[2] - cx[c] - gx[c]
    status = solve_sym3(Mx, rhs, acc)
    if status != OK:
        return status
    for c in range(3):
        ds[c] = s[3 + c]
        ds[3 + c] = acc[c]
    for i in range(3):
        thetadd[i] = J[i, 0] * acc[0] + J[i, 1] * acc[1] + J[i, 2] * acc[2] + jdxd[i]
    return OK


@njit
def potential_energy_terms(x: float, y: float, phi: float, p: np.ndarray) -> tuple[int, float]:
    """Potential energy -sum_k m_k g . r_k [J] at a pose, from the leg positions only.

    Returns (status, V): OK, or UNREACHABLE (V = 0).  Needs no J, so it is defined at type-1
    singular poses too (leg_terms' SINGULAR status is ignored: its positions are valid there).
    """
    l1 = p[P_L1]
    gxg, gyg = p[P_GX], p[P_GY]
    pe = -p[P_M7] * (gxg * x + gyg * y)
    lt = np.empty(LEG_SIZE)
    for i in range(3):
        status, b = leg_terms(x, y, phi, p, i, lt)
        if status == UNREACHABLE:
            return UNREACHABLE, 0.0
        ox, oy = p[P_OX + i], p[P_OY + i]
        # active link centre of mass, passive link centre of mass (midpoint of E_i and P_i)
        pe -= p[P_MA + i] * (gxg * (ox + 0.5 * l1 * lt[1]) + gyg * (oy + 0.5 * l1 * lt[2]))
        ex, ey = _elbow(lt[1], lt[2], p, i)
        pe -= p[P_MP + i] * (gxg * 0.5 * (ex + lt[10]) + gyg * 0.5 * (ey + lt[11]))
    return OK, pe


@njit
def energy_terms(s: np.ndarray, p: np.ndarray, out: np.ndarray) -> int:
    """out (2,) = (kinetic energy 1/2 x'^T Mx x', potential energy -sum m_k g . r_k) [J]."""
    J = np.empty((3, 3))
    Mx = np.empty((3, 3))
    jdxd = np.empty(3)
    cx = np.empty(3)
    gx = np.empty(3)
    th = np.empty(3)
    thd = np.empty(3)
    status = dynamics_terms(s, p, J, jdxd, Mx, cx, gx, th, thd)
    if status != OK:
        return status
    ke = 0.0
    for r in range(3):
        for c in range(3):
            ke += 0.5 * s[3 + r] * Mx[r, c] * s[3 + c]
    status, pe = potential_energy_terms(s[0], s[1], s[2], p)
    out[0] = ke
    out[1] = pe
    return status


@njit
def _margin_rows(x: float, y: float, phi: float, p: np.ndarray,
                 Ah: np.ndarray) -> tuple[int, float]:
    """The type 1 margin and the scaled A (3, 3) of ``margin_terms``: (status, m1), Ah written
    (status UNREACHABLE when a leg cannot be assembled, m1 = 1 and Ah unwritten then)."""
    LT = np.empty((3, LEG_SIZE))
    B = np.empty(3)
    ST = np.empty(3, dtype=np.int64)
    leg_rows(x, y, phi, p, LT, B, ST)
    if _any_unreachable(ST) != OK:
        return UNREACHABLE, 1.0
    return OK, _margin_rows_legs(LT, B, p, Ah)


@njit
def _margin_rows_legs(LT: np.ndarray, B: np.ndarray, p: np.ndarray, Ah: np.ndarray) -> float:
    """The type 1 margin min_i |B_ii| / (l1 l2) and the scaled A (3, 3) from the legs LT, B of a
    pose (``leg_rows``; every leg assembled, singular ones included)."""
    l1, l2, l3 = p[P_L1], p[P_L2], p[P_L3]
    m1 = 1.0
    for i in range(3):
        m1 = min(m1, abs(B[i]) / (l1 * l2))
        Ah[i, 0] = LT[i, 7] / l2
        Ah[i, 1] = LT[i, 8] / l2
        Ah[i, 2] = LT[i, 9] / (l2 * l3)
    return m1


@njit
def _margins_from_rows(m1: float, Ah: np.ndarray, out: np.ndarray) -> None:
    """out (2,) = (m1, sigma_min / sigma_max of Ah) (``margin_terms``)."""
    ev = np.linalg.eigvalsh(Ah.T @ Ah)          # ascending squared singular values
    out[0] = m1
    out[1] = math.sqrt(max(ev[0], 0.0) / ev[2])


@njit
def margins_above(x: float, y: float, phi: float, p: np.ndarray, limit: float) -> bool:
    """True when both margins of ``margin_terms`` at the pose are certainly >= limit, decided
    without the eigenvalues: the type 1 margin as margin_terms computes it, and the type 2 margin
    sigma_min / sigma_max >= |det A| / |A|_F^3 (lambda_1 >= det / lambda_3^2 for the squared
    singular values, lambda_3 <= trace) with a factor 2 to spare for rounding. False means
    "compute margin_terms" (also when a leg cannot be assembled). The plant's stop check
    (``plant_step``, for Plant.step and the compiled closed loop). For a limit below ~1e-8 the
    exact margin's eigenvalue (absolute error ~ eps lambda_max) is the less accurate of the two,
    so there the two tests may disagree on states that are singular to rounding."""
    Ah = np.empty((3, 3))
    status, m1 = _margin_rows(x, y, phi, p, Ah)
    if status != OK or not m1 >= limit:
        return False
    det = _det3(Ah)
    fro2 = 0.0
    for i in range(3):
        for j in range(3):
            fro2 += Ah[i, j] * Ah[i, j]
    return abs(det) > 2.0 * limit * fro2 * math.sqrt(fro2)


@njit
def margin_terms(x: float, y: float, phi: float, p: np.ndarray, out: np.ndarray) -> int:
    """Normalised singularity margins at a pose, out (2,) in [0, 1].

    out[0] type 1 (inverse kinematic, J singular): min_i |sin(angle between link 1 and link 2)|
    = min_i |B_ii| / (l1 l2).  out[1] type 2 (direct kinematic, A singular): inverse condition
    number sigma_min / sigma_max of A with rows divided by l2 and the phi column by l3
    (dimensionless).
    Returns UNREACHABLE when a leg cannot be assembled (out untouched).
    """
    Ah = np.empty((3, 3))
    status, m1 = _margin_rows(x, y, phi, p, Ah)
    if status != OK:
        return status
    _margins_from_rows(m1, Ah, out)
    return OK


@njit
def _leg_joint_angles(lt: np.ndarray, phi: float, p: np.ndarray, i: int, q9: np.ndarray) -> None:
    """The three joint angles of leg i into q9 (9,) (``joint_angle_terms``' convention) from its
    row lt of ``leg_terms``: theta_i, the link-2 direction relative to link 1, the platform ray's
    relative to link 2."""
    link2 = math.atan2(lt[6], lt[5])
    q9[i] = lt[0]
    q9[3 + i] = _wrap(link2 - lt[0])
    q9[6 + i] = _wrap(phi + p[P_OFF + i] - link2)


@njit
def joint_angle_terms(s: np.ndarray, p: np.ndarray, q9: np.ndarray, thetad: np.ndarray) -> int:
    """All nine joint angles q9 (9,) and active rates thetad (3,) at state s (6,).

    Same convention as ``kinematics.joint_angles``: active absolute, passive = link 2 relative to
    link 1, platform = ray P_i -> C (phi_i) relative to link 2, relative angles in [-pi, pi).
    """
    lt = np.empty(LEG_SIZE)
    for i in range(3):
        status, b = leg_terms(s[0], s[1], s[2], p, i, lt)
        if status != OK:
            return status
        _leg_joint_angles(lt, s[2], p, i, q9)
        thetad[i] = (lt[7] * s[3] + lt[8] * s[4] + lt[9] * s[5]) / b
    return OK


# ---- the kernels of the numpy functions (kinematics, dynamics) ---------------------------------
# ``kinematics`` computes a pose's legs with ``leg_rows`` (raising on an unreachable or singular
# leg with its own messages) and hands them to these; every formula is the kernels' own.


@njit
def platform_joint_terms(pose: np.ndarray, p: np.ndarray, P: np.ndarray) -> None:
    """The platform joints P (3, 2) [m] at pose (3,) (A.4-A.5)."""
    for i in range(3):
        px, py, _c, _s = _platform_joint(pose[0], pose[1], pose[2], p, i)
        P[i, 0] = px
        P[i, 1] = py


@njit
def elbow_terms(theta: np.ndarray, p: np.ndarray, E: np.ndarray) -> None:
    """The elbows E (3, 2) [m] for the active angles theta (3,) [rad]."""
    for i in range(3):
        ex, ey = _elbow(math.cos(theta[i]), math.sin(theta[i]), p, i)
        E[i, 0] = ex
        E[i, 1] = ey


@njit
def loop_closure_terms(pose: np.ndarray, theta: np.ndarray, p: np.ndarray, F: np.ndarray) -> None:
    """The loop-closure residuals F (3,) = |P_i - E_i|^2 - l2^2 [m^2] at pose (3,) and theta
    (3,) (the residual of the direct kinematics' Newton)."""
    ex = np.empty(3)
    ey = np.empty(3)
    for i in range(3):
        ex[i], ey[i] = _elbow(math.cos(theta[i]), math.sin(theta[i]), p, i)
    _dk_residual_and_A(pose[0], pose[1], pose[2], p, ex, ey, F, np.empty((3, 3)))


@njit
def constraint_terms(pose: np.ndarray, theta: np.ndarray, p: np.ndarray, A: np.ndarray,
                     b: np.ndarray) -> None:
    """A (3, 3) and the diagonal b (3,) of B in A x' = B theta' at pose (3,) and the active
    angles theta (3,) (any: A and B as functions of both)."""
    lt = np.empty(LEG_SIZE)
    for i in range(3):
        px, py, cph, sph = _platform_joint(pose[0], pose[1], pose[2], p, i)
        b[i] = _leg_row(px, py, cph, sph, theta[i], p, i, lt)
        A[i, 0] = lt[7]
        A[i, 1] = lt[8]
        A[i, 2] = lt[9]


@njit
def legs_jacobian(LT: np.ndarray, B: np.ndarray, J: np.ndarray) -> None:
    """J (3, 3) = B^-1 A (Eq. 1) from the legs LT (3, LEG_SIZE), B (3,) of ``leg_rows`` (no leg
    singular)."""
    for i in range(3):
        _jacobian_row(LT[i], B[i], J, i)


@njit
def legs_jacobian_dot(LT: np.ndarray, B: np.ndarray, pose_dot: np.ndarray, p: np.ndarray,
                      J: np.ndarray, Jd: np.ndarray) -> None:
    """J (3, 3) (Eq. 1) and J_dot (3, 3) along pose_dot (3,) (Eq. 7) from the legs of
    ``leg_rows`` (no leg singular): the formulas of ``jacobian_dot_terms``."""
    legs_jacobian(LT, B, J)
    _jacobian_dot_legs(LT, B, J, pose_dot[0], pose_dot[1], pose_dot[2], p, Jd)


@njit
def legs_constraint_rates(LT: np.ndarray, B: np.ndarray, pose_dot: np.ndarray, p: np.ndarray,
                          A_dot: np.ndarray, b_dot: np.ndarray) -> None:
    """A_dot (3, 3) and b_dot (3,): the time derivatives of A and b along pose_dot (3,) with
    theta' = J x' (``_leg_rates``), from the legs of ``leg_rows`` (no leg singular)."""
    J = np.empty((3, 3))
    legs_jacobian(LT, B, J)
    xd, yd, phid = pose_dot[0], pose_dot[1], pose_dot[2]
    for i in range(3):
        wdx, wdy, ad2, bd = _leg_rates(LT[i], _row_rate(J, i, xd, yd, phid), xd, yd, phid, p)
        A_dot[i, 0] = wdx
        A_dot[i, 1] = wdy
        A_dot[i, 2] = ad2
        b_dot[i] = bd


@njit
def legs_joint_angles(LT: np.ndarray, phi: float, p: np.ndarray, q9: np.ndarray) -> None:
    """The nine joint angles q9 (9,) (``joint_angle_terms``' convention) from the legs of
    ``leg_rows`` at a pose of orientation phi (singular legs included)."""
    for i in range(3):
        _leg_joint_angles(LT[i], phi, p, i, q9)


@njit
def legs_joint_rates(LT: np.ndarray, B: np.ndarray, pose_dot: np.ndarray, theta_dot: np.ndarray,
                     measured: bool, p: np.ndarray, out: np.ndarray) -> None:
    """The rates out (9,) of the nine joint angles [rad/s] along pose_dot (3,), from the legs of
    ``leg_rows``: the active rates theta_dot (3,) if measured, else J x' (then no leg may be
    singular); the link-2 direction turns at (w x w') / |w|^2 (w' of ``_leg_rates``), so the
    passive rate is that minus theta_i' and the platform joint's phi' minus it."""
    xd, yd, phid = pose_dot[0], pose_dot[1], pose_dot[2]
    J = np.empty((3, 3))
    if not measured:
        legs_jacobian(LT, B, J)
    for i in range(3):
        lt = LT[i]
        thd = theta_dot[i] if measured else _row_rate(J, i, xd, yd, phid)
        wdx, wdy, _ad2, _bd = _leg_rates(lt, thd, xd, yd, phid, p)
        wx, wy = lt[5], lt[6]
        link2_dot = (wx * wdy - wy * wdx) / (wx * wx + wy * wy)
        out[i] = thd
        out[3 + i] = link2_dot - thd
        out[6 + i] = phid - link2_dot


@njit
def legs_margins(LT: np.ndarray, B: np.ndarray, p: np.ndarray, out: np.ndarray) -> None:
    """The singularity margins out (2,) of ``margin_terms`` from the legs of ``leg_rows`` (every
    leg assembled, singular ones included)."""
    Ah = np.empty((3, 3))
    _margins_from_rows(_margin_rows_legs(LT, B, p, Ah), Ah, out)


# ---- the controller's per-step kernels ---------------------------------------------------------

#: length of the info vector of ``direct_kinematics_newton``
DK_INFO_SIZE = 5
#: number of singularity margins (type 1, type 2)
N_MARGINS = 2


@njit
def _solve3(A: np.ndarray, r: np.ndarray, out: np.ndarray) -> bool:
    """Solve A out = r for a general 3x3 A by Gaussian elimination with partial pivoting (the
    algorithm of LAPACK's dgesv).  Returns False if a pivot is exactly zero (A singular)."""
    return _solve3_ws(A, r, out, np.empty((3, 4)))


@njit
def _solve3_ws(A: np.ndarray, r: np.ndarray, out: np.ndarray, a: np.ndarray) -> bool:
    """``_solve3`` with its scratch a (3, 4) given (fully written before it is read)."""
    for i in range(3):
        for j in range(3):
            a[i, j] = A[i, j]
        a[i, 3] = r[i]
    for k in range(3):
        piv = k
        for i in range(k + 1, 3):
            if abs(a[i, k]) > abs(a[piv, k]):
                piv = i
        if a[piv, k] == 0.0:
            return False
        if piv != k:
            for j in range(4):
                tmp = a[k, j]
                a[k, j] = a[piv, j]
                a[piv, j] = tmp
        for i in range(k + 1, 3):
            f = a[i, k] / a[k, k]
            for j in range(k + 1, 4):
                a[i, j] -= f * a[k, j]
    for i in range(2, -1, -1):
        acc = a[i, 3]
        for j in range(i + 1, 3):
            acc -= a[i, j] * out[j]
        out[i] = acc / a[i, i]
    return True


@njit
def _det3(A: np.ndarray) -> float:
    return (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
            - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
            + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))


@njit
def _sign(v: float) -> float:
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit
def _dk_residual_and_A(x: float, y: float, phi: float, p: np.ndarray, ex: np.ndarray,
                       ey: np.ndarray, F: np.ndarray, A: np.ndarray) -> None:
    """Loop-closure residuals F_i = |P_i - E_i|^2 - l2^2 (3,) [m^2] and A (3, 3), dF/dx = 2 A."""
    l2, l3 = p[P_L2], p[P_L3]
    for i in range(3):
        px, py, cph, sph = _platform_joint(x, y, phi, p, i)
        wx = px - ex[i]
        wy = py - ey[i]
        F[i] = (wx * wx + wy * wy) - l2 * l2
        A[i, 0] = wx
        A[i, 1] = wy
        A[i, 2] = _a_phi(wx, wy, cph, sph, l3)


@njit
def direct_kinematics_newton(theta: np.ndarray, seed: np.ndarray, p: np.ndarray, tol: float,
                             max_iter: int, max_step: float, max_jump: float, check_mode: bool,
                             x_out: np.ndarray, info: np.ndarray) -> int:
    """Direct kinematics by Newton on F(x) = 0 seeded by the previous pose (scalar form of
    ``direct_kinematics.newton_polish`` + ``direct_kinematics.direct_kinematics``).

    theta (3,) [rad], seed (3,) [m, m, rad]; tol (relative to l2^2), max_iter, max_step [m] (cap
    of the homogenised step, phi scaled by l3), max_jump [m], check_mode (bool).  Writes the pose
    x_out (3,) (the last iterate on failure) and info (DK_INFO_SIZE,) = (iterations, max |F| at
    x_out [m^2], det A at the seed, det A at x_out, homogenised distance seed -> x_out [m]).
    Returns OK, BAD_INPUT, NOT_CONVERGED or (check_mode) ASSEMBLY_JUMP when det A changed sign
    or the pose moved farther than max_jump.
    """
    return direct_kinematics_newton_ws(theta, seed, p, tol, max_iter, max_step, max_jump,
                                       check_mode, x_out, info, direct_kinematics_work())


@njit
def direct_kinematics_work() -> tuple:
    """The scratch tuple of ``direct_kinematics_newton_ws`` (allocated once per loop, not per
    call; every array is written before it is read)."""
    return (np.empty(3), np.empty(3), np.empty(3), np.empty((3, 3)), np.empty((3, 3)),
            np.empty(3), np.empty(3), np.empty((3, 4)))


@njit
def direct_kinematics_newton_ws(theta: np.ndarray, seed: np.ndarray, p: np.ndarray, tol: float,
                                max_iter: int, max_step: float, max_jump: float, check_mode: bool,
                                x_out: np.ndarray, info: np.ndarray, w: tuple) -> int:
    """``direct_kinematics_newton`` with the scratch tuple w (``direct_kinematics_work``)."""
    for k in range(3):
        if not (math.isfinite(theta[k]) and math.isfinite(seed[k])):
            return BAD_INPUT
    l2, l3 = p[P_L2], p[P_L3]
    ex, ey, F, A, A2, rhs, dx, a34 = w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7]
    for i in range(3):
        ex[i], ey[i] = _elbow(math.cos(theta[i]), math.sin(theta[i]), p, i)
    x0, x1, x2 = seed[0], seed[1], seed[2]
    ftol = tol * l2 * l2
    converged = False
    solved = True
    iterations = max_iter
    for it in range(1, max_iter + 1):
        _dk_residual_and_A(x0, x1, x2, p, ex, ey, F, A)
        for r in range(3):
            rhs[r] = -F[r]
            for c in range(3):
                A2[r, c] = 2.0 * A[r, c]
        if not _solve3_ws(A2, rhs, dx, a34):
            solved = False
            iterations = it
            break
        n = math.sqrt(dx[0] * dx[0] + dx[1] * dx[1] + (dx[2] * l3) * (dx[2] * l3))
        if n > max_step:
            f = max_step / n
            dx[0] *= f
            dx[1] *= f
            dx[2] *= f
        x0 += dx[0]
        x1 += dx[1]
        x2 += dx[2]
        fmax = max(abs(F[0]), max(abs(F[1]), abs(F[2])))
        if fmax < ftol and n < 1e-12:
            converged = True
            iterations = it
            break
    x_out[0] = x0
    x_out[1] = x1
    x_out[2] = x2
    _dk_residual_and_A(x0, x1, x2, p, ex, ey, F, A)
    fmax = max(abs(F[0]), max(abs(F[1]), abs(F[2])))
    if solved and not converged:
        converged = fmax < 1e3 * ftol
    d1 = _det3(A)
    _dk_residual_and_A(seed[0], seed[1], seed[2], p, ex, ey, F, A)
    d0 = _det3(A)
    j0, j1, j2 = x0 - seed[0], x1 - seed[1], (x2 - seed[2]) * l3
    jump = math.sqrt(j0 * j0 + j1 * j1 + j2 * j2)
    info[0] = iterations
    info[1] = fmax
    info[2] = d0
    info[3] = d1
    info[4] = jump
    if not converged:
        return NOT_CONVERGED
    if check_mode and (_sign(d0) != _sign(d1) or jump > max_jump):
        return ASSEMBLY_JUMP
    return OK


@njit
def jacobian_dot_terms(x: float, y: float, phi: float, xd: float, yd: float, phid: float,
                       p: np.ndarray, Jd: np.ndarray) -> int:
    """J_dot (3, 3) along the pose rate (xd, yd, phid) (Eq. 7): J_dot = B^-1 (A_dot - B_dot J).

    Same formulas as ``kinematics.jacobian_dot`` and as the jdxd of ``dynamics_terms``
    (jdxd = J_dot x').  Returns the status code (UNREACHABLE, SINGULAR for a type-1 pose).
    """
    LT = np.empty((3, LEG_SIZE))
    B = np.empty(3)
    ST = np.empty(3, dtype=np.int64)
    leg_rows(x, y, phi, p, LT, B, ST)
    status = _first_failure(ST)
    if status != OK:
        return status
    J = np.empty((3, 3))
    for i in range(3):
        _jacobian_row(LT[i], B[i], J, i)
    _jacobian_dot_legs(LT, B, J, xd, yd, phid, p, Jd)
    return OK


@njit
def _jacobian_dot_legs(LT: np.ndarray, B: np.ndarray, J: np.ndarray, xd: float, yd: float,
                       phid: float, p: np.ndarray, Jd: np.ndarray) -> None:
    """``jacobian_dot_terms`` from the legs LT, B of the pose (``leg_rows``, all OK) and their J:
    J_dot = B^-1 (A_dot - B_dot J)."""
    for i in range(3):
        b = B[i]
        j0, j1, j2 = J[i, 0], J[i, 1], J[i, 2]
        thd = _row_rate(J, i, xd, yd, phid)
        wdx, wdy, ad2, bd = _leg_rates(LT[i], thd, xd, yd, phid, p)
        Jd[i, 0] = (wdx - bd * j0) / b
        Jd[i, 1] = (wdy - bd * j1) / b
        Jd[i, 2] = (ad2 - bd * j2) / b


@njit
def control_terms(pose: np.ndarray, rate: np.ndarray, rate_is_joint: bool, p: np.ndarray,
                  vel: np.ndarray, J: np.ndarray, Jd: np.ndarray, jdxd: np.ndarray, M: np.ndarray,
                  c: np.ndarray, g: np.ndarray, margins: np.ndarray) -> int:
    """Everything a computed-torque law needs at one pose, in one call.

    pose (3,) [m, m, rad]; rate (3,): theta' [rad/s] if rate_is_joint (then x' = J^-1 theta',
    Eq. 1) else x' [m/s, m/s, rad/s].  Writes vel (3,) = x', J (3, 3) (Eq. 1), Jd (3, 3) = J_dot
    along x' (Eq. 7), jdxd (3,) = J_dot x' [rad/s^2], the joint-space dynamics M (3, 3) [kg m^2]
    (symmetrised), c = C theta' (3,) and g = G (3,) [N m] (A.24-A.26: M = J^-T Mx J^-1,
    c = J^-T (cx - Mx J^-1 J_dot x'), g = J^-T gx) and margins (2,) (``margin_terms``).
    Returns OK, BAD_INPUT, UNREACHABLE or SINGULAR (type 1, or J not invertible).
    """
    return control_terms_ws(pose, rate, rate_is_joint, p, vel, J, Jd, jdxd, M, c, g, margins,
                            control_terms_work())


@njit
def control_terms_work() -> tuple:
    """The scratch tuple of ``control_terms_ws`` (allocated once per loop, not per call; every
    array is written before it is read)."""
    return (np.empty((3, LEG_SIZE)), np.empty(3), np.empty(3, dtype=np.int64), np.empty((3, 3)),
            np.empty(6), np.empty((3, 3)), np.empty(3), np.empty(3), np.empty(3), np.empty(3),
            np.empty((21, 3)), np.empty(21), np.empty((3, 3)), np.empty((3, 3)), np.empty(3),
            np.empty(3), np.empty((3, 4)), np.empty(LEG_SIZE))


@njit
def control_terms_ws(pose: np.ndarray, rate: np.ndarray, rate_is_joint: bool, p: np.ndarray,
                     vel: np.ndarray, J: np.ndarray, Jd: np.ndarray, jdxd: np.ndarray,
                     M: np.ndarray, c: np.ndarray, g: np.ndarray, margins: np.ndarray,
                     w: tuple) -> int:
    """``control_terms`` with the scratch tuple w (``control_terms_work``). The legs of the pose
    are computed once (``leg_rows``) for the margins, J and J_dot, which each computed them again
    before (the dynamics still compute their own): the same numbers."""
    for k in range(3):
        if not (math.isfinite(pose[k]) and math.isfinite(rate[k])):
            return BAD_INPUT
    LT, B, ST, Ah, s, Mx, cx, gx, th, thd = w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], \
        w[8], w[9]
    T, Tb, Ji, MJ, u, v, a34, lt = w[10], w[11], w[12], w[13], w[14], w[15], w[16], w[17]
    x, y, phi = pose[0], pose[1], pose[2]
    leg_rows(x, y, phi, p, LT, B, ST)
    status = _any_unreachable(ST)      # margin_terms' status
    if status != OK:
        return status
    _margins_from_rows(_margin_rows_legs(LT, B, p, Ah), Ah, margins)
    status = _first_failure(ST)        # type 1 singular
    if status != OK:
        return status
    for i in range(3):
        _jacobian_row(LT[i], B[i], J, i)
    if rate_is_joint:
        if not _solve3_ws(J, rate, vel, a34):
            return SINGULAR
    else:
        for k in range(3):
            vel[k] = rate[k]
    for k in range(3):
        s[k] = pose[k]
        s[3 + k] = vel[k]
    # the dynamics compute their legs again (one leg loop, shared with the plant's hot path)
    _dynamics_terms(s, p, J, jdxd, Mx, cx, gx, th, thd, lt, T, Tb)
    _jacobian_dot_legs(LT, B, J, vel[0], vel[1], vel[2], p, Jd)
    det = _det3(J)
    if det == 0.0:
        return SINGULAR
    # J^-1 by the adjugate
    Ji[0, 0] = (J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1]) / det
    Ji[0, 1] = (J[0, 2] * J[2, 1] - J[0, 1] * J[2, 2]) / det
    Ji[0, 2] = (J[0, 1] * J[1, 2] - J[0, 2] * J[1, 1]) / det
    Ji[1, 0] = (J[1, 2] * J[2, 0] - J[1, 0] * J[2, 2]) / det
    Ji[1, 1] = (J[0, 0] * J[2, 2] - J[0, 2] * J[2, 0]) / det
    Ji[1, 2] = (J[0, 2] * J[1, 0] - J[0, 0] * J[1, 2]) / det
    Ji[2, 0] = (J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]) / det
    Ji[2, 1] = (J[0, 1] * J[2, 0] - J[0, 0] * J[2, 1]) / det
    Ji[2, 2] = (J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]) / det
    for r in range(3):                  # Mx J^-1
        for k in range(3):
            MJ[r, k] = Mx[r, 0] * Ji[0, k] + Mx[r, 1] * Ji[1, k] + Mx[r, 2] * Ji[2, k]
    for r in range(3):
        for k in range(3):
            M[r, k] = Ji[0, r] * MJ[0, k] + Ji[1, r] * MJ[1, k] + Ji[2, r] * MJ[2, k]
    for r in range(3):
        for k in range(r + 1, 3):
            m = 0.5 * (M[r, k] + M[k, r])
            M[r, k] = m
            M[k, r] = m
    for r in range(3):                  # J^-1 J_dot x'
        u[r] = Ji[r, 0] * jdxd[0] + Ji[r, 1] * jdxd[1] + Ji[r, 2] * jdxd[2]
    for r in range(3):
        v[r] = cx[r] - (Mx[r, 0] * u[0] + Mx[r, 1] * u[1] + Mx[r, 2] * u[2])
    for r in range(3):
        c[r] = Ji[0, r] * v[0] + Ji[1, r] * v[1] + Ji[2, r] * v[2]
        g[r] = Ji[0, r] * gx[0] + Ji[1, r] * gx[1] + Ji[2, r] * gx[2]
    return OK

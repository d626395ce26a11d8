"""Fixed-step integrators of the plant ODE s' = f(s, tau + d(t)), s = (pose, pose_dot) (6,).

``rk4_step`` advances one control period of ``nsub`` classical Runge-Kutta 4 sub-steps of length
h with the command torque held (zero-order hold) and the disturbance given at every stage time
(``dist[k] = d(t_k), d(t_k + h/2), d(t_k + h)``).  It also evaluates f once more at the end
(5 dynamics evaluations per sub-step count 4 + 1 per period) to return the accelerations at the
end of the period.  Compiled with numba when available (``rrr3_model.jit``).
"""

from __future__ import annotations

import numpy as np

from rrr3_model.closed_form import OK, state_derivative_work, state_derivative_ws
from rrr3_model.jit import njit

__all__ = ["rk4_step", "rk4_step_ws", "rk4_work", "INTEGRATORS", "EVALUATIONS_PER_SUBSTEP"]


@njit
def rk4_step(s: np.ndarray, tau: np.ndarray, dist: np.ndarray, h: float, nsub: int, p: np.ndarray,
             s_out: np.ndarray, sdot_out: np.ndarray, thetadd_out: np.ndarray) -> int:
    """RK4 over nsub sub-steps of h [s].

    s (6,) start state; tau (3,) held torque [N m]; dist (nsub, 3, 3) disturbance [N m] at the
    stage times; p packed robot parameters.  Writes s_out (6,) end state, sdot_out (6,) = f at the
    end (pose_dot, pose_ddot) and thetadd_out (3,) joint accelerations at the end.
    Returns the status of ``closed_form`` (OK = 0); on failure s_out holds the last good state.
    """
    return rk4_step_ws(s, tau, dist, h, nsub, p, s_out, sdot_out, thetadd_out, rk4_work())


@njit
def rk4_work() -> tuple:
    """The scratch tuple of ``rk4_step_ws``: the stages, the state, the held input and the
    dynamics' own scratch (``state_derivative_work``); allocated once per loop, not per step
    (every array is written before it is read, so reusing it changes no number)."""
    return (np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6),
            np.empty(3), np.empty(3), state_derivative_work())


@njit
def rk4_step_ws(s: np.ndarray, tau: np.ndarray, dist: np.ndarray, h: float, nsub: int,
                p: np.ndarray, s_out: np.ndarray, sdot_out: np.ndarray, thetadd_out: np.ndarray,
                rw: tuple) -> int:
    """``rk4_step`` with the scratch tuple rw (``rk4_work``)."""
    y, k1, k2, k3, k4, tmp, u, thdd, w = rw
    y[:] = s
    for n in range(nsub):
        for j in range(3):
            u[j] = tau[j] + dist[n, 0, j]
        st = state_derivative_ws(y, u, p, k1, thdd, w)
        if st != OK:
            s_out[:] = y
            return st
        for j in range(3):
            u[j] = tau[j] + dist[n, 1, j]
        for j in range(6):
            tmp[j] = y[j] + 0.5 * h * k1[j]
        st = state_derivative_ws(tmp, u, p, k2, thdd, w)
        if st != OK:
            s_out[:] = y
            return st
        for j in range(6):
            tmp[j] = y[j] + 0.5 * h * k2[j]
        st = state_derivative_ws(tmp, u, p, k3, thdd, w)
        if st != OK:
            s_out[:] = y
            return st
        for j in range(3):
            u[j] = tau[j] + dist[n, 2, j]
        for j in range(6):
            tmp[j] = y[j] + h * k3[j]
        st = state_derivative_ws(tmp, u, p, k4, thdd, w)
        if st != OK:
            s_out[:] = y
            return st
        for j in range(6):
            y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    for j in range(3):
        u[j] = tau[j] + dist[nsub - 1, 2, j]
    st = state_derivative_ws(y, u, p, sdot_out, thetadd_out, w)
    s_out[:] = y
    return st


#: integrator name -> stepper (same signature)
INTEGRATORS = {"rk4": rk4_step}
#: dynamics evaluations per sub-step of each integrator
EVALUATIONS_PER_SUBSTEP = {"rk4": 4}

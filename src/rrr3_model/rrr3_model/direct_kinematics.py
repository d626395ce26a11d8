"""Direct kinematics of the 3-RRR: platform pose from the active joint angles (section 2.2).

With theta known the elbows E_i are fixed and the platform must satisfy the three loop-closure
equations F_i(x) = |P_i(x) - E_i|^2 - l2^2 = 0 (a 3-RPR with legs of length l2).  The paper's route
(A.11-A.19, a four-bar coupler curve; A.12 prints x_11 where y_11 is meant) solves the same
equations;
here:

* ``direct_kinematics``: Newton on F with dF/dx = 2 A (A of ``kinematics.constraint_matrices``),
  seeded by the previous pose, detecting non-convergence (``DirectKinematicsError``) and a jump to
  another assembly mode (``AssemblyModeJumpError``: sign of det A changed or moved too far); the
  iteration is the compiled kernel ``closed_form.direct_kinematics_newton`` (the controller's, one
  source), these functions map its status to the exceptions.
* ``assembly_modes``: all real solutions (up to six).  Subtracting equation 1 from 2 and 3 leaves a
  system linear in the centre c = (x, y); eliminating c gives one scalar equation g(phi) = 0 where
  g is a trigonometric polynomial of degree <= 5 (degree <= 10 in t = tan(phi/2) or z = e^{i phi},
  of which at most six roots are real, Gosselin).  Method 'polynomial' finds its coefficients
  exactly by FFT of samples and takes ``numpy.roots``; method 'scan' brackets sign changes of g on a
  grid and refines them with ``scipy.optimize.brentq``.  Every root is polished by Newton on the
  full
  system and kept only if its residual vanishes.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from . import closed_form as cf
from .errors import AssemblyModeJumpError, DirectKinematicsError
from .kinematics import elbows, loop_closure_residual, wrap_angle
from .params import RobotParams

__all__ = ["direct_kinematics", "direct_kinematics_packed", "direct_kinematics_error",
           "assembly_modes", "newton_polish", "elimination_function"]


def _inputs(theta: ArrayLike, seed: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """theta, seed as contiguous float arrays (3,); DirectKinematicsError unless both are 3 finite
    numbers."""
    th = np.ascontiguousarray(theta, dtype=float)
    x0 = np.ascontiguousarray(seed, dtype=float)
    if th.shape != (3,) or x0.shape != (3,) or not (np.all(np.isfinite(th))
                                                     and np.all(np.isfinite(x0))):
        raise DirectKinematicsError(
            f"theta and seed must be 3 finite numbers each, got {theta!r}, {seed!r}"
        )
    return th, x0


#: the cap of Newton's homogenised step [m] (``newton_polish``, ``direct_kinematics``)
_NEWTON_MAX_STEP = 0.05


def newton_polish(params: RobotParams, theta: ArrayLike, seed: ArrayLike, tol: float = 1e-13,
                  max_iter: int = 50, max_step: float = _NEWTON_MAX_STEP
                  ) -> tuple[np.ndarray, bool, int]:
    """Newton iteration on F(x) = 0 from seed (3,); returns (pose (3,), converged, iterations).

    tol: convergence when max |F_i| < tol * l2^2 and the last step < 1e-12 m; max_step [m] caps the
    homogenised step length (phi scaled by l3) to keep Newton from leaping across assembly modes.
    (``closed_form.direct_kinematics_newton`` without the assembly-mode check.)
    """
    th, x0 = _inputs(theta, seed)
    x, info = np.empty(3), np.empty(cf.DK_INFO_SIZE)
    status = cf.direct_kinematics_newton(th, x0, cf.packed_params(params), float(tol),
                                         int(max_iter), float(max_step), math.inf, False, x, info)
    return x, status == cf.OK, int(info[0])


def direct_kinematics_error(status: int, theta: np.ndarray, seed: np.ndarray, x: np.ndarray,
                            info: np.ndarray, max_jump: float) -> Exception:
    """The exception a failed ``closed_form.direct_kinematics_newton`` means: its status (not OK),
    theta, seed (3,), the last iterate x (3,) and its info vector (DK_INFO_SIZE,).
    NOT_CONVERGED: DirectKinematicsError; ASSEMBLY_JUMP: AssemblyModeJumpError (max_jump [m]
    named); BAD_INPUT: DirectKinematicsError on the inputs."""
    if status == cf.NOT_CONVERGED:
        return DirectKinematicsError(
            f"direct kinematics did not converge for theta {np.asarray(theta).tolist()} from seed "
            f"{np.asarray(seed).tolist()} ({int(info[0])} iterations, residual {info[1]:.3e} "
            f"m^2): no assembly near the seed"
        )
    if status == cf.ASSEMBLY_JUMP:
        return AssemblyModeJumpError(
            f"direct kinematics left the seed's assembly mode: det A {info[2]:.3e} -> "
            f"{info[3]:.3e}, moved {info[4]:.4f} m (bound {max_jump} m) from "
            f"{np.asarray(seed).tolist()} to {np.asarray(x).tolist()}"
        )
    if status == cf.BAD_INPUT:
        return DirectKinematicsError(
            f"theta and seed must be 3 finite numbers each, got {theta!r}, {seed!r}")
    return cf.status_error(status, seed)


def direct_kinematics_packed(p: np.ndarray, theta: ArrayLike, seed: ArrayLike, max_jump: float,
                             check_mode: bool,
                             tol: float, max_iter: int, max_step: float,
                             info: np.ndarray | None = None) -> np.ndarray:
    """``direct_kinematics`` on the packed parameters p (``closed_form.pack_params``): the kernel
    ``closed_form.direct_kinematics_newton`` and its status as the exceptions
    (``direct_kinematics_error``). info (DK_INFO_SIZE,): the kernel's info vector, written
    (default: a new one)."""
    th, x0 = _inputs(theta, seed)
    x = np.empty(3)
    info = np.empty(cf.DK_INFO_SIZE) if info is None else info
    status = cf.direct_kinematics_newton(th, x0, p, float(tol), int(max_iter), float(max_step),
                                         float(max_jump), bool(check_mode), x, info)
    if status == cf.OK:
        return x
    raise direct_kinematics_error(status, th, x0, x, info, max_jump)


def direct_kinematics(
    params: RobotParams,
    theta: ArrayLike,
    seed: ArrayLike,
    max_jump: float = 0.1,
    check_mode: bool = True,
    tol: float = 1e-13,
    max_iter: int = 50,
) -> np.ndarray:
    """Platform pose (3,) for active angles theta (3,), seeded by the previous pose seed (3,).

    Raises ``DirectKinematicsError`` if Newton does not converge (e.g. theta admits no assembly)
    and, if check_mode, ``AssemblyModeJumpError`` when the solution's det A has another sign than
    at the seed or lies farther than max_jump [m] (homogenised, phi scaled by l3) from the seed.
    The returned phi keeps the seed's branch (no wrapping).
    """
    return direct_kinematics_packed(cf.packed_params(params), theta, seed, max_jump, check_mode,
                                    tol, max_iter, _NEWTON_MAX_STEP)


def _elimination_terms(params: RobotParams, theta: ArrayLike,
                       phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Terms of the elimination at angles phi (n,): D (n,), numerator n (n, 2), e_1 (n, 2)."""
    E = elbows(params, theta)  # (3, 2)
    a = phi[:, None] + np.asarray(params.platform_joint_offsets)[None, :]  # (n, 3)
    e = -params.l3 * np.stack([np.cos(a), np.sin(a)], axis=-1) - E[None, :, :]  # (n, 3, 2)
    K = 2.0 * (e[:, 1:, :] - e[:, :1, :])  # (n, 2, 2)
    ee = np.sum(e * e, axis=-1)
    r = ee[:, :1] - ee[:, 1:]  # (n, 2)
    D = K[:, 0, 0] * K[:, 1, 1] - K[:, 0, 1] * K[:, 1, 0]
    num = np.stack(
        [K[:, 1, 1] * r[:, 0] - K[:, 0, 1] * r[:, 1], -K[:, 1, 0] * r[:, 0] + K[:, 0, 0] * r[:, 1]],
        axis=-1,
    )
    return D, num, e[:, 0, :]


def elimination_function(params: RobotParams, theta: ArrayLike, phi: ArrayLike) -> np.ndarray:
    """g(phi) (n,) = D^2 F_1(c(phi), phi) with c = n / D the centre solving equations 2-1 and 3-1.

    A trigonometric polynomial of degree <= 5 in phi [m^2 * m^8 scale]; its real roots are the
    orientations of the assembly modes (a root with D = 0 is spurious and removed by polishing).
    """
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    D, num, e1 = _elimination_terms(params, theta, phi)
    return (
        np.sum(num * num, axis=1)
        + 2.0 * D * np.sum(num * e1, axis=1)
        + D * D * (np.sum(e1 * e1, axis=1) - params.l2**2)
    )


def _phi_roots_polynomial(params: RobotParams, theta: ArrayLike) -> np.ndarray:
    n = 64
    phi = 2.0 * np.pi * np.arange(n) / n
    ck = np.fft.fft(elimination_function(params, theta, phi)) / n  # g = sum_k ck z^k
    deg = 5
    coeffs = np.array([ck[k % n] for k in range(deg, -deg - 1, -1)])  # z^5 g(z): highest first
    scale = np.max(np.abs(coeffs))
    if scale == 0.0:
        return np.zeros(0)
    coeffs = coeffs / scale
    while abs(coeffs[0]) < 1e-14 and coeffs.size > 1:
        coeffs = coeffs[1:]
    z = np.roots(coeffs)
    return np.angle(z[np.abs(np.abs(z) - 1.0) < 1e-2])


def _phi_roots_scan(params: RobotParams, theta: ArrayLike, n: int = 2048) -> np.ndarray:
    from scipy.optimize import brentq  # here, not at import: scipy.optimize costs ~0.3 s

    phi = np.linspace(-np.pi, np.pi, n + 1)
    g = elimination_function(params, theta, phi)
    roots = list(phi[:-1][g[:-1] == 0.0])
    idx = np.flatnonzero(g[:-1] * g[1:] < 0.0)
    for k in idx:
        roots.append(
            brentq(
                lambda f: elimination_function(params, theta, f)[0], phi[k], phi[k + 1], xtol=1e-14
            )
        )
    return np.asarray(roots)


def assembly_modes(
    params: RobotParams, theta: ArrayLike, method: str = "polynomial", tol: float = 1e-11
) -> np.ndarray:
    """All real assembly modes (k, 3), 0 <= k <= 6, for active angles theta (3,).

    method 'polynomial' (numpy.roots of the eliminated polynomial) or 'scan' (sign changes on a
    phi grid, brentq).  Poses are polished by Newton, kept if max |F_i| < tol l2^2, de-duplicated,
    phi wrapped to [-pi, pi), sorted by phi.
    """
    theta = np.asarray(theta, dtype=float)
    if method == "polynomial":
        phis = _phi_roots_polynomial(params, theta)
    elif method == "scan":
        phis = _phi_roots_scan(params, theta)
    else:
        raise ValueError(f"assembly_modes: method must be 'polynomial' or 'scan', got {method!r}")
    found: list[np.ndarray] = []
    for phi in phis:
        D, num, _ = _elimination_terms(params, theta, np.array([phi]))
        if abs(D[0]) < 1e-300:
            continue
        seed = np.array([num[0, 0] / D[0], num[0, 1] / D[0], phi])
        x, ok, _ = newton_polish(params, theta, seed, max_step=0.02)
        if not ok:
            continue
        F = loop_closure_residual(params, x, theta)
        if np.max(np.abs(F)) > tol * params.l2**2:
            continue
        x[2] = float(wrap_angle(x[2]))
        duplicate = any(
            np.linalg.norm(x[:2] - y[:2]) < 1e-7 and abs(wrap_angle(x[2] - y[2])) < 1e-7
            for y in found
        )
        if not duplicate:
            found.append(x)
    out = np.array(found).reshape(-1, 3)
    return out[np.argsort(out[:, 2])]

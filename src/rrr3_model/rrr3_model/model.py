"""``Rrr3Model``: the robot model as one object (kinematics, direct kinematics, dynamics, energy).

Every number comes from the compiled kernels of ``closed_form`` (the one source of the formulas),
through ``kinematics`` / ``direct_kinematics`` or directly: the dynamics (``dynamics_terms``,
``control_terms``, ``state_derivative``, ``energy_terms``), the direct kinematics' Newton
(``direct_kinematics_fast``: the kernel without the numpy wrapper's overhead) and ``control_terms``
(J, J_dot, M, c, g and the margins in one call, the controller's per-step call).
Shapes: pose, pose_dot, pose_ddot (3,) = (x, y, phi) [m, rad] and rates; theta and torques (3,).
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from . import closed_form as cf
from . import direct_kinematics as dkin
from . import kinematics as kin
from .errors import SingularityError, UnreachablePoseError
from .params import RobotParams, load_robot_params

__all__ = ["Rrr3Model", "ControlTerms", "JOINT_SPACE_MIN_MARGIN", "control_terms_error"]

#: default smallest singularity margin (either type, ``closed_form.margin_terms``) at which
#: ``joint_space_dynamics`` still answers: near a type-2 singularity M = J^-T Mx J^-1 grows like
#: 1/margin^2 (||M|| ~ 3e5 kg m^2 at margin 5e-4, 1.2 at the home pose), near a type-1 one Mx grows
#: like 1/margin^2 and the product loses that many digits.  Same value as the plant's
#: ``singularity_stop_margin`` (rrr3_sim plant.yaml), so every state the plant produces passes.
JOINT_SPACE_MIN_MARGIN = 1e-3

# the fast direct kinematics takes its defaults from the numpy reference (one source of truth)
_DK_DEFAULTS = {
    k: v.default
    for k, v in inspect.signature(dkin.direct_kinematics).parameters.items()
    if v.default is not inspect.Parameter.empty
}
_DK_MAX_STEP = inspect.signature(dkin.newton_polish).parameters["max_step"].default


def control_terms_error(status: int, pose: np.ndarray, rate: np.ndarray) -> Exception:
    """The exception a failed ``closed_form.control_terms`` means (status not OK) at pose (3,)
    with the rate (3,) it was given: UnreachablePoseError, SingularityError (type 1, or J not
    invertible) or ValueError (non-finite input)."""
    return cf.status_error(
        status,
        pose,
        singular="is singular (type 1, or J not invertible)",
        bad_input=f"control_terms: pose and rate must be finite, got "
        f"{np.asarray(pose).tolist()}, {np.asarray(rate).tolist()}",
    )


class ControlTerms(NamedTuple):
    """What a computed-torque law needs at one pose (``Rrr3Model.control_terms``).

    velocity (3,) x' [m/s, m/s, rad/s]; jacobian (3, 3) J (Eq. 1, J x' = theta');
    jacobian_dot (3, 3) J_dot along x' (Eq. 7); jacobian_dot_velocity (3,) J_dot x' [rad/s^2];
    mass (3, 3) M [kg m^2]; velocity_torque (3,) c = C theta' [N m]; gravity_torque (3,) G [N m]
    (A.24-A.26); margins (2,) normalised singularity margins [type 1, type 2].
    """

    velocity: np.ndarray
    jacobian: np.ndarray
    jacobian_dot: np.ndarray
    jacobian_dot_velocity: np.ndarray
    mass: np.ndarray
    velocity_torque: np.ndarray
    gravity_torque: np.ndarray
    margins: np.ndarray


class Rrr3Model:
    """The 3-RRR model for one ``RobotParams`` (default: the packaged ``robot.yaml``)."""

    def __init__(self, params: RobotParams | None = None):
        self.params = load_robot_params() if params is None else params
        self.packed = cf.pack_params(self.params)
        self._J = np.empty((3, 3))
        self._Mx = np.empty((3, 3))
        self._jdxd = np.empty(3)
        self._cx = np.empty(3)
        self._gx = np.empty(3)
        self._th = np.empty(3)
        self._thd = np.empty(3)
        self._dk_info = np.empty(cf.DK_INFO_SIZE)

    # ---- kinematics ---------------------------------------------------------------------------
    def inverse_kinematics(self, pose: ArrayLike) -> np.ndarray:
        """theta (3,) [rad] for pose (3,) in the configured working modes (A.1-A.10)."""
        return kin.inverse_kinematics(self.params, pose)

    def direct_kinematics(self, theta: ArrayLike, seed: ArrayLike, **kwargs: Any) -> np.ndarray:
        """pose (3,) for theta (3,) by Newton from seed (3,); see ``direct_kinematics``."""
        return dkin.direct_kinematics(self.params, theta, seed, **kwargs)

    def direct_kinematics_fast(
        self,
        theta: ArrayLike,
        seed: ArrayLike,
        max_jump: float = _DK_DEFAULTS["max_jump"],
        check_mode: bool = _DK_DEFAULTS["check_mode"],
        tol: float = _DK_DEFAULTS["tol"],
        max_iter: int = _DK_DEFAULTS["max_iter"],
    ) -> np.ndarray:
        """``direct_kinematics`` on this model's packed parameters (the controller's call: no
        parameter lookup). Same kernel, arguments, result and exceptions:
        ``DirectKinematicsError`` (bad input or no convergence), ``AssemblyModeJumpError`` (det A
        changed sign, or the pose moved farther than max_jump [m] from seed (3,)).  theta (3,)
        [rad]; returns pose (3,).
        """
        return dkin.direct_kinematics_packed(self.packed, theta, seed, max_jump, check_mode, tol,
                                             max_iter, _DK_MAX_STEP, self._dk_info)

    def direct_kinematics_settings(self) -> tuple[float, int, float, float, bool]:
        """The default (tol, max_iter, max_step, max_jump, check_mode) of
        ``direct_kinematics_fast``, in the argument order of closed_form.direct_kinematics_newton
        (the compiled closed loop calls that kernel with them)."""
        d = _DK_DEFAULTS
        return (float(d["tol"]), int(d["max_iter"]), float(_DK_MAX_STEP), float(d["max_jump"]),
                bool(d["check_mode"]))

    def assembly_modes(self, theta: ArrayLike, method: str = "polynomial") -> np.ndarray:
        """All real assembly modes (k, 3), k <= 6, for theta (3,)."""
        return dkin.assembly_modes(self.params, theta, method=method)

    def jacobian(self, pose: ArrayLike) -> np.ndarray:
        """J (3, 3), J x' = theta' (Eq. 1)."""
        return kin.jacobian(self.params, pose)

    def jacobian_dot(self, pose: ArrayLike, pose_dot: ArrayLike) -> np.ndarray:
        """J_dot (3, 3) along pose_dot (Eq. 7: theta'' = J x'' + J_dot x')."""
        return kin.jacobian_dot(self.params, pose, pose_dot)

    def joint_angles(self, pose: ArrayLike) -> np.ndarray:
        """All nine joint angles (9,): active (absolute), passive and platform (relative)."""
        return kin.joint_angles(self.params, pose)

    def singularity_margins(self, pose: ArrayLike) -> np.ndarray:
        """(2,) normalised margins [type 1 (J), type 2 (A)] in [0, 1]."""
        return kin.singularity_margins(self.params, pose)

    def control_terms(self, pose: ArrayLike, pose_dot: ArrayLike | None = None, *,
                      theta_dot: ArrayLike | None = None) -> ControlTerms:
        """``ControlTerms`` at pose (3,) in one compiled call (closed_form.control_terms).

        Give exactly one rate: pose_dot (3,) x', or theta_dot (3,) the measured joint rates, from
        which x' = J^-1 theta' (Eq. 1).  Equal (to rounding) to jacobian, jacobian_dot,
        joint_space_dynamics and singularity_margins; unlike joint_space_dynamics it applies no
        margin threshold (the margins are returned for the caller to check).  Raises
        UnreachablePoseError,
        SingularityError (type 1, or J not invertible) or ValueError (bad input).
        """
        if (pose_dot is None) == (theta_dot is None):
            raise ValueError("control_terms: give exactly one of pose_dot and theta_dot")
        joint = theta_dot is not None
        pose = np.ascontiguousarray(pose, dtype=float)
        rate = np.ascontiguousarray(theta_dot if joint else pose_dot, dtype=float)
        if pose.shape != (3,) or rate.shape != (3,):
            raise ValueError(
                f"control_terms: pose and rate must have shape (3,), got {pose.shape}, {rate.shape}"
            )
        out = ControlTerms(
            np.empty(3),
            np.empty((3, 3)),
            np.empty((3, 3)),
            np.empty(3),
            np.empty((3, 3)),
            np.empty(3),
            np.empty(3),
            np.empty(cf.N_MARGINS),
        )
        status = cf.control_terms(pose, rate, joint, self.packed, *out)
        if status == cf.OK:
            return out
        raise control_terms_error(status, pose, rate)

    # ---- dynamics -----------------------------------------------------------------------------
    @staticmethod
    def _state(pose: ArrayLike, pose_dot: ArrayLike) -> np.ndarray:
        return np.concatenate([np.asarray(pose, float), np.asarray(pose_dot, float)])

    def cartesian_dynamics(self, pose: ArrayLike,
                           pose_dot: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Mx (3,3), cx (3,), gx (3,)): Mx x'' + cx + gx = J^T tau (Cartesian NOC form)."""
        s = self._state(pose, pose_dot)
        status = cf.dynamics_terms(
            s, self.packed, self._J, self._jdxd, self._Mx, self._cx, self._gx, self._th, self._thd
        )
        if status != cf.OK:
            raise cf.status_error(status, s[:3], singular="is a type-1 singularity (J not defined)")
        return self._Mx.copy(), self._cx.copy(), self._gx.copy()

    def joint_space_dynamics(
        self, pose: Sequence[float] | np.ndarray, pose_dot: ArrayLike,
        min_margin: float = JOINT_SPACE_MIN_MARGIN
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M (3,3) [kg m^2], c = C theta' (3,) [N m], g = G (3,) [N m]) (A.24-A.26, Eq. 16).

        M theta'' + c + g = tau, with M = J^-T Mx J^-1, c = J^-T (cx - Mx J^-1 J_dot x'),
        g = J^-T gx (``control_terms``).  Raises SingularityError when either singularity margin
        at pose is below min_margin (dimensionless, default ``JOINT_SPACE_MIN_MARGIN``; 0 = only
        exactly singular poses) or J cannot be inverted, UnreachablePoseError when a leg cannot be
        assembled.
        """
        terms = self.control_terms(pose, pose_dot)
        margins = terms.margins
        if np.min(margins) < min_margin:
            raise SingularityError(
                f"pose {list(pose)} is too close to a singularity for the joint-space dynamics: "
                f"margins type 1 = {margins[0]:.3e}, type 2 = {margins[1]:.3e} < min_margin = "
                f"{min_margin:.3e} (M = J^-T Mx J^-1 would be ill-conditioned)"
            )
        return terms.mass, terms.velocity_torque, terms.gravity_torque

    def forward_dynamics(self, pose: ArrayLike, pose_dot: ArrayLike,
                         tau: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(theta_ddot (3,) [rad/s^2], pose_ddot (3,)) for total joint torque tau (3,) [N m]:
        x'' = Mx^-1 (J^T tau - cx - gx), theta'' = J x'' + J_dot x' (the plant's
        ``closed_form.state_derivative``)."""
        s = self._state(pose, pose_dot)
        ds, thetadd = np.empty(6), np.empty(3)
        status = cf.state_derivative(s, np.ascontiguousarray(tau, dtype=float), self.packed, ds,
                                     thetadd)
        if status != cf.OK:
            raise cf.status_error(status, s[:3], singular="is singular (J or Mx not invertible)")
        return thetadd, ds[3:].copy()

    def kinetic_energy(self, pose: ArrayLike, pose_dot: ArrayLike) -> float:
        """Kinetic energy 1/2 x'^T Mx x' [J] (``closed_form.energy_terms``)."""
        s = self._state(pose, pose_dot)
        out = np.empty(2)
        status = cf.energy_terms(s, self.packed, out)
        if status != cf.OK:
            raise cf.status_error(status, s[:3], singular="is a type-1 singularity (J not defined)")
        return float(out[0])

    def potential_energy(self, pose: ArrayLike) -> float:
        """Potential energy -sum_k m_k g . r_k [J] (zero for a horizontal plane) at pose (3,).

        From the body positions only (closed_form.potential_energy_terms), so it is defined at
        type-1 singular poses too; raises UnreachablePoseError (also for a non-finite pose).
        """
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise UnreachablePoseError(f"pose must be 3 finite numbers (x, y, phi), got {pose!r}")
        status, pe = cf.potential_energy_terms(pose[0], pose[1], pose[2], self.packed)
        if status != cf.OK:
            raise cf.status_error(status, pose)
        return float(pe)

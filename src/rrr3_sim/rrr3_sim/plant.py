"""The simulated 3-RRR: state (pose, pose_dot), torque saturation, disturbance, fixed-step ODE.

The plant integrates the platform state s = (x, y, phi, x', y', phi') (6,), a minimal set of
coordinates for the fixed working modes, so no direct kinematics and no constraint drift occur
inside the integrator; the active joint angles follow by inverse kinematics.  Equation of motion
(Cartesian NOC form): Mx(x) x'' + cx(x, x') + gx(x) = J^T (tau_sat + d(t)).

``plant_rhs(t, s, tau, p, disturbance)`` is the pure right-hand side (python-control style);
``Plant`` wraps it for stepping at the control rate.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from rrr3_model import closed_form as cf
from rrr3_model.jit import njit
from rrr3_model.params import RobotParams, load_robot_params
from rrr3_model.schema import Schema, check_fields, file_values, load_schema
from rrr3_model.yaml_files import read_yaml

from .disturbance import Disturbance, NoDisturbance, disturbance_from_config
from .errors import PlantConfigError, PlantStateError, SimError, TorqueCommandError
from .integrators import INTEGRATORS, rk4_step_ws, rk4_work

__all__ = [
    "PlantConfig",
    "load_plant_config",
    "plant_schema",
    "Plant",
    "PlantState",
    "StepResult",
    "Sensors",
    "plant_rhs",
    "plant_step",
    "plant_advance",
    "plant_step_ws",
    "margins_below",
    "sensor_terms",
    "plant_step_sensed",
    "warm_up",
]


_SCHEMA: list = []


def plant_schema() -> Schema:
    """The schema of PlantConfig (config/plant.yaml), read once."""
    if not _SCHEMA:
        _SCHEMA.append(load_schema("rrr3_sim", "plant"))
    return _SCHEMA[0]


@dataclass(frozen=True)
class PlantConfig:
    """Plant settings: no defaults here, build it with ``load_plant_config``
    (``config/plant.yaml``).

    dt [s] control period; substeps per period; integrator name; torque_limit (3,) [N m];
    initial_pose (3,) or () for the robot's home pose (robot.yaml; the plant knows no path: the
    closed loop, the cell and the launch file pass the path's start); initial_velocity (3,);
    disturbance mapping; singularity_stop_margin (dimensionless, in [0, 1)): the plant refuses a
    state whose smaller singularity margin (``closed_form.margin_terms``) is below it (0: only
    exactly singular states).
    """

    dt: float
    substeps: int
    integrator: str
    torque_limit: tuple[float, float, float]
    initial_pose: tuple[float, ...]
    initial_velocity: tuple[float, float, float]
    disturbance: Mapping[str, Any]
    singularity_stop_margin: float

    def __post_init__(self) -> None:
        try:
            for name in ("torque_limit", "initial_velocity"):
                object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
            object.__setattr__(
                self, "initial_pose", tuple(float(v) for v in (self.initial_pose or ()))
            )
        except (TypeError, ValueError) as exc:
            raise PlantConfigError(
                f"torque_limit, initial_pose and initial_velocity must be lists of numbers: {exc}"
            ) from exc
        # types, sizes, finiteness, bounds and choices: the schema (config/plant.yaml)
        check_fields(self, plant_schema(), PlantConfigError)
        if len(self.initial_pose) not in (0, 3):
            raise PlantConfigError(
                f"initial_pose must be [] or 3 numbers, got {self.initial_pose!r}"
            )
        disturbance_from_config(self.disturbance)  # validate early
        object.__setattr__(self, "singularity_stop_margin", float(self.singularity_stop_margin))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        for k, v in d.items():
            if isinstance(v, tuple):
                d[k] = list(v)
        return d


def load_plant_config(path: str | Path | None = None, **overrides: Any) -> PlantConfig:
    """Load ``PlantConfig`` from YAML (default: packaged ``config/plant.yaml``) plus overrides."""
    if path is None:
        data = dict(plant_schema().defaults)
        data["disturbance"] = dict(data["disturbance"])
    else:
        try:
            data = file_values(read_yaml(path) or {})
        except OSError as exc:
            raise PlantConfigError(f"cannot read plant config {path}: {exc}") from exc
    data.update(overrides)
    names = {f.name for f in dataclasses.fields(PlantConfig)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise PlantConfigError(f"unknown plant parameter(s) {unknown} in {path} or overrides")
    return PlantConfig(**data)


def plant_rhs(t: float, s: Any, tau: Any, p: np.ndarray,
              disturbance: Disturbance | None = None) -> np.ndarray:
    """Pure ODE right-hand side: s' (6,) for state s (6,), joint torque tau (3,) at time t.

    p: ``closed_form.pack_params(robot)``; disturbance d(t) added to tau.  Raises PlantStateError.
    """
    u = np.asarray(tau, dtype=float) + (0.0 if disturbance is None else disturbance(t))
    ds = np.empty(6)
    thdd = np.empty(3)
    status = cf.state_derivative(np.asarray(s, dtype=float), u, p, ds, thdd)
    if status != cf.OK:
        cause = cf.status_error(status, s[:3])
        raise PlantStateError(
            f"model undefined at state {np.asarray(s).tolist()} ({cause})"
        ) from cause
    return ds


@njit
def plant_advance(s: np.ndarray, tau_cmd: np.ndarray, limit: np.ndarray, dist: np.ndarray, h: float,
                  nsub: int, p: np.ndarray, s_out: np.ndarray, sdot: np.ndarray, thdd: np.ndarray,
                  tau: np.ndarray, sat: np.ndarray, rw: tuple) -> int:
    """``plant_step`` without the stop check: saturation into tau, sat and the RK4 step (rw the
    integrator's scratch, ``integrators.rk4_work``); returns the integration status."""
    for j in range(3):
        sat[j] = abs(tau_cmd[j]) > limit[j]
        tau[j] = min(max(tau_cmd[j], -limit[j]), limit[j])
    return rk4_step_ws(s, tau, dist, h, nsub, p, s_out, sdot, thdd, rw)


@njit
def plant_step(s: np.ndarray, tau_cmd: np.ndarray, limit: np.ndarray, dist: np.ndarray, h: float,
               nsub: int, p: np.ndarray, s_out: np.ndarray, sdot: np.ndarray, thdd: np.ndarray,
               tau: np.ndarray, sat: np.ndarray, stop_margin: float) -> tuple[int, bool]:
    """``plant_step_ws`` with the integrator's scratch made in the call (Plant.step: a tuple of
    arrays is costlier to pass from Python than to allocate here)."""
    return plant_step_ws(s, tau_cmd, limit, dist, h, nsub, p, s_out, sdot, thdd, tau, sat,
                         stop_margin, rk4_work())


@njit
def plant_step_ws(s: np.ndarray, tau_cmd: np.ndarray, limit: np.ndarray, dist: np.ndarray, h: float,
                  nsub: int, p: np.ndarray, s_out: np.ndarray, sdot: np.ndarray, thdd: np.ndarray,
                  tau: np.ndarray, sat: np.ndarray, stop_margin: float,
                  rw: tuple) -> tuple[int, bool]:
    """One control period of the plant (the kernel of ``Plant.step``, also the compiled closed
    loop's): saturation of tau_cmd (3,) [N m] to +-limit (3,) into tau (3,) with the flags sat
    (3,) bool, RK4 over nsub sub-steps of h [s] from s (6,) with the stage
    disturbances dist (nsub, 3, 3) (``rk4_step``: writes s_out, sdot, thdd; rw its scratch,
    ``integrators.rk4_work``), then the stop check's sufficient test at the end state: both
    singularity margins certainly >= stop_margin (``closed_form.margins_above``).

    Returns (integration status of ``closed_form``, OK = 0; margins certainly above). When the
    second is False the caller decides with the exact margins (``closed_form.margin_terms``).
    Clipping, comparisons and the margins' sufficient test are all that is added to the compiled
    RK4 step, so ``Plant.step`` gives the same numbers as before it used this kernel.
    """
    status = plant_advance(s, tau_cmd, limit, dist, h, nsub, p, s_out, sdot, thdd, tau, sat,
                              rw)
    if status != cf.OK:
        return status, False
    return status, cf.margins_above(s_out[0], s_out[1], s_out[2], p, stop_margin)


@njit
def margins_below(s: np.ndarray, p: np.ndarray, stop_margin: float, margins: np.ndarray) -> bool:
    """The stop check's exact decision at state s (6,): True when a leg cannot be assembled or
    the smaller singularity margin (``closed_form.margin_terms``, written into margins (2,)) is
    below stop_margin (Plant.step and the compiled closed loop, when ``plant_step``'s sufficient
    test cannot decide)."""
    status = cf.margin_terms(s[0], s[1], s[2], p, margins)
    return status != cf.OK or min(margins[0], margins[1]) < stop_margin


@njit
def sensor_terms(s: np.ndarray, p: np.ndarray, q9: np.ndarray, thetad: np.ndarray,
                 with_margins: bool, margins: np.ndarray) -> int:
    """``Plant.sensors``' kinematics in one compiled call: the joint angles q9 (9,) and rates
    thetad (3,) at state s (6,) (``closed_form.joint_angle_terms``; returns its status) and, if
    with_margins, the singularity margins (2,) of the pose (``closed_form.margin_terms``)."""
    status = cf.joint_angle_terms(s, p, q9, thetad)
    if status == cf.OK and with_margins:
        cf.margin_terms(s[0], s[1], s[2], p, margins)
    return status


#: The Plant's float buffer (``Plant._buf``): first what ``Plant.sensors`` reports, in the order
#: Sensors takes it (one copy of [0, _PB_SENSORS) per sample), then the step's own arrays: theta
#: (3), joint angles (9), theta' (3), theta'' (3), applied torque (3), state s (6), s' (6), the
#: disturbance at t (3), the singularity margins (2); the end state of a step (6), the applied
#: torque of a step (3).
_PB_POS, _PB_Q9, _PB_THD, _PB_THDD, _PB_TAU, _PB_S, _PB_SDOT, _PB_DIST, _PB_MARGINS = (
    0, 3, 12, 15, 18, 21, 27, 33, 36)
_PB_SENSORS = 38
_PB_SOUT, _PB_TAU_NEW = 38, 44
_PB_SIZE = 47
#: plant_step_sensed's stop codes
_GO, _NOT_FINITE, _STOPPED = 0, 1, 2


@njit
def plant_step_sensed(tau_cmd: np.ndarray, dist: np.ndarray, buf: np.ndarray, sat: np.ndarray,
                      p: np.ndarray, limit: np.ndarray, h: float, nsub: int,
                      stop_margin: float) -> tuple[int, int, int, bool]:
    """``Plant.step`` and the kinematics of the next ``Plant.sensors`` in one compiled call, on the
    plant's buffer buf (layout above; sat (3,) bool the saturation flags).

    A tau_cmd (3,) with an entry not finite: (OK, _NOT_FINITE, OK, False), nothing changed. Else
    ``plant_step_ws`` from the state; a failed integration: (its status, _GO, OK, False), the
    state kept; the stop check (the exact margins when the sufficient test cannot decide,
    ``margins_below``): (OK, _STOPPED, OK, False), the state kept, buf's margins those of the
    refused state. Else the end state becomes the state (s, s', theta'', the applied torque, the
    disturbance at the end: dist[-1, 2]) and the sensors' kinematics at it are computed: the
    joint angles and rates (``closed_form.joint_angle_terms``, its status third) and, when the
    stop check did not compute them, the margins (``closed_form.margin_terms``). Returns
    (integration status, stop code, joint_angle_terms' status, any joint saturated)."""
    for j in range(3):
        if not math.isfinite(tau_cmd[j]):
            return cf.OK, _NOT_FINITE, cf.OK, False
    s = buf[_PB_S:_PB_S + 6]
    s_out = buf[_PB_SOUT:_PB_SOUT + 6]
    tau_new = buf[_PB_TAU_NEW:_PB_TAU_NEW + 3]
    margins = buf[_PB_MARGINS:_PB_MARGINS + 2]
    status, above = plant_step_ws(s, tau_cmd, limit, dist, h, nsub, p, s_out,
                                  buf[_PB_SDOT:_PB_SDOT + 6], buf[_PB_THDD:_PB_THDD + 3],
                                  tau_new, sat, stop_margin, rk4_work())
    if status != cf.OK:
        return status, _GO, cf.OK, False
    if not above and margins_below(s_out, p, stop_margin, margins):
        return status, _STOPPED, cf.OK, False
    for j in range(6):
        s[j] = s_out[j]
    for j in range(3):
        buf[_PB_TAU + j] = tau_new[j]
        buf[_PB_DIST + j] = dist[nsub - 1, 2, j]
    q9 = buf[_PB_Q9:_PB_Q9 + 9]
    sensed = cf.joint_angle_terms(s, p, q9, buf[_PB_THD:_PB_THD + 3])
    if sensed == cf.OK:
        for j in range(3):
            buf[_PB_POS + j] = q9[j]
        if above:
            cf.margin_terms(s[0], s[1], s[2], p, margins)
    return status, _GO, sensed, bool(sat[0] or sat[1] or sat[2])


@dataclass(frozen=True)
class PlantState:
    """t [s]; pose (3,) [m, m, rad]; pose_dot (3,)."""

    t: float
    pose: np.ndarray
    pose_dot: np.ndarray


_F64 = np.dtype(np.float64)


class StepResult(NamedTuple):
    """Outcome of one control period: step index k (t_k = k dt), time t [s] at its end,
    applied (saturated) torque (3,) [N m], saturated flag per joint (3,) and any, disturbance at
    t."""

    step: int
    t: float
    applied_torque: np.ndarray
    saturated_joints: np.ndarray
    saturated: bool
    disturbance: np.ndarray


class Sensors(NamedTuple):
    """What the simulator publishes at time t (end of the last step) (immutable; a NamedTuple,
    built every step: a quarter of a frozen dataclass's construction time).

    joint_position, joint_velocity, joint_acceleration (3,) of the active joints [rad, rad/s,
    rad/s^2] (acceleration = value at t with the torque held over the last step), joint_effort
    (3,) applied torque of the last step [N m]; joint_angles (9,) (see rrr3_model.kinematics);
    pose, pose_dot, pose_ddot (3,) ground truth; disturbance (3,) [N m] at t; step index;
    singularity_margins (2,) [-] normalised type 1 / type 2 margins of the pose (closed_form
    margin_terms of the current state).
    """

    step: int
    t: float
    joint_position: np.ndarray
    joint_velocity: np.ndarray
    joint_acceleration: np.ndarray
    joint_effort: np.ndarray
    joint_angles: np.ndarray
    pose: np.ndarray
    pose_dot: np.ndarray
    pose_ddot: np.ndarray
    disturbance: np.ndarray
    singularity_margins: np.ndarray


class Plant:
    """Fixed-step simulation of the 3-RRR at the control rate.

    Parameters: config (PlantConfig, default packaged plant.yaml), robot (RobotParams, default
    packaged robot.yaml), disturbance (Disturbance or config mapping; default from config),
    sensor_model (rrr3_sim.sensor_models.SensorModel or None = exact sensors): applied to the
    joint position, velocity, acceleration and effort that ``sensors()`` reports.
    """

    def __init__(
        self,
        config: PlantConfig | None = None,
        robot: RobotParams | None = None,
        disturbance: Any = None,
        sensor_model: Any = None,
    ) -> None:
        self.sensor_model = sensor_model
        self.config = load_plant_config() if config is None else config
        self.robot = load_robot_params() if robot is None else robot
        self.disturbance = disturbance_from_config(
            self.config.disturbance if disturbance is None else disturbance
        )
        self._p = cf.pack_params(self.robot)
        self._stepper = INTEGRATORS[self.config.integrator]
        self._limit = np.asarray(self.config.torque_limit)
        self._dt = self.config.dt
        self._stop_margin = self.config.singularity_stop_margin
        n = self.config.substeps
        self._h = self.config.dt / n
        self._stage_offsets = (np.arange(n)[:, None] + np.array([0.0, 0.5, 1.0])[None, :]) * self._h
        # the state and what the sensors report, in one buffer (plant_step_sensed's layout)
        b = self._buf = np.zeros(_PB_SIZE)
        self._s = b[_PB_S:_PB_S + 6]
        self._sdot = b[_PB_SDOT:_PB_SDOT + 6]
        self._thdd = b[_PB_THDD:_PB_THDD + 3]
        self._tau = b[_PB_TAU:_PB_TAU + 3]
        self._dist = b[_PB_DIST:_PB_DIST + 3]
        self._q9 = b[_PB_Q9:_PB_Q9 + 9]
        self._thd = b[_PB_THD:_PB_THD + 3]
        self._s_out = b[_PB_SOUT:_PB_SOUT + 6]
        self._margins = b[_PB_MARGINS:_PB_MARGINS + cf.N_MARGINS]
        self._sat = np.zeros(3, dtype=np.bool_)
        self._margins_step = -1  # the step whose state _margins holds (-1: none)
        self._sensed_step = -1  # the step whose state the joint angles and rates are of
        self._sensed_status = cf.OK  # joint_angle_terms' status there
        self._no_disturbance = type(self.disturbance) is NoDisturbance
        # never written (plant_step does not write dist; step() keeps a view of it as _dist); not
        # flagged read-only: numba would compile every kernel it reaches once more for that type
        self._zero_dist = np.zeros((n, 3, 3))
        self.saturated_steps = 0
        pose = self.config.initial_pose or tuple(self.robot.home_pose)
        self.reset(pose, self.config.initial_velocity)

    # ---- state --------------------------------------------------------------------------------
    def reset(self, pose: Any, pose_dot: Any = None, t: float = 0.0) -> None:
        """Set the state: pose (3,), pose_dot (3,) (default zeros = rest), time t [s]; step = 0."""
        pose = np.asarray(pose, dtype=float)
        pose_dot = np.zeros(3) if pose_dot is None else np.asarray(pose_dot, dtype=float)
        if pose.shape != (3,) or pose_dot.shape != (3,):
            raise PlantConfigError(
                f"reset needs pose (3,) and pose_dot (3,), got {pose!r}, {pose_dot!r}"
            )
        s = np.concatenate([pose, pose_dot])
        thdd = np.empty(3)
        sdot = np.empty(6)
        d = self.disturbance(t)
        status = cf.state_derivative(s, d, self._p, sdot, thdd)
        if status != cf.OK:
            cause = cf.status_error(status, pose)
            raise PlantStateError(
                f"cannot start at pose {pose.tolist()}: the model is undefined "
                f"there (status {status}: {cause})"
            ) from cause
        self._check_margins(s, f"cannot start at t = {float(t):.6f} s")
        self._s[:] = s
        self._t0 = float(t)
        self._k = 0
        self._margins_step = 0  # _check_margins computed them at s
        self._sensed_step = -1
        self._tau[:] = 0.0
        self._sdot[:] = sdot
        self._thdd[:] = thdd
        self._dist[:] = d
        self.saturated_steps = 0
        if self.sensor_model is not None:
            self.sensor_model.reset()

    @property
    def t(self) -> float:
        return self._t0 + self._k * self._dt

    @property
    def step_index(self) -> int:
        return self._k

    @property
    def state(self) -> PlantState:
        return PlantState(self.t, self._s[:3].copy(), self._s[3:].copy())

    # ---- stepping -----------------------------------------------------------------------------
    def step(self, tau_cmd: Any) -> StepResult:
        """Advance one control period dt with tau_cmd (3,) [N m] held (after saturation)."""
        if (type(tau_cmd) is np.ndarray and tau_cmd.dtype == _F64
                and tau_cmd.flags.c_contiguous):  # the usual case, as it is
            tau = tau_cmd
        else:  # contiguous too: the kernel is compiled for one array layout
            try:
                tau = np.ascontiguousarray(tau_cmd, dtype=float)
            except (TypeError, ValueError) as exc:
                raise TorqueCommandError(
                    f"torque command must be 3 finite numbers, got {tau_cmd!r}"
                ) from exc
        if tau.shape != (3,):
            raise TorqueCommandError(f"torque command must be 3 finite numbers, got {tau_cmd!r}")
        if self._no_disturbance:  # the same zeros, without sampling
            dist = self._zero_dist
        else:
            t0 = self._t0 + self._k * self._dt  # = self.t
            dist = self.disturbance.sample((t0 + self._stage_offsets).ravel()).reshape(-1, 3, 3)
        limit = self._stop_margin
        # the step and the next sample's kinematics: one compiled call on the plant's buffer
        status, stop, sensed, any_sat = plant_step_sensed(
            tau, dist, self._buf, self._sat, self._p, self._limit, self._h, self.config.substeps,
            limit)
        if stop == _NOT_FINITE:
            raise TorqueCommandError(f"torque command must be 3 finite numbers, got {tau_cmd!r}")
        if status != cf.OK:
            m = self._margins_now()
            cause = cf.status_error(status, self._s_out[:3])
            t0 = self.t
            raise PlantStateError(
                f"integration failed in the step from t = {t0:.6f} s: the platform reached a pose "
                f"where the model is undefined (status {status}: {cause}) (margins at the last "
                f"accepted state: type 1 = {m[0]:.3e}, type 2 = {m[1]:.3e}; "
                f"singularity_stop_margin = {limit:.3e})"
            ) from cause
        if stop == _STOPPED:  # the exact margins (of the refused state) decided
            self._margins_step = -1
            m, s = self._margins, self._s_out
            raise PlantStateError(
                f"stopped in the step from t = {self.t:.6f} s: the platform is too close to a "
                f"singularity at pose {s[:3].tolist()}: margins type 1 = {m[0]:.3e}, type 2 = "
                f"{m[1]:.3e}, below singularity_stop_margin = {limit:.3e}"
            )
        self._k += 1
        self._sensed_step, self._sensed_status = self._k, sensed
        if sensed == cf.OK:  # the margins: the stop check's, or computed with the joint angles
            self._margins_step = self._k
        self.saturated_steps += any_sat
        return StepResult(self._k, self.t, self._tau.copy(), self._sat.copy(), any_sat,
                          self._dist.copy())

    def _margins_now(self) -> np.ndarray:
        """The singularity margins (2,) of the current state (``closed_form.margin_terms``),
        computed once per step when asked for (the stop check decides without them when it
        can)."""
        if self._margins_step != self._k:
            s = self._s
            cf.margin_terms(s[0], s[1], s[2], self._p, self._margins)
            self._margins_step = self._k
        return self._margins

    def _check_margins(self, s: np.ndarray, what: str) -> None:
        """Raise PlantStateError if a singularity margin at state s (6,) is below the stop margin.

        Near a singularity the dynamics turn stiff (Mx grows like 1/margin^2 near type 1, the
        joint rates like 1/margin near both types), so fixed-step RK4 would return garbage long
        before a state is exactly singular; the state is left at the last accepted step.
        """
        m = self._margins
        self._margins_step = -1  # m is about to hold the margins of s, not of the state
        limit = self._stop_margin
        if margins_below(s, self._p, limit, m):
            raise PlantStateError(
                f"{what}: the platform is too close to a singularity at pose {s[:3].tolist()}: "
                f"margins type 1 = {m[0]:.3e}, type 2 = {m[1]:.3e}, below "
                f"singularity_stop_margin = {limit:.3e}"
            )

    def sensors(self) -> Sensors:
        """Measurements and ground truth at the current time (see ``Sensors``; fresh arrays). The
        kinematics were computed by the step that reached this state (``plant_step_sensed``), or
        here after a reset."""
        if self._sensed_step != self._k:
            need = self._margins_step != self._k
            self._sensed_status = sensor_terms(self._s, self._p, self._q9, self._thd, need,
                                               self._margins)
            self._sensed_step = self._k
            if self._sensed_status == cf.OK:
                self._buf[_PB_POS:_PB_POS + 3] = self._q9[:3]
                self._margins_step = self._k
        if self._sensed_status != cf.OK:
            raise PlantStateError(f"joint angles undefined at {self._s[:3].tolist()}")
        c = self._buf[:_PB_SENSORS].copy()  # every array of the sample: views of one copy
        pos, thd, thdd, tau = (c[_PB_POS:_PB_POS + 3], c[_PB_THD:_PB_THD + 3],
                               c[_PB_THDD:_PB_THDD + 3], c[_PB_TAU:_PB_TAU + 3])
        if self.sensor_model is not None:
            pos, thd, thdd, tau = self.sensor_model.measure(self._k, pos, thd, thdd, tau)
        return Sensors(self._k, self._t0 + self._k * self._dt, pos, thd, thdd, tau,
                       c[_PB_Q9:_PB_Q9 + 9], c[_PB_S:_PB_S + 3], c[_PB_S + 3:_PB_S + 6],
                       c[_PB_SDOT + 3:_PB_SDOT + 6], c[_PB_DIST:_PB_DIST + 3],
                       c[_PB_MARGINS:_PB_MARGINS + cf.N_MARGINS])


def warm_up(config: PlantConfig, robot: RobotParams) -> None:
    """Step a throwaway plant of the same configuration (plain and saturated torque) so that the
    compiled kernels (numba: loaded from its cache at the first call, tens to hundreds of ms, or
    compiled after a build, seconds to a minute) are ready before a node says it is ready: a
    realtime run's first steps keep their period and a lockstep run's first step does not stall
    the samples. No other plant is touched. A failure here is left to the real first step."""
    try:
        p = Plant(config, robot)
        p.reset(config.initial_pose, config.initial_velocity)
        p.step(np.zeros(3))
        p.step(10.0 * np.asarray(config.torque_limit, dtype=float))
        p.sensors()
    except SimError:
        pass

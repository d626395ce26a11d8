"""The controller contract (after ros2_control): ``Controller.reset()`` and
``Controller.update(t, sample, ref) -> ControlOutput``, the mode registry and the configuration.

Modes (``CONTROLLERS``):

    rac        linear PD outer loop (Eq. 17), Eq. 7, computed torque through the controller's model
    flrac      fuzzy PD outer loop (two-level tuning), Eq. 7, computed torque
    flrac_afc  fuzzy PD, Eq. 7, AFC (Eq. 32) in series: tau = IN theta_ref'' + tau_d* (classic)
    rac_afc    linear PD, Eq. 7, AFC (ablation)
    flrac_aafc fuzzy PD, Eq. 7, AFC with IN estimated online (inertia_estimation)
    rac_aafc   linear PD, Eq. 7, AFC with IN estimated online (ablation)

The pose is estimated by direct kinematics from the joint sensors (seeded by the previous estimate),
never from the ground truth; x' = J^-1 theta'. The AFC estimator runs in every mode, so a run-time
``switch_mode`` finds warm states: the torque after a switch is exactly what the new law asks for
the
same inputs. The torque is always finite and within the controller's torque limit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import (
    Any,
    NamedTuple,
    Protocol,
    cast,
)

import numpy as np
import yaml

from rrr3_model import closed_form as cf
from rrr3_model.direct_kinematics import direct_kinematics_error
from rrr3_model.jit import njit
from rrr3_model.model import control_terms_error
from rrr3_model.schema import Schema, check_fields, file_values, load_schema
from rrr3_model.yaml_files import read_yaml

from . import rac
from .afc import (
    AfcParams,
    FirstOrderLowPass,
    afc_base_kernel,
    afc_command_kernel,
    afc_nominal_kernel,
    afc_update_kernel,
    clip_scalar,
)
from .errors import ControlConfigError, SamplePeriodError, UnknownModeError
from .fuzzy import FuzzyPDParams, RuleCoupledFuzzyPD, _min_max_pd, _product_sum_pd
from .inertia_estimation import InertiaEstimator, InertiaEstimatorParams
from .trajectory import Setpoint

__all__ = [
    "ModeSpec",
    "CONTROLLERS",
    "check_mode",
    "is_afc_mode",
    "ControllerConfig",
    "ActuatorSample",
    "ControlOutput",
    "Controller",
    "ControllerModel",
    "JointSample",
    "OuterLoop",
    "LinearPD",
    "OUTER_LOOPS",
    "load_controller_config",
    "controller_schema",
    "make_controller",
    "control_step",
    "StepParams",
    "StepState",
    "StepOutput",
    "step_mode",
    "step_work",
    "STEP_OK",
]


class ModeSpec(NamedTuple):
    """What a mode is made of: the outer loop ('pd' or 'fuzzy'), whether AFC closes the inner
    loop, and whether the AFC's IN is the online estimate (inertia_estimation) rather than the
    fixed afc_inertia."""

    outer: str
    afc: bool
    adaptive: bool = False


CONTROLLERS: dict[str, ModeSpec] = {
    "rac": ModeSpec("pd", False),
    "flrac": ModeSpec("fuzzy", False),
    "flrac_afc": ModeSpec("fuzzy", True),
    "rac_afc": ModeSpec("pd", True),
    "flrac_aafc": ModeSpec("fuzzy", True, True),
    "rac_aafc": ModeSpec("pd", True, True),
}


def check_mode(mode: str) -> ModeSpec:
    """The ModeSpec of ``mode``; UnknownModeError (the one wording, listing the valid modes)
    otherwise."""
    try:
        return CONTROLLERS[mode]
    except (KeyError, TypeError):
        raise UnknownModeError(
            f"unknown controller mode {mode!r}; valid modes: {', '.join(sorted(CONTROLLERS))}"
        ) from None


def is_afc_mode(mode: str) -> bool:
    """True when ``mode`` is a registered mode with the AFC loop (fixed or adaptive IN); False
    for any other string (a bag may name modes this registry does not know)."""
    spec = CONTROLLERS.get(mode) if isinstance(mode, str) else None
    return bool(spec is not None and spec.afc)


_SCHEMA: list = []


def controller_schema() -> Schema:
    """The schema of ControllerConfig (config/controller.yaml), read once."""
    if not _SCHEMA:
        _SCHEMA.append(load_schema("rrr3_control", "controller"))
    return _SCHEMA[0]


def _triple(name: str, value: Any) -> tuple[float, float, float]:
    v = np.asarray(value, dtype=float)
    if v.shape == ():
        v = np.full(3, float(v))
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ControlConfigError(
            f"controller: {name} must be a number or three finite numbers, got {value!r}"
        )
    return (float(v[0]), float(v[1]), float(v[2]))


@dataclass(frozen=True)
class ControllerConfig:
    """All controller parameters. No defaults here: the values (the paper's) live once, in the
    packaged config/controller.yaml; build it with ``load_controller_config`` (or ``replace``).

    Gains per axis (x, y, phi): kp [1/s^2], kd [1/s]; fuzzy_e_max [m, m, rad]; fuzzy_peaks_e/_de
    (S1, S2);
    afc_inertia [kg m^2]; afc_cutoff_hz [Hz]; afc_torque_band [N m]; torque_limit [N m];
    singularity_threshold [-]; aafc_*: the online IN estimator (inertia_estimation,
    controller.yaml);
    control_period [s] (the spacing the controller expects between sample stamps).
    """

    mode: str
    control_period: float
    kp: tuple[float, float, float]
    kd: tuple[float, float, float]
    fuzzy_e_max: tuple[float, float, float]
    fuzzy_peaks_e: tuple[float, float]
    fuzzy_peaks_de: tuple[float, float]
    fuzzy_inference: str
    afc_inertia: tuple[float, float, float]
    afc_combination: str
    afc_cutoff_hz: float
    afc_torque_band: float
    torque_limit: tuple[float, float, float]
    singularity_threshold: float
    aafc_estimator: str
    aafc_forgetting: float
    aafc_initial_covariance: float
    aafc_covariance_max: float
    aafc_gradient_gain: float
    aafc_excitation_min: float
    aafc_contraction_margin: float
    aafc_inertia_min: float
    aafc_inertia_max: float
    aafc_step_factor: float
    aafc_tracking_factor: float
    aafc_stair_samples: int
    aafc_backoff: float
    aafc_backoff_release: float
    aafc_start_stair_samples: int
    aafc_pool_forgetting: float
    aafc_pool_loud_factor: float
    aafc_start_step_factor: float
    aafc_schedule_steps: int
    aafc_schedule_inertia: float

    def __post_init__(self) -> None:
        check_mode(self.mode)
        for name in ("kp", "kd", "fuzzy_e_max", "afc_inertia", "torque_limit"):
            object.__setattr__(self, name, _triple(name, getattr(self, name)))
        try:
            for name in ("control_period", "afc_cutoff_hz", "singularity_threshold",
                         "aafc_forgetting", "aafc_initial_covariance", "aafc_covariance_max",
                         "aafc_gradient_gain", "aafc_excitation_min", "aafc_contraction_margin",
                         "aafc_inertia_min", "aafc_inertia_max", "aafc_step_factor",
                         "aafc_tracking_factor", "aafc_backoff", "aafc_backoff_release",
                         "aafc_pool_forgetting", "aafc_pool_loud_factor", "aafc_start_step_factor",
                         "aafc_schedule_inertia"):
                object.__setattr__(self, name, float(getattr(self, name)))
            for name in ("fuzzy_peaks_e", "fuzzy_peaks_de"):
                object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
        except (TypeError, ValueError) as exc:
            raise ControlConfigError(f"controller: a parameter is not a number: {exc}") from exc
        # types, sizes, finiteness, bounds and choices: the schema (config/controller.yaml)
        check_fields(self, controller_schema(), ControlConfigError, "controller: ")
        # validate the parts now, so that a bad file fails at load time with a clear message
        self.fuzzy_params()
        self.afc_params()
        self.inertia_estimator_params()

    def fuzzy_params(self) -> FuzzyPDParams:
        """The fuzzy PD's parameters (level 1 from kp, kd, fuzzy_e_max; level 2 from the peaks)."""
        return FuzzyPDParams(
            kp=self.kp,
            kd=self.kd,
            e_max=self.fuzzy_e_max,
            peaks_e=self.fuzzy_peaks_e,
            peaks_de=self.fuzzy_peaks_de,
            inference=self.fuzzy_inference,
        )

    def afc_params(self) -> AfcParams:
        """The AFC loop's parameters."""
        return AfcParams(
            inertia=self.afc_inertia, combination=self.afc_combination,
            cutoff_hz=self.afc_cutoff_hz, torque_limit=self.torque_limit,
            torque_band=self.afc_torque_band,
        )

    def inertia_estimator_params(self) -> InertiaEstimatorParams:
        """The online IN estimator's parameters (the *_aafc modes); it starts from afc_inertia."""
        return InertiaEstimatorParams(
            estimator=self.aafc_estimator, initial_inertia=self.afc_inertia,
            forgetting=self.aafc_forgetting, initial_covariance=self.aafc_initial_covariance,
            covariance_max=self.aafc_covariance_max, gradient_gain=self.aafc_gradient_gain,
            excitation_min=self.aafc_excitation_min,
            contraction_margin=self.aafc_contraction_margin,
            inertia_min=self.aafc_inertia_min, inertia_max=self.aafc_inertia_max,
            step_factor=self.aafc_step_factor, tracking_factor=self.aafc_tracking_factor,
            stair_samples=self.aafc_stair_samples, backoff=self.aafc_backoff,
            backoff_release=self.aafc_backoff_release,
            start_stair_samples=self.aafc_start_stair_samples,
            pool_forgetting=self.aafc_pool_forgetting,
            pool_loud_factor=self.aafc_pool_loud_factor,
            start_step_factor=self.aafc_start_step_factor,
            schedule_steps=self.aafc_schedule_steps,
            schedule_inertia=self.aafc_schedule_inertia,
        )

    def replace(self, **overrides: Any) -> ControllerConfig:
        """A copy with some fields replaced (validated)."""
        return dataclasses.replace(self, **overrides)


def load_controller_config(
    path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> ControllerConfig:
    """ControllerConfig from YAML (default: the packaged config/controller.yaml) plus overrides."""
    if path is None:
        data = dict(controller_schema().defaults)
    else:
        path = Path(path)
        try:
            data = file_values(read_yaml(path) or {})
        except (OSError, yaml.YAMLError) as exc:
            raise ControlConfigError(f"controller: cannot read {path}: {exc}") from exc
    data.update(dict(overrides or {}))
    known = {f.name for f in dataclasses.fields(ControllerConfig)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ControlConfigError(
            f"controller: unknown parameter(s) {unknown}; known: {sorted(known)}"
        )
    missing = sorted(known - set(data))
    if missing:
        raise ControlConfigError(
            f"controller: {path or 'controller.yaml'} lacks parameter(s) {missing}"
        )
    return ControllerConfig(**data)


@dataclass(frozen=True)
class ActuatorSample:
    """Sensing of the three active joints at t_k (rrr3_msgs/ActuatorState): position [rad],
    velocity [rad/s], acceleration [rad/s^2] over the step that ended at t_k, and effort: the
    measured actuator torque [N m] applied over that step. Each shape (3,)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    effort: np.ndarray


@dataclass(frozen=True)
class ControlOutput:
    """What the controller did for one sample (rrr3_msgs/ControllerStatus + TorqueCommand).

    torque (3,) [N m] (finite, within the limit); pose_estimate, velocity_estimate (3,);
    pose_error, velocity_error (3,) = desired - estimated; disturbance_estimate (3,) [N m] (the
    AFC's
    estimate of the applied disturbance, plant sign; zeros in modes without AFC); theta_ref_dd (3,).
    saturated: the control law's torque was clipped to the torque limit (real clipping only);
    fault: the control law did not run for this sample (rejected input, no setpoint yet, pose
    estimate or control law failed) and the last good torque is held; ``message`` says why.
    inertia_estimate (3,) [kg m^2]: the online IN (inertia_estimation; it runs in every mode, the
    *_aafc modes apply it).
    """

    mode: str
    torque: np.ndarray
    pose_estimate: np.ndarray
    velocity_estimate: np.ndarray
    pose_error: np.ndarray
    velocity_error: np.ndarray
    disturbance_estimate: np.ndarray
    theta_ref_dd: np.ndarray
    saturated: bool
    fault: bool
    near_singularity: bool
    singularity_margin: float
    setpoint_stale: bool
    rejected_inputs: int
    message: str = ""
    inertia_estimate: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))


def _finite3(a: np.ndarray) -> bool:
    """True if the three entries of a (shape (3,)) are finite (scalar math: ~10x faster than
    np.isfinite(a).all() on three numbers)."""
    return math.isfinite(a[0]) and math.isfinite(a[1]) and math.isfinite(a[2])


def _vec3(v: Any) -> np.ndarray | None:
    """v as a finite float array of shape (3,) (a contiguous writeable copy: the compiled step's
    argument type), or None."""
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError):
        return None
    if a.shape != (3,) or not _finite3(a):
        return None
    return a


# -- the contract's types ----------------------------------------------------------------------
class ControllerModel(Protocol):
    """What the controller needs of its own model (rrr3_model.model.Rrr3Model provides it): the
    packed parameters and the direct kinematics' settings the compiled step runs with."""

    @property
    def packed(self) -> np.ndarray:
        """The model's parameters packed for the kernels (rrr3_model.closed_form.pack_params)."""
        ...

    def direct_kinematics_settings(self) -> tuple[float, int, float, float, bool]:
        """(tol, max_iter, max_step, max_jump, check_mode) of the direct kinematics."""
        ...


class JointSample(Protocol):
    """What the controller reads of a sensor sample (ActuatorSample, or a message converted to
    one): each of shape (3,), possibly malformed (then the sample is rejected)."""

    @property
    def position(self) -> Any:
        """Active joint angles [rad]."""

    @property
    def velocity(self) -> Any:
        """Active joint rates [rad/s]."""

    @property
    def acceleration(self) -> Any:
        """Active joint accelerations over the last step [rad/s^2]."""

    @property
    def effort(self) -> Any:
        """Measured actuator torque over the last step [N m]."""


class OuterLoop(Protocol):
    """The outer loop of Eq. 17: u_PD (3,) [m/s^2, m/s^2, rad/s^2] from e, e' (3,) each."""

    def __call__(self, e: np.ndarray, de: np.ndarray) -> np.ndarray:
        """u_PD for the errors e (3,) [m, m, rad] and e' (3,) [m/s, m/s, rad/s]."""
        ...


class LinearPD:
    """The linear RAC outer loop (Eq. 17): u_PD = Kp e + Kd e' with per-axis gains (3,)."""

    def __init__(self, kp: np.ndarray, kd: np.ndarray):
        self.kp = np.asarray(kp)
        self.kd = np.asarray(kd)

    def __call__(self, e: np.ndarray, de: np.ndarray) -> np.ndarray:
        """Kp e + Kd e' (3,)."""
        return rac.linear_pd(e, de, self.kp, self.kd)


#: The outer loops a ModeSpec names, each built once per Controller from its ControllerConfig.
OUTER_LOOPS: dict[str, Callable[[ControllerConfig], OuterLoop]] = {
    "pd": lambda config: LinearPD(np.asarray(config.kp), np.asarray(config.kd)),
    "fuzzy": lambda config: RuleCoupledFuzzyPD(config.fuzzy_params()),
}


# -- the control step: the one spelling of the controller's sequence ------------------------------
#: control_step's results: OK, or where the step stopped (the controller holds its last torque)
STEP_OK = 0
STEP_DK_FAILED = 1         # the direct kinematics failed (its status in StepOutput.codes[0])
STEP_DK_NOT_FINITE = 2     # it returned a non-finite pose
STEP_TERMS_FAILED = 3      # control_terms failed (its status in StepOutput.codes[0])
STEP_VEL_NOT_FINITE = 4    # x' = J^-1 theta' is not finite
STEP_TAU_NOT_FINITE = 5    # the law gave a non-finite torque
#: the outer loop of a mode, as control_step's mode tuple names it
OUTER_PD, OUTER_FUZZY_PRODUCT_SUM, OUTER_FUZZY_MIN_MAX = 0, 1, 2


class StepParams(NamedTuple):
    """What ``control_step`` runs with, fixed for a Controller (``Controller.step_params``).

    p: the controller model's packed parameters; dk_*: the direct kinematics' settings; kp, kd
    (3,): the linear PD; s_e, s_de, s_u (3,), peaks_e, peaks_de (7,), grid (G,), out_mf (13, G):
    the fuzzy PD (RuleCoupledFuzzyPD); classic: the AFC combination; afc_inertia (3,) [kg m^2]:
    the fixed IN; limit (3,) [N m]: the torque limit; band [N m]: the AFC's torque band; alpha:
    its low-pass factor."""

    p: np.ndarray
    dk_tol: float
    dk_max_iter: int
    dk_max_step: float
    dk_max_jump: float
    dk_check_mode: bool
    kp: np.ndarray
    kd: np.ndarray
    s_e: np.ndarray
    s_de: np.ndarray
    s_u: np.ndarray
    peaks_e: np.ndarray
    peaks_de: np.ndarray
    grid: np.ndarray
    out_mf: np.ndarray
    classic: bool
    afc_inertia: np.ndarray
    limit: np.ndarray
    band: float
    alpha: float


class StepState(NamedTuple):
    """The controller's state between steps (arrays ``control_step`` updates in place).

    pose, vel (3,): the last good pose estimate and x'; last_torque (3,) [N m]: the last clipped
    command (the AFC's band centre); afc_y, tau_d (2, 3): the low-pass states and the estimates
    tau_d* of the two AFC estimators (row 0: the fixed IN, row 1: the online IN of the *_aafc
    modes; both run in every mode); flags (3,) int64: a pose estimate exists, and each filter's
    state is valid."""

    pose: np.ndarray
    vel: np.ndarray
    last_torque: np.ndarray
    afc_y: np.ndarray
    tau_d: np.ndarray
    flags: np.ndarray


class StepOutput(NamedTuple):
    """What ``control_step`` wrote (buffers reused every step).

    pose, vel (3,): this sample's estimate; e, de (3,): the errors; theta_ref_dd (3,); tau (3,):
    the law's torque, torque (3,): clipped to the limit; margins (2,); dk_info (DK_INFO_SIZE,):
    the direct kinematics' info; codes (2,) int64: the failed kernel's status, saturated."""

    pose: np.ndarray
    vel: np.ndarray
    e: np.ndarray
    de: np.ndarray
    theta_ref_dd: np.ndarray
    tau: np.ndarray
    torque: np.ndarray
    margins: np.ndarray
    dk_info: np.ndarray
    codes: np.ndarray


def step_work(grid_points: int) -> tuple[Any, ...]:
    """The scratch tuple of ``control_step`` (every array written before it is read): the kernels'
    own, J, J_dot, J_dot x', M, c, g, and the law's intermediate results; grid_points: the fuzzy
    PD's output grid (its min-max scratch)."""
    return (cf.direct_kinematics_work(), cf.control_terms_work(), np.empty((3, 3)),
            np.empty((3, 3)), np.empty(3), np.empty((3, 3)), np.empty(3), np.empty(3),
            np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3),
            np.empty(3), np.empty(3), np.empty((3, grid_points)))


def step_mode(spec: ModeSpec, inference: str) -> tuple[int, bool, bool]:
    """``control_step``'s mode tuple (outer loop code, AFC, adaptive IN) of a ModeSpec."""
    if spec.outer == "pd":
        outer = OUTER_PD
    else:
        outer = OUTER_FUZZY_MIN_MAX if inference == "min_max" else OUTER_FUZZY_PRODUCT_SUM
    return outer, bool(spec.afc), bool(spec.adaptive)


@njit
def _finite3_kernel(a: np.ndarray) -> bool:
    """All three entries of a (3,) finite."""
    return math.isfinite(a[0]) and math.isfinite(a[1]) and math.isfinite(a[2])


@njit
def _afc_update(k: int, inertia: np.ndarray, theta_dd: np.ndarray, mass: np.ndarray,
                bias: np.ndarray, q_meas: np.ndarray, prm: StepParams, st: StepState,
                nom: np.ndarray) -> None:
    """AFC estimator k (0: fixed IN, 1: online IN) from the measured torque and acceleration
    (Eq. 32, ActiveForceControl.update with the last command as the band's centre)."""
    afc_nominal_kernel(prm.classic, inertia, theta_dd, mass, bias, nom)
    valid, _bounded = afc_update_kernel(q_meas, nom, st.last_torque, True, prm.limit, prm.band,
                                        prm.alpha, st.afc_y[k], st.flags[1 + k] != 0,
                                        st.tau_d[k])
    st.flags[1 + k] = 1 if valid else 0


@njit
def _afc_without_pose(theta_dd: np.ndarray, q_meas: np.ndarray, inertia: np.ndarray,
                      prm: StepParams, st: StepState, nom: np.ndarray, mass: np.ndarray,
                      bias: np.ndarray) -> None:
    """A step without a pose estimate keeps the classic AFC estimates current (they need no
    pose: IN theta''); the model-based ones wait."""
    if prm.classic:
        _afc_update(0, prm.afc_inertia, theta_dd, mass, bias, q_meas, prm, st, nom)
        _afc_update(1, inertia, theta_dd, mass, bias, q_meas, prm, st, nom)


@njit
def control_step(sample: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                 ref: tuple[np.ndarray, np.ndarray, np.ndarray], inertia: np.ndarray,
                 mode: tuple[int, bool, bool], prm: StepParams, st: StepState, out: StepOutput,
                 w: tuple[Any, ...]) -> int:
    """One controller step after its inputs were accepted: the pose estimate, the mode's law, the
    AFC estimates and the clipped command (``Controller.update`` and the compiled closed loop,
    rrr3_study.fast_loop, both run it).

    sample: (theta, theta', theta'', Q) (3,) each [rad, rad/s, rad/s^2, N m], finite; ref: the
    setpoint (pose, velocity, acceleration) (3,) each; inertia (3,) [kg m^2]: the online IN of
    this sample; mode: ``step_mode``'s (outer loop, AFC, adaptive); prm: StepParams; st:
    StepState (updated); out: StepOutput (written); w: ``step_work``'s scratch.

    1. the pose by direct kinematics seeded by the last estimate (the setpoint's pose before the
       first), x' = J^-1 theta' (Eq. 1) and the model terms there (closed_form.control_terms);
       on failure the estimate is held and the classic AFC estimates are kept current;
    2. e, e' (Eq. 18), the outer loop (Eq. 17: linear PD or fuzzy PD), Eq. 7;
    3. both AFC estimates from the last step's torque and acceleration (Eq. 32), every mode;
    4. the computed torque, or the AFC command (Eq. 32 in series, fixed or online IN) with its
       back-calculation; clipped to the limit.
    Returns STEP_OK or the STEP_* code of where it stopped.
    """
    theta, theta_d, theta_dd, q_meas = sample
    ref_pose, ref_vel, ref_acc = ref
    outer, afc, adaptive = mode
    dk_w, ct_w, J, Jd, jdxd, M, c, g, seed, u_pd, acc_ref, bias, nom, tau_ct, base, work3, \
        mm_work = w
    for j in range(3):
        seed[j] = st.pose[j] if st.flags[0] != 0 else ref_pose[j]
    status = cf.direct_kinematics_newton_ws(
        theta, seed, prm.p, prm.dk_tol, prm.dk_max_iter, prm.dk_max_step, prm.dk_max_jump,
        prm.dk_check_mode, out.pose, out.dk_info, dk_w,
    )
    if status != cf.OK or not _finite3_kernel(out.pose):
        out.codes[0] = status
        _afc_without_pose(theta_dd, q_meas, inertia, prm, st, nom, M, bias)
        return STEP_DK_FAILED if status != cf.OK else STEP_DK_NOT_FINITE
    status = cf.control_terms_ws(out.pose, theta_d, True, prm.p, out.vel, J, Jd, jdxd, M, c, g,
                                 out.margins, ct_w)
    if status != cf.OK or not _finite3_kernel(out.vel):
        out.codes[0] = status
        _afc_without_pose(theta_dd, q_meas, inertia, prm, st, nom, M, bias)
        return STEP_TERMS_FAILED if status != cf.OK else STEP_VEL_NOT_FINITE
    for j in range(3):
        st.pose[j] = out.pose[j]
        st.vel[j] = out.vel[j]
    st.flags[0] = 1
    rac.tracking_errors_kernel(ref_pose, ref_vel, out.pose, out.vel, out.e, out.de)
    if outer == OUTER_PD:
        rac.linear_pd_kernel(out.e, out.de, prm.kp, prm.kd, u_pd)
    elif outer == OUTER_FUZZY_PRODUCT_SUM:
        _product_sum_pd(out.e, out.de, prm.s_e, prm.s_de, prm.s_u, prm.peaks_e, prm.peaks_de,
                        True, u_pd)
    else:
        _min_max_pd(out.e, out.de, prm.s_e, prm.s_de, prm.s_u, prm.peaks_e, prm.peaks_de, True,
                    prm.grid, prm.out_mf, mm_work, u_pd)
    rac.resolved_acceleration_kernel(ref_acc, u_pd, acc_ref)                     # Eq. 17
    rac.joint_reference_acceleration_kernel(J, Jd, acc_ref, out.vel, out.theta_ref_dd,
                                            work3)                               # Eq. 7
    for j in range(3):
        bias[j] = c[j] + g[j]
    _afc_update(0, prm.afc_inertia, theta_dd, M, bias, q_meas, prm, st, nom)
    _afc_update(1, inertia, theta_dd, M, bias, q_meas, prm, st, nom)
    rac.computed_torque_kernel(M, bias, out.theta_ref_dd, tau_ct)
    if afc:
        k = 1 if adaptive else 0
        afc_base_kernel(prm.classic, inertia if adaptive else prm.afc_inertia,
                        out.theta_ref_dd, tau_ct, base)
        afc_command_kernel(base, st.tau_d[k], prm.limit, out.tau)
    else:
        for j in range(3):
            out.tau[j] = tau_ct[j]
    if not _finite3_kernel(out.tau):
        return STEP_TAU_NOT_FINITE
    saturated = False
    for j in range(3):                  # np.clip(tau, -limit, limit)
        out.torque[j] = clip_scalar(out.tau[j], prm.limit[j])
        saturated = saturated or out.torque[j] != out.tau[j]
        st.last_torque[j] = out.torque[j]
    out.codes[1] = 1 if saturated else 0
    return STEP_OK


class _Inputs(NamedTuple):
    """One sample's accepted inputs: theta, theta', theta'' [rad, rad/s, rad/s^2], the measured
    torque [N m] (3,) each; the setpoint used and whether it is a held (stale) one."""

    theta: np.ndarray
    theta_d: np.ndarray
    theta_dd: np.ndarray
    q_meas: np.ndarray
    ref: Setpoint
    stale: bool


class _Hold(Exception):
    """Internal: the law cannot run for this sample; ``update`` answers with the held torque."""

    def __init__(self, message: str, stale: bool, margin: float = float("nan")):
        super().__init__(message)
        self.message, self.stale, self.margin = message, stale, margin


_NAN3 = np.full(3, np.nan)


class Controller:
    """A controller of the registry. Never touches hardware: arrays in, ControlOutput out.

    model: the controller's own model (ControllerModel, e.g. rrr3_model.model.Rrr3Model: its
    parameters may differ from the plant's); config: ControllerConfig; mode: one of CONTROLLERS
    (default config.mode). The mode's outer loop is an OuterLoop object (OUTER_LOOPS); the step
    itself is the compiled ``control_step`` on ``step_params`` and ``step_state``.
    """

    def __init__(
        self, model: ControllerModel, config: ControllerConfig, mode: str | None = None
    ):
        self.model = model
        self.config = config
        self._limit = np.asarray(config.torque_limit)
        self.outer_loops: dict[str, OuterLoop] = {
            name: OUTER_LOOPS[name](config)
            for name in sorted({m.outer for m in CONTROLLERS.values()})
        }
        self.fuzzy = cast(RuleCoupledFuzzyPD, self.outer_loops["fuzzy"])
        pd = cast(LinearPD, self.outer_loops["pd"])
        afc = config.afc_params()
        tol, max_iter, max_step, max_jump, dk_check = model.direct_kinematics_settings()
        fz = self.fuzzy
        #: control_step's fixed inputs
        self.step_params = StepParams(
            np.ascontiguousarray(model.packed, dtype=float), tol, max_iter, max_step, max_jump,
            dk_check, np.array(pd.kp, dtype=float), np.array(pd.kd, dtype=float), fz.s_e,
            fz.s_de, fz.s_u, fz._peaks_e, fz._peaks_de, fz._grid, fz._out_mf,
            afc.combination == "classic", np.array(afc.inertia), np.array(afc.torque_limit),
            afc.torque_band, FirstOrderLowPass(afc.cutoff_hz, config.control_period).alpha,
        )
        #: the state control_step updates (reset() zeroes it)
        self.step_state = StepState(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros((2, 3)),
                                    np.zeros((2, 3)), np.zeros(3, dtype=np.int64))
        self.step_output = StepOutput(np.empty(3), np.empty(3), np.empty(3), np.empty(3),
                                      np.empty(3), np.empty(3), np.empty(3),
                                      np.empty(cf.N_MARGINS), np.empty(cf.DK_INFO_SIZE),
                                      np.zeros(2, dtype=np.int64))
        self.step_scratch = step_work(fz._grid.shape[0])
        self.inertia_estimator = InertiaEstimator(
            config.inertia_estimator_params(), config.control_period)
        self.mode = config.mode if mode is None else mode
        self._spec = check_mode(self.mode)
        self._outer = self.outer_loops[self._spec.outer]
        self.step_mode = step_mode(self._spec, config.fuzzy_inference)
        self.reset()

    # -- lifecycle ---------------------------------------------------------------------------------
    def reset(self, seed_pose: np.ndarray | None = None) -> None:
        """Forget all state. seed_pose (3,): first seed of the direct kinematics (default: the first
        setpoint's pose)."""
        st = self.step_state
        self.inertia_estimator.reset()
        self._inertia = self.inertia_estimator.inertia
        for a in (st.vel, st.last_torque, st.afc_y, st.tau_d, st.flags):
            a[...] = 0
        if seed_pose is not None:
            st.pose[:] = np.asarray(seed_pose, dtype=float)
            st.flags[0] = 1
        self._last_ref: Setpoint | None = None
        self._t_prev: float | None = None
        self.rejected_inputs = 0
        self.faults = 0
        self.lost_samples = 0

    def switch_mode(self, new_mode: str) -> None:
        """Change the control law at run time; pose estimate and AFC/filter states are kept."""
        self._spec = check_mode(new_mode)
        self._outer = self.outer_loops[self._spec.outer]
        self.step_mode = step_mode(self._spec, self.config.fuzzy_inference)
        self.mode = new_mode

    @property
    def pose_estimate(self) -> np.ndarray | None:
        """Last good pose estimate (3,) or None before the first sample."""
        st = self.step_state
        return st.pose.copy() if st.flags[0] else None

    # -- the step ----------------------------------------------------------------------------------
    def update(
        self, t: float, sample: JointSample, ref: Setpoint | None, setpoint_stale: bool = False
    ) -> ControlOutput:
        """One control step at time t [s].

        sample: an ActuatorSample (or anything with position, velocity, acceleration, effort of
        shape (3,)); ref: the Setpoint of the same instant (None or malformed: the last one is held
        and setpoint_stale is reported). Returns ControlOutput; its torque is held over [t, t + dt].

        t is the sample's stamp: consecutive stamps must be control_period apart, or a whole
        multiple
        of it (lost samples, counted in ``lost_samples`` and noted in the message); anything else
        means the plant's dt differs from control_period and raises SamplePeriodError.

        Read the inputs, update the online IN, then ``control_step`` (pose estimate, law, AFC,
        clipped command); a step that cannot go on answers with the held torque (fault,
        ``_hold``).
        """
        lost = self._check_sample_time(t)
        try:
            inputs = self._read_inputs(sample, ref, setpoint_stale)
        except _Hold as hold:
            return self._hold(hold.message, hold.stale, hold.margin)
        # the online IN estimate, from the measured torque and acceleration: every mode
        self._inertia = self.inertia_estimator.update(inputs.q_meas, inputs.theta_dd)
        st, out, r = self.step_state, self.step_output, inputs.ref
        seed = st.pose.copy() if st.flags[0] else r.pose
        status = control_step(
            (inputs.theta, inputs.theta_d, inputs.theta_dd, inputs.q_meas),
            (r.pose, r.velocity, r.acceleration), self._inertia, self.step_mode,
            self.step_params, st, out, self.step_scratch,
        )
        margin = float(min(out.margins[0], out.margins[1]))
        if status != STEP_OK:
            return self._hold(self._step_failure(status, inputs, seed), inputs.stale,
                              margin if status == STEP_TAU_NOT_FINITE else float("nan"))
        messages = [f"{lost} sample(s) lost before this one"] if lost else []
        if not (margin >= self.config.singularity_threshold):
            messages.append(f"near singularity (margin {margin:.3g})")
        saturated = bool(out.codes[1])
        if saturated:
            messages.append("torque clipped to the limit")
        return self._output(
            out.torque.copy(),
            out.pose,
            out.vel,
            out.e.copy(),
            out.de.copy(),
            out.theta_ref_dd.copy(),
            saturated,
            False,
            margin,
            inputs.stale,
            "; ".join(messages),
        )

    def _step_failure(self, status: int, inputs: _Inputs, seed: np.ndarray) -> str:
        """The message of a ``control_step`` that stopped with ``status``."""
        out = self.step_output
        if status == STEP_DK_FAILED:
            exc = direct_kinematics_error(int(out.codes[0]), inputs.theta, seed, out.pose,
                                          out.dk_info, self.step_params.dk_max_jump)
            return f"pose estimate failed, last good estimate held: {exc}"
        if status == STEP_DK_NOT_FINITE:
            return "pose estimate failed, last good estimate held: non-finite direct kinematics"
        if status == STEP_TERMS_FAILED:
            exc = control_terms_error(int(out.codes[0]), out.pose, inputs.theta_d)
            return f"pose estimate failed, last good estimate held: {exc}"
        if status == STEP_VEL_NOT_FINITE:
            return "velocity estimate not finite (singular J), last good estimate held"
        return "control law gave a non-finite torque, last torque held"

    def _read_inputs(self, sample: JointSample, ref: Setpoint | None, stale: bool) -> _Inputs:
        """The sensor sample and the setpoint, checked (a malformed one is counted in
        rejected_inputs; a missing or malformed setpoint holds the last one, stale)."""
        theta, theta_d, theta_dd, q_meas = (
            _vec3(getattr(sample, n, None))
            for n in ("position", "velocity", "acceleration", "effort")
        )
        if theta is None or theta_d is None or theta_dd is None or q_meas is None:
            self.rejected_inputs += 1
            raise _Hold(
                "rejected sensor sample (NaN, inf or wrong length)", stale or self._last_ref is None
            )
        fields = None if ref is None else [_vec3(getattr(ref, n, None)) for n in Setpoint._fields]
        if fields is not None and all(f is not None for f in fields):
            ref = Setpoint(*cast(list[np.ndarray], fields))
            self._last_ref = ref
        else:
            if ref is not None:
                self.rejected_inputs += 1
            if self._last_ref is None:
                raise _Hold("no setpoint yet", True)
            ref, stale = self._last_ref, True
        return _Inputs(theta, theta_d, theta_dd, q_meas, ref, stale)

    def _hold(self, message: str, stale: bool, margin: float = float("nan")) -> ControlOutput:
        """Fallback output (fault = True): the last good torque within the limit, the last good
        estimate."""
        self.faults += 1
        st = self.step_state
        tau = np.clip(st.last_torque, -self._limit, self._limit)
        pose = st.pose if st.flags[0] else _NAN3
        return self._output(
            tau,
            pose,
            st.vel,
            _NAN3.copy(),
            _NAN3.copy(),
            _NAN3.copy(),
            bool((tau != st.last_torque).any()),
            True,
            margin,
            stale,
            message,
        )

    def _output(
        self,
        torque: np.ndarray,
        pose: np.ndarray,
        vel: np.ndarray,
        e: np.ndarray,
        de: np.ndarray,
        theta_ref_dd: np.ndarray,
        saturated: bool,
        fault: bool,
        margin: float,
        stale: bool,
        message: str,
    ) -> ControlOutput:
        """The one place a ControlOutput is built (estimates copied)."""
        spec = self._spec
        return ControlOutput(
            mode=self.mode,
            torque=torque,
            pose_estimate=pose.copy(),
            velocity_estimate=vel.copy(),
            pose_error=e,
            velocity_error=de,
            disturbance_estimate=(
                -self.step_state.tau_d[1 if spec.adaptive else 0] if spec.afc else np.zeros(3)
            ),
            theta_ref_dd=theta_ref_dd,
            saturated=saturated,
            fault=fault,
            near_singularity=not (margin >= self.config.singularity_threshold),
            singularity_margin=float(margin),
            setpoint_stale=bool(stale),
            rejected_inputs=self.rejected_inputs,
            message=message,
            inertia_estimate=self._inertia.copy(),
        )

    def _check_sample_time(self, t: float) -> int:
        """Check the stamp t [s] against the previous one; returns the number of lost samples (0
        when
        the spacing is one control period). Raises SamplePeriodError otherwise."""
        dt = self.config.control_period
        t = float(t)
        if not math.isfinite(t):
            raise SamplePeriodError(f"controller: sample stamp t = {t!r} s is not finite")
        prev, self._t_prev = self._t_prev, t
        if prev is None:
            return 0
        gap = t - prev
        periods = round(gap / dt)
        # stamps are whole nanoseconds: allow their rounding, and a thousandth of a period
        if periods >= 1 and abs(gap - periods * dt) <= max(1e-3 * dt, 2e-9):
            self.lost_samples += periods - 1
            return periods - 1
        self._t_prev = prev
        raise SamplePeriodError(
            f"controller: sample at t = {t:.9f} s comes {gap * 1e3:.6g} ms after the previous one "
            f"(t = {prev:.9f} s), which is not a whole multiple of the control period "
            f"control_period = {dt * 1e3:.6g} ms: the plant's step (rrr3_sim plant.yaml / "
            f"simulator parameter 'dt') must equal the controller's control_period "
            f"(controller.yaml)"
            + (" (time did not advance)" if gap <= 0 else "")
        )


def make_controller(
    mode: str, model: ControllerModel, config: ControllerConfig | None = None
) -> Controller:
    """A Controller for ``mode`` (one of CONTROLLERS) on the controller's own ``model``.

    config: ControllerConfig (default: load_controller_config()). Unknown mode: UnknownModeError
    listing the valid ones.
    """
    check_mode(mode)
    config = load_controller_config() if config is None else config
    return Controller(model, config, mode)

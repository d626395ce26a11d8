"""The controller contract (after ros2_control): ``reset()`` and ``update(t, sample, ref,
setpoint_stale=False) -> ControlOutput``, the built-in modes' ``Controller`` and the
configuration.

The modes are those of the registry (rrr3_control.registry: entry points of the group
``rrr3_control.controllers``); ``make_controller`` builds any of them. The built-in modes
(``CONTROLLERS``, the ones the compiled step serves) are this module's ``Controller``:

    rac        linear PD outer loop (Eq. 17), Eq. 7, computed torque through the controller's model
    flrac      fuzzy PD outer loop (two-level tuning), Eq. 7, computed torque
    flrac_afc  fuzzy PD, Eq. 7, AFC (Eq. 32) in series: tau = IN theta_ref'' + tau_d* (classic)
    rac_afc    linear PD, Eq. 7, AFC (ablation)
    flrac_aafc fuzzy PD, Eq. 7, AFC with IN estimated online (inertia_estimation)
    rac_aafc   linear PD, Eq. 7, AFC with IN estimated online (ablation)

The pose is estimated by direct kinematics from the joint sensors (seeded by the previous estimate),
never from the ground truth; x' = J^-1 theta'. The AFC estimator runs in every mode, so a run-time
``switch_mode`` finds warm states: the torque after a switch is exactly what the new law asks for
the same inputs. The torque is always finite and within the controller's torque limit.

Any other registered mode is a plug-in law: ``make_controller`` puts it behind the fault boundary
``PluginController`` (the same input checks; a law that raises or returns a non-finite torque or
one of the wrong shape is a counted fault, the torque held safe). docs/extending.md.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable, Iterator, Mapping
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
from rrr3_model.jit import jitable, njit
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
from .contract import ActuatorSample, ControlOutput, JointSample, law_output
from .errors import ControlConfigError, PluginError, SamplePeriodError
from .fuzzy import FuzzyPDParams, RuleCoupledFuzzyPD, _min_max_pd, _product_sum_pd
from .inertia_estimation import (
    InertiaEstimator,
    InertiaEstimatorParams,
    contraction_inertia,
    contraction_kernel,
)
from .registry import LawContext, ModeSpec, builtin_modes, check_mode, is_afc_mode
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
    "InputChecks",
    "InputHold",
    "Inputs",
    "ControllerModel",
    "JointSample",
    "OuterLoop",
    "LinearPD",
    "OUTER_LOOPS",
    "load_controller_config",
    "controller_schema",
    "make_controller",
    "builtin_controller",
    "PluginController",
    "law_output",
    "control_step",
    "StepParams",
    "StepState",
    "StepOutput",
    "step_mode",
    "step_work",
    "controller_step",
    "STEP_OK",
    "STEP_SAMPLE_NOT_FINITE",
    "STEP_REF_NOT_FINITE",
]


class _BuiltinModes(Mapping[str, ModeSpec]):
    """The built-in modes (the registry's modes the compiled step serves) and their ModeSpec, in
    sorted order; read from the registry when first used (``registry.builtin_modes``)."""

    def __getitem__(self, mode: str) -> ModeSpec:
        return builtin_modes()[mode]

    def __iter__(self) -> Iterator[str]:
        return iter(builtin_modes())

    def __len__(self) -> int:
        return len(builtin_modes())

    def __repr__(self) -> str:
        return f"CONTROLLERS({builtin_modes()!r})"


#: The built-in modes: name -> ModeSpec (from the registry; ``registry.mode_names`` lists every
#: registered mode, plug-ins included). check_mode and is_afc_mode are the registry's.
CONTROLLERS: Mapping[str, ModeSpec] = _BuiltinModes()


def _builtin_spec(mode: str) -> ModeSpec:
    """The ModeSpec of a built-in mode; UnknownModeError for an unregistered one (listing the
    valid modes), ControlConfigError for a plug-in (the Controller class runs the built-ins)."""
    spec = check_mode(mode).compiled
    if spec is None:
        raise ControlConfigError(
            f"controller mode {mode!r} is a plug-in: the Controller class runs the built-in modes "
            f"({', '.join(CONTROLLERS)}); make_controller builds any registered mode")
    return spec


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
    singularity_threshold [-]; plugin_fault_torque: 'hold' | 'zero' (a plug-in law's failed
    step, PluginController); aafc_*: the online IN estimator (inertia_estimation,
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
    plugin_fault_torque: str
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
    aafc_shape_spread: float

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
                         "aafc_schedule_inertia", "aafc_shape_spread"):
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
            shape_spread=self.aafc_shape_spread,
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


@njit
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


#: controller_step's answers before control_step runs (nothing is changed): a sample or setpoint
#: entry is not finite (Controller.update then takes the checked path, InputChecks)
STEP_SAMPLE_NOT_FINITE = 6
STEP_REF_NOT_FINITE = 7

#: The Controller's float buffer (``Controller.update``'s one owned store, ``_pack``):
#: control_step's parameters, state and output, the online IN's state, the held setpoint.
#: ``block`` (8, 3) holds the rows a ControlOutput takes: torque, pose, velocity, e, e',
#: theta_ref'', the disturbance estimate and the IN of the sample.
_F_FIELDS = ("p", "kp", "kd", "s_e", "s_de", "s_u", "peaks_e", "peaks_de", "grid", "out_mf",
             "afc_inertia", "limit", "scalars", "st_pose", "st_vel", "last_torque", "afc_y",
             "tau_d", "block", "tau", "margins", "dk_info", "prev_q", "hist", "prev_y", "cst",
             "cprm", "ref")
(_P, _KP, _KD, _SE, _SDE, _SU, _PE, _PDE, _GRID, _OUTMF, _AFCIN, _LIMIT, _SCAL, _STPOSE, _STVEL,
 _LASTTAU, _AFCY, _TAUD, _BLOCK, _TAU, _MARGINS, _DKINFO, _PREVQ, _HIST, _PREVY, _CST, _CPRM,
 _REF) = range(len(_F_FIELDS))
#: block's rows
(_B_TORQUE, _B_POSE, _B_VEL, _B_E, _B_DE, _B_THDD, _B_DIST, _B_INERTIA) = range(8)
#: the int buffer: dk_max_iter, dk_check_mode, classic, then StepState.flags (3), StepOutput.codes
#: (2)
_I_SIZE = 8


@jitable
def _v(f: np.ndarray, lay: np.ndarray, k: int) -> np.ndarray:
    """Field k of the packed buffer f, 1-D (a view)."""
    return f[lay[k, 0]:lay[k, 1]]


@jitable
def _m(f: np.ndarray, lay: np.ndarray, k: int) -> np.ndarray:
    """Field k of the packed buffer f, 2-D of lay[k, 2] rows (a view)."""
    a = f[lay[k, 0]:lay[k, 1]]
    return a.reshape((lay[k, 2], (lay[k, 1] - lay[k, 0]) // lay[k, 2]))


@jitable
def _views(f: np.ndarray, fi: np.ndarray, lay: np.ndarray) -> tuple[Any, ...]:
    """StepParams, StepState and StepOutput as views of the packed buffers (f, fi; lay the
    layout, ``_pack``), and the block (8, 3)."""
    sc = _v(f, lay, _SCAL)
    blk = _m(f, lay, _BLOCK)
    prm = StepParams(_v(f, lay, _P), sc[0], fi[0], sc[1], sc[2], fi[1] != 0, _v(f, lay, _KP),
                     _v(f, lay, _KD), _v(f, lay, _SE), _v(f, lay, _SDE), _v(f, lay, _SU),
                     _v(f, lay, _PE), _v(f, lay, _PDE), _v(f, lay, _GRID), _m(f, lay, _OUTMF),
                     fi[2] != 0, _v(f, lay, _AFCIN), _v(f, lay, _LIMIT), sc[3], sc[4])
    st = StepState(_v(f, lay, _STPOSE), _v(f, lay, _STVEL), _v(f, lay, _LASTTAU),
                   _m(f, lay, _AFCY), _m(f, lay, _TAUD), fi[3:6])
    out = StepOutput(blk[_B_POSE], blk[_B_VEL], blk[_B_E], blk[_B_DE], blk[_B_THDD],
                     _v(f, lay, _TAU), blk[_B_TORQUE], _v(f, lay, _MARGINS), _v(f, lay, _DKINFO),
                     fi[6:8])
    return prm, st, out, blk


@njit
def controller_step(theta: np.ndarray, theta_d: np.ndarray, theta_dd: np.ndarray,
                    q_meas: np.ndarray, ref_pose: np.ndarray, ref_vel: np.ndarray,
                    ref_acc: np.ndarray, f: np.ndarray, fi: np.ndarray, lay: np.ndarray,
                    mode: tuple[int, bool, bool], estimate: bool) -> int:
    """``Controller.update``'s per-sample work in one compiled call, on the Controller's packed
    buffers (f float, fi int, lay their layout: ``Controller._f``, ``_fi``, ``_lay``).

    The sample (theta, theta', theta'', Q) and the setpoint (pose, velocity, acceleration), (3,)
    float arrays each: STEP_SAMPLE_NOT_FINITE or STEP_REF_NOT_FINITE (nothing changed) when an
    entry is not finite. Else the setpoint is kept (the held one, row ``ref``), the online IN
    is updated from Q and theta'' when ``estimate`` (contraction_kernel: the 'contraction'
    estimator; otherwise the caller has written the IN into the block's last row), and
    ``control_step`` runs (mode: ``step_mode``'s tuple) on the views of the buffers with a scratch
    of its own (``step_work``: every array written before it is read); the block's disturbance
    row gets the AFC's estimate (plant sign; zeros without AFC). Returns control_step's code."""
    if not (_finite3_kernel(theta) and _finite3_kernel(theta_d) and _finite3_kernel(theta_dd)
            and _finite3_kernel(q_meas)):
        return STEP_SAMPLE_NOT_FINITE
    if not (_finite3_kernel(ref_pose) and _finite3_kernel(ref_vel)
            and _finite3_kernel(ref_acc)):
        return STEP_REF_NOT_FINITE
    prm, st, out, blk = _views(f, fi, lay)
    held = _m(f, lay, _REF)
    for j in range(3):
        held[0, j] = ref_pose[j]
        held[1, j] = ref_vel[j]
        held[2, j] = ref_acc[j]
    inertia = blk[_B_INERTIA]
    if estimate:
        cst = _v(f, lay, _CST)
        contraction_kernel(q_meas, theta_dd, _v(f, lay, _PREVQ), _m(f, lay, _HIST),
                           _v(f, lay, _PREVY), cst, _v(f, lay, _CPRM))
        c = contraction_inertia(cst)
        for j in range(3):
            inertia[j] = c
    status = control_step((theta, theta_d, theta_dd, q_meas), (held[0], held[1], held[2]),
                          inertia, mode, prm, st, out, step_work(prm.grid.shape[0]))
    afc, adaptive = mode[1], mode[2]
    k = 1 if adaptive else 0
    for j in range(3):
        blk[_B_DIST, j] = -st.tau_d[k, j] if afc else 0.0
    return status


def _pack(fields: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The float buffer of ``_F_FIELDS`` holding a copy of each of ``fields`` (name -> array),
    its layout (n, 3) int64 (start, stop, rows of a 2-D field, else 1) and a view of each field
    shaped as given."""
    lay = np.zeros((len(_F_FIELDS), 3), dtype=np.int64)
    start = 0
    for k, name in enumerate(_F_FIELDS):
        a = fields[name]
        lay[k] = start, start + a.size, a.shape[0] if a.ndim == 2 else 1
        start += a.size
    f = np.empty(start)
    views = {}
    for k, name in enumerate(_F_FIELDS):
        a = fields[name]
        v = f[lay[k, 0]:lay[k, 1]].reshape(a.shape)
        v[...] = a
        views[name] = v
    return f, lay, views


_F64 = np.dtype(np.float64)


def _control_output(values: dict[str, Any]) -> ControlOutput:
    """The ControlOutput of ``values`` (every field by name), made without the frozen
    dataclass's generated ``__init__`` (sixteen ``object.__setattr__`` calls: a fifth of the
    step's time): the instance's dict is set at once; the same object (ControlOutput has no
    ``__post_init__``, no slots)."""
    out = object.__new__(ControlOutput)
    out.__dict__.update(values)
    return out


def _arrays3(*values: Any) -> bool:
    """True when every value is a C-contiguous float64 array of shape (3,): what controller_step
    takes as it is (anything else goes through InputChecks' conversion)."""
    for a in values:
        if not (type(a) is np.ndarray and a.dtype is _F64 and a.shape == (3,)
                and a.flags.c_contiguous):
            return False
    return True


class Inputs(NamedTuple):
    """(InputChecks) One sample's accepted inputs: theta, theta', theta'' [rad, rad/s, rad/s^2],
    the measured torque [N m] (3,) each; the setpoint used and whether it is a held (stale)
    one."""

    theta: np.ndarray
    theta_d: np.ndarray
    theta_dd: np.ndarray
    q_meas: np.ndarray
    ref: Setpoint
    stale: bool


class InputHold(Exception):
    """(InputChecks) The law cannot run for this sample (``message`` says why; ``stale``: the
    setpoint is a held one); ``update`` answers with the held torque."""

    def __init__(self, message: str, stale: bool, margin: float = float("nan")):
        super().__init__(message)
        self.message, self.stale, self.margin = message, stale, margin


_NAN3 = np.full(3, np.nan)


class InputChecks:
    """The input side of the controller contract, shared by the built-in ``Controller`` and the
    plug-in boundary (``PluginController``): the sample stamps' spacing and the sample
    and setpoint checks. Uses ``config.control_period`` and keeps ``_t_prev``, ``_last_ref``,
    ``rejected_inputs`` and ``lost_samples``, beside the contract's fault counters ``faults`` and
    ``law_faults`` (``_reset_checks`` clears them all; the subclass's ``reset`` calls it)."""

    config: ControllerConfig
    _t_prev: float | None
    _last_ref: Setpoint | None
    rejected_inputs: int
    lost_samples: int
    faults: int
    #: samples whose control law gave no usable torque
    law_faults: int

    def _reset_checks(self) -> None:
        """Forget the last setpoint and sample time; every input and fault counter to 0."""
        self._last_ref = None
        self._t_prev = None
        self.rejected_inputs = 0
        self.faults = 0
        self.law_faults = 0
        self.lost_samples = 0

    def _read_inputs(self, sample: JointSample, ref: Setpoint | None, stale: bool) -> Inputs:
        """The sensor sample and the setpoint, checked (a malformed one is counted in
        rejected_inputs; a missing or malformed setpoint holds the last one, stale)."""
        theta, theta_d, theta_dd, q_meas = (
            _vec3(getattr(sample, n, None))
            for n in ("position", "velocity", "acceleration", "effort")
        )
        if theta is None or theta_d is None or theta_dd is None or q_meas is None:
            self.rejected_inputs += 1
            raise InputHold(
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
                raise InputHold("no setpoint yet", True)
            ref, stale = self._last_ref, True
        return Inputs(theta, theta_d, theta_dd, q_meas, ref, stale)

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


class Controller(InputChecks):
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
            name: OUTER_LOOPS[name](config) for name in sorted(OUTER_LOOPS)
        }
        self.fuzzy = cast(RuleCoupledFuzzyPD, self.outer_loops["fuzzy"])
        pd = cast(LinearPD, self.outer_loops["pd"])
        afc = config.afc_params()
        tol, max_iter, max_step, max_jump, dk_check = model.direct_kinematics_settings()
        fz = self.fuzzy
        g = fz._grid.shape[0]
        ie_arrays = InertiaEstimator.contraction_arrays(config.inertia_estimator_params())
        # every array the step reads or writes, in one float buffer (and one int buffer): the
        # compiled step (controller_step) takes three arrays for all of them
        self._f, self._lay, v = _pack({
            "p": np.asarray(model.packed, dtype=float), "kp": np.asarray(pd.kp, dtype=float),
            "kd": np.asarray(pd.kd, dtype=float), "s_e": fz.s_e, "s_de": fz.s_de, "s_u": fz.s_u,
            "peaks_e": fz._peaks_e, "peaks_de": fz._peaks_de, "grid": fz._grid,
            "out_mf": fz._out_mf, "afc_inertia": np.asarray(afc.inertia, dtype=float),
            "limit": np.asarray(afc.torque_limit, dtype=float),
            "scalars": np.array([tol, max_step, max_jump, afc.torque_band,
                                 FirstOrderLowPass(afc.cutoff_hz, config.control_period).alpha]),
            "st_pose": np.zeros(3), "st_vel": np.zeros(3), "last_torque": np.zeros(3),
            "afc_y": np.zeros((2, 3)), "tau_d": np.zeros((2, 3)), "block": np.zeros((8, 3)),
            "tau": np.zeros(3), "margins": np.zeros(cf.N_MARGINS),
            "dk_info": np.zeros(cf.DK_INFO_SIZE), "prev_q": ie_arrays[0], "hist": ie_arrays[1],
            "prev_y": ie_arrays[2], "cst": ie_arrays[3], "cprm": ie_arrays[4],
            "ref": np.zeros((3, 3)),
        })
        self._fi = np.zeros(_I_SIZE, dtype=np.int64)
        self._fi[:3] = int(max_iter), int(bool(dk_check)), int(afc.combination == "classic")
        blk = self._block = v["block"]
        #: control_step's fixed inputs (views of the packed buffer)
        self.step_params = StepParams(
            v["p"], float(tol), int(max_iter), float(max_step), float(max_jump), bool(dk_check),
            v["kp"], v["kd"], v["s_e"], v["s_de"], v["s_u"], v["peaks_e"], v["peaks_de"],
            v["grid"], v["out_mf"], afc.combination == "classic", v["afc_inertia"], v["limit"],
            float(afc.torque_band), float(v["scalars"][4]),
        )
        #: the state control_step updates (reset() zeroes it; views of the packed buffers)
        self.step_state = StepState(v["st_pose"], v["st_vel"], v["last_torque"], v["afc_y"],
                                    v["tau_d"], self._fi[3:6])
        #: what control_step wrote (views of the packed buffers)
        self.step_output = StepOutput(blk[_B_POSE], blk[_B_VEL], blk[_B_E], blk[_B_DE],
                                      blk[_B_THDD], v["tau"], blk[_B_TORQUE], v["margins"],
                                      v["dk_info"], self._fi[6:8])
        self.step_scratch = step_work(g)
        #: the IN of the sample (the block's row; control_step's inertia)
        self._inertia = blk[_B_INERTIA]
        self._held_ref = Setpoint(v["ref"][0], v["ref"][1], v["ref"][2])
        self.inertia_estimator = InertiaEstimator(
            config.inertia_estimator_params(), config.control_period,
            arrays=(v["prev_q"], v["hist"], v["prev_y"], v["cst"], v["cprm"]))
        #: the online IN runs inside controller_step ('contraction'), else in Python before it
        self._compiled_estimator = config.aafc_estimator == "contraction"
        self.mode = config.mode if mode is None else mode
        self._spec = _builtin_spec(self.mode)
        self._outer = self.outer_loops[self._spec.outer]
        self.step_mode = step_mode(self._spec, config.fuzzy_inference)
        self.reset()

    # -- lifecycle ---------------------------------------------------------------------------------
    def reset(self, seed_pose: np.ndarray | None = None) -> None:
        """Forget all state. seed_pose (3,): first seed of the direct kinematics (default: the first
        setpoint's pose)."""
        st = self.step_state
        self.inertia_estimator.reset()
        self._inertia[:] = self.inertia_estimator.inertia
        for a in (st.vel, st.last_torque, st.afc_y, st.tau_d, st.flags):
            a[...] = 0
        if seed_pose is not None:
            st.pose[:] = np.asarray(seed_pose, dtype=float)
            st.flags[0] = 1
        self._reset_checks()  # law_faults here: a non-finite torque

    def switch_mode(self, new_mode: str) -> None:
        """Change the control law at run time; pose estimate and AFC/filter states are kept."""
        self._spec = _builtin_spec(new_mode)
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
        if ref is not None and self._compiled_estimator:
            # the usual case, as the nodes and the closed loop call it: float arrays (3,), passed
            # as they are (the kernel checks that they are finite)
            theta, theta_d = getattr(sample, "position", None), getattr(sample, "velocity", None)
            theta_dd, q_meas = getattr(sample, "acceleration", None), getattr(sample, "effort",
                                                                               None)
            pose, vel, acc = (getattr(ref, "pose", None), getattr(ref, "velocity", None),
                              getattr(ref, "acceleration", None))
            if _arrays3(theta, theta_d, theta_dd, q_meas, pose, vel, acc):
                status = controller_step(theta, theta_d, theta_dd, q_meas, pose, vel, acc,
                                         self._f, self._fi, self._lay, self.step_mode, True)
                if status < STEP_SAMPLE_NOT_FINITE:
                    self._last_ref = self._held_ref
                    return self._finish(status, lost, bool(setpoint_stale),
                                        cast(np.ndarray, theta), cast(np.ndarray, theta_d))
        # anything else: the checked inputs (a rejected sample, a missing or malformed setpoint)
        try:
            inputs = self._read_inputs(sample, ref, setpoint_stale)
        except InputHold as hold:
            return self._hold(hold.message, hold.stale, hold.margin)
        if not self._compiled_estimator:  # the online IN of the other estimators, interpreted
            self._inertia[:] = self.inertia_estimator.update(inputs.q_meas, inputs.theta_dd)
        r = inputs.ref
        status = controller_step(inputs.theta, inputs.theta_d, inputs.theta_dd, inputs.q_meas,
                                 r.pose, r.velocity, r.acceleration, self._f, self._fi,
                                 self._lay, self.step_mode, self._compiled_estimator)
        return self._finish(status, lost, inputs.stale, inputs.theta, inputs.theta_d)

    def _finish(self, status: int, lost: int, stale: bool, theta: np.ndarray,
                theta_d: np.ndarray) -> ControlOutput:
        """The ControlOutput of a controller_step that answered ``status`` (its block copied once:
        the output's arrays are the caller's)."""
        m0, m1 = self._f[self._lay[_MARGINS, 0]:self._lay[_MARGINS, 0] + 2].tolist()
        margin = min(m0, m1)
        if status != STEP_OK:
            self.law_faults += status == STEP_TAU_NOT_FINITE
            return self._hold(self._step_failure(status, theta, theta_d), stale,
                              margin if status == STEP_TAU_NOT_FINITE else float("nan"))
        near = not (margin >= self.config.singularity_threshold)
        saturated = bool(self._fi[7])
        message = ""
        if lost or near or saturated:
            messages = [f"{lost} sample(s) lost before this one"] if lost else []
            if near:
                messages.append(f"near singularity (margin {margin:.3g})")
            if saturated:
                messages.append("torque clipped to the limit")
            message = "; ".join(messages)
        blk = self._block.copy()
        return _control_output({
            "mode": self.mode, "torque": blk[_B_TORQUE], "pose_estimate": blk[_B_POSE],
            "velocity_estimate": blk[_B_VEL], "pose_error": blk[_B_E],
            "velocity_error": blk[_B_DE], "disturbance_estimate": blk[_B_DIST],
            "theta_ref_dd": blk[_B_THDD], "saturated": saturated, "fault": False,
            "near_singularity": near, "singularity_margin": margin, "setpoint_stale": stale,
            "rejected_inputs": self.rejected_inputs, "message": message,
            "inertia_estimate": blk[_B_INERTIA],
        })

    def _step_failure(self, status: int, theta: np.ndarray, theta_d: np.ndarray) -> str:
        """The message of a ``control_step`` that stopped with ``status`` (the sample's theta
        and theta'; the state is the one before the step: a failed step does not change it)."""
        out, st = self.step_output, self.step_state
        seed = st.pose.copy() if st.flags[0] else self._held_ref.pose.copy()
        if status == STEP_DK_FAILED:
            exc = direct_kinematics_error(int(out.codes[0]), theta, seed, out.pose,
                                          out.dk_info, self.step_params.dk_max_jump)
            return f"pose estimate failed, last good estimate held: {exc}"
        if status == STEP_DK_NOT_FINITE:
            return "pose estimate failed, last good estimate held: non-finite direct kinematics"
        if status == STEP_TERMS_FAILED:
            exc = control_terms_error(int(out.codes[0]), out.pose, theta_d)
            return f"pose estimate failed, last good estimate held: {exc}"
        if status == STEP_VEL_NOT_FINITE:
            return "velocity estimate not finite (singular J), last good estimate held"
        return "control law gave a non-finite torque, last torque held"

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


#: ControlOutput's (3,) arrays a plug-in law may fill (PluginController reads each; NaN = unknown)
_PLUGIN_ARRAYS = ("pose_estimate", "velocity_estimate", "pose_error", "velocity_error",
                  "disturbance_estimate", "theta_ref_dd", "inertia_estimate")


def _array3(v: Any) -> np.ndarray | None:
    """v as a float array of shape (3,) (NaN allowed: an estimate the law does not make), or
    None."""
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError):
        return None
    return a if a.shape == (3,) else None


def _describe(v: Any) -> str:
    """A short account of a value a law returned (its shape, or its type)."""
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        return f"a {type(v).__name__}"
    return f"{np.array2string(a, precision=4, threshold=6)} (shape {a.shape})"


class PluginController(InputChecks):
    """A plug-in law (a registry mode the compiled step does not serve) behind the fault
    boundary, with the contract of ``Controller`` (``make_controller`` builds it).

    law: its RegisteredLaw; model: the controller's own model; config: the ControllerConfig;
    params: the law's own parameters (None: its schema's defaults). The law object comes from the
    law's factory (``RegisteredLaw.build``) and is ``law``.

    The inputs are checked as the built-in Controller checks them (``InputChecks``: the stamps'
    spacing, a sample with NaN/inf or of the wrong length is rejected and counted in
    ``rejected_inputs``, a malformed or missing setpoint holds the last one): the law sees only
    finite samples (ActuatorSample) and setpoints. Its answer must carry a ``torque`` of three
    finite numbers (a ControlOutput, e.g. ``law_output``; the other (3,) fields of ControlOutput
    are taken when present, NaN otherwise). A step that raises, or returns no such torque, or an
    estimate of another shape, is a law fault: counted in ``law_faults`` (and ``faults``), its
    reason in the output's ``message`` (``last_law_fault`` keeps the latest, ``first_law_fault``
    the first) and the torque is the last good one (``plugin_fault_torque: hold``) or zeros
    (``zero``). A good torque is clipped to ``torque_limit`` (``saturated``). ``mode`` is the
    registered name; ``switch_mode`` only to that name (a plug-in is chosen at start).
    """

    def __init__(self, law: Any, model: ControllerModel, config: ControllerConfig,
                 params: Mapping[str, Any] | None = None):
        self.registered = law
        self.mode: str = law.name
        self.model = model
        self.config = config
        self.params = law.parameters() if params is None else dict(params)
        self._limit = np.asarray(config.torque_limit)
        self.law = law.build(model, config, self.params)
        for name in ("reset", "update"):
            if not callable(getattr(self.law, name, None)):
                raise PluginError(f"controller plug-in {self.mode!r} ('{law.entry_point}'): its "
                                  f"law {type(self.law).__name__} has no {name}() method")
        try:
            params_of_update = list(inspect.signature(self.law.update).parameters.values())
        except (TypeError, ValueError):
            params_of_update = []
        #: the law's update takes setpoint_stale (the contract's keyword; optional for a law)
        self._passes_stale = any(p.name == "setpoint_stale" or p.kind is p.VAR_KEYWORD
                                 for p in params_of_update)
        self.reset()

    def reset(self, seed_pose: np.ndarray | None = None) -> None:
        """Forget all state and reset the law (``law.reset()``). seed_pose: accepted for the
        contract of Controller.reset; a plug-in seeds its own estimates."""
        del seed_pose
        self._reset_checks()
        self.first_law_fault = ""
        self.last_law_fault = ""
        self._last_torque = np.zeros(3)
        self._pose = _NAN3.copy()
        self._vel = _NAN3.copy()
        try:
            self.law.reset()
        except Exception as exc:  # noqa: BLE001 - a plug-in may raise anything
            raise PluginError(f"controller plug-in {self.mode!r} "
                              f"('{self.registered.entry_point}'): reset() raised "
                              f"{type(exc).__name__}: {exc}") from exc

    def switch_mode(self, new_mode: str) -> None:
        """A plug-in runs as the mode it was built for: ControlConfigError for any other."""
        if new_mode != self.mode:
            raise ControlConfigError(
                f"controller mode {self.mode!r} is a plug-in, chosen at start: no run-time switch "
                f"to {new_mode!r}")

    @property
    def pose_estimate(self) -> np.ndarray | None:
        """The law's last finite pose estimate (3,), or None."""
        return self._pose.copy() if _finite3(self._pose) else None

    def update(
        self, t: float, sample: JointSample, ref: Setpoint | None, setpoint_stale: bool = False
    ) -> ControlOutput:
        """One step at time t [s] (Controller.update's contract; see the class docstring)."""
        lost = self._check_sample_time(t)
        try:
            inputs = self._read_inputs(sample, ref, setpoint_stale)
        except InputHold as hold:
            return self._hold(hold.message, hold.stale, self._last_torque)
        clean = ActuatorSample(inputs.theta, inputs.theta_d, inputs.theta_dd, inputs.q_meas)
        try:
            if self._passes_stale:
                out = self.law.update(float(t), clean, inputs.ref, setpoint_stale=inputs.stale)
            else:
                out = self.law.update(float(t), clean, inputs.ref)
        except Exception as exc:  # noqa: BLE001 - the boundary: a plug-in may raise anything
            return self._law_fault(f"raised {type(exc).__name__}: {exc}", inputs.stale)
        raw = getattr(out, "torque", None)
        tau = _vec3(raw)
        if tau is None:
            what = (f"a {type(out).__name__} without a torque" if raw is None
                    else f"the torque {_describe(raw)}")
            return self._law_fault(f"returned {what}, not three finite numbers", inputs.stale)
        arrays = {}
        for name in _PLUGIN_ARRAYS:
            v = getattr(out, name, None)
            a = _NAN3.copy() if v is None else _array3(v)
            if a is None:
                return self._law_fault(f"returned {name} {_describe(v)}, not of shape (3,)",
                                       inputs.stale)
            arrays[name] = a
        torque = np.clip(tau, -self._limit, self._limit)
        saturated = bool((torque != tau).any())
        self._last_torque = torque
        self._pose, self._vel = arrays["pose_estimate"], arrays["velocity_estimate"]
        try:
            margin = float(getattr(out, "singularity_margin", float("nan")))
        except (TypeError, ValueError):
            margin = float("nan")
        law_fault = bool(getattr(out, "fault", False))
        self.faults += law_fault
        messages = [f"{lost} sample(s) lost before this one"] if lost else []
        note = getattr(out, "message", "")
        if isinstance(note, str) and note:
            messages.append(note)
        if saturated:
            messages.append("torque clipped to the limit")
        return ControlOutput(
            mode=self.mode, torque=torque, pose_estimate=arrays["pose_estimate"].copy(),
            velocity_estimate=arrays["velocity_estimate"].copy(),
            pose_error=arrays["pose_error"], velocity_error=arrays["velocity_error"],
            disturbance_estimate=arrays["disturbance_estimate"],
            theta_ref_dd=arrays["theta_ref_dd"], saturated=saturated, fault=law_fault,
            near_singularity=math.isfinite(margin) and margin < self.config.singularity_threshold,
            singularity_margin=margin, setpoint_stale=bool(inputs.stale),
            rejected_inputs=self.rejected_inputs, message="; ".join(messages),
            inertia_estimate=arrays["inertia_estimate"],
        )

    def _law_fault(self, reason: str, stale: bool) -> ControlOutput:
        """The law's step failed: counted, the torque held safe (plugin_fault_torque)."""
        self.law_faults += 1
        zero = self.config.plugin_fault_torque == "zero"
        message = (f"plug-in law {self.mode!r} {reason}; "
                   + ("zero torque sent" if zero else "last good torque held"))
        self.last_law_fault = message
        self.first_law_fault = self.first_law_fault or message
        return self._hold(message, stale, np.zeros(3) if zero else self._last_torque)

    def _hold(self, message: str, stale: bool, torque: np.ndarray) -> ControlOutput:
        """Fallback output (fault = True) with ``torque`` within the limit, the last estimates."""
        self.faults += 1
        tau = np.clip(torque, -self._limit, self._limit)
        return ControlOutput(
            mode=self.mode, torque=tau, pose_estimate=self._pose.copy(),
            velocity_estimate=self._vel.copy(), pose_error=_NAN3.copy(),
            velocity_error=_NAN3.copy(), disturbance_estimate=np.zeros(3),
            theta_ref_dd=_NAN3.copy(), saturated=bool((tau != torque).any()), fault=True,
            near_singularity=False, singularity_margin=float("nan"), setpoint_stale=bool(stale),
            rejected_inputs=self.rejected_inputs, message=message,
        )


def builtin_controller(ctx: LawContext) -> Controller:
    """The factory of the built-in modes (registry entries of ``builtin_modes``): the Controller
    of ``ctx.mode`` on ``ctx.model`` and ``ctx.config``."""
    return Controller(ctx.model, ctx.config, ctx.mode)


def make_controller(
    mode: str,
    model: ControllerModel,
    config: ControllerConfig | None = None,
    params: Mapping[str, Any] | None = None,
) -> Any:
    """The controller of any registered ``mode`` (rrr3_control.registry) on the controller's own
    ``model``: a ``Controller`` for a built-in mode, the plug-in's law behind the fault boundary
    (``PluginController``) otherwise. Both keep the contract: ``reset()``,
    ``update(t, sample, ref, setpoint_stale=False) -> ControlOutput``, ``mode``, ``config``,
    ``rejected_inputs``, ``faults``, ``law_faults``, ``lost_samples``.

    config: ControllerConfig (default: load_controller_config()); params: the law's own
    parameters (``RegisteredLaw.parameters``; None: its schema's defaults). Unknown mode:
    UnknownModeError listing the valid ones; a plug-in that does not load: PluginError.
    """
    law = check_mode(mode)
    config = load_controller_config() if config is None else config
    if law.builtin:
        return law.build(model, config, params)
    return PluginController(law, model, config, params)

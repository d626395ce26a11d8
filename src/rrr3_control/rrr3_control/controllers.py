"""The controller contract (after ros2_control): ``Controller.reset()`` and
``Controller.update(t, sample, ref) -> ControlOutput``, the mode registry and the configuration.

Modes (``CONTROLLERS``):

    rac        linear PD outer loop (Eq. 17), Eq. 7, computed torque through the controller's model
    flrac      fuzzy PD outer loop (two-level tuning), Eq. 7, computed torque
    flrac_afc  fuzzy PD, Eq. 7, AFC (Eq. 32) in series: tau = IN theta_ref'' + tau_d* (classic)
    rac_afc    linear PD, Eq. 7, AFC (ablation)
    flrac_aafc fuzzy PD, Eq. 7, AFC with IN estimated online (inertia_estimation; issue 12)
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

from rrr3_model.errors import ModelError
from rrr3_model.model import ControlTerms
from rrr3_model.schema import Schema, check_fields, file_values, load_schema
from rrr3_model.yaml_files import read_yaml

from . import rac
from .afc import ActiveForceControl, AfcParams
from .errors import ControlConfigError, SamplePeriodError, UnknownModeError
from .fuzzy import FuzzyPDParams, RuleCoupledFuzzyPD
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
    """v as a finite float array of shape (3,), or None."""
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        return None
    if a.shape != (3,) or not _finite3(a):
        return None
    return a


# -- the contract's types ----------------------------------------------------------------------
class ControllerModel(Protocol):
    """What the controller needs of its own model (rrr3_model.model.Rrr3Model provides it)."""

    def direct_kinematics_fast(self, theta: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """pose (3,) [m, m, rad] for theta (3,) [rad], Newton from seed (3,)."""
        ...

    def control_terms(
        self,
        pose: np.ndarray,
        pose_dot: np.ndarray | None = None,
        *,
        theta_dot: np.ndarray | None = None,
    ) -> ControlTerms:
        """J, J_dot, M, C theta' + G, the margins and x' at pose (3,) (one compiled call)."""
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


class _Inputs(NamedTuple):
    """One sample's accepted inputs: theta, theta', theta'' [rad, rad/s, rad/s^2], the measured
    torque [N m] (3,) each; the setpoint used and whether it is a held (stale) one."""

    theta: np.ndarray
    theta_d: np.ndarray
    theta_dd: np.ndarray
    q_meas: np.ndarray
    ref: Setpoint
    stale: bool


class _Estimate(NamedTuple):
    """The pose estimate of one sample: pose, x' (3,), the model terms there, the smaller margin."""

    pose: np.ndarray
    vel: np.ndarray
    terms: ControlTerms
    margin: float


class _Law(NamedTuple):
    """The control law's result: torque (3,) [N m] before the limit, e, e' (3,), theta_ref''."""

    tau: np.ndarray
    e: np.ndarray
    de: np.ndarray
    theta_ref_dd: np.ndarray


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
    (default config.mode). The mode's outer loop is an OuterLoop object (OUTER_LOOPS).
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
        self.fuzzy = self.outer_loops["fuzzy"]
        self.afc = ActiveForceControl(config.afc_params(), config.control_period)
        #: the AFC estimator of the *_aafc modes (IN = the online estimate); both run every step
        self.aafc = ActiveForceControl(config.afc_params(), config.control_period)
        self.inertia_estimator = InertiaEstimator(
            config.inertia_estimator_params(), config.control_period)
        self.mode = config.mode if mode is None else mode
        self._spec = check_mode(self.mode)
        self._outer = self.outer_loops[self._spec.outer]
        self.reset()

    # -- lifecycle ---------------------------------------------------------------------------------
    def reset(self, seed_pose: np.ndarray | None = None) -> None:
        """Forget all state. seed_pose (3,): first seed of the direct kinematics (default: the first
        setpoint's pose)."""
        self.afc.reset()
        self.aafc.reset()
        self.inertia_estimator.reset()
        self._inertia = self.inertia_estimator.inertia
        self._pose = None if seed_pose is None else np.asarray(seed_pose, dtype=float).copy()
        self._vel = np.zeros(3)
        self._last_torque = np.zeros(3)
        self._last_ref: Setpoint | None = None
        self._t_prev: float | None = None
        self.rejected_inputs = 0
        self.faults = 0
        self.lost_samples = 0

    def switch_mode(self, new_mode: str) -> None:
        """Change the control law at run time; pose estimate and AFC/filter states are kept."""
        self._spec = check_mode(new_mode)
        self._outer = self.outer_loops[self._spec.outer]
        self.mode = new_mode

    @property
    def pose_estimate(self) -> np.ndarray | None:
        """Last good pose estimate (3,) or None before the first sample."""
        return None if self._pose is None else self._pose.copy()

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

        Four steps: read the inputs, estimate the pose, run the law, build the output; a step that
        cannot go on answers with the held torque (fault, ``_hold``).
        """
        lost = self._check_sample_time(t)
        try:
            inputs = self._read_inputs(sample, ref, setpoint_stale)
            # the online IN estimate, from the measured torque and acceleration: every mode
            self._inertia = self.inertia_estimator.update(inputs.q_meas, inputs.theta_dd)
            est = self._estimate_pose(inputs)
            law = self._law(inputs, est)
        except _Hold as hold:
            return self._hold(hold.message, hold.stale, hold.margin)
        messages = [f"{lost} sample(s) lost before this one"] if lost else []
        if not (est.margin >= self.config.singularity_threshold):
            messages.append(f"near singularity (margin {est.margin:.3g})")
        tau_sat = np.minimum(np.maximum(law.tau, -self._limit), self._limit)  # = np.clip (finite)
        saturated = bool((tau_sat != law.tau).any())
        if saturated:
            messages.append("torque clipped to the limit")
        self._last_torque = tau_sat
        return self._output(
            tau_sat,
            est.pose,
            est.vel,
            law.e,
            law.de,
            law.theta_ref_dd,
            saturated,
            False,
            est.margin,
            inputs.stale,
            "; ".join(messages),
        )

    def _read_inputs(self, sample: JointSample, ref: Setpoint | None, stale: bool) -> _Inputs:
        """Step 1: the sensor sample and the setpoint, checked (a malformed one is counted in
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

    def _estimate_pose(self, inputs: _Inputs) -> _Estimate:
        """Step 2: the pose by direct kinematics seeded by the previous estimate, x' = J^-1 theta'
        (Eq. 1), and the model terms there; on failure the last good estimate is held."""
        seed = self._pose if self._pose is not None else inputs.ref.pose
        try:
            # compiled kernels, equal to direct_kinematics / jacobian / singularity_margins /
            # jacobian_dot / joint_space_dynamics to rounding (rrr3_model test_fast_paths.py)
            pose = self.model.direct_kinematics_fast(inputs.theta, seed)
            if pose.shape != (3,) or not _finite3(pose):
                raise ValueError("non-finite direct kinematics")
            terms = self.model.control_terms(pose, theta_dot=inputs.theta_d)
            vel = terms.velocity
            margin = float(min(terms.margins[0], terms.margins[1]))
        except (ModelError, ValueError, np.linalg.LinAlgError) as exc:
            self._update_afc_classic_only(inputs.q_meas, inputs.theta_dd)
            raise _Hold(
                f"pose estimate failed, last good estimate held: {exc}", inputs.stale
            ) from None
        if not _finite3(vel):
            self._update_afc_classic_only(inputs.q_meas, inputs.theta_dd)
            raise _Hold(
                "velocity estimate not finite (singular J), last good estimate held", inputs.stale
            )
        self._pose, self._vel = pose, vel
        return _Estimate(pose, vel, terms, margin)

    def _law(self, inputs: _Inputs, est: _Estimate) -> _Law:
        """Step 3: the mode's outer loop (Eq. 17), Eq. 7, computed torque, AFC (Eq. 32) in series
        when the mode has it. The AFC estimate runs in every mode (warm after a switch)."""
        terms, ref = est.terms, inputs.ref
        try:
            e, de = rac.tracking_errors(ref.pose, ref.velocity, est.pose, est.vel)
            acc_ref = rac.resolved_acceleration(ref.acceleration, self._outer(e, de))  # Eq. 17
            theta_ref_dd = rac.joint_reference_acceleration(
                terms.jacobian, terms.jacobian_dot, acc_ref, est.vel
            )  # Eq. 7
            mass = terms.mass
            bias = terms.velocity_torque + terms.gravity_torque
            # AFC estimate from the last step's measured torque and acceleration (Eq. 32),
            # in every mode
            self.afc.update(
                inputs.q_meas, self.afc.nominal_torque(inputs.theta_dd, mass=mass, bias=bias),
                self._last_torque,
            )
            self.aafc.update(
                inputs.q_meas,
                self.aafc.nominal_torque(inputs.theta_dd, mass=mass, bias=bias,
                                         inertia=self._inertia),
                self._last_torque,
            )
            tau_ct = rac.computed_torque(mass, bias, theta_ref_dd)
            if not self._spec.afc:
                tau = tau_ct
            elif self._spec.adaptive:
                tau = self.aafc.command(theta_ref_dd, computed_torque=tau_ct,
                                        inertia=self._inertia)
            else:
                tau = self.afc.command(theta_ref_dd, computed_torque=tau_ct)
        except (ModelError, ValueError, np.linalg.LinAlgError) as exc:
            raise _Hold(f"control law failed: {exc}", inputs.stale, est.margin) from None
        if not _finite3(tau):
            raise _Hold(
                "control law gave a non-finite torque, last torque held", inputs.stale, est.margin
            )
        return _Law(tau, e, de, theta_ref_dd)

    def _hold(self, message: str, stale: bool, margin: float = float("nan")) -> ControlOutput:
        """Fallback output (fault = True): the last good torque within the limit, the last good
        estimate."""
        self.faults += 1
        tau = np.clip(self._last_torque, -self._limit, self._limit)
        pose = self._pose if self._pose is not None else _NAN3
        return self._output(
            tau,
            pose,
            self._vel,
            _NAN3.copy(),
            _NAN3.copy(),
            _NAN3.copy(),
            bool((tau != self._last_torque).any()),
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
        """Step 4, the one place a ControlOutput is built (estimates copied)."""
        return ControlOutput(
            mode=self.mode,
            torque=torque,
            pose_estimate=pose.copy(),
            velocity_estimate=vel.copy(),
            pose_error=e,
            velocity_error=de,
            disturbance_estimate=(
                (self.aafc if self._spec.adaptive else self.afc).disturbance_estimate
                if self._spec.afc else np.zeros(3)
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

    def _update_afc_classic_only(self, q_meas: np.ndarray, theta_dd: np.ndarray) -> None:
        """Keep the AFC estimate current when no pose is available (classic form needs none)."""
        if self.afc.params.combination == "classic":
            self.afc.update(q_meas, self.afc.nominal_torque(theta_dd), self._last_torque)
            self.aafc.update(q_meas, self.aafc.nominal_torque(theta_dd, inertia=self._inertia),
                             self._last_torque)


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

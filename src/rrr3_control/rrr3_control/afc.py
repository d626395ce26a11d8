"""Active force control (Hewit and Burdett; paper Sec. 3.3, Eq. 30-32).

Disturbance estimate from the measured actuator torque Q and the measured joint acceleration
theta'' of the previous sample (Eq. 32):

    classic:      tau_d* = Q - IN theta''                       (IN = diag(0.1, 0.1, 0.1) kg m^2)
    model_based:  tau_d* = Q - (M theta'' + C theta' + G)       (a disturbance observer)

optionally through a first-order low-pass filter (cutoff_hz = 0: off). The two ways of combining
the estimate with the resolved-acceleration command are

    classic (paper Fig. 8, in series):  tau = IN theta_ref'' + tau_d*
    model_based:                        tau = M theta_ref'' + C theta' + G + tau_d*

The classic form does not count the modelled dynamics twice: tau_d* then holds everything beyond
IN theta'' (the rest of the inertia, the velocity terms and the external disturbance), which is
time-delay estimation. Adding the classic tau_d* on top of a full computed torque would apply the
modelled dynamics once through the model and once more through the estimate.

Bounds and anti-windup (docs/robustness.md). Written as a time-delay estimate,
the classic loop is an integrator, tau_k = Q_(k-1) + IN (theta_ref''_k - theta''_(k-1)): its state
is the measured torque. A torque the controller did not command (a stray publisher's burst,
clipped by
the actuators to their limit) would enter that state and be applied again by the controller itself,
decaying only by (1 - IN/M) = 0.89 per step; a 10 ms burst that the plain computed torque rides out
then drives the platform into a singularity. So:

    Q used          = clip(Q, last own command - torque_band, last own command + torque_band),
                      and within +-torque_limit (the actuators cannot apply more)
    tau_d*          = clip(Q used - nominal torque, -torque_limit, +torque_limit)
    command         = IN theta_ref'' + tau_d*, clipped by the controller to +-torque_limit; when it
                      clips, tau_d* is set back to (clipped command - IN theta_ref'')
                      (back-calculation), so the estimate never holds torque the actuators cannot
                      deliver.

In a run where the actuators obey (Q equals the last command, the command stays inside the limit)
none of the bounds acts, and the results are bit-identical to the unbounded estimator.

Sign: the plant obeys M theta'' + C theta' + G = tau + tau_dist. Eq. 32's tau_d* is the torque the
actuators must add, i.e. minus the disturbance. ``disturbance_estimate`` reports -tau_d*, the
estimate of tau_dist in the plant's convention, so that it compares directly with the applied
disturbance (paper Fig. 15).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rrr3_model.jit import interpreted, jitable, njit

from .errors import ControlConfigError

__all__ = [
    "AFC_COMBINATIONS",
    "AfcParams",
    "FirstOrderLowPass",
    "ActiveForceControl",
    "tde_inertia_bound",
    "low_pass_kernel",
    "afc_nominal_kernel",
    "afc_update_kernel",
    "afc_base_kernel",
    "afc_command_kernel",
    "clip_scalar",
]

# The kernels: the AFC's arithmetic on float arrays (3,), written into outputs element by element
# (no temporaries; the clips follow np.minimum / np.maximum's scalar rule). The classes below run
# them interpreted (``rrr3_model.jit.interpreted``: the reference's numbers); the compiled closed
# loop (rrr3_study.fast_loop) runs them compiled. One source for both.


@jitable
def low_pass_kernel(y: Any, u: Any, alpha: float) -> Any:
    """One step of ``FirstOrderLowPass`` from the state y: y + alpha (u - y), on floats or float
    arrays alike (``FirstOrderLowPass`` on (3,) arrays, ``afc_update_kernel`` element by
    element)."""
    return y + alpha * (u - y)


@jitable
def _maximum(a: float, b: float) -> float:
    """np.maximum of two floats (a NaN wins), without an array."""
    return a if (a >= b or a != a) else b


@jitable
def _minimum(a: float, b: float) -> float:
    """np.minimum of two floats (a NaN wins), without an array."""
    return a if (a <= b or a != a) else b


@jitable
def clip_scalar(v: float, lim: float) -> float:
    """np.clip(v, -lim, lim) of one float (np.minimum(np.maximum(v, -lim), lim): a NaN wins)."""
    return _minimum(_maximum(v, -lim), lim)


@njit
def afc_nominal_kernel(classic: bool, inertia: np.ndarray, theta_dd: np.ndarray, mass: np.ndarray,
                       bias: np.ndarray, out: np.ndarray) -> None:
    """``ActiveForceControl.nominal_torque`` into out (3,): IN theta'' (classic) or
    M theta'' + bias (numpy's product)."""
    if classic:
        for j in range(3):
            out[j] = inertia[j] * theta_dd[j]
        return
    np.dot(mass, theta_dd, out)
    for j in range(3):
        out[j] += bias[j]


@jitable
def _used_torque(q: np.ndarray, commanded: np.ndarray, use_band: bool, lim: np.ndarray, band: float,
                 j: int) -> float:
    """The measured torque of joint j bounded to commanded +- band (use_band) and to +-lim."""
    if use_band:
        lo = _maximum(commanded[j] - band, -lim[j])
        hi = _minimum(commanded[j] + band, lim[j])
    else:
        lo = -lim[j]
        hi = lim[j]
    return _minimum(_maximum(q[j], lo), hi)


@njit
def afc_update_kernel(q: np.ndarray, nominal: np.ndarray, commanded: np.ndarray, use_band: bool,
                      lim: np.ndarray, band: float, alpha: float, y: np.ndarray, y_valid: bool,
                      estimate: np.ndarray) -> tuple[bool, bool]:
    """``ActiveForceControl.update`` (Eq. 32 with the bounds of the module docstring) in place:
    y (3,) the low-pass state (used if y_valid), estimate (3,) tau_d* [N m] (left as it is when
    the raw estimate is not finite). q, nominal, commanded, lim (3,) [N m]; use_band: bound Q to
    commanded +- band. Returns (the filter state's validity, a bound acted). Element by element,
    the operations of np.clip / np.minimum / np.maximum on (3,) arrays, without temporaries."""
    for j in range(3):
        if not math.isfinite(_used_torque(q, commanded, use_band, lim, band, j) - nominal[j]):
            return y_valid, False
    acted = False
    for j in range(3):
        q_used = _used_torque(q, commanded, use_band, lim, band, j)
        raw = q_used - nominal[j]
        est = low_pass_kernel(y[j], raw, alpha) if y_valid else raw
        y[j] = est
        bounded = clip_scalar(est, lim[j])
        estimate[j] = bounded
        acted = acted or bounded != est or q_used != q[j]
    return True, acted


@njit
def afc_base_kernel(classic: bool, inertia: np.ndarray, theta_ref_dd: np.ndarray,
                    computed_torque: np.ndarray, out: np.ndarray) -> None:
    """The AFC command's base torque into out (3,): IN theta_ref'' (classic) or the computed
    torque."""
    for j in range(3):
        out[j] = inertia[j] * theta_ref_dd[j] if classic else computed_torque[j]


@njit
def afc_command_kernel(base: np.ndarray, estimate: np.ndarray, lim: np.ndarray,
                       tau: np.ndarray) -> bool:
    """``ActiveForceControl.command`` from its base torque (3,): writes tau (3,) = base + tau_d*
    unclipped and returns whether it back-calculated; when tau exceeds +-lim (and is finite)
    estimate (3,) is set back in place so that the clipped torque equals base + tau_d*."""
    clipped = False
    for j in range(3):
        tau[j] = base[j] + estimate[j]
        clipped = clipped or clip_scalar(tau[j], lim[j]) != tau[j]
    if clipped and (
        math.isfinite(tau[0]) and math.isfinite(tau[1]) and math.isfinite(tau[2])
    ):
        # back-calculation: keep only what the actuators deliver
        for j in range(3):
            estimate[j] = clip_scalar(clip_scalar(tau[j], lim[j]) - base[j], lim[j])
        return True
    return False

AFC_COMBINATIONS = ("classic", "model_based")


@dataclass(frozen=True)
class AfcParams:
    """AFC parameters (no defaults: built by ``ControllerConfig.afc_params`` from controller.yaml's
    afc_inertia, afc_combination, afc_cutoff_hz).

    inertia: diagonal of IN, shape (3,) [kg m^2] (paper: 0.1 each).
    combination: 'classic' (tau = IN theta_ref'' + tau_d*) or 'model_based' (disturbance observer).
    cutoff_hz: first-order low-pass on tau_d* [Hz]; 0 switches the filter off.
    torque_limit: the actuators' limit per joint, shape (3,) [N m] (controller.yaml torque_limit):
    bound of the measured torque used, of tau_d* and of the AFC torque.
    torque_band: how far the measured torque may depart from the controller's own last command
    before it is bounded (anti-windup against torques the controller did not command) [N m], >= 0.
    """

    inertia: tuple[float, float, float]
    combination: str
    cutoff_hz: float
    torque_limit: tuple[float, float, float]
    torque_band: float

    def __post_init__(self) -> None:
        v = np.asarray(self.inertia, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
            raise ControlConfigError(
                f"AFC: inertia must be three positive numbers [kg m^2], got {self.inertia!r}"
            )
        object.__setattr__(self, "inertia", tuple(float(a) for a in v))
        if self.combination not in AFC_COMBINATIONS:
            raise ControlConfigError(
                f"AFC: combination {self.combination!r} is not one of {AFC_COMBINATIONS}"
            )
        c = float(self.cutoff_hz)
        if not np.isfinite(c) or c < 0:
            raise ControlConfigError(
                f"AFC: cutoff_hz must be >= 0 (0 = off), got {self.cutoff_hz!r}"
            )
        object.__setattr__(self, "cutoff_hz", c)
        lim = np.asarray(self.torque_limit, dtype=float)
        if lim.shape != (3,) or not np.all(np.isfinite(lim)) or np.any(lim <= 0):
            raise ControlConfigError(
                f"AFC: torque_limit must be three positive numbers [N m], got {self.torque_limit!r}"
            )
        object.__setattr__(self, "torque_limit", tuple(float(a) for a in lim))
        try:
            band = float(self.torque_band)
        except (TypeError, ValueError):
            band = float("nan")
        if not (math.isfinite(band) and band >= 0):
            raise ControlConfigError(
                f"AFC: torque_band must be a number >= 0 [N m], got {self.torque_band!r}"
            )
        object.__setattr__(self, "torque_band", band)


class FirstOrderLowPass:
    """Discrete first-order low-pass y_k = y_(k-1) + a (u_k - y_(k-1)), a = 1 - exp(-2 pi f_c dt)
    (exact discretisation of 1 / (1 + s / (2 pi f_c)) for a held input). cutoff_hz = 0: y_k = u_k.

    Signals of shape (3,); the first sample after reset() initialises the state (no start-up
    transient).
    """

    def __init__(self, cutoff_hz: float, dt: float):
        if not (np.isfinite(dt) and dt > 0):
            raise ControlConfigError(f"low-pass: dt must be positive, got {dt!r}")
        self.alpha = 1.0 if cutoff_hz == 0 else float(1.0 - np.exp(-2.0 * np.pi * cutoff_hz * dt))
        self._y: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the state."""
        self._y = None

    @property
    def state(self) -> np.ndarray | None:
        """Last output, shape (3,), or None after reset."""
        return None if self._y is None else self._y.copy()

    def __call__(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if self._y is None:
            self._y = u.copy()
        else:
            self._y = interpreted(low_pass_kernel)(self._y, u, self.alpha)
        return self._y.copy()


class ActiveForceControl:
    """The AFC loop's estimator (Eq. 32) with its optional filter.

    ``update(q_measured, nominal_torque)`` takes the measured actuator torque Q over the last step
    and
    the torque the nominal model explains for the measured motion (IN theta'' for 'classic';
    M theta'' + C theta' + G for 'model_based', see ``nominal_torque``), both shape (3,) [N m], and
    returns tau_d* (Eq. 32), shape (3,) [N m].
    """

    def __init__(self, params: AfcParams, dt: float):
        self.params = params
        self.inertia = np.asarray(params.inertia, dtype=float)
        self._filter = FirstOrderLowPass(params.cutoff_hz, dt)
        self._limit = np.asarray(params.torque_limit, dtype=float)
        self._band = params.torque_band
        self._estimate = np.zeros(3)
        self.bounded_updates = 0

    def reset(self) -> None:
        """Zero estimate, empty filter."""
        self._filter.reset()
        self._estimate = np.zeros(3)
        self.bounded_updates = 0

    @property
    def tau_d_star(self) -> np.ndarray:
        """Current tau_d* (Eq. 32), shape (3,) [N m] (zeros before the first update)."""
        return self._estimate.copy()

    @property
    def disturbance_estimate(self) -> np.ndarray:
        """Estimate of the applied disturbance in the plant's sign convention, -tau_d*, shape (3,)
        [N m]."""
        return -self._estimate

    def nominal_torque(
        self,
        theta_dd: np.ndarray,
        mass: np.ndarray | None = None,
        bias: np.ndarray | None = None,
        inertia: np.ndarray | None = None,
    ) -> np.ndarray:
        """Torque the nominal model explains for the measured acceleration theta_dd (shape (3,)).

        classic: IN theta''; model_based: M theta'' + bias with M shape (3, 3) and
        bias = C theta' + G
        shape (3,), both from the controller's own model. inertia: the diagonal of IN (3,) to use
        instead of the fixed one (the online estimate of the *_aafc modes); None: params.inertia.
        """
        theta_dd = np.asarray(theta_dd, dtype=float)
        out = np.empty(3)
        if self.params.combination == "classic":
            interpreted(afc_nominal_kernel)(
                True, self.inertia if inertia is None else inertia, theta_dd, None, None, out
            )
            return out
        if mass is None or bias is None:
            raise ControlConfigError("AFC model_based: the model's M and C theta' + G are required")
        interpreted(afc_nominal_kernel)(
            False, None, theta_dd, np.asarray(mass), np.asarray(bias), out
        )
        return out

    def update(
        self,
        q_measured: np.ndarray,
        nominal_torque: np.ndarray,
        commanded: np.ndarray | None = None,
    ) -> np.ndarray:
        """Eq. 32: tau_d* = Q - (nominal torque), low-pass filtered, bounded (module docstring);
        returns shape (3,) [N m].

        commanded: the controller's own last command (3,) [N m], the centre of the band the
        measured torque Q is held to (None: no band, only the actuators' limit).
        """
        q = np.asarray(q_measured, dtype=float)
        lim = self._limit
        use_band = commanded is not None
        c = np.asarray(commanded, dtype=float) if use_band else lim
        f = self._filter
        y_valid = f._y is not None
        y = f._y if f._y is not None else np.empty(3)
        estimate = self._estimate.copy()
        y_valid, bounded = interpreted(afc_update_kernel)(
            q, np.asarray(nominal_torque, dtype=float), c, use_band, lim, self._band, f.alpha,
            y, y_valid, estimate,
        )
        if y_valid:
            f._y = y
        self.bounded_updates += int(bounded)
        self._estimate = estimate
        return self._estimate.copy()

    def command(
        self,
        theta_ref_dd: np.ndarray,
        computed_torque: np.ndarray | None = None,
        inertia: np.ndarray | None = None,
    ) -> np.ndarray:
        """The AFC torque: classic IN theta_ref'' + tau_d*; model_based computed_torque + tau_d*.
        When it exceeds +-torque_limit, tau_d* is set back (back-calculation, module docstring) so
        that the clipped torque equals base + tau_d*; the torque is returned unclipped (the
        controller clips it and flags the step saturated).

        theta_ref_dd: shape (3,) [rad/s^2]; computed_torque: M theta_ref'' + C theta' + G,
        shape (3,).
        inertia: IN's diagonal (3,) instead of the fixed one (None: params.inertia).
        A non-finite base torque is returned unbounded (the controller's fault path handles it).
        """
        classic = self.params.combination == "classic"
        if not classic and computed_torque is None:
            raise ControlConfigError("AFC model_based: the computed torque is required")
        base = np.empty(3)
        interpreted(afc_base_kernel)(
            classic,
            self.inertia if inertia is None else inertia,
            np.asarray(theta_ref_dd, dtype=float),
            None if classic else np.asarray(computed_torque, dtype=float),
            base,
        )
        estimate = self._estimate.copy()
        tau = np.empty(3)
        back = interpreted(afc_command_kernel)(base, estimate, self._limit, tau)
        self._estimate = estimate
        self.bounded_updates += int(back)
        return tau


def tde_inertia_bound(mass_matrices: np.ndarray) -> float:
    """The largest IN (= c I, scalar c [kg m^2]) for which the classic AFC's time-delay estimate is
    stable at every given joint-space inertia matrix M (shape (N, 3, 3) or (3, 3)) [kg m^2].

    With the actuators obeying, the estimate's error obeys e_(k+1) = (I - IN M^-1) e_k; its
    eigenvalues are 1 - c / lambda_i(M), inside the unit circle iff 0 < c < 2 lambda_i(M). So the
    bound is 2 min_i lambda_i(M) over the matrices (docs/robustness.md).
    """
    m = np.asarray(mass_matrices, dtype=float).reshape(-1, 3, 3)
    lam = np.linalg.eigvalsh(0.5 * (m + np.transpose(m, (0, 2, 1))))
    return float(2.0 * lam.min())

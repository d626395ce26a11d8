"""Online estimation of the AFC's estimated inertia IN (docs/adaptive-afc.md).

The paper takes IN = diag(0.1, 0.1, 0.1) kg m^2 from trial runs and names "intelligent methods"
as the alternative. Here IN = c I comes from what the AFC already measures, the actuator torque
Q_k (applied over the step that ended at t_k) and the joint acceleration a_k, without the model.

The classic AFC is a time-delay estimator (TDE). With the actuators obeying, its error follows
e_(k+1) = (I - IN M^-1) e_k: the eigenvalues are 1 - c / lambda_i(M), so the loop contracts iff
0 < c < 2 lambda_min(M), and for c > lambda_min the fastest mode alternates in sign each step.

    contraction (default)  the measured-contraction tuner. c is held for a stair of stair_samples
              samples. Over the stair, y_k = (-1)^k (Q_k - 2 Q_(k-1) + Q_(k-2)) turns the
              alternating TDE mode (-|rho|)^k into the geometric |rho|^k, while the slow signals
              (path, disturbance up to 200 rad/s) stay alternating; rho = sum y_k y_(k-1) /
              sum y_(k-1)^2. At the stair's end, rho > 0 (an alternating mode: c > lambda_min)
              gives lambda_min = c / (1 + rho), measured by the loop itself, and c = 2 kappa
              lambda_min; otherwise c grows by step_factor (tracking_factor once a mode has been
              measured). A stair ends at once when the mode grows (rho > 1). step_factor <= 2 kappa,
              so a stair from c < lambda_min ends below 2 kappa lambda_min. Until a mode has been
              measured the stairs after the first are start_stair_samples long (default 4; 6: all
              stairs alike). Pooled (pool_forgetting > 0; default 0.95; 0: off):
              1 + rho_j = c_j / lambda_min for every stair j, so the
              sums of the stairs that measured an alternating mode (rho_j > 0) are pooled,
              weighted by their energy and with forgetting per pooled stair, into one least-squares
              lambda_min = sum c_j SYY_j / sum (SXY_j + SYY_j), a convex combination of the
              stairs' own c_j / (1 + rho_j); rho = c / lambda_min - 1 then drives the rule above.
              A stair with its own rho > 1 and an energy above pool_loud_factor times the pool's
              mean acts on its own rho when that is the larger. The pool keeps one noisy stair
              from setting c. First growth (start_step_factor in [1, 2]; default 2; 0: off,
              the step_factor): until a mode has been measured c grows by it
              per stair, a stair from below lambda_min then ends below 2 lambda_min, inside the
              region (without the margin kappa). Optional back-off
              (backoff < 1): after a growing mode at c, c <= cap = backoff c, the cap released by
              backoff_release per stair; it only lowers c.
    diagonal  the measured-contraction tuner per joint: IN = diag(d_1, d_2, d_3), the stairs
              shared, each d_i set from joint i's own y_i (its own rho_i, pooled per joint on the
              stairs where it is > 0) as c above, the three factors of a stair kept within
              shape_spread gamma < 1 / kappa of each other (``diagonal_kernel``;
              docs/adaptive-afc.md, the diagonal case).
    rls       recursive least squares with forgetting lam on the increments dQ_k = M dA_k + dh_k
              (dA_k = a_k - a_(k-1), h = C theta' + G - tau_dist):
                  g = P dA / (lam + dA' P dA);  W += (dQ - W dA) g';  P = (P - g dA' P) / lam,
              trace(P) <= covariance_max; then IN = project_inertia(W)
    gradient  normalised gradient (NLMS): W += mu (dQ - W dA) dA' / (eps + dA' dA), then the same
    schedule  not an estimator but a reference for studies: IN = initial_inertia for the first
              schedule_steps samples, then schedule_inertia I (a value known beforehand, e.g. the
              best fixed IN of a case): what the samples spent at the start cost when the IN
              to switch to is known (docs/adaptive-afc.md; a climb through intermediate INs
              can do better than holding and jumping, so this is a reference, not a bound).
    climb     the same kind of reference: the fastest climb the contraction argument admits,
              stopped at schedule_inertia known beforehand: c = mean(initial_inertia) for the
              first stair (stair_samples), then x start_step_factor (step_factor if 0) per
              start_stair_samples samples, capped at schedule_inertia. It measures nothing.

The regressions update only when |dA| >= excitation_min. In closed loop under a disturbance they are
biased: the AFC makes dQ follow the disturbance while dA stays small, so the disturbed joint's
inertia comes out several times too large (docs/adaptive-afc.md); the contraction tuner measures
the quantity the stability depends on instead. c is always within [inertia_min, inertia_max].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rrr3_model.jit import interpreted, jitable, njit

from .errors import ControlConfigError

__all__ = ["INERTIA_ESTIMATORS", "REFERENCE_ESTIMATORS", "InertiaEstimatorParams",
           "InertiaEstimator", "project_inertia", "convergence_time", "contraction_kernel",
           "CONTRACTION_STATE_SIZE", "contraction_settings", "contraction_inertia",
           "diagonal_kernel", "reference_kernel", "estimator_kernel", "JOINT_STATE_SIZE",
           "COMPILED_ESTIMATORS"]

INERTIA_ESTIMATORS = ("contraction", "diagonal", "rls", "gradient", "schedule", "climb")
#: the estimators with a compiled kernel (``estimator_kernel``: the fast loop runs them)
COMPILED_ESTIMATORS = ("contraction", "diagonal", "schedule", "climb")
#: the entries of INERTIA_ESTIMATORS that measure nothing (references for studies)
REFERENCE_ESTIMATORS = ("schedule", "climb")


@dataclass(frozen=True)
class InertiaEstimatorParams:
    """Parameters (no defaults: built by ``ControllerConfig.inertia_estimator_params`` from
    controller.yaml's aafc_* entries).

    estimator: 'rls' or 'gradient'; initial_inertia (3,) [kg m^2]: the starting IN (the AFC's
    afc_inertia), also the starting estimate of M (diagonal); forgetting: RLS factor lam in (0, 1];
    initial_covariance: RLS P_0 = p0 I [kg^-2 m^-4 s^-4 ... as (rad/s^2)^-2]; covariance_max:
    bound of trace(P); gradient_gain: NLMS step mu in (0, 2); excitation_min: dead zone on |dA|
    [rad/s^2]; contraction_margin kappa in (0, 1); inertia_min, inertia_max: bounds of c [kg m^2];
    step_factor, tracking_factor, stair_samples: the contraction tuner's stairs; backoff in (0, 1]
    (1: off) and backoff_release >= 1: the cap of the contraction tuner (c <= a cap set to backoff
    x the c at which a growing mode was measured, raised by backoff_release per stair);
    start_stair_samples >= 4: the stairs' length until a mode has been measured; pool_forgetting
    in [0, 1) (0: off) and pool_loud_factor > 0: the pooled measurement (module docstring);
    start_step_factor 0 (off: step_factor) or in [1, 2]: the growth per stair until a mode has
    been measured; schedule_steps >= 0 and schedule_inertia > 0 [kg m^2]: the 'schedule'
    reference. The defaults of start_stair_samples .. start_step_factor are controller.yaml's
    (4, 0.95 and 2: the best settings of the adaptive-AFC study); start_stair_samples = 6 with
    pool_forgetting = 0 and start_step_factor = 0 is the tuner without them.
    """

    estimator: str
    initial_inertia: tuple[float, float, float]
    forgetting: float
    initial_covariance: float
    covariance_max: float
    gradient_gain: float
    excitation_min: float
    contraction_margin: float
    inertia_min: float
    inertia_max: float
    step_factor: float
    tracking_factor: float
    stair_samples: int
    backoff: float = 1.0
    backoff_release: float = 1.0
    start_stair_samples: int = 4
    pool_forgetting: float = 0.95
    pool_loud_factor: float = 20.0
    start_step_factor: float = 2.0
    schedule_steps: int = 0
    schedule_inertia: float = 0.6
    shape_spread: float = 1.05

    def __post_init__(self) -> None:
        if self.estimator not in INERTIA_ESTIMATORS:
            raise ControlConfigError(
                f"AAFC: estimator {self.estimator!r} is not one of {INERTIA_ESTIMATORS}")
        v = np.asarray(self.initial_inertia, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
            raise ControlConfigError(
                "AAFC: initial inertia must be three positive numbers, got "
                f"{self.initial_inertia!r}")
        object.__setattr__(self, "initial_inertia", tuple(float(a) for a in v))
        checks = (
            ("forgetting", lambda x: 0 < x <= 1), ("initial_covariance", lambda x: x > 0),
            ("covariance_max", lambda x: x > 0), ("gradient_gain", lambda x: 0 < x < 2),
            ("excitation_min", lambda x: x >= 0), ("contraction_margin", lambda x: 0 < x < 1),
            ("inertia_min", lambda x: x > 0), ("inertia_max", lambda x: x > 0),
            ("step_factor", lambda x: x >= 1), ("tracking_factor", lambda x: x >= 1),
            ("backoff", lambda x: 0 < x <= 1), ("backoff_release", lambda x: x >= 1),
            ("pool_forgetting", lambda x: 0 <= x < 1), ("pool_loud_factor", lambda x: x > 0),
            ("start_step_factor", lambda x: x == 0 or 1 <= x <= 2),
            ("schedule_inertia", lambda x: x > 0), ("shape_spread", lambda x: x >= 1),
        )
        for name, ok in checks:
            x = float(getattr(self, name))
            if not (math.isfinite(x) and ok(x)):
                raise ControlConfigError(f"AAFC: {name} out of range, got {getattr(self, name)!r}")
            object.__setattr__(self, name, x)
        h = self.stair_samples
        if isinstance(h, bool) or not isinstance(h, (int, float)) or h != int(h) or h < 6:
            raise ControlConfigError(f"AAFC: stair_samples must be an integer >= 6, got {h!r}")
        object.__setattr__(self, "stair_samples", int(h))
        h0 = self.start_stair_samples
        if isinstance(h0, bool) or not isinstance(h0, (int, float)) or h0 != int(h0) or h0 < 4:
            raise ControlConfigError(
                f"AAFC: start_stair_samples must be an integer >= 4, got {h0!r}")
        object.__setattr__(self, "start_stair_samples", int(h0))
        ks = self.schedule_steps
        if isinstance(ks, bool) or not isinstance(ks, (int, float)) or ks != int(ks) or ks < 0:
            raise ControlConfigError(
                f"AAFC: schedule_steps must be an integer >= 0, got {ks!r}")
        object.__setattr__(self, "schedule_steps", int(ks))
        if max(self.step_factor, self.tracking_factor) > 2.0 * self.contraction_margin:
            raise ControlConfigError(
                f"AAFC: step_factor {self.step_factor} and tracking_factor {self.tracking_factor} "
                f"must be <= 2 kappa = {2.0 * self.contraction_margin} (contraction_margin): a "
                f"larger stair could jump from below lambda_min past 2 kappa lambda_min")
        if self.estimator == "diagonal" and self.shape_spread * self.contraction_margin >= 1.0:
            raise ControlConfigError(
                f"AAFC: shape_spread {self.shape_spread} must be < 1 / kappa = "
                f"{1.0 / self.contraction_margin} (contraction_margin): the diagonal tuner's "
                f"corrections could otherwise end past 2 lambda_min")
        if self.inertia_min > self.inertia_max:
            raise ControlConfigError(
                f"AAFC: inertia_min {self.inertia_min} > inertia_max {self.inertia_max}")


def project_inertia(mass_estimate: np.ndarray, kappa: float, lo: float, hi: float) -> np.ndarray:
    """The AFC's IN (3,) [kg m^2] (diagonal c I) from an estimate W (3, 3) of M: c = 2 kappa
    lambda_min((W + W') / 2) clipped to [lo, hi]; lo when the symmetric part is not positive
    definite or not finite. Always lo <= c <= hi and c <= max(lo, 2 kappa lambda_min)."""
    w = np.asarray(mass_estimate, dtype=float)
    if not np.all(np.isfinite(w)):
        return np.full(3, lo)
    lam = float(np.linalg.eigvalsh(0.5 * (w + w.T))[0])
    c = 2.0 * kappa * lam if lam > 0 else lo
    return np.full(3, min(max(c, lo), hi))


#: Layout of the contraction tuner's state vector (``contraction_kernel``): a previous sample
#: exists, parity, samples in the stair, sum y_k y_(k-1), sum y_(k-1)^2, second differences held
#: (0..2), a previous y exists, a mode was measured, c [kg m^2], the last rho, updates, cuts,
#: the back-off's cap on c [kg m^2] (inf: none), the pool's sum (SXY + SYY), sum c SYY and sum SYY
#: (each with forgetting pool_forgetting per pooled stair), the stairs ended, the climb's level
#: before the target's cap [kg m^2] (``reference_kernel``; it counts its samples in the stair's
#: slot).
(_HAS_PREV, _PARITY, _STAIR, _SXY, _SYY, _NHIST, _HAS_Y, _MEASURED, _C, _RHO, _UPDATES, _CUTS,
 _CAP, _POOL_A, _POOL_B, _POOL_S, _STAIRS, _CLIMB) = range(18)
CONTRACTION_STATE_SIZE = 18


@jitable
def _take_sample(q: np.ndarray, a: np.ndarray, prev_q: np.ndarray, hist: np.ndarray,
                 st: np.ndarray) -> int:
    """The tuners' common start of a sample (``contraction_kernel``, ``diagonal_kernel``):
    0 when q or a is not finite (skipped); 1 for the first sample (q kept, nothing else); else 2,
    with dQ = q - prev_q pushed into the two-sample history hist, q kept, the parity flipped and
    the stair's sample count advanced."""
    if not (math.isfinite(q[0]) and math.isfinite(q[1]) and math.isfinite(q[2])
            and math.isfinite(a[0]) and math.isfinite(a[1]) and math.isfinite(a[2])):
        return 0
    had = st[_HAS_PREV] != 0.0
    if had:
        dq = q - prev_q
    prev_q[:] = q
    st[_HAS_PREV] = 1.0
    if not had:
        return 1
    if st[_NHIST] < 2.0:
        hist[int(st[_NHIST])] = dq
        st[_NHIST] += 1.0
    else:
        hist[0] = hist[1]
        hist[1] = dq
    st[_PARITY] = -st[_PARITY]
    st[_STAIR] += 1.0
    return 2


@njit
def contraction_kernel(q: np.ndarray, a: np.ndarray, prev_q: np.ndarray, hist: np.ndarray,
                       prev_y: np.ndarray, st: np.ndarray, prm: np.ndarray) -> bool:
    """One sample of the measured-contraction tuner (``InertiaEstimator`` with estimator
    'contraction'; its arithmetic, run interpreted by the class and compiled by the fast loop).

    q, a (3,) the measured torque [N m] and acceleration [rad/s^2]; state in place: prev_q (3,),
    hist (2, 3) the last two dQ, prev_y (3,), st (CONTRACTION_STATE_SIZE,) (layout above); prm
    (12,) = ``contraction_settings``. Non-finite inputs are skipped (returns False).

    Until a mode has been measured a stair is start_stair_samples prm[8] long, then stair_samples
    prm[0]. With pool_forgetting prm[9] > 0 the rho that sets c is the pooled one (module
    docstring; a loud growing stair, energy > pool_loud_factor prm[10] x the pool's mean, acts on
    its own rho when larger); with prm[9] = 0 each stair acts on its own rho. Until a mode has
    been measured a stair without one grows c by prm[11] (start_step_factor, <= 2; step_factor
    when off); the correction of a measured mode still grows c by at most step_factor.

    With backoff prm[6] < 1, a stair that measures a growing mode (rho > 1) at c sets the cap to
    backoff c, the cap rises by backoff_release prm[7] per stair, and c never exceeds it; with
    backoff = 1 (off) that branch is not taken and the arithmetic is the tuner's without it."""
    taken = _take_sample(q, a, prev_q, hist, st)
    if taken < 2:
        return taken == 1
    if st[_NHIST] == 2.0 and st[_STAIR] > 2.0:
        y = st[_PARITY] * (hist[1] - hist[0])  # demodulated second difference of Q
        if st[_HAS_Y] != 0.0:
            st[_SXY] += y @ prev_y
            st[_SYY] += prev_y @ prev_y
        prev_y[:] = y
        st[_HAS_Y] = 1.0
    stair = st[_STAIR]
    # start_stair_samples until a mode has been measured, except the first stair (the starting IN
    # may be above the bound: its stair is a full one, to see the growing mode)
    length = prm[8] if st[_MEASURED] == 0.0 and st[_STAIRS] > 0.0 else prm[0]
    if stair < length and not (stair >= 6.0 and st[_SXY] > st[_SYY] > 1e-300):
        return True  # a stair ends early when the measured mode grows (rho > 1: not contracting)
    rho = st[_SXY] / st[_SYY] if st[_SYY] > 1e-300 else math.nan
    c = st[_C]
    if prm[9] > 0.0:
        # the pool: 1 + rho_j = c_j / lambda_min for every stair j, so the SYY-weighted least
        # squares over the stairs with rho_j > 0 (forgetting prm[9] per such stair) is
        # lambda_min = B / A, A = sum (SXY_j + SYY_j), B = sum c_j SYY_j (a convex combination of
        # the stairs' c_j / (1 + rho_j)); rho := c / lambda_min - 1 at the current c
        loud = st[_SYY] > prm[10] * (1.0 - prm[9]) * st[_POOL_S]
        st[_POOL_S] = prm[9] * st[_POOL_S] + st[_SYY]
        if st[_SYY] > 1e-300 and rho > 0.0:  # only stairs that measured an alternating mode
            st[_POOL_A] = prm[9] * st[_POOL_A] + (st[_SXY] + st[_SYY])
            st[_POOL_B] = prm[9] * st[_POOL_B] + c * st[_SYY]
        if st[_POOL_B] > 1e-300:
            pooled = c * st[_POOL_A] / st[_POOL_B] - 1.0
            # a loud stair whose own mode grows acts on its own rho when that is the larger
            if not (rho > 1.0 and loud and pooled < rho):
                rho = pooled
    st[_RHO] = rho
    grow = prm[2] if st[_MEASURED] != 0.0 else prm[1]
    if rho > 0.0:
        # an alternating mode: lambda_min = c / (1 + rho), measured; never grow past a stair
        c = min(2.0 * prm[3] * c / (1.0 + rho), c * grow)
        st[_MEASURED] = 1.0
        st[_CUTS] += 1.0
    elif st[_MEASURED] == 0.0:
        # no mode measured yet: start_step_factor prm[11] (<= 2: a stair from below lambda_min
        # ends below 2 lambda_min; prm[11] = step_factor when the option is off)
        c = c * prm[11]
    else:
        c = c * grow
    if prm[6] < 1.0:
        # back off from the last measured growth: a cap only lowers c (never less safe)
        st[_CAP] *= prm[7]
        if rho > 1.0:
            st[_CAP] = min(st[_CAP], prm[6] * st[_C])
        c = min(c, st[_CAP])
    c = min(max(c, prm[4]), prm[5])
    if c != st[_C]:
        st[_UPDATES] += 1.0
    st[_C] = c
    st[_STAIRS] += 1.0
    st[_STAIR] = 0.0
    st[_SXY] = 0.0
    st[_SYY] = 0.0
    st[_HAS_Y] = 0.0
    return True


@jitable
def contraction_inertia(st: np.ndarray) -> float:
    """The IN c [kg m^2] of the contraction tuner's state st (``contraction_kernel``): IN = c I."""
    return st[_C]


#: Layout of the diagonal tuner's per-joint state (``diagonal_kernel``, js (3, JOINT_STATE_SIZE)):
#: sum y_k y_(k-1), sum y_(k-1)^2 of the joint over the stair, its IN d_i [kg m^2], its last rho,
#: its pool's sum (SXY + SYY), sum d SYY and sum SYY.
_J_SXY, _J_SYY, _J_C, _J_RHO, _J_POOL_A, _J_POOL_B, _J_POOL_S = range(7)
JOINT_STATE_SIZE = 7


@njit
def diagonal_kernel(q: np.ndarray, a: np.ndarray, prev_q: np.ndarray, hist: np.ndarray,
                    prev_y: np.ndarray, st: np.ndarray, js: np.ndarray, prm: np.ndarray) -> bool:
    """One sample of the diagonal tuner (``InertiaEstimator`` with estimator 'diagonal'; run
    interpreted by the class and compiled by the fast loop): IN = diag(d_1, d_2, d_3), each d_i
    set by the contraction measurement of joint i's own demodulated torque difference y_i.

    Arguments as ``contraction_kernel``'s, with js (3, JOINT_STATE_SIZE) the per-joint state
    (layout above; d_i in js[i, 2]); st keeps the shared stair (its c and pool entries unused);
    prm = ``contraction_settings`` (prm[13]: shape_spread gamma).

    The stairs are common to the three joints (first stairs, stair_samples, a stair ends at once
    when any joint's mode grows). At a stair's end each joint has its rho_i (its own lag-1 ratio
    over the stair; when that is > 0, its pooled one as in ``contraction_kernel``, per joint). If
    no joint measured an alternating mode (all rho_i <= 0), every d_i grows by the first growth
    (start_step_factor) until a mode has been measured, by tracking_factor after. Otherwise
    f_i = min(2 kappa / (1 + rho_i), grow) for the joints with rho_i > 0, f_i = the smallest of
    those for the others (a joint whose mode is not seen does not grow apart), then every
    f_i <= gamma min_j f_j: the factors differ by at most gamma < 1 / kappa, so after the
    correction the fastest mode contracts with mu <= 2 kappa gamma < 2 (docs/adaptive-afc.md,
    the diagonal case). d_i = clip(f_i d_i, inertia_min, inertia_max)."""
    taken = _take_sample(q, a, prev_q, hist, st)
    if taken < 2:
        return taken == 1
    if st[_NHIST] == 2.0 and st[_STAIR] > 2.0:
        y = st[_PARITY] * (hist[1] - hist[0])  # demodulated second difference of Q, per joint
        if st[_HAS_Y] != 0.0:
            for i in range(3):
                js[i, _J_SXY] += y[i] * prev_y[i]
                js[i, _J_SYY] += prev_y[i] * prev_y[i]
        prev_y[:] = y
        st[_HAS_Y] = 1.0
    stair = st[_STAIR]
    length = prm[8] if st[_MEASURED] == 0.0 and st[_STAIRS] > 0.0 else prm[0]
    growing = False
    for i in range(3):
        if stair >= 6.0 and js[i, _J_SXY] > js[i, _J_SYY] > 1e-300:
            growing = True
    if stair < length and not growing:
        return True  # a stair ends early when a joint's measured mode grows
    rho = np.empty(3)
    for i in range(3):
        r = js[i, _J_SXY] / js[i, _J_SYY] if js[i, _J_SYY] > 1e-300 else math.nan
        if prm[9] > 0.0:
            # joint i's pool, as contraction_kernel's: lambda_i = B / A, a convex combination of
            # its stairs' d_i,j / (1 + rho_i,j) over the stairs with rho_i,j > 0
            loud = js[i, _J_SYY] > prm[10] * (1.0 - prm[9]) * js[i, _J_POOL_S]
            js[i, _J_POOL_S] = prm[9] * js[i, _J_POOL_S] + js[i, _J_SYY]
            if js[i, _J_SYY] > 1e-300 and r > 0.0:
                js[i, _J_POOL_A] = prm[9] * js[i, _J_POOL_A] + (js[i, _J_SXY] + js[i, _J_SYY])
                js[i, _J_POOL_B] = prm[9] * js[i, _J_POOL_B] + js[i, _J_C] * js[i, _J_SYY]
            if js[i, _J_POOL_B] > 1e-300 and r > 0.0:
                # applied only when the joint's own stair saw an alternating mode: one early
                # misreading in a joint's pool cannot hold all three joints
                pooled = js[i, _J_C] * js[i, _J_POOL_A] / js[i, _J_POOL_B] - 1.0
                if not (r > 1.0 and loud and pooled < r):
                    r = pooled
        rho[i] = r
        js[i, _J_RHO] = r
    grow = prm[2] if st[_MEASURED] != 0.0 else prm[1]
    f = np.empty(3)
    mode = rho[0] > 0.0 or rho[1] > 0.0 or rho[2] > 0.0
    if mode:
        # the joints that measured an alternating mode: their own correction; the others follow
        # the smallest of those (a joint whose mode is not seen does not grow apart); then the
        # spread: at most gamma between the joints' factors (the diagonal case's bound)
        f_min = math.inf
        for i in range(3):
            if rho[i] > 0.0:
                f[i] = min(2.0 * prm[3] / (1.0 + rho[i]), grow)
                f_min = min(f_min, f[i])
        for i in range(3):
            f[i] = min(f[i], prm[13] * f_min) if rho[i] > 0.0 else f_min
        st[_MEASURED] = 1.0
        st[_CUTS] += 1.0
    else:
        for i in range(3):
            f[i] = prm[11] if st[_MEASURED] == 0.0 else grow
    changed = False
    for i in range(3):
        d = min(max(js[i, _J_C] * f[i], prm[4]), prm[5])
        changed = changed or d != js[i, _J_C]
        js[i, _J_C] = d
        js[i, _J_SXY] = 0.0
        js[i, _J_SYY] = 0.0
    if changed:
        st[_UPDATES] += 1.0
    st[_STAIRS] += 1.0
    st[_STAIR] = 0.0
    st[_HAS_Y] = 0.0
    return True


@njit
def reference_kernel(st: np.ndarray, js: np.ndarray, prm: np.ndarray) -> None:
    """One sample of a reference that measures nothing (module docstring; run interpreted by
    ``InertiaEstimator`` and compiled by the fast loop), on the tuners' state: st[_STAIR] counts
    the samples (k, this one's index), prm = ``contraction_settings``.

    prm[12] = 2, 'climb': IN = c I, c in st[_C] (the start's mean within the bounds), its level
    before the cap in st[_CLIMB]; at k = stair_samples prm[0] + j start_stair_samples prm[8]
    (j = 0, 1, ...) the level grows by the first growth prm[11] while below the target
    schedule_inertia prm[14], and c = min(level, target) within [inertia_min, inertia_max].
    prm[12] = 3, 'schedule': IN per joint in js[:, _J_C] (the start as given), at k =
    schedule_steps prm[15] set to the target within the bounds."""
    k = st[_STAIR]
    st[_STAIR] = k + 1.0
    if prm[12] == 2.0:
        if k >= prm[0] and (k - prm[0]) % prm[8] == 0.0:
            # a stair ends: one growth step, until the target
            if st[_CLIMB] < prm[14]:
                st[_CLIMB] *= prm[11]
            c = min(max(min(st[_CLIMB], prm[14]), prm[4]), prm[5])
            if c != st[_C]:
                st[_C] = c
                st[_UPDATES] += 1.0
    elif k == prm[15]:
        c = min(max(prm[14], prm[4]), prm[5])
        for j in range(3):
            js[j, _J_C] = c
        st[_UPDATES] += 1.0


@njit
def estimator_kernel(q: np.ndarray, a: np.ndarray, prev_q: np.ndarray, hist: np.ndarray,
                     prev_y: np.ndarray, st: np.ndarray, js: np.ndarray, prm: np.ndarray,
                     inertia: np.ndarray) -> bool:
    """One sample of the compiled estimator prm[12] selects (0: ``contraction_kernel``, IN = c I;
    1: ``diagonal_kernel``; 2, 3: ``reference_kernel``, the 'climb' and 'schedule' references),
    its IN (3,) [kg m^2] written into inertia."""
    if prm[12] >= 2.0:
        reference_kernel(st, js, prm)
        for j in range(3):
            inertia[j] = st[_C] if prm[12] == 2.0 else js[j, _J_C]
        return True
    if prm[12] == 1.0:
        ok = diagonal_kernel(q, a, prev_q, hist, prev_y, st, js, prm)
        for j in range(3):
            inertia[j] = js[j, _J_C]
        return ok
    ok = contraction_kernel(q, a, prev_q, hist, prev_y, st, prm)
    for j in range(3):
        inertia[j] = st[_C]
    return ok


#: the compiled estimator's code in ``contraction_settings`` (``estimator_kernel``; 0 else)
_KERNEL_CODES = {"diagonal": 1.0, "climb": 2.0, "schedule": 3.0}


def contraction_settings(params: InertiaEstimatorParams) -> np.ndarray:
    """The parameter vector (16,) of ``contraction_kernel``: stair_samples, step_factor,
    tracking_factor, contraction_margin, inertia_min, inertia_max, backoff, backoff_release,
    start_stair_samples, pool_forgetting, pool_loud_factor, the first growth (start_step_factor,
    or step_factor when it is 0), the compiled estimator's code (``estimator_kernel``: 1 for
    'diagonal', 2 'climb', 3 'schedule', else 0), shape_spread, schedule_inertia,
    schedule_steps."""
    p = params
    return np.array([p.stair_samples, p.step_factor, p.tracking_factor, p.contraction_margin,
                     p.inertia_min, p.inertia_max, p.backoff, p.backoff_release,
                     p.start_stair_samples, p.pool_forgetting, p.pool_loud_factor,
                     p.start_step_factor if p.start_step_factor > 0 else p.step_factor,
                     _KERNEL_CODES.get(p.estimator, 0.0), p.shape_spread, p.schedule_inertia,
                     p.schedule_steps],
                    dtype=float)


class InertiaEstimator:
    """The online IN (module docstring): one of INERTIA_ESTIMATORS.

    ``update(q_measured, acceleration)`` takes one sample's measured torque Q_k and acceleration
    a_k, shape (3,) each [N m, rad/s^2], and returns the IN to use at this step, shape (3,)
    [kg m^2]. ``mass_estimate`` is W (3, 3) (rls, gradient), ``alternation`` the measured
    |rho| of the fast TDE mode (contraction), ``inertia`` the current IN, ``updates`` the samples
    that changed the estimate, ``cuts`` the contraction estimator's corrections.

    dt: the control period [s] (the climb rate is per second).
    """

    def __init__(self, params: InertiaEstimatorParams, dt: float,
                 arrays: tuple[np.ndarray, ...] | None = None):
        if not (math.isfinite(dt) and dt > 0):
            raise ControlConfigError(f"AAFC: dt must be positive, got {dt!r}")
        self.params = params
        # the contraction tuner's arrays (contraction_kernel's prev_q, hist, prev_y, state,
        # settings), reset in place: the Controller's compiled step updates them where it keeps
        # them (arrays: the shapes of contraction_arrays)
        c_arrays = self.contraction_arrays(params) if arrays is None else arrays
        shapes = [a.shape for a in self.contraction_arrays(params)]
        if [a.shape for a in c_arrays] != shapes:
            raise ControlConfigError(f"AAFC: the tuner's arrays must have the shapes {shapes}")
        self._c_prev_q, self._c_hist, self._c_prev_y, self._cst, self._cprm = c_arrays
        #: the diagonal tuner's per-joint state (``diagonal_kernel``)
        self._js = np.zeros((3, JOINT_STATE_SIZE))
        self.reset()

    @staticmethod
    def contraction_arrays(params: InertiaEstimatorParams) -> tuple[np.ndarray, ...]:
        """New arrays for the contraction tuner (``contraction_kernel``'s prev_q (3,), hist (2, 3),
        prev_y (3,), state (CONTRACTION_STATE_SIZE,), settings (16,) = contraction_settings); the
        state is set by ``reset``."""
        return (np.zeros(3), np.zeros((2, 3)), np.zeros(3), np.zeros(CONTRACTION_STATE_SIZE),
                contraction_settings(params))

    def reset(self) -> None:
        """Back to the start: W = diag(initial_inertia), P = p0 I, IN = c I with c the mean of
        initial_inertia (contraction, climb) or initial_inertia (rls, gradient, schedule), no
        previous sample."""
        p = self.params
        self._w = np.diag(np.asarray(p.initial_inertia, dtype=float))
        self._p = p.initial_covariance * np.eye(3)
        self._prev_q: np.ndarray | None = None
        self._prev_a: np.ndarray | None = None
        # the contraction tuner's state (contraction_kernel); updates also count the regressions'
        self._cst[:] = 0.0
        self._cst[_PARITY] = 1.0
        self._cst[_CAP] = math.inf
        self._cprm[:] = contraction_settings(p)
        self._c_prev_q[:] = 0.0
        self._c_hist[:] = 0.0
        self._c_prev_y[:] = 0.0
        self._js[:] = 0.0
        self._js[:, _J_RHO] = math.nan
        if p.estimator == "diagonal":
            for i in range(3):
                self._js[i, _J_C] = self._within_bounds(p.initial_inertia[i])
            self._inertia = self._js[:, _J_C].copy()
        elif p.estimator in ("contraction", "climb"):
            c = self._within_bounds(float(np.mean(p.initial_inertia)))
            self._cst[_C] = c
            self._cst[_CLIMB] = c  # the climb's level before the target's cap
            self._inertia = np.full(3, c)
        else:
            self._inertia = np.asarray(p.initial_inertia, dtype=float).copy()
            self._js[:, _J_C] = self._inertia  # the schedule's IN per joint (reference_kernel)
        self._cst[_RHO] = float("nan")

    def _within_bounds(self, c: float) -> float:
        """c [kg m^2] kept within [inertia_min, inertia_max]."""
        return min(max(c, self.params.inertia_min), self.params.inertia_max)

    @property
    def measured(self) -> bool:
        """The contraction tuner has measured an alternating mode."""
        return bool(self._cst[_MEASURED])

    @property
    def alternation(self) -> float:
        """The last measured rho of the fast TDE mode (contraction; nan before)."""
        return float(self._cst[_RHO])

    @property
    def joint_alternation(self) -> np.ndarray:
        """The diagonal tuner's last rho per joint (3,) (nan before)."""
        return self._js[:, _J_RHO].copy()

    @property
    def cap(self) -> float:
        """The contraction tuner's back-off cap on c [kg m^2] (inf while none is set)."""
        return float(self._cst[_CAP])

    @property
    def updates(self) -> int:
        """Samples that changed the estimate."""
        return int(self._cst[_UPDATES])

    @property
    def cuts(self) -> int:
        """The contraction tuner's corrections."""
        return int(self._cst[_CUTS])

    @property
    def mass_estimate(self) -> np.ndarray:
        """W, the current estimate of M (3, 3) [kg m^2] (rls, gradient; the start value else)."""
        return self._w.copy()

    @property
    def inertia(self) -> np.ndarray:
        """The current IN (3,) [kg m^2] (contraction: c I from the tuner's state, which the
        Controller's compiled step may have advanced)."""
        if self.params.estimator == "contraction":
            return np.full(3, self._cst[_C])
        return self._inertia.copy()

    def update(self, q_measured: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        """One sample (module docstring); returns IN (3,) [kg m^2]. Non-finite inputs are skipped
        (the previous sample is kept)."""
        q = np.asarray(q_measured, dtype=float)
        a = np.asarray(acceleration, dtype=float)
        if self.params.estimator == "contraction":
            interpreted(contraction_kernel)(
                q, a, self._c_prev_q, self._c_hist, self._c_prev_y, self._cst, self._cprm
            )
            return np.full(3, self._cst[_C])
        if self.params.estimator == "diagonal":
            interpreted(diagonal_kernel)(
                q, a, self._c_prev_q, self._c_hist, self._c_prev_y, self._cst, self._js,
                self._cprm
            )
            self._inertia = self._js[:, _J_C].copy()
            return self._inertia.copy()
        if self.params.estimator in REFERENCE_ESTIMATORS:
            interpreted(reference_kernel)(self._cst, self._js, self._cprm)
            self._inertia = (np.full(3, self._cst[_C]) if self.params.estimator == "climb"
                             else self._js[:, _J_C].copy())
            return self._inertia.copy()
        if not (all(map(math.isfinite, q.tolist())) and all(map(math.isfinite, a.tolist()))):
            return self._inertia.copy()
        prev_q, prev_a = self._prev_q, self._prev_a
        self._prev_q, self._prev_a = q.copy(), a.copy()
        if prev_q is None or prev_a is None:
            return self._inertia.copy()
        self._regression(q - prev_q, a - prev_a)
        return self._inertia.copy()

    def _regression(self, dq: np.ndarray, da: np.ndarray) -> None:
        """rls / gradient on dQ = W dA (module docstring), then the projection."""
        p = self.params
        if math.sqrt(float(da @ da)) < p.excitation_min:
            return
        err = dq - self._w @ da
        if p.estimator == "rls":
            pda = self._p @ da
            g = pda / (p.forgetting + float(da @ pda))
            self._w = self._w + np.outer(err, g)
            pn = (self._p - np.outer(g, pda)) / p.forgetting
            pn = 0.5 * (pn + pn.T)
            tr = float(np.trace(pn))
            self._p = pn * (p.covariance_max / tr) if tr > p.covariance_max else pn
        else:
            self._w = self._w + (p.gradient_gain / (1e-12 + float(da @ da))) * np.outer(err, da)
        self._cst[_UPDATES] += 1.0
        self._inertia = project_inertia(self._w, p.contraction_margin, p.inertia_min,
                                        p.inertia_max)


def convergence_time(t: np.ndarray, inertia: np.ndarray, tol: float = 0.1,
                     final_window: float = 0.5) -> tuple[float, float, float]:
    """(final IN [kg m^2], convergence time [s], fraction outside) of a recorded IN (N,) or (N, 3)
    (first column) over the times t (N,) [s]. The final value is the median over the last
    ``final_window`` s; the convergence time the first t at which |IN - final| <= tol final; the
    fraction outside: of the samples after it, those outside that band (the tuner's stairs move IN
    by a few per cent around its final value). nan, nan, nan for an empty record."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(inertia, dtype=float)
    x = x[:, 0] if x.ndim == 2 else x
    if len(t) == 0:
        return float("nan"), float("nan"), float("nan")
    final = float(np.median(x[t >= t[-1] - final_window]))
    inside = np.abs(x - final) <= tol * abs(final)
    k = int(np.argmax(inside))  # inside is never all False: the median is a sample or between two
    if not inside[k]:
        return final, float("nan"), float("nan")
    return final, float(t[k]), float(1.0 - inside[k:].mean())

"""The online IN estimator: the estimators against independent computations, the
projection's bound, the contraction tuner on a linear time-delay-estimation loop with a known M."""

import dataclasses
from typing import Any

import numpy as np
import pytest

from rrr3_control.controllers import load_controller_config
from rrr3_control.errors import ControlConfigError
from rrr3_control.inertia_estimation import (
    CONTRACTION_STATE_SIZE,
    JOINT_STATE_SIZE,
    InertiaEstimator,
    contraction_settings,
    convergence_time,
    diagonal_kernel,
    estimator_kernel,
    project_inertia,
)

DT = 1e-3
M_TRUE = np.array([[0.859, -0.316, -0.286], [-0.316, 0.900, -0.170], [-0.286, -0.170, 0.835]])


#: the contraction tuner without its start options (first stairs, pooled measurement, first
#: growth: on by default)
PLAIN = {"start_stair_samples": 6, "pool_forgetting": 0.0, "start_step_factor": 0.0}


def _params(**overrides):
    cfg = load_controller_config()
    return dataclasses.replace(cfg.inertia_estimator_params(), **overrides)


#: the default contraction margin kappa (aafc_contraction_margin), which the tuner ends at
KAPPA = _params().contraction_margin


def _increment_data(n=400, seed=3, noise=0.0):
    """Q_k, a_k (n, 3) with Q_k - Q_(k-1) = M (a_k - a_(k-1)) + noise."""
    rng = np.random.default_rng(seed)
    a = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    q = a @ M_TRUE.T + noise * rng.normal(size=(n, 3))
    return q, a


def test_rls_equals_weighted_batch_least_squares():
    """RLS with forgetting lam and P0 = p0 I is the exponentially weighted least squares with the
    prior W0 = diag(initial) and a ridge lam^N / p0 (computed here independently, in one solve)."""
    lam, p0 = 0.98, 10.0
    p = _params(estimator="rls", forgetting=lam, initial_covariance=p0, covariance_max=1e12,
                excitation_min=0.0, initial_inertia=(0.2, 0.3, 0.4))
    est = InertiaEstimator(p, DT)
    q, a = _increment_data(noise=0.05)
    for k in range(len(q)):
        est.update(q[k], a[k])
    dq, da = np.diff(q, axis=0), np.diff(a, axis=0)
    n = len(dq)
    w = lam ** (n - 1 - np.arange(n))
    w0 = np.diag([0.2, 0.3, 0.4])
    ridge = lam ** n / p0
    lhs = (da * w[:, None]).T @ da + ridge * np.eye(3)
    rhs = (da * w[:, None]).T @ dq + ridge * w0.T
    w_batch = np.linalg.solve(lhs, rhs).T
    np.testing.assert_allclose(est.mass_estimate, w_batch, rtol=1e-8, atol=1e-10)
    assert np.abs(est.mass_estimate - M_TRUE).max() < 0.03


def test_gradient_converges_to_the_true_inertia_on_clean_data():
    """NLMS on noiseless increments reaches M; its IN is the projection of M."""
    est = InertiaEstimator(_params(estimator="gradient", gradient_gain=0.5, excitation_min=0.0), DT)
    q, a = _increment_data(n=3000)
    for k in range(len(q)):
        est.update(q[k], a[k])
    np.testing.assert_allclose(est.mass_estimate, M_TRUE, atol=1e-6)
    # and the IN it gives is the projection of that estimate
    lam_min = np.linalg.eigvalsh(M_TRUE)[0]
    np.testing.assert_allclose(est.inertia, 2 * KAPPA * lam_min, rtol=1e-5)


def test_dead_zone_and_non_finite_inputs_leave_the_estimate():
    """Below excitation_min and for NaN inputs the regression does not move."""
    est = InertiaEstimator(_params(estimator="rls", excitation_min=1.0), DT)
    w0 = est.mass_estimate
    est.update(np.zeros(3), np.zeros(3))
    est.update(np.ones(3), np.full(3, 0.1))  # |dA| < 1: dead zone
    est.update(np.full(3, np.nan), np.ones(3))
    np.testing.assert_array_equal(est.mass_estimate, w0)
    assert est.updates == 0


def test_projection_keeps_the_bound():
    """lo <= c <= hi and c <= max(lo, 2 kappa lambda_min) for random estimates; lo if not > 0."""
    rng = np.random.default_rng(5)
    for _ in range(500):
        w = rng.normal(size=(3, 3)) * rng.uniform(0.01, 3.0)
        kappa, lo, hi = rng.uniform(0.05, 0.99), 0.05, 2.0
        c = project_inertia(w, kappa, lo, hi)
        lam = np.linalg.eigvalsh(0.5 * (w + w.T))[0]
        assert c.shape == (3,) and np.all(c == c[0])
        assert lo <= c[0] <= hi
        assert c[0] <= max(lo, 2 * kappa * lam) + 1e-15
    assert project_inertia(np.full((3, 3), np.nan), 0.9, 0.05, 2.0)[0] == 0.05
    assert project_inertia(-np.eye(3), 0.9, 0.05, 2.0)[0] == 0.05


def _tde_loop(est, mass, steps, rng, h_amp=0.0, noise=0.0, c_fixed=None):
    """A linear time-delay-estimation loop: the plant M a_k = Q_k - h_k (Q_k = the last command),
    the classic AFC command tau_k = c r_k + Q_k - c a_k (r = 0: regulation), the estimator fed
    (Q_k, a_k). Returns the IN applied per step and the command norms."""
    q = np.zeros(3)
    cs, taus = [], []
    for k in range(steps):
        h = h_amp * np.array([np.sin(50 * k * DT), 0.3, -0.2])
        a = np.linalg.solve(mass, q - h) + noise * rng.normal(size=3)
        c = est.update(q, a) if c_fixed is None else np.full(3, c_fixed)
        tau = q - c * a
        cs.append(c[0])
        taus.append(np.linalg.norm(tau))
        q = tau + (1e-3 * rng.normal(size=3) if k == 0 else 0.0)
    return np.array(cs), np.array(taus)


MASSES = (M_TRUE, 2.5 * M_TRUE, np.diag([0.4, 1.0, 1.5]))


@pytest.mark.parametrize("start", [0.05, 0.3, 1.0])
@pytest.mark.parametrize("mass", MASSES)
def test_contraction_tuner_measures_lambda_min(start, mass):
    """On the linear TDE loop with a known M, excited once (a 1e-3 N m kick), the tuner ends at
    2 kappa lambda_min (0.5 %) from below and from above the stability bound 2 lambda_min, and the
    applied IN is above 2 lambda_min only in the first stairs (< 2 % of the steps)."""
    lam_min = np.linalg.eigvalsh(mass)[0]
    est = InertiaEstimator(_params(estimator="contraction", initial_inertia=(start,) * 3,
                                   **PLAIN), DT)
    cs, taus = _tde_loop(est, mass, 1000, np.random.default_rng(1))
    assert est.measured and est.cuts >= 1
    np.testing.assert_allclose(cs[-1], 2 * KAPPA * lam_min, rtol=0.005)
    assert (cs > 2 * lam_min).mean() < 0.02
    assert taus.max() < 0.05  # the kick never grew


@pytest.mark.parametrize("mass", MASSES)
def test_contraction_tuner_under_a_smooth_disturbance_stays_bounded(mass):
    """With a 50 rad/s disturbance the measurement is biased toward a larger lambda_min (the
    disturbance's demodulated content; docs/adaptive-afc.md): the IN then hugs the bound, median
    within [1.7, 2.1] lambda_min, and the loop stays bounded (the command stays at the torque
    that cancels h, |h| <= 1.06 N m)."""
    lam_min = np.linalg.eigvalsh(mass)[0]
    est = InertiaEstimator(_params(estimator="contraction", initial_inertia=(0.05,) * 3), DT)
    cs, taus = _tde_loop(est, mass, 1500, np.random.default_rng(2), h_amp=1.0)
    assert 1.7 * lam_min <= np.median(cs[500:]) <= 2.1 * lam_min
    assert np.isfinite(taus).all() and taus[100:].max() < 1.5


def test_stair_factor_is_refused_above_two_kappa():
    """A stair factor above 2 kappa (the argument's condition) and unknown estimators refused."""
    with pytest.raises(ControlConfigError, match="2 kappa"):
        _params(step_factor=1.9, contraction_margin=0.9)
    with pytest.raises(ControlConfigError, match="estimator"):
        _params(estimator="fuzzy")


def test_convergence_time():
    """First entry into the 10 % band, final value, the fraction outside afterwards."""
    t = np.arange(1000) * DT
    x = np.where(t < 0.2, 0.1, 0.6)
    x[700] = 0.9  # one excursion after convergence
    final, tc, outside = convergence_time(t, x)
    assert final == 0.6 and tc == pytest.approx(0.2) and outside == pytest.approx(1 / 800)
    assert convergence_time(t, np.full(1000, 0.3)) == (0.3, 0.0, 0.0)


def test_backoff_off_leaves_the_tuner_unchanged():
    """aafc_backoff = 1 (the default) is the tuner without back-off, whatever the release."""
    runs = []
    for over in ({}, {"backoff": 1.0, "backoff_release": 1.5}):
        est = InertiaEstimator(_params(estimator="contraction", initial_inertia=(0.05,) * 3,
                                       **over), DT)
        runs.append(_tde_loop(est, M_TRUE, 600, np.random.default_rng(2), h_amp=1.0)[0])
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.parametrize("release", [1.0, 1.01])
def test_backoff_caps_the_in_below_the_in_at_which_a_mode_grew(release):
    """Started above the bound (IN 1.0 > 2 lambda_min), the first stair measures a growing mode
    (rho > 1): the cap becomes backoff x that IN, it then rises by release per stair only, and the
    applied IN never exceeds it; with the cap above 2 kappa lambda_min the tuner still ends
    there."""
    lam_min = np.linalg.eigvalsh(M_TRUE)[0]
    assert 2 * lam_min < 1.0
    est = InertiaEstimator(_params(estimator="contraction", initial_inertia=(1.0,) * 3,
                                   backoff=0.8, backoff_release=release), DT)
    rng = np.random.default_rng(1)
    q = np.zeros(3)
    caps: Any = []
    cs: Any = []
    first = None
    for k in range(1000):
        c_before = float(est.inertia[0])
        a = np.linalg.solve(M_TRUE, q)
        c = est.update(q, a)
        if first is None and est.cap < float("inf"):
            first = (c_before, est.alternation, est.cap)
        caps.append(est.cap)
        cs.append(c[0])
        q = q - c * a + (1e-3 * rng.normal(size=3) if k == 0 else 0.0)
    assert first is not None and first[1] > 1.0 and first[2] == pytest.approx(0.8 * first[0])
    caps, cs = np.array(caps), np.array(cs)
    k0 = int(np.argmax(np.isfinite(caps)))
    assert np.all(cs[k0:] <= caps[k0:] + 1e-15)
    ratio = caps[k0 + 1:] / caps[k0:-1]
    assert np.all(ratio <= release * (1 + 1e-12))
    np.testing.assert_allclose(cs[-1], 2 * KAPPA * lam_min, rtol=0.005)


def test_backoff_bounds_are_refused():
    """backoff outside (0, 1] and a release below 1 refused."""
    for over in ({"backoff": 0.0}, {"backoff": 1.2}, {"backoff_release": 0.99}):
        with pytest.raises(ControlConfigError, match="backoff"):
            _params(**over)


# -- the first stairs and the pooled measurement --------------------------------------------------
def _stair_sums(q, stair=6):
    """Per stair j (ending at sample 6 + 6 j) the kernel's lag-1 sums from the definition:
    y_i = (-1)^i (Q_i - 2 Q_(i-1) + Q_(i-2)) on the stair's samples 3..6, SXY = sum y_i y_(i-1),
    SYY = sum y_(i-1)^2 (the sign pattern cancels in y_i y_(i-1) = -z_i z_(i-1))."""
    z = q[2:] - 2 * q[1:-1] + q[:-2]  # z[i - 2] is sample i's second difference
    out = []
    for end in range(stair, len(q), stair):
        idx = [end - 2, end - 1, end]
        sxy = -sum(float(z[i - 2] @ z[i - 3]) for i in idx)
        syy = sum(float(z[i - 3] @ z[i - 3]) for i in idx)
        out.append((end, sxy, syy))
    return out


def test_pool_is_the_energy_weighted_least_squares_of_the_alternating_stairs():
    """An open-loop torque record (the stairs' sums do not depend on c): after each stair the rho
    that set c is c_j A_j / B_j - 1 with A_j = sum f^(m-l) (SXY_l + SYY_l), B_j = sum f^(m-l) c_l
    SYY_l over the stairs l <= j whose own rho_l > 0 (computed here from the torque; m - l counts
    the pooled stairs since l), the pooled
    lambda_min = B / A lies within the pooled stairs' own c_l / (1 + rho_l), and c follows the
    documented rule with that rho."""
    f = 0.9
    rng = np.random.default_rng(4)
    n = 600
    k = np.arange(n)
    slow = 30.0 * np.sin(0.3 * k)[:, None] * ((k // 60) % 2 == 1)[:, None]
    q = rng.normal(size=(n, 3)) + slow
    est = InertiaEstimator(_params(estimator="contraction", initial_inertia=(0.3,) * 3,
                                   pool_forgetting=f, pool_loud_factor=1e12), DT)
    c_before, rho_after, c_after = {}, {}, {}
    for i in range(n):
        c_before[i] = float(est.inertia[0])
        est.update(q[i], np.zeros(3))
        rho_after[i], c_after[i] = est.alternation, float(est.inertia[0])
    a_pool = b_pool = 0.0
    own: list[Any] = []
    kinds = set()
    for end, sxy, syy in _stair_sums(q):
        c = c_before[end]
        rho_own = sxy / syy
        if rho_own > 0:  # the forgetting counts the pooled stairs
            a_pool, b_pool = f * a_pool, f * b_pool
            own = [(lam, w * f) for lam, w in own]
            a_pool += sxy + syy
            b_pool += c * syy
            own.append((c / (1 + rho_own), (sxy + syy)))
        kinds.add(rho_own > 0)
        if b_pool > 0:
            rho = c * a_pool / b_pool - 1
            lams = [lam for lam, w in own if w > 1e-12 * a_pool]
            assert min(lams) * (1 - 1e-12) <= b_pool / a_pool <= max(lams) * (1 + 1e-12)
        else:
            rho = rho_own
        assert rho_after[end] == pytest.approx(rho, rel=1e-9, abs=1e-12)
        grow = 1.05 if est.measured and c != 0.3 else 1.8
        expect = min(2 * KAPPA * c / (1 + rho), c * grow) if rho > 0 else c * grow
        expect = min(max(expect, 0.05), 5.0)
        if est.measured and c != 0.3:
            assert c_after[end] == pytest.approx(expect, rel=1e-12)
    assert kinds == {True, False}  # stairs of both kinds were seen (the slow blocks: rho < 0)


def test_a_loud_growing_stair_acts_on_its_own_rho():
    """After quiet stairs, a stair of a growing alternating mode (Q_k ~ (-1.5)^k: rho = 1.5 exactly)
    with far more energy than the pool's mean acts on its own rho; with an unreachable energy
    factor the pooled rho (below it) acts instead."""
    rng = np.random.default_rng(6)
    quiet = 1e-3 * rng.normal(size=(121, 3))  # stairs end at samples 6, ..., 120
    burst = 1.0 * (-1.5) ** np.arange(1, 7)[:, None] * np.ones((6, 3))
    q = np.vstack([quiet, quiet[-1] + burst])
    rhos = []
    for loud in (20.0, 1e12):
        est = InertiaEstimator(_params(estimator="contraction", initial_inertia=(0.3,) * 3,
                                       pool_forgetting=0.95, pool_loud_factor=loud), DT)
        for i in range(len(q)):
            est.update(q[i], np.zeros(3))
        rhos.append(est.alternation)
    assert rhos[0] == pytest.approx(1.5, rel=1e-9)
    assert rhos[1] < 1.5


def test_start_options_off_are_the_tuner_without_them():
    """start_stair_samples = stair_samples and pool_forgetting = 0 are the tuner without these
    options, whatever the loud factor: the same IN sequence on the disturbed linear loop."""
    runs = []
    for over in (PLAIN, {**PLAIN, "pool_loud_factor": 3.0}):
        est = InertiaEstimator(_params(estimator="contraction", initial_inertia=(0.05,) * 3,
                                       **over), DT)
        runs.append(_tde_loop(est, M_TRUE, 600, np.random.default_rng(2), h_amp=1.0)[0])
    assert np.array_equal(runs[0], runs[1])


def test_first_stairs_are_start_stair_samples_long():
    """From a small start on the linear loop, the first stair is a full one (stair_samples: the
    start may be above the bound), the next ones, until a mode is measured, start_stair_samples
    long, each growing IN by step_factor; afterwards the stairs are stair_samples long."""
    est = InertiaEstimator(_params(estimator="contraction", initial_inertia=(0.05,) * 3,
                                   start_stair_samples=4, pool_forgetting=0.95,
                                   start_step_factor=0.0), DT)
    cs, _ = _tde_loop(est, M_TRUE, 200, np.random.default_rng(1))
    changes = np.flatnonzero(np.diff(cs) != 0) + 1  # the first sample with a new IN
    levels = cs[np.r_[0, changes]]
    # the first stair ends at sample 6 (the first sample only sets the previous Q): the IN
    # returned there is the new one
    assert changes[0] == 6
    growth = levels[1:] / levels[:-1]
    n_up = int(np.argmax(~np.isclose(growth, 1.8)))  # stairs that grew by step_factor
    assert n_up >= 2
    np.testing.assert_array_equal(np.diff(changes[:n_up + 1]), 4)
    assert est.measured
    lam_min = np.linalg.eigvalsh(M_TRUE)[0]
    np.testing.assert_allclose(cs[-1], 2 * KAPPA * lam_min, rtol=0.01)


def test_start_option_bounds_are_refused():
    """start_stair_samples below 4, pool_forgetting outside [0, 1), loud factor <= 0 refused."""
    for over, word in (({"start_stair_samples": 3}, "start_stair_samples"),
                       ({"pool_forgetting": 1.0}, "pool_forgetting"),
                       ({"pool_forgetting": -0.1}, "pool_forgetting"),
                       ({"pool_loud_factor": 0.0}, "pool_loud_factor")):
        with pytest.raises(ControlConfigError, match=word):
            _params(**over)


def test_first_growth_off_is_the_tuner_without_it():
    """start_step_factor = 0 and start_step_factor = step_factor are the tuner without a first
    growth: the kernel's first growth is step_factor, the same IN sequence on the disturbed
    linear loop, with and without the other start options."""
    off = _params(start_step_factor=0.0)
    assert contraction_settings(off)[11] == off.step_factor == 1.8
    for opts in ({"start_stair_samples": 6, "pool_forgetting": 0.0},
                 {"start_stair_samples": 4, "pool_forgetting": 0.95}):
        runs = []
        for over in ({"start_step_factor": 0.0}, {"start_step_factor": 1.8}):
            est = InertiaEstimator(_params(estimator="contraction", initial_inertia=(0.05,) * 3,
                                           **opts, **over), DT)
            runs.append(_tde_loop(est, M_TRUE, 600, np.random.default_rng(2), h_amp=1.0)[0])
        assert np.array_equal(runs[0], runs[1])


def _levels(cs):
    """The IN levels of a run and the first sample of each (a new IN starts a stair)."""
    changes = np.flatnonzero(np.diff(cs) != 0) + 1
    return cs[np.r_[0, changes]], np.r_[0, changes]


@pytest.mark.parametrize("mass", MASSES)
def test_first_growth_is_start_step_factor_until_a_mode_is_measured(mass):
    """From a small start on the linear loop, with start_step_factor 2: until the first measured
    mode every stair grows IN by exactly 2 (computed here from the levels), the first correction
    grows it by at most step_factor, the tuner ends at 2 kappa lambda_min and the kick never
    grows (that it gets there sooner: tests/test_fast_loop.py, closed loop). Start 0.06, not 0.05:
    0.05 x 2^3 is exactly lambda_min of diag(0.4, 1, 1.5), a dead-beat stair that zeroes that
    mode's state exactly, so that the later stairs cannot see it (docs/adaptive-afc.md)."""
    lam_min = np.linalg.eigvalsh(mass)[0]
    base = dict(estimator="contraction", initial_inertia=(0.06,) * 3, start_stair_samples=4,
                pool_forgetting=0.95)
    est = InertiaEstimator(_params(**base, start_step_factor=2.0), DT)
    cs, taus = _tde_loop(est, mass, 1000, np.random.default_rng(1))
    levels, _ = _levels(cs)
    growth = levels[1:] / levels[:-1]
    n_up = int(np.argmax(~np.isclose(growth, 2.0, rtol=1e-12)))  # stairs that grew by 2
    assert n_up >= 2
    assert growth[n_up] <= 1.8 * (1 + 1e-12)  # the first correction: at most step_factor
    np.testing.assert_allclose(cs[-1], 2 * KAPPA * lam_min, rtol=0.005)
    assert taus.max() < 0.05


@pytest.mark.parametrize("mass", MASSES)
def test_first_growth_from_below_lambda_min_stays_in_the_region(mass):
    """The argument's first point with start_step_factor 2: from every start below lambda_min
    (20 starts, undisturbed and disturbed linear loop), each stair that grew IN from below
    lambda_min ends below 2 lambda_min, and the kick never grows."""
    lam_min = np.linalg.eigvalsh(mass)[0]
    for start in np.geomspace(0.05, 0.99 * lam_min, 20):
        for h_amp in (0.0, 1.0):
            est = InertiaEstimator(_params(estimator="contraction", initial_inertia=(start,) * 3,
                                           start_stair_samples=4, pool_forgetting=0.95,
                                           start_step_factor=2.0), DT)
            cs, taus = _tde_loop(est, mass, 400, np.random.default_rng(1), h_amp=h_amp)
            levels, _ = _levels(cs)
            below = levels[:-1] < lam_min
            assert np.all(levels[1:][below] < 2 * lam_min), start
            assert np.isfinite(taus).all()
            if h_amp == 0.0:
                assert taus.max() < 0.05, start


def test_first_growth_bounds_are_refused():
    """start_step_factor outside {0} and [1, 2] refused (above 2 a stair from below lambda_min
    could end past 2 lambda_min)."""
    for bad in (2.01, 3.0, 0.5, -1.0, float("nan")):
        with pytest.raises(ControlConfigError, match="start_step_factor"):
            _params(start_step_factor=bad)
    with pytest.raises(ControlConfigError):
        load_controller_config(overrides={"aafc_start_step_factor": 2.5})
    assert _params(start_step_factor=2.0).start_step_factor == 2.0


# ---------------------------------------------------------------- the schedule reference
@pytest.mark.parametrize("steps", [0, 1, 7])
def test_schedule_holds_the_start_for_its_samples_then_the_given_in(steps):
    """'schedule' measures nothing: IN = initial_inertia (as given, per joint) for the first
    schedule_steps samples, then schedule_inertia on every joint, whatever the inputs (NaN too)."""
    est = InertiaEstimator(_params(estimator="schedule", initial_inertia=(0.1, 0.2, 0.3),
                                   schedule_steps=steps, schedule_inertia=0.6), DT)
    assert np.array_equal(est.inertia, [0.1, 0.2, 0.3])  # before the first sample
    rng = np.random.default_rng(5)
    got = [est.update(rng.normal(size=3), np.full(3, np.nan) if k == 2 else rng.normal(size=3))
           for k in range(steps + 5)]
    want = [[0.1, 0.2, 0.3]] * steps + [[0.6] * 3] * 5
    assert np.array_equal(np.array(got), np.array(want))
    assert est.updates == 1
    est.reset()
    assert np.array_equal(est.inertia, [0.1, 0.2, 0.3])
    assert np.array_equal(est.update(np.zeros(3), np.zeros(3)),
                          [0.6] * 3 if steps == 0 else [0.1, 0.2, 0.3])


def test_schedule_keeps_to_the_in_bounds_and_refuses_bad_values():
    est = InertiaEstimator(_params(estimator="schedule", schedule_steps=0, schedule_inertia=9.0,
                                   inertia_max=5.0), DT)
    assert np.array_equal(est.update(np.zeros(3), np.zeros(3)), [5.0] * 3)
    for bad in (-1, 1.5, True):
        with pytest.raises(ControlConfigError, match="schedule_steps"):
            _params(estimator="schedule", schedule_steps=bad)
    for bad in (0.0, -0.1, float("nan")):
        with pytest.raises(ControlConfigError, match="schedule_inertia"):
            _params(estimator="schedule", schedule_inertia=bad)
    with pytest.raises(ControlConfigError):
        load_controller_config(overrides={"aafc_schedule_steps": -3})


@pytest.mark.parametrize("start,target", [(0.05, 0.6), (0.1, 0.6), (0.3, 0.7), (0.8, 0.6)])
def test_climb_is_the_fastest_staircase_the_argument_admits_stopped_at_the_target(start, target):
    """'climb' measures nothing: the first stair (stair_samples) at the start, then x
    start_step_factor per start_stair_samples samples until the target, which caps it (a start
    above the target stays there for the first stair, then is the target). Against the staircase
    written out here."""
    est = InertiaEstimator(_params(estimator="climb", initial_inertia=(start,) * 3,
                                   stair_samples=6, start_stair_samples=4, start_step_factor=2.0,
                                   schedule_inertia=target), DT)

    c0 = float(np.mean([start] * 3))  # as the contraction tuner starts (the mean of the three)

    def want(k):
        if k < 6:
            return c0
        return min(target, c0 * 2.0 ** (1 + (k - 6) // 4))

    got = [est.update(np.zeros(3), np.zeros(3)) for _ in range(40)]
    assert np.array_equal(np.array(got), np.array([[want(k)] * 3 for k in range(40)]))
    est.reset()
    assert np.array_equal(est.update(np.zeros(3), np.zeros(3)), [c0] * 3)


@pytest.mark.parametrize("over", [
    {},  # controller.yaml's stairs: 6 samples, growth step_factor 1.8 (start_step_factor 0)
    {"start_stair_samples": 4, "start_step_factor": 2.0},
    {"start_stair_samples": 5, "start_step_factor": 1.5, "stair_samples": 7},
])
@pytest.mark.parametrize("initial", [(0.1, 0.2, 0.3), (0.05, 0.05, 0.05), (0.01, 0.01, 0.01)])
def test_climb_without_a_target_is_the_contraction_tuner_that_never_sees_a_mode(over, initial):
    """An independent reference for 'climb': the contraction tuner fed zero torque and
    acceleration never measures a mode, so it climbs by its first growth per first stair up to
    inertia_max: the climb with an unreachable target must give the same INs, bit for bit, and
    the same count of changes (mean of the three starting INs, clamped to inertia_min 0.05)."""
    climb = InertiaEstimator(_params(estimator="climb", initial_inertia=initial,
                                     schedule_inertia=1e9, **over), DT)
    tuner = InertiaEstimator(_params(estimator="contraction", initial_inertia=initial, **over),
                             DT)
    z = np.zeros(3)
    a = np.array([climb.update(z, z) for _ in range(120)])
    b = np.array([tuner.update(z, z) for _ in range(120)])
    assert np.array_equal(a, b)
    assert a[0, 0] == max(float(np.mean(initial)), 0.05) and a[-1, 0] == 5.0  # clamped both ends
    assert climb.updates == tuner.updates > 3


# -- the diagonal tuner ------------------------------------------------------------------------


def _tde_loop_diag(est, mass, steps, rng, noise=1e-3):
    """The linear TDE loop (_tde_loop) with a white torque disturbance of ``noise`` N m per joint
    every step (it keeps every joint's mode excited) and the whole IN (3,) recorded per step."""
    q = np.zeros(3)
    ds, taus = [], []
    for _ in range(steps):
        a = np.linalg.solve(mass, q - noise * rng.normal(size=3))
        d = est.update(q, a)
        q = q - d * a
        ds.append(d)
        taus.append(np.linalg.norm(q))
    return np.array(ds), np.array(taus)


def _mu(ds, mass):
    """The fastest TDE mode's |1 - rho| = max eig(IN M^-1) per step: the loop contracts iff < 2."""
    inv = np.linalg.inv(mass)
    return np.array([np.linalg.eigvals(np.diag(d) @ inv).real.max() for d in ds])


DIAGONAL_MASSES = (np.diag([0.45, 1.1, 1.5]), np.diag([1.2, 0.5, 0.7]))


@pytest.mark.parametrize("start", [0.05, 1.0])
@pytest.mark.parametrize("mass", DIAGONAL_MASSES)
def test_diagonal_tuner_follows_each_joints_inertia(start, mass):
    """On the linear TDE loop with a known diagonal M (the joints' modes apart, kept excited by a
    white disturbance), from a start below and one above the bound, the diagonal tuner's IN takes
    M's shape: d_i / M_ii within 35 % of each other (the scalar c I would be 3.3 x and 2.4 x
    apart); the loop stays inside the region (max eig(IN M^-1) < 2 in 99 % of the steps, and at
    the end within [1.3, 2 kappa gamma]; the white noise biases the measured mode up, so the IN
    ends below 2 kappa M_ii) and the IN within [inertia_min, inertia_max]."""
    p = _params(estimator="diagonal", initial_inertia=(start,) * 3)
    est = InertiaEstimator(p, DT)
    ds, taus = _tde_loop_diag(est, mass, 3000, np.random.default_rng(1))
    ratio = ds[-1] / np.diag(mass)
    assert ratio.max() / ratio.min() < 1.35, ratio
    mu = _mu(ds, mass)
    assert (mu < 2.0).mean() > 0.99
    assert 1.3 <= mu[-1] <= 2 * p.contraction_margin * p.shape_spread
    assert (ds >= p.inertia_min).all() and (ds <= p.inertia_max).all()
    assert np.isfinite(taus).all() and taus.max() < 0.05
    assert est.measured and np.isfinite(est.joint_alternation).all()


def test_diagonal_tuner_corrections_keep_the_spread():
    """On the coupled M of the path (M_TRUE), each stair's per-joint factors differ by at most
    shape_spread (and they do differ); the loop stays inside the region after the first
    stairs (max eig(IN M^-1) < 2 from step 200)."""
    p = _params(estimator="diagonal", initial_inertia=(0.05,) * 3, shape_spread=1.05)
    est = InertiaEstimator(p, DT)
    ds, taus = _tde_loop_diag(est, M_TRUE, 1500, np.random.default_rng(2))
    ratios = ds[1:] / ds[:-1]
    moved = np.abs(ratios - 1.0).max(axis=1) > 0
    spread = ratios[moved].max(axis=1) / ratios[moved].min(axis=1)
    assert spread.max() <= 1.05 * (1 + 1e-12)  # growth stairs: one factor for all joints
    assert spread.max() > 1.0 + 1e-6  # the joints' corrections did differ
    assert _mu(ds[200:], M_TRUE).max() < 2.0
    assert np.isfinite(taus).all() and taus.max() < 0.05


def test_diagonal_kernel_compiled_equals_interpreted():
    """estimator_kernel (compiled, as the fast loop runs it) and the class's interpreted
    diagonal_kernel give the same IN and state, sample by sample, on a random record."""
    p = _params(estimator="diagonal", initial_inertia=(0.1, 0.2, 0.3))
    est = InertiaEstimator(p, DT)
    prm = contraction_settings(p)
    assert prm[12] == 1.0
    st = np.zeros(CONTRACTION_STATE_SIZE)
    st[1] = 1.0  # parity
    st[12] = np.inf  # cap
    js = np.zeros((3, JOINT_STATE_SIZE))
    js[:, 2] = (0.1, 0.2, 0.3)
    js[:, 3] = np.nan
    prev_q, hist, prev_y, inertia = np.zeros(3), np.zeros((2, 3)), np.zeros(3), np.empty(3)
    rng = np.random.default_rng(5)
    q = np.cumsum(rng.normal(size=(600, 3)), axis=0)
    q[::7] *= -1.0  # alternating content
    a = rng.normal(size=(600, 3))
    for k in range(600):
        want = est.update(q[k], a[k])
        assert estimator_kernel(q[k], a[k], prev_q, hist, prev_y, st, js, prm, inertia)
        np.testing.assert_array_equal(inertia, want)
    assert est.updates > 10 and np.ptp(inertia) > 0
    assert diagonal_kernel(np.full(3, np.nan), a[0], prev_q, hist, prev_y, st, js, prm) is False


def test_diagonal_tuner_bad_parameters_are_refused():
    """shape_spread below 1, or at or above 1 / kappa (the corrected loop could end past the
    bound), is refused; the contraction tuner does not depend on it."""
    with pytest.raises(ControlConfigError, match="shape_spread"):
        _params(estimator="diagonal", shape_spread=0.99)
    with pytest.raises(ControlConfigError, match="1 / kappa"):
        _params(estimator="diagonal", shape_spread=1.12, contraction_margin=0.9)
    _params(estimator="contraction", shape_spread=1.12, contraction_margin=0.9)
    cfg = load_controller_config()
    assert cfg.aafc_estimator == "contraction" and cfg.aafc_shape_spread == 1.05


def test_the_default_margin_keeps_the_arguments_bounds():
    """At the default kappa (0.95) the shipped factors keep to the argument: step and tracking
    factor <= 2 kappa = 1.9, the diagonal tuner's shape_spread 1.05 < 1 / kappa = 1.053; just past
    those bounds (a step factor of 1.95, a spread of 1.06) the defaults' kappa refuses them."""
    p = _params(estimator="diagonal")
    assert p.contraction_margin == KAPPA == 0.95
    assert max(p.step_factor, p.tracking_factor) <= 2 * KAPPA
    assert p.shape_spread * KAPPA < 1.0
    with pytest.raises(ControlConfigError, match="2 kappa"):
        _params(step_factor=1.95)
    with pytest.raises(ControlConfigError, match="1 / kappa"):
        _params(estimator="diagonal", shape_spread=1.06)

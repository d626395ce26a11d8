"""Tests of the rule-coupled fuzzy PD: level-1 linearity, level-2 gains, scikit-fuzzy reference."""

from typing import Any

import numpy as np
import pytest

from rrr3_control.errors import ControlConfigError
from rrr3_control.fuzzy import (
    LINEAR_PEAKS,
    FuzzyPDParams,
    RuleCoupledFuzzyPD,
    derive_error_ranges,
    input_memberships,
    input_peaks,
)

KP, KD = (60.0, 60.0, 60.0), (40.0, 40.0, 40.0)
E_MAX = (4e-3, 4e-3, 2e-3)


def linear_pd():
    return RuleCoupledFuzzyPD(FuzzyPDParams(kp=KP, kd=KD, e_max=E_MAX))


def test_memberships_partition_of_unity_and_peaks():
    peaks = input_peaks(0.2, 0.5)
    x = np.linspace(-1, 1, 401)
    mu = input_memberships(x, peaks)
    assert mu.shape == (401, 7)
    np.testing.assert_allclose(mu.sum(axis=1), 1.0, atol=1e-15)
    assert np.all(mu >= 0)
    np.testing.assert_allclose(input_memberships(peaks, peaks), np.eye(7), atol=1e-15)


def test_level1_equals_linear_pd_inside_range():
    pd = linear_pd()
    rng = np.random.default_rng(1)
    e_max, de_max = np.asarray(E_MAX), np.asarray(E_MAX) * 60.0 / 40.0
    for _ in range(200):
        e = rng.uniform(-1, 1, 3) * e_max
        de = rng.uniform(-1, 1, 3) * de_max
        np.testing.assert_allclose(pd(e, de), np.asarray(KP) * e + np.asarray(KD) * de, rtol=0,
                                   atol=1e-12)


def test_level1_per_axis_gains_and_saturation_outside_range():
    kp, kd = (60.0, 50.0, 30.0), (40.0, 35.0, 20.0)
    pd = RuleCoupledFuzzyPD(FuzzyPDParams(kp=kp, kd=kd, e_max=E_MAX))
    e = 0.5 * np.asarray(E_MAX)
    de = -0.3 * np.asarray(E_MAX) * np.asarray(kp) / np.asarray(kd)
    np.testing.assert_allclose(pd(e, de), np.asarray(kp) * e + np.asarray(kd) * de, atol=1e-12)
    # far outside the range both inputs clip at 1: u = S_u = 2 Kp e_max
    big = pd(100 * np.asarray(E_MAX), 100 * np.asarray(E_MAX))
    np.testing.assert_allclose(big, 2 * np.asarray(kp) * np.asarray(E_MAX), rtol=1e-12)


def test_rule_matrix_matches_closed_form_for_nonlinear_peaks():
    """Second formulation: product-sum centre average of U_(i+j) = (f_e(e_n) + f_de(de_n)) / 6,
    f the piecewise-linear map of the peaks onto -3..3."""
    params = FuzzyPDParams(kp=KP, kd=KD, e_max=E_MAX, peaks_e=(0.2, 0.5), peaks_de=(0.25, 0.6))
    pd = RuleCoupledFuzzyPD(params)
    rng = np.random.default_rng(2)
    en, den = rng.uniform(-1, 1, 500), rng.uniform(-1, 1, 500)
    f_e = np.interp(en, input_peaks(0.2, 0.5), np.arange(-3, 4))
    f_de = np.interp(den, input_peaks(0.25, 0.6), np.arange(-3, 4))
    np.testing.assert_allclose(pd.normalised_output(en, den), (f_e + f_de) / 6.0, atol=1e-14)


def test_level2_raises_small_signal_gain_keeps_full_scale():
    lin = linear_pd()
    nl = RuleCoupledFuzzyPD(FuzzyPDParams(kp=KP, kd=KD, e_max=E_MAX, peaks_e=(0.2, 0.5),
                                          peaks_de=(0.2, 0.5)))
    kp_eff, kd_eff = nl.small_signal_gains()
    np.testing.assert_allclose(kp_eff, 60.0 / 0.6)
    h = 1e-9
    z = np.zeros(3)
    fd_kp = (nl(np.full(3, h), z) - nl(-np.full(3, h), z)) / (2 * h)
    np.testing.assert_allclose(fd_kp, kp_eff, rtol=1e-6)
    fd_kd = (nl(z, np.full(3, h)) - nl(z, -np.full(3, h))) / (2 * h)
    np.testing.assert_allclose(fd_kd, kd_eff, rtol=1e-6)
    full = 2.0 * np.asarray(E_MAX)
    np.testing.assert_allclose(nl(full, full), lin(full, full), rtol=1e-12)
    # monotone in e along a line
    e_line = np.linspace(-1, 1, 101)[:, None] * np.asarray(E_MAX)[None, :]
    u = np.array([nl(e, z) for e in e_line])
    assert np.all(np.diff(u, axis=0) > 0)


def test_min_max_centroid_is_nearly_linear():
    pd = RuleCoupledFuzzyPD(FuzzyPDParams(kp=KP, kd=KD, e_max=E_MAX, inference="min_max"))
    rng = np.random.default_rng(3)
    en, den = rng.uniform(-1, 1, 300), rng.uniform(-1, 1, 300)
    dev = np.abs(pd.normalised_output(en, den) - (en + den) / 2)
    inner = np.abs(en + den) < 1.5
    # nearly linear away from the corners (measured 0.026 on a grid) ...
    assert dev[inner].max() < 0.03
    assert dev[inner].max() > 1e-3  # ... but not exactly
    # near the corners the half-triangle output sets at +/-1 pull the centroid inward (0.108
    # measured)
    assert dev.max() < 0.12


def _skfuzzy_reference(en, den, s_e, s_de, method):
    fuzz = pytest.importorskip("skfuzzy")
    h = 1.0 / 6.0
    u = np.linspace(-1 - h, 1 + h, 28001) if method == "product_sum" else np.linspace(-1, 1, 1201)
    pe, pde = input_peaks(*s_e), input_peaks(*s_de)
    xin = np.linspace(-1, 1, 20001)

    def mfs(peaks):
        out = []
        for k in range(7):
            a = peaks[k - 1] if k > 0 else peaks[0] - 1.0
            c = peaks[k + 1] if k < 6 else peaks[6] + 1.0
            out.append(fuzz.trimf(xin, [a, peaks[k], c]))
        return out

    mf_e, mf_de = mfs(pe), mfs(pde)
    mu_e = np.array([fuzz.interp_membership(xin, m, en) for m in mf_e])
    mu_de = np.array([fuzz.interp_membership(xin, m, den) for m in mf_de])
    out = [fuzz.trimf(u, [c - h, c, c + h]) for c in np.arange(-6, 7) / 6.0]
    agg = np.zeros_like(u)
    for i in range(7):
        for j in range(7):
            if method == "product_sum":
                agg = agg + mu_e[i] * mu_de[j] * out[i + j]  # product implication, sum aggregation
            else:
                agg = np.fmax(agg, np.fmin(min(mu_e[i], mu_de[j]), out[i + j]))
    return fuzz.defuzz(u, agg, "centroid")


@pytest.mark.parametrize("method", ["product_sum", "min_max"])
@pytest.mark.parametrize("peaks", [LINEAR_PEAKS, (0.2, 0.5)])
def test_against_scikit_fuzzy(method, peaks):
    params = FuzzyPDParams(kp=KP, kd=KD, e_max=E_MAX, peaks_e=peaks, peaks_de=peaks,
                           inference=method)
    pd = RuleCoupledFuzzyPD(params)
    points = [(0.0, 0.0), (0.13, -0.41), (-0.77, 0.52), (0.95, 0.9), (-0.3, -0.66)]
    for en, den in points:
        ref = _skfuzzy_reference(en, den, peaks, peaks, method)
        ours = float(pd.normalised_output(np.array([en]), np.array([den]))[0])
        # grids: skfuzzy's centroid on 28001 / 1201 points, ours analytic / 1201 points
        assert ours == pytest.approx(ref, abs=2e-4), (en, den)


def test_derive_error_ranges():
    err = np.array([[3e-3, 4e-3, 1e-4], [-1e-3, 0.0, -7e-4], [0.0, 0.0, 0.0]])
    derr = np.zeros((3, 3))
    np.testing.assert_allclose(derive_error_ranges(err, derr, KP, KD), [5e-3, 5e-3, 7e-4])
    derr[1] = [0.0, 0.03, 0.003]  # rate range dominates: (Kd/Kp) * 0.03 = 0.02 > 5e-3
    np.testing.assert_allclose(derive_error_ranges(err, derr, KP, KD), [0.02, 0.02, 2e-3])
    with pytest.raises(ControlConfigError):
        derive_error_ranges(np.zeros((4, 3)), np.zeros((4, 3)), KP, KD)
    with pytest.raises(ControlConfigError):
        derive_error_ranges(np.full((2, 3), np.nan), np.zeros((2, 3)), KP, KD)


def test_level1_on_derived_ranges_reproduces_the_run():
    """With ranges derived from a run, the level-1 fuzzy PD equals the linear PD on every sample."""
    rng = np.random.default_rng(5)
    err = rng.normal(size=(400, 3)) * [1e-3, 2e-3, 5e-3]
    derr = rng.normal(size=(400, 3)) * [5e-2, 5e-2, 1e-1]
    e_max = derive_error_ranges(err, derr, KP, KD)
    pd = RuleCoupledFuzzyPD(FuzzyPDParams(kp=KP, kd=KD, e_max=tuple(e_max)))
    for e, de in zip(err, derr, strict=True):
        np.testing.assert_allclose(pd(e, de), 60.0 * e + 40.0 * de, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs",
    [dict(kp=(60, 60)), dict(e_max=(1e-3, 0.0, 1e-3)), dict(peaks_e=(0.5, 0.4)),
     dict(inference="centroid")],
)
def test_invalid_params_raise(kwargs):
    base: dict[str, Any] = dict(kp=KP, kd=KD, e_max=E_MAX)
    base.update(kwargs)
    with pytest.raises(ControlConfigError):
        FuzzyPDParams(**base)

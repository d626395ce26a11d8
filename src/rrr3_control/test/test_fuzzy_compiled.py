"""The compiled product-sum inference of the fuzzy PD (fuzzy._product_sum_pd) against the full
7x7 rule matrix evaluated with numpy from input_memberships (every rule, zero weights included)."""

import numpy as np
import pytest

from rrr3_control import fuzzy
from rrr3_control.fuzzy import FuzzyPDParams, RuleCoupledFuzzyPD, input_memberships, input_peaks
from rrr3_model import jit

E_MAX = (0.05, 0.05, 0.2)


def _rule_matrix_output(en, den, peaks_e, peaks_de):
    """u_hat (n,): product AND of all 49 rules, sum aggregation, centre average of U_(i+j)."""
    w = input_memberships(en, peaks_e)[:, :, None] * input_memberships(den, peaks_de)[:, None, :]
    centres = (np.add.outer(np.arange(7), np.arange(7)) - 6) / 6.0
    return np.einsum("nij,ij->n", w, centres) / w.sum(axis=(1, 2))


@pytest.mark.parametrize("peaks", [((1 / 3, 2 / 3), (1 / 3, 2 / 3)), ((0.2, 0.5), (0.25, 0.6)),
                                   ((0.1, 0.9), (0.45, 0.55))])
def test_compiled_inference_equals_the_full_rule_matrix(peaks):
    pd = RuleCoupledFuzzyPD(FuzzyPDParams(kp=(60, 50, 30), kd=(40, 35, 20), e_max=E_MAX,
                                          peaks_e=peaks[0], peaks_de=peaks[1]))
    pe, pde = input_peaks(*peaks[0]), input_peaks(*peaks[1])
    rng = np.random.default_rng(7)
    en, den = rng.uniform(-1, 1, 2000), rng.uniform(-1, 1, 2000)
    en[:7], den[:7] = pe, pde[::-1]                         # exactly on the peaks, and at +-1
    np.testing.assert_allclose(pd.normalised_output(en, den), _rule_matrix_output(en, den, pe, pde),
                               rtol=0, atol=1e-15)
    # __call__ normalises (Eq. 28-29, clipping outside the range) and scales in the same kernel
    for _ in range(200):
        e = rng.uniform(-2, 2, 3) * np.asarray(E_MAX)
        de = rng.uniform(-2, 2, 3) * np.asarray(E_MAX) * 3
        e_n, de_n = pd.normalise(e, de)
        ref = pd.s_u * _rule_matrix_output(e_n, de_n, pe, pde)
        np.testing.assert_allclose(pd(e, de), ref, rtol=1e-14, atol=1e-14)


def test_non_finite_input_gives_nan_not_a_number_that_looks_valid():
    pd = RuleCoupledFuzzyPD(FuzzyPDParams(kp=(60, 60, 60), kd=(40, 40, 40), e_max=E_MAX))
    u = pd(np.array([np.nan, 0.01, 0.0]), np.zeros(3))
    assert np.isnan(u[0]) and np.all(np.isfinite(u[1:]))


@pytest.mark.skipif(not jit.JIT_ENABLED, reason="numba not installed: only the Python path exists")
def test_jit_and_python_source_agree():
    pe, pde = input_peaks(0.2, 0.5), input_peaks(0.3, 0.7)
    rng = np.random.default_rng(8)
    e, de = rng.uniform(-0.1, 0.1, 500), rng.uniform(-0.3, 0.3, 500)
    s_e, s_de, s_u = np.full(500, 20.0), np.full(500, 5.0), np.full(500, 6.0)
    out_jit, out_py = np.empty(500), np.empty(500)
    fuzzy._product_sum_pd(e, de, s_e, s_de, s_u, pe, pde, True, out_jit)
    jit.interpreted(fuzzy._product_sum_pd)(e, de, s_e, s_de, s_u, pe, pde, True, out_py)
    np.testing.assert_allclose(out_jit, out_py, rtol=1e-14, atol=1e-15)
    assert np.ptp(out_jit) > 1.0

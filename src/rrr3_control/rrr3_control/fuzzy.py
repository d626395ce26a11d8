"""Rule-coupled fuzzy PD with two-level tuning (paper Sec. 3.2, after Mann, Hu and Gosine 2001).

Per Cartesian axis (x, y, phi), two normalised inputs (Eq. 28-29)

    e_n  = clip(S_e  * e,  -1, 1),     de_n = clip(S_de * de, -1, 1),

seven triangular sets per input with peaks {-1, -S2, -S1, 0, S1, S2, 1} (50 % overlap, memberships
sum to one), the 7x7 rule matrix "if e_n is E_i and de_n is E_j then u_hat is U_(i+j)" with 13
output sets centred at k/6 (k = -6..6), and u_PD = S_u * u_hat.

Inference: product AND, sum aggregation, centre-average defuzzification (default, ``product_sum``),
or min AND, max aggregation, centroid (``min_max``, only nearly linear).

Level 1 (linear tuning): with the peaks at S1 = 1/3, S2 = 2/3 and product-sum inference the
normalised output is exactly (e_n + de_n) / 2, so with S_e = 1/e_max, S_u = 2 Kp e_max and
S_de = S_e Kd / Kp the fuzzy PD equals the linear PD Kp e + Kd de inside |S_e e|, |S_de de| <= 1.
Level 2 (nonlinear tuning): the inner peaks (S1, S2) of each input are moved; peaks moved toward
zero raise the gain near zero error by 1/(3 S1) and leave the full-scale output (the largest
command) unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rrr3_model.jit import njit

from .errors import ControlConfigError

__all__ = [
    "LINEAR_PEAKS",
    "INFERENCE_METHODS",
    "FuzzyPDParams",
    "RuleCoupledFuzzyPD",
    "input_peaks",
    "input_memberships",
    "derive_error_ranges",
]

#: Inner input peaks (S1, S2) for which the product-sum fuzzy PD is exactly linear (level 1).
LINEAR_PEAKS: tuple[float, float] = (1.0 / 3.0, 2.0 / 3.0)
INFERENCE_METHODS = ("product_sum", "min_max")

_N_SETS = 7  # input sets per input
_OUT_CENTRES = np.arange(-6, 7) / 6.0  # 13 output centres U_-6..U_6 [-]


def input_peaks(s1: float, s2: float) -> np.ndarray:
    """Peaks of the seven input sets E_-3..E_3 for inner peaks (S1, S2); shape (7,), normalised
    [-]."""
    return np.array([-1.0, -s2, -s1, 0.0, s1, s2, 1.0])


def input_memberships(x: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """Memberships of the seven triangular sets at normalised inputs ``x``.

    x: shape (n,), values in [-1, 1]; peaks: shape (7,) increasing. Returns shape (n, 7); each row
    sums to one (adjacent triangles overlap by 50 %, feet at the neighbouring peaks).
    """
    x = np.asarray(x, dtype=float)
    # index of the left peak of the interval holding x, in 0..5
    k = np.clip(np.searchsorted(peaks, x, side="right") - 1, 0, _N_SETS - 2)
    left, right = peaks[k], peaks[k + 1]
    w_right = (x - left) / (right - left)
    mu = np.zeros((x.shape[0], _N_SETS))
    rows = np.arange(x.shape[0])
    mu[rows, k] = 1.0 - w_right
    mu[rows, k + 1] += w_right
    return mu


@njit
def _left_peak(x: float, peaks: np.ndarray) -> tuple[int, float]:
    """Index k in 0..5 of the left peak of the interval of ``peaks`` (7,) holding x, and the
    membership w of set k + 1 (set k has 1 - w): the scalar form of ``input_memberships``."""
    k = -1
    for i in range(_N_SETS):
        if peaks[i] <= x:
            k = i
    k = min(max(k, 0), _N_SETS - 2)
    return k, (x - peaks[k]) / (peaks[k + 1] - peaks[k])


@njit
def _fired_sets(e: float, de: float, s_e: float, s_de: float, normalise: bool,
                peaks_e: np.ndarray, peaks_de: np.ndarray) -> tuple[bool, int, float, int, float]:
    """The inputs of one element as both inference kernels take them: normalised if asked
    (e_n = clip(s_e e, -1, 1), de_n = clip(s_de de, -1, 1), Eq. 28-29), then the left peak and
    the right membership of each (``_left_peak``). Returns (finite, ke, we, kd, wd); finite is
    False (and the rest meaningless) when e_n or de_n is not finite."""
    en = e
    dn = de
    if normalise:
        en = min(max(s_e * en, -1.0), 1.0)
        dn = min(max(s_de * dn, -1.0), 1.0)
    if not (math.isfinite(en) and math.isfinite(dn)):
        return False, 0, 0.0, 0, 0.0
    ke, we = _left_peak(en, peaks_e)
    kd, wd = _left_peak(dn, peaks_de)
    return True, ke, we, kd, wd


@njit
def _product_sum_pd(e: np.ndarray, de: np.ndarray, s_e: np.ndarray, s_de: np.ndarray,
                    s_u: np.ndarray, peaks_e: np.ndarray, peaks_de: np.ndarray, normalise: bool,
                    out: np.ndarray) -> None:
    """Product AND, sum aggregation, centre average over the 7x7 rule matrix, per element.

    e, de (n,); if normalise, e_n = clip(s_e e, -1, 1), de_n = clip(s_de de, -1, 1) (Eq. 28-29)
    and out = s_u u_hat, with s_e, s_de, s_u (n,); else e, de are e_n, de_n and out = u_hat.
    Only the four rules between the two non-zero memberships of each input fire; rule (i, j)
    has the output centre (i + j - 6) / 6.
    """
    for r in range(e.shape[0]):
        finite, ke, we, kd, wd = _fired_sets(e[r], de[r], s_e[r], s_de[r], normalise, peaks_e,
                                             peaks_de)
        if not finite:
            out[r] = math.nan
            continue
        num = 0.0
        den = 0.0
        for a in range(2):
            ma = we if a == 1 else 1.0 - we
            for b in range(2):
                w = ma * (wd if b == 1 else 1.0 - wd)
                num += w * ((ke + a + kd + b - 6) / 6.0)
                den += w
        if normalise:
            out[r] = s_u[r] * (num / den)
        else:
            out[r] = num / den


@njit
def _block_sum(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's sum of a block a[lo:lo + n], n <= 128: one accumulator below 8 entries, else eight
    (entry i into accumulator i % 8) combined pairwise, then the rest (``_pairwise_sum``)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit
def _pairwise_sum(a: np.ndarray, lo: int, n: int) -> float:
    """The sum of a[lo:lo + n] in numpy's pairwise order (np.sum of a float64 array: blocks of up
    to 128 entries (``_block_sum``), a longer range split in two at n / 2 rounded down to a
    multiple of 8, the halves' sums added), so that the compiled min-max inference rounds as
    ``scipy.integrate.trapezoid`` did. numpy's recursion is run on an explicit stack (numba does
    not cache recursive functions)."""
    depth = 64
    los = np.empty(depth, dtype=np.int64)
    ns = np.empty(depth, dtype=np.int64)
    stage = np.empty(depth, dtype=np.int64)
    vals = np.empty(depth)
    los[0], ns[0], stage[0] = lo, n, 0
    sp, vsp = 1, 0
    while sp > 0:
        top = sp - 1
        m = ns[top]
        if m <= 128:
            vals[vsp] = _block_sum(a, los[top], m)
            vsp += 1
            sp -= 1
            continue
        n2 = m // 2
        n2 -= n2 % 8
        if stage[top] == 0:             # the left half first
            stage[top] = 1
            los[sp], ns[sp], stage[sp] = los[top], n2, 0
            sp += 1
        elif stage[top] == 1:           # then the right half
            stage[top] = 2
            los[sp], ns[sp], stage[sp] = los[top] + n2, m - n2, 0
            sp += 1
        else:                           # both done: their sum
            vals[vsp - 2] = vals[vsp - 2] + vals[vsp - 1]
            vsp -= 1
            sp -= 1
    return vals[0]


@njit
def _trapezoid(y: np.ndarray, x: np.ndarray, terms: np.ndarray) -> float:
    """The trapezoid rule of scipy.integrate.trapezoid(y, x) on (G,) arrays: the terms
    (x_(i+1) - x_i) (y_(i+1) + y_i) / 2 into terms (G - 1,) and their pairwise sum."""
    n = x.shape[0] - 1
    for i in range(n):
        terms[i] = (x[i + 1] - x[i]) * (y[i + 1] + y[i]) / 2.0
    return _pairwise_sum(terms, 0, n)


@njit
def _min_max_pd(e: np.ndarray, de: np.ndarray, s_e: np.ndarray, s_de: np.ndarray, s_u: np.ndarray,
                peaks_e: np.ndarray, peaks_de: np.ndarray, normalise: bool, grid: np.ndarray,
                out_mf: np.ndarray, work: np.ndarray, out: np.ndarray) -> None:
    """Min AND, max aggregation per output set, centroid of the clipped union, per element.

    e, de (n,), normalise, s_e, s_de, s_u (n,) as in ``_product_sum_pd``; grid (G,) the output
    grid, out_mf (13, G) the output sets on it, work (3, G) scratch. Only the rules between the
    two non-zero memberships of each input fire (the others have strength 0, as does every set
    they alone would reach); the centroid is the ratio of two trapezoid integrals."""
    agg, y, terms = work[0], work[1], work[2]
    strength = np.zeros(13)
    for r in range(e.shape[0]):
        finite, ke, we, kd, wd = _fired_sets(e[r], de[r], s_e[r], s_de[r], normalise, peaks_e,
                                             peaks_de)
        if not finite:
            out[r] = math.nan
            continue
        for k in range(13):
            strength[k] = 0.0
        for a in range(2):
            ma = we if a == 1 else 1.0 - we
            for b in range(2):
                k = ke + a + kd + b
                strength[k] = max(strength[k], min(ma, wd if b == 1 else 1.0 - wd))
        for g in range(grid.shape[0]):
            v = 0.0
            for k in range(ke + kd, ke + kd + 3):
                v = max(v, min(strength[k], out_mf[k, g]))
            agg[g] = v
            y[g] = v * grid[g]
        u = _trapezoid(y, grid, terms) / _trapezoid(agg, grid, terms)
        out[r] = s_u[r] * u if normalise else u


def _trimf(u: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    """Triangle with feet a, c and peak b evaluated on grid u; shape like u."""
    up = (u - a) / (b - a)
    down = (c - u) / (c - b)
    return np.clip(np.minimum(up, down), 0.0, 1.0)


@dataclass(frozen=True)
class FuzzyPDParams:
    """Parameters of the per-axis fuzzy PD.

    kp, kd: linear PD gains per axis (x, y, phi), shape (3,) [1/s^2], [1/s].
    e_max: normalisation range of the position/orientation error per axis, shape (3,) [m, m, rad];
        S_e = 1 / e_max (level 1).
    peaks_e, peaks_de: inner peaks (S1, S2) of the error and error-rate inputs [-]
        (level 2; LINEAR_PEAKS makes the controller linear).
    inference: 'product_sum' (centre average) or 'min_max' (centroid on a grid of centroid_points).
    """

    kp: tuple[float, float, float]
    kd: tuple[float, float, float]
    e_max: tuple[float, float, float]
    peaks_e: tuple[float, float] = LINEAR_PEAKS
    peaks_de: tuple[float, float] = LINEAR_PEAKS
    inference: str = "product_sum"
    centroid_points: int = 1201

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "e_max"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ControlConfigError(
                    f"fuzzy PD: {name} must be three positive finite numbers, got "
                    f"{getattr(self, name)!r}"
                )
            object.__setattr__(self, name, tuple(float(a) for a in v))
        for name in ("peaks_e", "peaks_de"):
            peaks = tuple(float(a) for a in getattr(self, name))
            if len(peaks) != 2 or not (0.0 < peaks[0] < peaks[1] < 1.0):
                raise ControlConfigError(
                    f"fuzzy PD: {name} must be (S1, S2) with 0 < S1 < S2 < 1, got "
                    f"{getattr(self, name)!r}"
                )
            object.__setattr__(self, name, peaks)
        if self.inference not in INFERENCE_METHODS:
            raise ControlConfigError(
                f"fuzzy PD: inference {self.inference!r} is not one of {INFERENCE_METHODS}"
            )
        if int(self.centroid_points) < 101:
            raise ControlConfigError("fuzzy PD: centroid_points must be at least 101")

    @property
    def is_linear(self) -> bool:
        """True when both inputs use the level-1 peaks (1/3, 2/3)."""
        return bool(
            np.allclose(self.peaks_e, LINEAR_PEAKS) and np.allclose(self.peaks_de, LINEAR_PEAKS)
        )


class RuleCoupledFuzzyPD:
    """The rule-coupled fuzzy PD, vectorised over the three Cartesian axes.

    ``u = pd(e, de)`` with e, de shape (3,) [m, m, rad] and [m/s, m/s, rad/s]; returns the
    outer-loop
    acceleration correction u_PD, shape (3,) [m/s^2, m/s^2, rad/s^2] (it replaces Kp e + Kd de in
    Eq. 17). Stateless.
    """

    def __init__(self, params: FuzzyPDParams):
        self.params = params
        kp, kd, e_max = (np.asarray(v) for v in (params.kp, params.kd, params.e_max))
        # Level 1 (linear tuning): Kp = S_u S_e / 2, Kd = S_u S_de / 2.
        self.s_e = 1.0 / e_max
        self.s_u = 2.0 * kp * e_max
        self.s_de = self.s_e * kd / kp
        self._peaks_e = input_peaks(*params.peaks_e)
        self._peaks_de = input_peaks(*params.peaks_de)
        self._grid = np.linspace(-1.0, 1.0, int(params.centroid_points))
        h = 1.0 / 6.0
        #: the output sets on the grid (13, G) and the min-max inference's scratch (3, G)
        self._out_mf = np.stack([_trimf(self._grid, c - h, c, c + h) for c in _OUT_CENTRES])
        self._mm_work = np.empty((3, self._grid.shape[0]))

    def normalise(self, e: np.ndarray, de: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 28-29: normalised, clipped inputs; shapes (3,), (3,) in [-1, 1]."""
        e_n = np.clip(self.s_e * np.asarray(e, dtype=float), -1.0, 1.0)
        de_n = np.clip(self.s_de * np.asarray(de, dtype=float), -1.0, 1.0)
        return e_n, de_n

    def normalised_output(self, e_n: np.ndarray, de_n: np.ndarray) -> np.ndarray:
        """u_hat in [-1, 1] for normalised inputs, shape (n,) each -> (n,), by the 7x7 rule
        matrix."""
        if self.params.inference == "product_sum":  # compiled (_product_sum_pd)
            e_n, de_n = (
                np.ascontiguousarray(e_n, dtype=float),
                np.ascontiguousarray(de_n, dtype=float),
            )
            out = np.empty(e_n.shape[0])
            _product_sum_pd(e_n, de_n, out, out, out, self._peaks_e, self._peaks_de, False, out)
            return out
        # min AND, max aggregation per output set, centroid of the clipped union (compiled)
        e_n, de_n = (
            np.ascontiguousarray(e_n, dtype=float),
            np.ascontiguousarray(de_n, dtype=float),
        )
        out = np.empty(e_n.shape[0])
        _min_max_pd(e_n, de_n, out, out, out, self._peaks_e, self._peaks_de, False, self._grid,
                    self._out_mf, self._mm_work, out)
        return out

    def __call__(self, e: np.ndarray, de: np.ndarray) -> np.ndarray:
        """u_PD = S_u * u_hat(e_n, de_n), shape (3,)."""
        # normalise, infer and scale in one compiled call
        if self.params.inference == "product_sum":
            out = np.empty(3)
            _product_sum_pd(
                np.ascontiguousarray(e, dtype=float),
                np.ascontiguousarray(de, dtype=float),
                self.s_e,
                self.s_de,
                self.s_u,
                self._peaks_e,
                self._peaks_de,
                True,
                out,
            )
            return out
        out = np.empty(3)
        _min_max_pd(
            np.ascontiguousarray(e, dtype=float),
            np.ascontiguousarray(de, dtype=float),
            self.s_e,
            self.s_de,
            self.s_u,
            self._peaks_e,
            self._peaks_de,
            True,
            self._grid,
            self._out_mf,
            self._mm_work,
            out,
        )
        return out

    def small_signal_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """Gains of u_PD at zero error (product-sum): Kp / (3 S1_e), Kd / (3 S1_de); shapes (3,),
        (3,)."""
        kp, kd = np.asarray(self.params.kp), np.asarray(self.params.kd)
        return kp / (3.0 * self.params.peaks_e[0]), kd / (3.0 * self.params.peaks_de[0])


def derive_error_ranges(
    pose_errors: np.ndarray, velocity_errors: np.ndarray, kp: ArrayLike, kd: ArrayLike
) -> np.ndarray:
    """Normalisation ranges e_max (= 1/S_e) from a linear RAC run (paper: from the maximum position
    and orientation errors of the end-effector).

    pose_errors, velocity_errors: shape (N, 3), x_des - x_act and x_des' - x_act' [m, m, rad] and
    rates; kp, kd: the linear gains, shape (3,). Level 1 fixes the rate range to e_max Kp / Kd, so
    e_max is chosen such that both normalised inputs of that run stay inside [-1, 1]:
    e_max = max(max |e|, (Kd / Kp) max |e'|), with x and y sharing the position value (error norm
    in the plane) and phi its own. On that run the level-1 fuzzy PD then equals the linear PD.
    Returns shape (3,) [m, m, rad].
    """
    err = np.asarray(pose_errors, dtype=float)
    derr = np.asarray(velocity_errors, dtype=float)
    if err.ndim != 2 or err.shape[1] != 3 or err.shape[0] == 0 or derr.shape != err.shape:
        raise ControlConfigError(
            f"derive_error_ranges: expected two arrays of shape (N, 3), got {err.shape}, "
            f"{derr.shape}"
        )
    if not (np.all(np.isfinite(err)) and np.all(np.isfinite(derr))):
        raise ControlConfigError("derive_error_ranges: the run's errors contain NaN or inf")
    ratio = np.asarray(kd, dtype=float) / np.asarray(kp, dtype=float)
    pos = max(
        float(np.max(np.hypot(err[:, 0], err[:, 1]))),
        float(np.max(np.hypot(ratio[0] * derr[:, 0], ratio[1] * derr[:, 1]))),
    )
    phi = max(float(np.max(np.abs(err[:, 2]))), float(ratio[2] * np.max(np.abs(derr[:, 2]))))
    if pos <= 0.0 or phi <= 0.0:
        raise ControlConfigError(
            f"derive_error_ranges: zero error range (position {pos}, orientation {phi})"
        )
    return np.array([pos, pos, phi])

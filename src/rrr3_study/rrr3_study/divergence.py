"""The divergence verdict: pure, no ROS.

A run is *diverged* from the first step k at which one of these holds (parameters in
``config/divergence.yaml``, overridable per scenario by ``divergence_overrides``):

    |(x, y)_des - (x, y)_act|_k  > max_position_error_m
    |wrap(phi_des - phi_act)|_k  > max_orientation_error_rad
    saturated steps among the last saturation_window_steps (k included)
                                 >= saturation_fraction * saturation_window_steps

``DivergenceMonitor`` checks step by step (the closed loop stops a diverged run at that step; the
cell can do the same from the simulator's ground truth and the controller's saturation flag);
``divergence_verdict`` runs the same monitor over recorded arrays (metrics of a trace or a bag), so
both give the same verdict. A non-finite error is diverged too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rrr3_model.closed_form import _wrap as wrap_scalar
from rrr3_model.errors import SchemaError
from rrr3_model.jit import interpreted, njit
from rrr3_model.schema import Schema, load_schema

from .errors import MetricsError

__all__ = [
    "DivergenceCriterion",
    "load_divergence_criterion",
    "DivergenceMonitor",
    "divergence_verdict",
    "monitor_kernel",
    "tracking_error_kernel",
    "step_errors",
    "MONITOR_STATE_SIZE",
]

#: the monitor's state vector (``monitor_kernel``): steps seen, saturated steps in the window,
#: next window slot, window entries filled
MONITOR_STATE_SIZE = 4
#: monitor_kernel's verdict codes
OK, NON_FINITE, POSITION, ORIENTATION, SATURATION = range(5)


@njit
def tracking_error_kernel(desired_pose: np.ndarray, actual_pose: np.ndarray) -> tuple[float, float]:
    """(|(x, y)_des - (x, y)_act| [m], wrap(phi_des - phi_act) [rad]) of one step's poses (3,):
    the errors the monitor judges, as metrics.tracking_metrics computes them (np.hypot, the one
    wrap; run interpreted by ``step_errors``, compiled by the fast closed loop)."""
    pos = np.hypot(desired_pose[0] - actual_pose[0], desired_pose[1] - actual_pose[1])
    return pos, wrap_scalar(desired_pose[2] - actual_pose[2])


def step_errors(desired_pose: Any, actual_pose: Any) -> tuple[float, float]:
    """``tracking_error_kernel`` on poses (3,) [m, m, rad], as Python floats."""
    pos, phi = interpreted(tracking_error_kernel)(
        np.asarray(desired_pose, dtype=float).reshape(3),
        np.asarray(actual_pose, dtype=float).reshape(3),
    )
    return float(pos), float(phi)


@njit
def monitor_kernel(pos_err: float, phi_err: float, saturated: bool, window: np.ndarray,
                   st: np.ndarray, max_pos: float, max_phi: float, need: float) -> int:
    """One step of ``DivergenceMonitor`` (run interpreted by the class, compiled by the fast
    closed loop): position error norm [m], orientation error [rad], saturated flag; window (W,)
    the last W saturation flags (ring), st (MONITOR_STATE_SIZE,) in place; need = fraction * W.
    Returns the verdict code: OK (0), NON_FINITE, POSITION, ORIENTATION or SATURATION."""
    st[0] += 1.0
    w = window.shape[0]
    full = st[3] == w
    head = int(st[2])
    if full:
        st[1] -= window[head]
    sat = 1.0 if saturated else 0.0
    window[head] = sat
    st[2] = (head + 1) % w
    if not full:
        st[3] += 1.0
    st[1] += sat
    if not (math.isfinite(pos_err) and math.isfinite(phi_err)):
        return NON_FINITE
    if pos_err > max_pos:
        return POSITION
    if abs(phi_err) > max_phi:
        return ORIENTATION
    if st[3] == w and st[1] >= need:
        return SATURATION
    return OK



@dataclass(frozen=True)
class DivergenceCriterion:
    """The thresholds of the module docstring (no defaults: ``load_divergence_criterion``).

    max_position_error_m [m]; max_orientation_error_rad [rad]; saturation_window_steps [steps];
    saturation_fraction [-] in [0, 1].
    """

    max_position_error_m: float
    max_orientation_error_rad: float
    saturation_window_steps: int
    saturation_fraction: float


_SETTINGS: Schema | None = None


def _settings() -> Schema:
    global _SETTINGS
    if _SETTINGS is None:
        _SETTINGS = load_schema("rrr3_study", "divergence")
    return _SETTINGS


def load_divergence_criterion(overrides: Mapping[str, Any] | None = None) -> DivergenceCriterion:
    """The packaged criterion (config/divergence.yaml) with ``overrides``; unknown names or values
    outside their bounds raise MetricsError."""
    s = _settings()
    values = dict(s.defaults)
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(values))
    if unknown:
        raise MetricsError(f"divergence: unknown parameter(s) {unknown}; known: {sorted(values)}")
    values.update(overrides)
    for name, v in values.items():
        try:
            why = s.specs[name].reason(name, v)
        except (TypeError, SchemaError) as exc:
            why = str(exc)
        if why or isinstance(v, bool) or not isinstance(v, (int, float)):
            raise MetricsError(f"divergence: bad value {why or f'{name}: {v!r}'}")
    if int(values["saturation_window_steps"]) != values["saturation_window_steps"]:
        raise MetricsError("divergence: saturation_window_steps must be an integer")
    return DivergenceCriterion(
        float(values["max_position_error_m"]),
        float(values["max_orientation_error_rad"]),
        int(values["saturation_window_steps"]),
        float(values["saturation_fraction"]),
    )


class DivergenceMonitor:
    """Step-by-step verdict. ``update(pos_err, phi_err, saturated)`` (position error norm [m],
    orientation error [rad], torque clipped in this step) returns the reason (str) at the step the
    run diverges and on every later step, '' before; ``diverged``, ``reason``, ``step`` (k of the
    first diverged step, None before)."""

    def __init__(self, criterion: DivergenceCriterion | None = None):
        self.criterion = load_divergence_criterion() if criterion is None else criterion
        c = self.criterion
        self._window = np.zeros(int(c.saturation_window_steps))
        self._st = np.zeros(MONITOR_STATE_SIZE)
        self._need = c.saturation_fraction * c.saturation_window_steps
        self.reason = ""
        self.step: int | None = None

    @property
    def diverged(self) -> bool:
        return bool(self.reason)

    def update(self, pos_err: float, phi_err: float, saturated: bool) -> str:
        if self.reason:
            return self.reason
        c = self.criterion
        k = int(self._st[0])
        code = interpreted(monitor_kernel)(
            pos_err, phi_err, bool(saturated), self._window, self._st, c.max_position_error_m,
            c.max_orientation_error_rad, self._need,
        )
        why = "" if code == OK else self.reason_text(code, k, pos_err, phi_err)
        if why:
            self.reason, self.step = why, k
        return why

    def reason_text(self, code: int, k: int, pos_err: float, phi_err: float) -> str:
        """The reason of verdict ``code`` (monitor_kernel) at step k with these errors."""
        c = self.criterion
        if code == NON_FINITE:
            return f"non-finite tracking error at step {k}"
        if code == POSITION:
            return (
                f"position error {pos_err * 1e3:.1f} mm > {c.max_position_error_m * 1e3:.1f} mm "
                f"at step {k}"
            )
        if code == ORIENTATION:
            return (
                f"orientation error {abs(phi_err):.3f} rad > {c.max_orientation_error_rad:.3f} rad "
                f"at step {k}"
            )
        return (
            f"torque saturated in {int(self._st[1])} of the last {self._window.shape[0]} steps "
            f"(>= {c.saturation_fraction:.0%}) at step {k}"
        )


def divergence_verdict(
    position_error: np.ndarray,
    phi_error: np.ndarray,
    saturated: np.ndarray,
    criterion: DivergenceCriterion | None = None,
) -> tuple[bool, str]:
    """(diverged, reason) of recorded arrays (N,) each: position error norm [m], orientation error
    [rad] (wrapped), saturated flags; the DivergenceMonitor run over them."""
    mon = DivergenceMonitor(criterion)
    c = mon.criterion
    pos = np.ascontiguousarray(position_error, dtype=float).reshape(-1)
    phi = np.ascontiguousarray(phi_error, dtype=float).reshape(-1)
    sat = np.ascontiguousarray(saturated, dtype=bool).reshape(-1)
    n = min(pos.shape[0], phi.shape[0], sat.shape[0])
    k, code = _first_divergence(
        pos[:n], phi[:n], sat[:n], mon._window, mon._st, c.max_position_error_m,
        c.max_orientation_error_rad, mon._need,
    )
    if code != OK:
        mon.reason = mon.reason_text(code, k, float(pos[k]), float(phi[k]))
        mon.step = k
    return mon.diverged, mon.reason


@njit
def _first_divergence(pos: np.ndarray, phi: np.ndarray, sat: np.ndarray, window: np.ndarray,
                      st: np.ndarray, max_pos: float, max_phi: float,
                      need: float) -> tuple[int, int]:
    """``monitor_kernel`` over recorded arrays (n,): (first diverged step, its code), or (-1,
    OK). Comparisons and counts only, so compiled and interpreted agree exactly."""
    for k in range(pos.shape[0]):
        code = monitor_kernel(pos[k], phi[k], sat[k], window, st, max_pos, max_phi, need)
        if code != OK:
            return k, code
    return -1, OK

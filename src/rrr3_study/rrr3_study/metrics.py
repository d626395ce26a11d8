"""Tracking metrics of a run: the single implementation, pure numpy, no ROS.

Used by the ROS-free closed loop (``closed_loop.compute_metrics``) and by the report on bags.
Inputs are arrays over the control steps k = 0..N-1 at t_k:

    rms_pos_err_m, max_pos_err_m   RMS and max of |(x, y)_des - (x, y)_act| [m]
    rms_pos_err_after_m            RMS of the same for t_k >= rms_start (default RMS_AFTER_S =
                                   0.5 s: the start transient left out; None if no sample) [m]
    rms_phi_err_rad                RMS of phi_des - phi_act wrapped to [-pi, pi) [rad]
    peak_torque_nm, rms_torque_nm  per joint, of the commanded torque (3 values each) [N m]
    saturated_steps                steps in which a torque was clipped
    dist_rms_nm                    RMS of the applied disturbance's norm [N m] (None if not given)
    dist_est_rms_err_nm            RMS of |tau_d* - tau_dist| at the same t_k for t_k >= settle
                                   (AFC runs only, else None) [N m]
    diverged, diverged_reason      the divergence verdict (rrr3_study.divergence):
                                   bool and its reason ('' if not diverged)

Tables (``format_metrics_table``) print ``diverged`` instead of the numbers of a diverged run.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rrr3_model.kinematics import wrap_angle  # the one wrap (re-exported for plots)

from .divergence import DivergenceCriterion, divergence_verdict
from .errors import MetricsError

__all__ = [
    "METRIC_KEYS",
    "REASON_KEY",
    "SETTLE_S",
    "RMS_AFTER_S",
    "rms_after",
    "wrap_angle",
    "position_error_norm",
    "tracking_metrics",
    "format_metrics_table",
]

#: Keys of the metrics dictionary, in table order.
METRIC_KEYS = (
    "rms_pos_err_m",
    "rms_pos_err_after_m",
    "max_pos_err_m",
    "rms_phi_err_rad",
    "peak_torque_nm",
    "rms_torque_nm",
    "saturated_steps",
    "dist_rms_nm",
    "dist_est_rms_err_nm",
    "diverged",
)
#: The key of the divergence verdict's reason (a string: not compared as a number).
REASON_KEY = "diverged_reason"
#: Time after which the disturbance estimate is judged [s] (the estimator's start-up is excluded).
SETTLE_S = 0.5
#: Start time of the RMS position error after the start transient (rms_pos_err_after_m) [s].
RMS_AFTER_S = 0.5


def position_error_norm(desired_pose: np.ndarray, actual_pose: np.ndarray) -> np.ndarray:
    """|(x, y)_des - (x, y)_act| (N,) [m] from poses (N, 3) [m, m, rad]."""
    d = np.asarray(desired_pose, dtype=float)[:, :2] - np.asarray(actual_pose, dtype=float)[:, :2]
    return np.hypot(d[:, 0], d[:, 1])


def _rms(x: np.ndarray, axis: int | None = None) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=axis))


def rms_after(t: np.ndarray, x: np.ndarray, start: float = RMS_AFTER_S) -> float | None:
    """RMS of x (N,) over the samples with t (N,) [s] >= start [s]; None if there is none."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    if t.shape != x.shape:
        raise MetricsError(f"rms_after: t has shape {t.shape}, x {x.shape}")
    after = t >= start
    return float(_rms(x[after])) if np.any(after) else None


def tracking_metrics(
    t: np.ndarray,
    desired_pose: np.ndarray,
    actual_pose: np.ndarray,
    torque: np.ndarray,
    saturated: np.ndarray,
    disturbance: np.ndarray | None = None,
    disturbance_estimate: np.ndarray | None = None,
    afc: bool = False,
    settle: float = SETTLE_S,
    criterion: DivergenceCriterion | None = None,
    rms_start: float = RMS_AFTER_S,
) -> dict[str, Any]:
    """The metrics of the module docstring.

    t (N,) [s]; desired_pose, actual_pose (N, 3) [m, m, rad]; torque (N, 3) [N m] commanded;
    saturated (N,) bool; disturbance, disturbance_estimate (N, 3) [N m] or None; afc: whether the
    run's controller estimates the disturbance (only then is dist_est_rms_err_nm computed);
    criterion: the divergence criterion (None: config/divergence.yaml); rms_start: the start
    time [s] of rms_pos_err_after_m (on the run's own clock t). Raises MetricsError (a
    ValueError) on empty or mismatched inputs.
    """
    t = np.asarray(t, dtype=float)
    n = t.shape[0]
    des, act, tau = (np.asarray(a, dtype=float) for a in (desired_pose, actual_pose, torque))
    sat = np.asarray(saturated, dtype=bool)
    if n == 0:
        raise MetricsError("tracking_metrics: no samples")
    for name, arr, shape in (
        ("desired_pose", des, (n, 3)),
        ("actual_pose", act, (n, 3)),
        ("torque", tau, (n, 3)),
        ("saturated", sat, (n,)),
    ):
        if arr.shape != shape:
            raise MetricsError(f"tracking_metrics: {name} has shape {arr.shape}, expected {shape}")
    pos = position_error_norm(des, act)
    phi = wrap_angle(des[:, 2] - act[:, 2])
    m: dict[str, Any] = {
        "rms_pos_err_m": float(_rms(pos)),
        "rms_pos_err_after_m": rms_after(t, pos, rms_start),
        "max_pos_err_m": float(np.max(pos)),
        "rms_phi_err_rad": float(_rms(phi)),
        "peak_torque_nm": [float(v) for v in np.max(np.abs(tau), axis=0)],
        "rms_torque_nm": [float(v) for v in _rms(tau, axis=0)],
        "saturated_steps": int(np.count_nonzero(sat)),
        "dist_rms_nm": None,
        "dist_est_rms_err_nm": None,
    }
    if disturbance is not None:
        dist = np.asarray(disturbance, dtype=float)
        if dist.shape != (n, 3):
            raise MetricsError(
                f"tracking_metrics: disturbance has shape {dist.shape}, expected {(n, 3)}"
            )
        m["dist_rms_nm"] = float(_rms(np.linalg.norm(dist, axis=1)))
        after = t >= settle
        if afc and disturbance_estimate is not None and np.any(after):
            est = np.asarray(disturbance_estimate, dtype=float)
            if est.shape != (n, 3):
                raise MetricsError(
                    f"tracking_metrics: disturbance_estimate has shape {est.shape}, "
                    f"expected {(n, 3)}"
                )
            m["dist_est_rms_err_nm"] = float(_rms(np.linalg.norm(est[after] - dist[after], axis=1)))
    m["diverged"], m[REASON_KEY] = divergence_verdict(pos, phi, sat, criterion)
    return m


def format_metrics_table(
    table: Mapping[str, Mapping[str, Any]], extra: Mapping[str, Mapping[str, str]] | None = None
) -> str:
    """The metrics of several runs as one Markdown table (mm, mrad, N m), one row per run.

    table: {run label: metrics of ``tracking_metrics``}, in row order; extra: more columns,
    {column header: {run label: cell text}} (e.g. the wall time or the real-time factor), appended
    on the right ('-' where a run has no entry). Used by the closed loop, the cell and reproduce.
    A diverged run (``m['diverged']``) shows ``diverged`` in every column but the saturated steps.
    """
    extra = dict(extra or {})

    def opt(v: Any) -> str:
        return "-" if v is None else f"{v:.3f}"

    head = (
        "| run | RMS pos. err. [mm] | max pos. err. [mm] | RMS phi err. [mrad] "
        "| peak torque [N m] (1, 2, 3) "
        "| RMS torque [N m] (1, 2, 3) | sat. steps | dist. RMS [N m] | AFC est. RMS err. [N m] |"
    )
    rows = [head + "".join(f" {h} |" for h in extra), "|---" * (9 + len(extra)) + "|"]
    for key, m in table.items():
        if m.get("diverged"):
            rows.append(
                f"| {key} |"
                + " diverged |" * 5
                + f" {m['saturated_steps']} |"
                + " diverged |" * 2
                + "".join(f" {col.get(key, '-')} |" for col in extra.values())
            )
            continue
        rows.append(
            f"| {key} | {1e3 * m['rms_pos_err_m']:.4f} | {1e3 * m['max_pos_err_m']:.4f} | "
            f"{1e3 * m['rms_phi_err_rad']:.4f} | "
            f"{', '.join(f'{v:.2f}' for v in m['peak_torque_nm'])} | "
            f"{', '.join(f'{v:.2f}' for v in m['rms_torque_nm'])} | {m['saturated_steps']} | "
            f"{opt(m['dist_rms_nm'])} | {opt(m['dist_est_rms_err_nm'])} |"
            + "".join(f" {col.get(key, '-')} |" for col in extra.values())
        )
    return "\n".join(rows)

"""Per-sample arrays of a controller run, kept in memory on request (pure core: no ROS).

For the one-process cell and the tests (``keep_history``): for every answered sample, its step
and time, the torque sent, the law's output (pose estimate, errors, disturbance estimate, flags,
margin, mode), the setpoint it was answered with and whether that setpoint was a held one.
Nothing is kept when it is off.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["SampleHistory", "HISTORY_KEYS"]

#: the arrays of ``SampleHistory.arrays``
HISTORY_KEYS = ("step", "t", "torque", "pose_estimate", "pose_error", "velocity_error",
                "disturbance_estimate", "desired_pose", "desired_velocity", "saturated",
                "near_singularity", "singularity_margin", "setpoint_stale", "setpoint_held",
                "mode")


class SampleHistory:
    """The rows of every answered sample when ``keep`` (module docstring)."""

    def __init__(self, keep: bool):
        self.keep = bool(keep)
        self._rows: dict[str, list[Any]] = {k: [] for k in HISTORY_KEYS}

    def record(self, step: int, t: float, torque: Sequence[float], out: Any, ref: Any,
               held: bool) -> None:
        """Book an answered sample: its ``step`` and ``t`` [s], the ``torque`` (3,) [N m] sent,
        the law's output ``out`` (a ControlOutput), the setpoint ``ref`` it was answered with
        (None: none yet, NaN rows) and ``held`` (that setpoint was the last good one held)."""
        if not self.keep:
            return
        h = self._rows
        h["step"].append(step)
        h["t"].append(t)
        h["torque"].append(np.array(torque))
        h["pose_estimate"].append(out.pose_estimate)
        h["pose_error"].append(out.pose_error)
        h["velocity_error"].append(out.velocity_error)
        h["disturbance_estimate"].append(out.disturbance_estimate)
        h["desired_pose"].append(np.full(3, np.nan) if ref is None else ref.pose)
        h["desired_velocity"].append(np.full(3, np.nan) if ref is None else ref.velocity)
        h["saturated"].append(out.saturated)
        h["near_singularity"].append(out.near_singularity)
        h["singularity_margin"].append(out.singularity_margin)
        h["setpoint_stale"].append(out.setpoint_stale)
        h["setpoint_held"].append(held)
        h["mode"].append(out.mode)

    def arrays(self) -> dict[str, np.ndarray]:
        """step, t (N,); torque, pose_estimate, pose_error, velocity_error, disturbance_estimate,
        desired_pose, desired_velocity (N, 3); saturated, near_singularity, singularity_margin,
        setpoint_stale, setpoint_held, mode (N,)."""
        return {k: np.array(v) for k, v in self._rows.items()}

    def rows(self) -> Mapping[str, Sequence[Any]]:
        """The live per-sample lists behind ``arrays()`` (no copy; read them, never change
        them)."""
        return self._rows

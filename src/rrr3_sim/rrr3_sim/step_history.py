"""Per-step arrays of a simulator run, kept in memory on request (pure core: no ROS).

For the one-process cell and the tests (``keep_history``): at each step k -> k + 1, the sample
before the step (t_k, pose, pose_dot, disturbance at t_k) and the step's result (the torque
applied over [t_k, t_k+1] after the limit, saturated). Nothing is kept when it is off.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["StepHistory", "HISTORY_KEYS"]

#: the arrays of ``StepHistory.arrays``
HISTORY_KEYS = ("t", "pose", "pose_dot", "disturbance", "applied_torque", "saturated")


class StepHistory:
    """The rows of every step when ``keep`` (module docstring)."""

    def __init__(self, keep: bool):
        self.keep = bool(keep)
        self._rows: dict[str, list[Any]] = {k: [] for k in HISTORY_KEYS}

    def record(self, before: Any, result: Any) -> None:
        """Book a step: ``before`` the sensors of sample k (``t``, ``pose``, ``pose_dot``,
        ``disturbance``), ``result`` the plant's step result (``applied_torque``,
        ``saturated``)."""
        if not self.keep:
            return
        h = self._rows
        h["t"].append(before.t)
        h["pose"].append(before.pose)
        h["pose_dot"].append(before.pose_dot)
        h["disturbance"].append(before.disturbance)
        h["applied_torque"].append(result.applied_torque)
        h["saturated"].append(result.saturated)

    def arrays(self) -> dict[str, np.ndarray]:
        """t (N,), pose, pose_dot, disturbance (N, 3) at t_k before step k, applied_torque
        (N, 3) held over [t_k, t_k+1], saturated (N,)."""
        return {k: np.array(v) for k, v in self._rows.items()}

    def rows(self) -> Mapping[str, Sequence[Any]]:
        """The live per-step lists behind ``arrays()`` (no copy; read them, never change them)."""
        return self._rows

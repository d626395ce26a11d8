"""One recorded run as arrays: what the report, the plots and the animation read (``RunData``).

``rrr3_recording.bag_io.read_run`` builds it from a bag; the study's figures take it without
reading a bag themselves.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rrr3_control.registry import is_afc_mode

__all__ = ["RunData"]


@dataclass
class RunData:
    """One recorded run, aligned on the control steps present in every needed topic.

    t (N,) [s] header stamps common to /setpoint, /platform/state and the torque source;
    desired_pose, actual_pose (N, 3) [m, m, rad] (setpoint, ground truth); torque (N, 3) [N m]
    commanded (ControllerStatus.effort, else TorqueCommand.effort); saturated (N,) bool
    (controller clipped at t_k, or the simulator clipped the step that started at t_k);
    disturbance (N, 3) [N m] applied (ground truth; None when /disturbance is absent);
    disturbance_estimate (N, 3) [N m] (ControllerStatus; None when absent); inertia_estimate
    (N, 3) [kg m^2] the controller's online IN (ControllerStatus; None when absent,
    nan in a bag of a status without the field); mode and
    disturbance_model: the strings the cell published ('' when absent; mode: the last one).
    modes: every controller mode of the run in order of first use; segments: the run cut where
    the mode switched, [(mode, i0, i1)] (sample indices i0 <= k < i1 of t; [] without
    /controller/status). coverage: coverage.coverage_section of the bag's per-step topics
    (steps 0 .. the last simulator step), with ``resent`` {topic: identical lockstep re-sends
    left out}. namespace: the topics' prefix ('' = root).
    """

    t: np.ndarray
    desired_pose: np.ndarray
    actual_pose: np.ndarray
    torque: np.ndarray
    saturated: np.ndarray
    disturbance: np.ndarray | None = None
    disturbance_estimate: np.ndarray | None = None
    inertia_estimate: np.ndarray | None = None
    mode: str = ""
    disturbance_model: str = ""
    source: str = ""
    topics: dict[str, int] = field(default_factory=dict)
    modes: list[str] = field(default_factory=list)
    segments: list[tuple[str, int, int]] = field(default_factory=list)
    coverage: dict[str, Any] = field(default_factory=dict)
    namespace: str = ""

    @property
    def afc(self) -> bool:
        """True when the controller ran an AFC mode (its last mode)."""
        return is_afc_mode(self.mode)

    @property
    def complete(self) -> bool:
        """True when every per-step topic holds every step once (coverage says so)."""
        return bool(self.coverage.get("complete", True))

    @property
    def label(self) -> str:
        """Every mode the run used, in order ('rac -> flrac'), or its mode."""
        return " -> ".join(self.modes) if self.modes else self.mode

"""The controller contract's types, for the laws of the registry (rrr3_control.registry): what a
law's ``update(t, sample, ref, setpoint_stale=False)`` gets (``JointSample``: an ``ActuatorSample``;
``ref``: the trajectory's Setpoint of the same instant, fields pose, velocity, acceleration (3,)
each) and what it returns (``ControlOutput``; ``law_output`` builds one from a torque).

A plug-in imports these from here: this module needs numpy only (no compiled kernel), so a
plug-in's module stays light for the registry's questions (rrr3_control.registry.is_afc_mode).
rrr3_control.controllers re-exports them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .errors import ControlConfigError

__all__ = ["ActuatorSample", "ControlOutput", "JointSample", "law_output"]


@dataclass(frozen=True)
class ActuatorSample:
    """Sensing of the three active joints at t_k (rrr3_msgs/ActuatorState): position [rad],
    velocity [rad/s], acceleration [rad/s^2] over the step that ended at t_k, and effort: the
    measured actuator torque [N m] applied over that step. Each shape (3,)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    effort: np.ndarray


@dataclass(frozen=True)
class ControlOutput:
    """What the controller did for one sample (rrr3_msgs/ControllerStatus + TorqueCommand).

    torque (3,) [N m] (finite, within the limit); pose_estimate, velocity_estimate (3,);
    pose_error, velocity_error (3,) = desired - estimated; disturbance_estimate (3,) [N m] (the
    AFC's
    estimate of the applied disturbance, plant sign; zeros in modes without AFC); theta_ref_dd (3,).
    saturated: the control law's torque was clipped to the torque limit (real clipping only);
    fault: the control law did not run for this sample (rejected input, no setpoint yet, pose
    estimate or control law failed) and the last good torque is held; ``message`` says why.
    inertia_estimate (3,) [kg m^2]: the online IN (inertia_estimation; it runs in every mode, the
    *_aafc modes apply it).
    """

    mode: str
    torque: np.ndarray
    pose_estimate: np.ndarray
    velocity_estimate: np.ndarray
    pose_error: np.ndarray
    velocity_error: np.ndarray
    disturbance_estimate: np.ndarray
    theta_ref_dd: np.ndarray
    saturated: bool
    fault: bool
    near_singularity: bool
    singularity_margin: float
    setpoint_stale: bool
    rejected_inputs: int
    message: str = ""
    inertia_estimate: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))


class JointSample(Protocol):
    """What the controller reads of a sensor sample (ActuatorSample, or a message converted to
    one): each of shape (3,), possibly malformed (then the sample is rejected)."""

    @property
    def position(self) -> Any:
        """Active joint angles [rad]."""

    @property
    def velocity(self) -> Any:
        """Active joint rates [rad/s]."""

    @property
    def acceleration(self) -> Any:
        """Active joint accelerations over the last step [rad/s^2]."""

    @property
    def effort(self) -> Any:
        """Measured actuator torque over the last step [N m]."""


def law_output(torque: Any, **fields: Any) -> ControlOutput:
    """A ControlOutput for a plug-in law to return: ``torque`` (3,) [N m] and any other field of
    ControlOutput by name (pose_estimate, pose_error, singularity_margin, message...); the rest
    NaN or off. The boundary (PluginController) sets mode, the clipping, the fault and stale
    flags and the counters itself."""
    nan3 = np.full(3, np.nan)
    base: dict[str, Any] = {
        "mode": "", "torque": torque, "pose_estimate": nan3, "velocity_estimate": nan3,
        "pose_error": nan3, "velocity_error": nan3, "disturbance_estimate": np.zeros(3),
        "theta_ref_dd": nan3, "saturated": False, "fault": False, "near_singularity": False,
        "singularity_margin": float("nan"), "setpoint_stale": False, "rejected_inputs": 0,
        "message": "", "inertia_estimate": nan3,
    }
    unknown = sorted(set(fields) - set(base))
    if unknown:
        raise ControlConfigError(f"law_output: unknown field(s) {unknown}; known: {sorted(base)}")
    base.update(fields)
    return ControlOutput(**base)

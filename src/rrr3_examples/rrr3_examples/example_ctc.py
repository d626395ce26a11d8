"""``example_ctc``: a computed-torque PD in joint space, registered as a controller plug-in.

    theta_d = IK(x_d),  theta_d' = J(x_d) x_d',  theta_d'' = J(x_d) x_d'' + J_dot(x_d) x_d'
    tau = M(x) (theta_d'' + Kp (theta_d - theta) + Kd (theta_d' - theta')) + C theta' + G

x is the pose estimated by direct kinematics from the measured theta (seeded by the previous
estimate, the setpoint's pose before the first), M, C theta' and G are taken there, all from the
controller's own model (rrr3_model.model.Rrr3Model, ``LawContext.model``). Kp, Kd per joint:
config/example_ctc.yaml. The controller's boundary (rrr3_control.controllers.PluginController)
checks the inputs, clips the torque to the limit and catches a failing step (a direct kinematics
that does not converge raises here: a counted fault, the torque held).

Registered in setup.py: ``'rrr3_control.controllers': ['example_ctc =
rrr3_examples.example_ctc:LAW']``. This module imports no compiled kernel: the registry can load
``LAW`` cheaply; the model's kernels run when the law does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rrr3_control.contract import ControlOutput, law_output
from rrr3_control.registry import ControllerLaw, LawContext

__all__ = ["ExampleCtc", "LAW"]


class ExampleCtc:
    """The law (module docstring); built by the registry from a LawContext."""

    def __init__(self, ctx: LawContext):
        self.model = ctx.model
        self.kp = np.asarray(ctx.params["kp"], dtype=float)
        self.kd = np.asarray(ctx.params["kd"], dtype=float)
        self.reset()

    def reset(self) -> None:
        """Forget the pose estimate."""
        self.pose: np.ndarray | None = None

    def update(self, _t: float, sample: Any, ref: Any) -> ControlOutput:
        """The torque for the sample (theta, theta' (3,)) and the setpoint ref (pose, velocity,
        acceleration (3,)) of the sample's time (unused: the law is time-invariant)."""
        seed = ref.pose if self.pose is None else self.pose
        pose = self.model.direct_kinematics_fast(sample.position, seed)
        now = self.model.control_terms(pose, theta_dot=sample.velocity)  # x', M, C theta', G
        self.pose = pose
        want = self.model.control_terms(ref.pose, pose_dot=ref.velocity)  # J, J_dot x' at x_d
        theta_d = self.model.inverse_kinematics(ref.pose)
        theta_d_dot = want.jacobian @ ref.velocity
        theta_d_dd = want.jacobian @ ref.acceleration + want.jacobian_dot_velocity
        v = (theta_d_dd + self.kp * (theta_d - sample.position)
             + self.kd * (theta_d_dot - sample.velocity))
        tau = now.mass @ v + now.velocity_torque + now.gravity_torque
        e = ref.pose - pose
        e[2] = (e[2] + np.pi) % (2 * np.pi) - np.pi
        return law_output(tau, pose_estimate=pose, velocity_estimate=now.velocity, pose_error=e,
                          velocity_error=ref.velocity - now.velocity, theta_ref_dd=v,
                          singularity_margin=float(min(now.margins)))


#: The registry entry (entry point ``example_ctc``): the law and its parameter schema.
LAW = ControllerLaw(factory=ExampleCtc, schema=("rrr3_examples", "example_ctc"),
                    description="computed-torque PD in joint space (an example plug-in)")

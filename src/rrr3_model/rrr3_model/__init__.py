"""rrr3_model: the 3-RRR planar parallel manipulator model (no ROS dependency).

Parameters (``params``), kinematics (``kinematics``, ``direct_kinematics``), NOC dynamics
(``dynamics``; compiled scalar form ``closed_form``), the model object (``model.Rrr3Model``) and the
home-pose analysis (``workspace``).
"""

from .errors import (
    AssemblyModeJumpError,
    DirectKinematicsError,
    ModelError,
    ParameterError,
    SingularityError,
    UnreachablePoseError,
)
from .model import Rrr3Model
from .params import RobotParams, load_robot_params

__all__ = [
    "Rrr3Model", "RobotParams", "load_robot_params", "ModelError", "ParameterError",
    "UnreachablePoseError", "DirectKinematicsError", "AssemblyModeJumpError", "SingularityError",
]

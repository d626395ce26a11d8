"""rrr3_model: the 3-RRR planar parallel manipulator model (no ROS dependency).

Parameters (``params``), kinematics (``kinematics``, ``direct_kinematics``), NOC dynamics
(``dynamics``; compiled scalar form ``closed_form``), the model object (``model.Rrr3Model``) and the
home-pose analysis (``workspace``).
"""

from typing import TYPE_CHECKING, Any

from .errors import (
    AssemblyModeJumpError,
    DirectKinematicsError,
    ModelError,
    ParameterError,
    SingularityError,
    UnreachablePoseError,
)

if TYPE_CHECKING:
    from .model import Rrr3Model
    from .params import RobotParams, load_robot_params

#: names loaded on first use: ``rrr3_model.errors`` or ``rrr3_model.schema`` alone (what the
#: parameter layer and the recorder need) does not compile or load the numba kernels
_LAZY = {"Rrr3Model": "model", "RobotParams": "params", "load_robot_params": "params"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from importlib import import_module

        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Rrr3Model", "RobotParams", "load_robot_params", "ModelError", "ParameterError",
    "UnreachablePoseError", "DirectKinematicsError", "AssemblyModeJumpError", "SingularityError",
]

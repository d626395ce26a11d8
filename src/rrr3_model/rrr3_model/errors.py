"""Exception types of the robot model (one base class, ``ModelError``)."""

__all__ = [
    "ModelError",
    "ParameterError",
    "SchemaError",
    "UnreachablePoseError",
    "DirectKinematicsError",
    "AssemblyModeJumpError",
    "SingularityError",
]


class ModelError(Exception):
    """Base class of every error raised by ``rrr3_model``."""


class ParameterError(ModelError, ValueError):
    """A robot parameter is missing, malformed or physically impossible."""


class SchemaError(ModelError, ValueError):
    """A parameter schema file (rrr3_model.schema) is malformed, or a default violates its entry."""


class UnreachablePoseError(ModelError):
    """A platform pose cannot be assembled: some leg is too short or too long (A.3 has |cos| >
    1)."""


class DirectKinematicsError(ModelError):
    """The direct kinematics did not converge, or the joint angles admit no assembly."""


class AssemblyModeJumpError(DirectKinematicsError):
    """The direct kinematics converged, but to another assembly mode than the seed's."""


class SingularityError(ModelError):
    """The pose is (numerically) singular: J or the constraint matrix A cannot be inverted."""

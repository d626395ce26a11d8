"""Exceptions of rrr3_common: one base class, one subclass per kind of failure."""

from __future__ import annotations

__all__ = ["CommonError", "ParameterSpecError", "DuplicateNodeNameError"]


class CommonError(Exception):
    """Base class of every rrr3_common error."""


class ParameterSpecError(CommonError, ValueError):
    """A node parameter cannot be declared from its dataclass field (no spec, no ROS type), or a
    value is outside its declared bounds/choices."""


class DuplicateNodeNameError(CommonError):
    """Another node with this node's fully qualified name is already on the ROS graph."""

"""Exception types of rrr3_control (one base class, caught at the node boundary)."""

__all__ = [
    "ControlError",
    "ControlConfigError",
    "PluginError",
    "SamplePeriodError",
    "SetpointWindowError",
    "TrajectoryError",
    "UnknownModeError",
]


class ControlError(Exception):
    """Base class of every error raised by rrr3_control."""


class ControlConfigError(ControlError, ValueError):
    """A controller, fuzzy, AFC or trajectory parameter is missing, malformed or out of range."""


class SamplePeriodError(ControlConfigError):
    """The sensor samples' stamps are not spaced by the controller's control_period (or a whole
    multiple of it, lost samples): the plant's dt and the controller's control_period disagree, or
    time went backwards. A configuration mismatch, so a ControlConfigError."""


class SetpointWindowError(ControlError):
    """A setpoint window (rrr3_msgs/CartesianSetpointWindow) is malformed: its arrays do not hold
    three values per stamp. The controller refuses the whole window (counted, logged)."""


class TrajectoryError(ControlError):
    """The desired path is unreachable, or passes too close to a singularity, or t is invalid."""


class UnknownModeError(ControlError, KeyError):
    """A controller mode that is not in the registry was requested."""

    def __str__(self) -> str:  # KeyError would quote the message otherwise
        return str(self.args[0]) if self.args else ""


class PluginError(ControlError):
    """A registered controller law cannot be used: its entry point does not load or names no
    ControllerLaw, its factory or parameter schema does not import or read, building it failed,
    or its mode is registered twice. The message names the entry point and its distribution."""

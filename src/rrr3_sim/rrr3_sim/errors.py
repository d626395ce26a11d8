"""Exception types of the simulator core (one base class, ``SimError``)."""

__all__ = ["SimError", "PlantConfigError", "TorqueCommandError", "PlantStateError",
           "ControlRateError"]


class SimError(Exception):
    """Base class of every error raised by ``rrr3_sim``."""


class PlantConfigError(SimError, ValueError):
    """A plant or disturbance parameter is missing or malformed."""


class TorqueCommandError(SimError, ValueError):
    """A torque command is not three finite numbers."""


class PlantStateError(SimError):
    """The integration reached a pose where the model is undefined (unreachable or singular)."""


class ControlRateError(SimError, ValueError):
    """The control rate is not the plant's rate divided by a whole number (>= 1)."""

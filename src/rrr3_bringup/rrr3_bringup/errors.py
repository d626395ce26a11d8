"""Exceptions of rrr3_bringup: one base class, one subclass per kind of failure.

``PROJECT_ERRORS`` are the error bases a runner catches at its boundary: its own and those of the
study and recording packages it calls (each package has its own base class).
"""

from __future__ import annotations

from rrr3_recording.errors import RecordingError
from rrr3_study.errors import StudyError

# (ParameterSpecError lives in rrr3_common.errors, with the parameter declaration it belongs to.)
__all__ = ["BringupError", "ReproductionError", "CellError", "CellInterrupted", "IsolationError",
           "PROJECT_ERRORS"]


class BringupError(Exception):
    """Base class of every rrr3_bringup error."""


class ReproductionError(BringupError):
    """A reproduction scenario failed to run or produced no usable bag."""


class CellError(BringupError):
    """The one-process cell could not run its scenario to the end (node refused, stop, timeout)."""


class CellInterrupted(CellError):
    """The one-process cell stopped on a stop request (SIGINT/SIGTERM through
    rrr3_common.entry_point.StopRequest) before its scenario was done; not a failure."""


class IsolationError(BringupError):
    """No free DDS domain for an isolated run, or a bad explicit one (rrr3_bringup.isolation)."""


#: what a runner of this package catches at its boundary (its own errors, the study's, the
#: recording's)
PROJECT_ERRORS = (BringupError, StudyError, RecordingError)

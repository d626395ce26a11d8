"""Exceptions of rrr3_bringup: one base class, one subclass per kind of failure."""

from __future__ import annotations

# (ParameterSpecError lives in rrr3_common.errors, with the parameter declaration it belongs to.)
__all__ = ["BringupError", "RecorderError", "BagReadError", "ReindexError", "ReportError", "ReproductionError",
           "ScenarioError", "CellError", "CellInterrupted", "MetricsError", "IsolationError"]


class BringupError(Exception):
    """Base class of every rrr3_bringup error."""


class RecorderError(BringupError):
    """The recorder cannot start or had to stop (existing output, unwritable path, write failure)."""


class BagReadError(BringupError):
    """A bag cannot be read, or lacks the topics an analysis needs."""


class ReindexError(BagReadError):
    """A bag's storage file cannot be read back into a bag (none, several, unreadable tables)."""


class ReportError(BringupError):
    """A report cannot be produced (bad arguments, nothing to analyse)."""


class ReproductionError(BringupError):
    """A reproduction scenario failed to run or produced no usable bag."""


class ScenarioError(BringupError, ValueError):
    """A scenario name or file cannot be found or read, or a scenario value is malformed."""


class CellError(BringupError):
    """The one-process cell could not run its scenario to the end (node refused, stop, timeout)."""


class CellInterrupted(CellError):
    """The one-process cell stopped on a stop request (SIGINT/SIGTERM through
    rrr3_common.entry_point.StopRequest) before its scenario was done; not a failure."""


class MetricsError(BringupError, ValueError):
    """Metrics asked of empty or mismatched arrays."""


class SweepError(BringupError, ValueError):
    """A bad sweep spec or a failed sweep (rrr3_bringup.sweep)."""


class IsolationError(BringupError):
    """No free DDS domain for an isolated run, or a bad explicit one (rrr3_bringup.isolation)."""

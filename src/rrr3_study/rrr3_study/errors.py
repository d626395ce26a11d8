"""Exceptions of rrr3_study: one base class, one subclass per kind of failure."""

from __future__ import annotations

__all__ = ["StudyError", "ScenarioError", "MetricsError", "SweepError", "ReportError",
           "CompareError"]


class StudyError(Exception):
    """Base class of every rrr3_study error."""


class ScenarioError(StudyError, ValueError):
    """A scenario name or file cannot be found or read, or a scenario value is malformed."""


class MetricsError(StudyError, ValueError):
    """Metrics asked of empty or mismatched arrays."""


class SweepError(StudyError, ValueError):
    """A bad sweep spec or a failed sweep (rrr3_study.sweep)."""


class ReportError(StudyError):
    """A report or figure cannot be produced (bad arguments, nothing to analyse)."""


class CompareError(StudyError, ValueError):
    """A comparison's input cannot be used (no such bag or scenario, a bad mode, a mode given
    to a bag, labels that clash) (rrr3_study.compare)."""

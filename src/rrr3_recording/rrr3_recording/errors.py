"""Exceptions of rrr3_recording: one base class, one subclass per kind of failure."""

from __future__ import annotations

__all__ = ["RecordingError", "RecorderError", "BagWriteError", "BagReadError", "ReindexError"]


class RecordingError(Exception):
    """Base class of every rrr3_recording error."""


class RecorderError(RecordingError):
    """The recorder cannot start or had to stop (existing output, unwritable path, write
    failure)."""


class BagWriteError(RecorderError):
    """A write into the bag being recorded failed (full disk, a topic that cannot be added)."""


class BagReadError(RecordingError):
    """A bag cannot be read, or lacks the topics an analysis needs."""


class ReindexError(BagReadError):
    """A bag's storage file cannot be read back into a bag (none, several, unreadable tables)."""

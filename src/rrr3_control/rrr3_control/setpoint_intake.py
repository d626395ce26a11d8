"""The controller's setpoint intake: the stream's setpoints and the windows into its buffer.

``SetpointIntake`` takes what the controller node's setpoint subscriptions deliver (a
CartesianSetpoint of the stream, a CartesianSetpointWindow; read duck-typed) into the
``SetpointBuffer``, with the checks made on arrival, and keeps the counts and the throttled
warnings of what it leaves out: a setpoint stamped at or before the last answered sample is stale
(dropped, ``stale_setpoints``); a stream setpoint the controller's model refuses
(rrr3_control.setpoint_check: non-finite, unreachable, singular, margin below ``min_margin``) and
a window's non-finite one go in as ``REFUSED`` (``rejected_setpoints``: the sample is answered
with the last good setpoint held); a window's setpoint of a stamp the buffer holds already is
ignored (``duplicate_setpoints``); a malformed window is refused whole (``rejected_windows``), one
out of stamp order taken all the same (``out_of_order_windows``). A window's setpoint is checked
against the model when a sample uses it (``admitted_planned``, from the node's step): one check
per sample. ``check_ahead`` runs that check early, for the setpoint the next sample will use,
after the node has answered the current one (off the path from the sample to its command); its
result is kept and used, counted and logged when the sample comes, so what is counted, logged and
answered is the same either way. ``received`` counts the messages taken (the node adds its
samples).

The logger is the node's (``warning(text, throttle_duration_sec=...)``). It reads the messages
themselves (their stamps through rrr3_common.stamps, a setpoint through
rrr3_control.conversions), so it belongs to the controller's ROS shell, beside the node and the
conversions; it imports no rclpy and is tested without it.
"""

from __future__ import annotations

from typing import Any

from rrr3_common.stamps import msg_stamp_ns, pairing_key
from rrr3_model.model import Rrr3Model

from .conversions import setpoint_from_msg
from .errors import SetpointWindowError
from .setpoint_buffer import Pairing, SetpointBuffer
from .setpoint_check import setpoint_rejection
from .setpoint_window import PlannedSetpoint, take_window, window_arrays
from .trajectory import Setpoint

__all__ = ["REFUSED", "SetpointIntake"]

#: Stands in the setpoint buffer for a refused setpoint: its sample is answered with the last good
#: one held (the pairing stays exact, no setpoint_timeout wait).
REFUSED: Any = object()


class SetpointIntake:
    """Setpoints into ``buffer`` (see the module docstring); ``model`` is the admission check's
    own model instance, ``logger`` the node's."""

    def __init__(self, buffer: SetpointBuffer, model: Rrr3Model, min_margin: float, logger: Any):
        self.buffer = buffer
        self.model = model
        self.min_margin = min_margin
        self._log = logger
        #: messages taken: samples (counted by the node), stream setpoints, windows (and the
        #: setpoints they held)
        self.received = {"samples": 0, "setpoints": 0, "windows": 0, "window_setpoints": 0}
        #: check_ahead's result: (the PlannedSetpoint, its Setpoint, the rejection or None)
        self._ahead: tuple[PlannedSetpoint, Setpoint, str | None] | None = None
        self.rejected_setpoints = 0
        self.stale_setpoints = 0
        #: window setpoints ignored (a stamp the buffer held already), windows refused whole
        #: (malformed), windows whose stamps were not in increasing order (taken all the same)
        self.duplicate_setpoints = 0
        self.rejected_windows = 0
        self.out_of_order_windows = 0

    def admitted(self, sp: Setpoint, ns: int) -> Any:
        """``sp`` if the controller's model admits it (rrr3_control.setpoint_check), else
        ``REFUSED`` (counted, logged): its sample is answered with the last good one held."""
        why = setpoint_rejection(self.model, sp, self.min_margin)
        if why is None:
            return sp
        self._warn_rejected(ns, why, 1)
        return REFUSED

    def check_ahead(self, planned: Any) -> None:
        """Run the model check of ``planned`` (a window's PlannedSetpoint; anything else is
        ignored) now and keep its result for ``admitted_planned``."""
        if isinstance(planned, PlannedSetpoint):
            sp = planned.setpoint()
            self._ahead = (planned, sp, setpoint_rejection(self.model, sp, self.min_margin))

    def admitted_planned(self, planned: PlannedSetpoint, ns: int) -> Any:
        """``admitted`` for a window's setpoint: its Setpoint if the model admits it, else
        ``REFUSED`` (counted, logged); the check ``check_ahead`` ran for this very setpoint is
        used, else it runs now."""
        ahead = self._ahead
        self._ahead = None
        if ahead is None or ahead[0] is not planned:
            return self.admitted(planned.setpoint(), ns)
        sp, why = ahead[1], ahead[2]
        if why is None:
            return sp
        self._warn_rejected(ns, why, 1)
        return REFUSED

    def _warn_stale(self, ns: int, count: int, answered_key: int) -> None:
        self.stale_setpoints += count
        self._log.warning(
            f"setpoint for t = {ns * 1e-9:.6f} s came after the sample of t = "
            f"{answered_key * 1e-6:.6f} s had been answered: dropped ({self.stale_setpoints} "
            "stale setpoints so far)", throttle_duration_sec=1.0)

    def _warn_rejected(self, ns: int, why: str, count: int) -> None:
        self.rejected_setpoints += count
        self._log.warning(
            f"rejected setpoint for t = {ns * 1e-9:.6f} s: {why}; holding the last good one "
            f"({self.rejected_setpoints} rejected setpoints so far)", throttle_duration_sec=1.0)

    def stream(self, msg: Any, last_key: int | None) -> Pairing | None:
        """A stream setpoint (``last_key``: the last answered sample's, None before the first):
        checked on arrival; one of a stamp the buffer holds replaces it (a live stream corrects
        what it or a window sent before). The pairing it completes, if any."""
        self.received["setpoints"] += 1
        ns = msg_stamp_ns(msg.header.stamp)
        key = pairing_key(ns)
        if last_key is not None and key <= last_key:
            self._warn_stale(ns, 1, last_key)
            return None
        sp = self.admitted(setpoint_from_msg(msg), ns)
        return self.buffer.offer_setpoint(key, sp)

    def window(self, msg: Any, last_key: int | None) -> Pairing | None:
        """A window: every setpoint into the buffer (rrr3_control.setpoint_window.take_window);
        the pairing it completes, if any."""
        self.received["windows"] += 1
        stamps = msg.stamp_ns
        self.received["window_setpoints"] += len(stamps)
        try:
            arrays = window_arrays(len(stamps), msg.pose, msg.velocity, msg.acceleration)
        except SetpointWindowError as exc:
            self.rejected_windows += 1
            self._log.warning(f"refused a setpoint window: {exc} ({self.rejected_windows} "
                              "windows refused so far)", throttle_duration_sec=1.0)
            return None
        keys = [pairing_key(ns) for ns in stamps]
        got = take_window(self.buffer, keys, arrays, last_key, REFUSED)
        self.duplicate_setpoints += got.duplicates
        if got.out_of_order:
            self.out_of_order_windows += 1
            self._log.warning(
                f"setpoint window of {len(keys)} setpoints has {got.out_of_order} stamps not "
                "above the one before: each taken by its own stamp "
                f"({self.out_of_order_windows} such windows so far)", throttle_duration_sec=1.0)
        if got.stale:
            answered = last_key
            if answered is None:  # stale behind the sample a setpoint of this window answered
                assert got.pairing is not None
                answered = got.pairing.key
            self._warn_stale(min(stamps), got.stale, answered)
        if got.refused:
            self._warn_rejected(got.refused_at[0] * 1000, "non-finite pose, velocity or "
                                "acceleration in a window", got.refused)
        return got.pairing

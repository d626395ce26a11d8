"""The control rate of a sampled-data run: which plant steps are samples (pure core: no ROS).

The plant integrates at its own step dt (plant.yaml ``dt``) under a zero-order hold of the last
command; the controller sees a sample and answers it only every ``every`` = plant rate /
control rate plant steps (a whole number >= 1, else ``ControlRateError``). Sample m is the plant
step m x every, at t = m x every x dt; the torque that answers it is held over the ``every``
plant steps that follow. A slower control rate is therefore a sampled-data system, not a slower
robot: the plant's step, its disturbance and its sensors stay those of dt.

    rate = ControlRate(dt=0.001, control_rate_hz=250.0)   # every = 4, period = 0.004 s
    rate.is_sample(8), rate.sample_index(8)                # True, 2

``control_rate_hz`` = 0 is the plant rate (every = 1: every step is a sample, as without it).
The simulator node (its lockstep and realtime steps) and the ROS-free closed loop
(rrr3_study.closed_loop) ask this one class when the controller is asked.
"""

from __future__ import annotations

from .errors import ControlRateError

__all__ = ["ControlRate", "RATIO_TOLERANCE"]

#: how far plant rate / control rate may be from a whole number (relative) [-]
RATIO_TOLERANCE = 1e-9


class ControlRate:
    """The samples of a run with plant step ``dt`` [s] at ``control_rate_hz`` [Hz] (0 = the plant
    rate). Attributes: ``every`` (plant steps per control period), ``period`` (the control
    period every x dt [s]), ``rate_hz`` (the control rate [Hz])."""

    def __init__(self, dt: float, control_rate_hz: float = 0.0):
        dt, rate = float(dt), float(control_rate_hz)
        if not dt > 0.0:
            raise ControlRateError(f"control rate: the plant step dt = {dt!r} s must be > 0")
        if rate == 0.0:
            every = 1
        else:
            if not rate > 0.0 or rate != rate:
                raise ControlRateError(f"control_rate_hz = {control_rate_hz!r} must be > 0 "
                                       "(0: the plant rate)")
            ratio = 1.0 / (dt * rate)
            every = round(ratio)
            if every < 1 or abs(ratio - every) > RATIO_TOLERANCE * max(1.0, ratio):
                raise ControlRateError(
                    f"control_rate_hz = {rate:g} Hz: the plant rate 1 / dt = {1.0 / dt:g} Hz "
                    f"(dt = {dt:g} s) divided by it is {ratio:.6g}, not a whole number >= 1; "
                    "give a control rate that divides the plant rate (e.g. "
                    f"{', '.join(f'{1.0 / (dt * n):g}' for n in (1, 2, 4, 5, 10))} Hz), or 0 "
                    "for the plant rate")
        self.dt = dt
        self.every = int(every)
        self.period = self.every * dt
        self.rate_hz = 1.0 / self.period

    def check_watchdog(self, timeout_s: float) -> None:
        """Realtime: the watchdog (fed by each answer, checked once a control period) must allow
        more than one control period of silence; ControlRateError otherwise."""
        if not float(timeout_s) > self.period:
            raise ControlRateError(
                f"watchdog_timeout = {timeout_s:g} s must exceed the control period "
                f"{self.period:g} s (control_rate_hz = {self.rate_hz:g} Hz), or every period "
                "would trip it")

    def is_sample(self, step: int) -> bool:
        """Plant step ``step`` is a sample (the controller is asked there)."""
        return step % self.every == 0

    def sample_index(self, step: int) -> int:
        """The index m of the control period that plant step ``step`` lies in (m x every <= step
        < (m + 1) x every)."""
        return step // self.every

    def __repr__(self) -> str:
        return f"ControlRate(dt={self.dt!r}, every={self.every})"

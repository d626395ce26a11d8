"""A burst of stray torque commands: what a second publisher on the command
topic sends, as a pure description both the ROS-free loop and a node-level test can use.

``StrayBurst(start_step, steps, torque)``: during steps k = start_step .. start_step + steps - 1 the
actuators apply ``torque`` (3,) [N m] instead of the controller's command (the plant clips it to its
limit); ``torque_at(k)`` gives it (None outside the burst), ``commands(dt)`` the (t_k [s], torque)
pairs a publisher would send. ``PAPER_BURST`` is the burst of the tests: 10 ms of
(+1e6, -1e6, +1e6) N m (clipped to +-200 N m) from t = 1 s, which FLRAC rides out (63 mm peak error)
and which drove the unbounded FLRAC-AFC into a singularity (docs/robustness.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ScenarioError

__all__ = ["StrayBurst", "PAPER_BURST"]


@dataclass(frozen=True)
class StrayBurst:
    """start_step (k of the first stray step, t_k = k dt), steps (>= 1), torque (3,) [N m]."""

    start_step: int
    steps: int
    torque: tuple[float, float, float]

    def __post_init__(self) -> None:
        if int(self.start_step) != self.start_step or self.start_step < 0:
            raise ScenarioError(
                f"stray burst: start_step must be an integer >= 0, got {self.start_step!r}"
            )
        if int(self.steps) != self.steps or self.steps < 1:
            raise ScenarioError(f"stray burst: steps must be an integer >= 1, got {self.steps!r}")
        tau = np.asarray(self.torque, dtype=float)
        if tau.shape != (3,) or not np.all(np.isfinite(tau)):
            raise ScenarioError(
                f"stray burst: torque must be three finite numbers, got {self.torque!r}"
            )
        object.__setattr__(self, "start_step", int(self.start_step))
        object.__setattr__(self, "steps", int(self.steps))
        object.__setattr__(self, "torque", tuple(float(v) for v in tau))

    def torque_at(self, k: int) -> np.ndarray | None:
        """The stray torque (3,) [N m] applied over step k, or None outside the burst."""
        if self.start_step <= k < self.start_step + self.steps:
            return np.array(self.torque)
        return None

    def commands(self, dt: float) -> list[tuple[float, np.ndarray]]:
        """(t_k [s], torque (3,) [N m]) for every stray step, dt the control period [s]."""
        return [
            (k * dt, np.array(self.torque))
            for k in range(self.start_step, self.start_step + self.steps)
        ]


#: The tests' burst (module docstring).
PAPER_BURST = StrayBurst(start_step=1000, steps=10, torque=(1e6, -1e6, 1e6))

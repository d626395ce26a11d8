"""A test-only controller plug-in that misbehaves on purpose (test_plugin_faults.py registers it
at run time through a patched entry-point list): a zero-torque law that, at chosen samples,
raises, returns NaN, returns a torque of the wrong shape or returns something without a torque.

``FAULTS``: sample index -> what goes wrong there; every other sample answers a small constant
torque, so that a held (last good) torque differs from zeros.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rrr3_control.contract import ControlOutput, law_output
from rrr3_control.registry import ControllerLaw, LawContext

#: sample index -> the fault of that sample
FAULTS = {3: "raise", 5: "nan", 7: "shape", 9: "none"}
#: the torque of a good sample [N m]
GOOD_TORQUE = np.array([0.5, -0.25, 0.125])


class FaultyLaw:
    """See the module docstring; ``resets`` counts reset() calls."""

    def __init__(self, ctx: LawContext):
        self.mode = ctx.mode
        self.resets = 0
        self.k = 0

    def reset(self) -> None:
        self.resets += 1
        self.k = 0

    def update(self, _t: float, _sample: Any, ref: Any) -> ControlOutput | None:
        k, self.k = self.k, self.k + 1
        fault = FAULTS.get(k)
        if fault == "raise":
            raise ZeroDivisionError("the law divided by zero on purpose")
        if fault == "nan":
            return law_output(np.array([np.nan, 0.0, 0.0]))
        if fault == "shape":
            return law_output(np.zeros(4))
        if fault == "none":
            return None
        return law_output(GOOD_TORQUE.copy(), pose_estimate=np.asarray(ref.pose))


LAW = ControllerLaw(factory=FaultyLaw, description="a law that fails on purpose (tests)")
#: an entry point's object that is no ControllerLaw (the registry refuses it)
NOT_A_LAW = FaultyLaw

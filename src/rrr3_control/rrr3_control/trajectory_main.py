"""The ``trajectory`` executable: ``trajectory_node.main`` with the model's kernels interpreted.

The trajectory process evaluates the model once, in the start-up check of the whole path
(``ButterflyTrajectory.check_path``, 501 poses by default), and never on the 1 kHz path. Run
interpreted (``RRR3_NO_JIT=1``, rrr3_model.jit: the same kernel source), that check and the imports
take about 0.3 s of CPU; with numba they take about 1 s (numba's import, its target and the cached
kernels loaded), which every start of the process paid. The setpoints are plain numpy either way.
A ``RRR3_NO_JIT`` already set in the environment wins.
"""

from __future__ import annotations

import os

os.environ.setdefault("RRR3_NO_JIT", "1")

from .trajectory_node import main  # noqa: E402  (after the switch: rrr3_model.jit reads it)

__all__ = ["main"]

"""The ``trajectory`` executable's module (rrr3_control.trajectory_main) runs the model's kernels
interpreted: numba is not even imported, a ``RRR3_NO_JIT`` already set wins, and the path check it
runs at start gives exactly the compiled kernels' result."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params
from rrr3_model.jit import JIT_ENABLED
from rrr3_model.model import Rrr3Model
from rrr3_model.params import load_robot_params

_PROBE = """
import json, sys
import rrr3_control.trajectory_main
from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params
from rrr3_model.jit import JIT_ENABLED
from rrr3_model.model import Rrr3Model
from rrr3_model.params import load_robot_params
check = ButterflyTrajectory(load_trajectory_params()).check_path(Rrr3Model(load_robot_params()))
print(json.dumps({"numba": "numba" in sys.modules, "jit": JIT_ENABLED,
                  "margin": check.min_margin.hex(), "t": check.t_min.hex()}))
"""


def _probe(**env: str) -> dict:
    full = {k: v for k, v in os.environ.items() if k != "RRR3_NO_JIT"}
    full.update(env)
    out = subprocess.run([sys.executable, "-c", _PROBE], env=full, capture_output=True, text=True,
                         timeout=120, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_the_executable_runs_interpreted_and_checks_the_path_as_the_compiled_kernels_do():
    got = _probe()
    assert got["numba"] is False and got["jit"] is False, got
    assert JIT_ENABLED, "this test process should run the compiled kernels (RRR3_NO_JIT unset)"
    compiled = ButterflyTrajectory(load_trajectory_params()).check_path(
        Rrr3Model(load_robot_params()))
    assert float.fromhex(got["margin"]) == compiled.min_margin
    assert float.fromhex(got["t"]) == compiled.t_min
    assert np.isfinite(compiled.min_margin) and compiled.min_margin > 0


def test_a_jit_switch_set_in_the_environment_wins():
    got = _probe(RRR3_NO_JIT="0")
    assert got["numba"] is True and got["jit"] is True, got

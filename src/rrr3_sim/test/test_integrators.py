"""The integrators: the compiled and pure-Python paths agree, RK4 is fourth order."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rrr3_model import jit
from rrr3_sim.plant import Plant

_SRC = Path(__file__).resolve().parents[2]

_SCRIPT = r"""
import json, numpy as np
from rrr3_model import jit, load_robot_params
from rrr3_sim.plant import Plant
pl = Plant(robot=load_robot_params(gravity=[0.0, -9.81]),
           disturbance={"model": "harmonic", "joint": 1, "amplitude": 2.0, "omega": 50.0})
pl.reset(pl.state.pose, [0.01, 0.02, 0.05])
for k in range(40):
    pl.step([0.3 * np.sin(0.1 * k), 0.1, -0.2])
s = pl.sensors()
print(json.dumps({"jit": jit.JIT_ENABLED, "s": list(pl._s), "thdd": list(s.joint_acceleration)}))
"""


def _run(no_jit: bool) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(_SRC / "rrr3_model"),
                                                       str(_SRC / "rrr3_sim"),
                                                      os.environ.get("PYTHONPATH", "")]))
    env["RRR3_NO_JIT"] = "1" if no_jit else "0"
    out = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True,
                         timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not jit.JIT_ENABLED, reason="numba not installed: only the Python path exists")
def test_jit_and_pure_python_paths_agree():
    pure = _run(no_jit=True)
    comp = _run(no_jit=False)
    assert pure["jit"] is False and comp["jit"] is True
    np.testing.assert_allclose(comp["s"], pure["s"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(comp["thdd"], pure["thdd"], rtol=1e-10, atol=1e-12)
    assert np.linalg.norm(np.array(comp["s"][3:])) > 0.0


def test_rk4_is_fourth_order():
    # error of one period against a 16x finer reference shrinks ~16x when the step halves
    def run(substeps):
        from rrr3_sim.plant import load_plant_config
        pl = Plant(config=load_plant_config(dt=0.02, substeps=substeps))
        pl.reset(pl.state.pose, [0.05, -0.05, 0.3])
        for _ in range(10):
            pl.step([0.5, -0.3, 0.2])
        return pl._s.copy()
    ref = run(64)
    e1 = np.linalg.norm(run(1) - ref)
    e2 = np.linalg.norm(run(2) - ref)
    assert 10.0 < e1 / e2 < 24.0

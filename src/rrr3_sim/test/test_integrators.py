"""The integrators: the compiled and pure-Python paths agree, RK4 is fourth order."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from rrr3_model import jit
from rrr3_sim.plant import Plant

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


def _run_both() -> tuple:
    """The results of _SCRIPT interpreted (RRR3_NO_JIT=1) and compiled, both processes at once,
    on the installed packages (as the nodes and the rest of this suite import them)."""
    procs = [subprocess.Popen([sys.executable, "-c", _SCRIPT], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True,
                              env=dict(os.environ, RRR3_NO_JIT=flag))
             for flag in ("1", "0")]
    outs = []
    try:
        for p in procs:
            out, err = p.communicate(timeout=300)
            assert p.returncode == 0, err[-3000:]
            outs.append(json.loads(out.strip().splitlines()[-1]))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=30)
    return tuple(outs)


@pytest.mark.skipif(not jit.JIT_ENABLED, reason="numba not installed: only the Python path exists")
def test_jit_and_pure_python_paths_agree():
    pure, comp = _run_both()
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

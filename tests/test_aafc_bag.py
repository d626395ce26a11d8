"""In a recorded bag: the online IN of flrac_aafc (ControllerStatus.inertia_estimate) is
recorded by the cell and read back by rrr3_recording.bag_io.read_run, equal to the ROS-free closed
loop's Trace.inertia_estimate (the lockstep cell equals the closed loop); a fixed-IN mode's bag
carries the estimator that runs in every mode, not applied."""

from __future__ import annotations

import numpy as np
import pytest

from rrr3_bringup.cell import run_cell
from rrr3_recording.bag_io import read_run
from rrr3_study.closed_loop import HARMONIC, run_closed_loop
from rrr3_study.scenario import make_scenario

DURATION = 0.15


def _scenario(mode: str):
    return make_scenario(mode=mode, disturbance=dict(HARMONIC), duration=DURATION,
                         name=f"aafc_bag_{mode}",
                         controller_overrides={"afc_inertia": [0.1, 0.1, 0.1]})


@pytest.mark.parametrize("mode", ["flrac_aafc", "flrac_afc"])
def test_the_recorded_inertia_estimate_is_the_closed_loops(tmp_path, mode):
    """Recorded by the cell, read by read_run: the closed loop's IN (1e-12), not a constant."""
    sc = _scenario(mode)
    ref, _ = run_closed_loop(sc)
    res = run_cell(sc, output_dir=tmp_path, record=True)
    assert res.steps == len(ref.t) == int(round(DURATION / 1e-3))
    assert res.bag is not None
    run = read_run(res.bag)
    assert run.mode == mode
    assert run.inertia_estimate is not None and run.inertia_estimate.shape == (len(ref.t), 3)
    assert np.allclose(run.t, ref.t, rtol=0, atol=1e-12)
    diff = float(np.max(np.abs(run.inertia_estimate - ref.inertia_estimate)))
    assert diff <= 1e-12, f"recorded IN differs from the closed loop's by {diff}"
    # not a constant: the tuner starts at afc_inertia = 0.1 and climbs to near the bound (~0.6)
    assert run.inertia_estimate[0, 0] == pytest.approx(0.1, abs=1e-15)
    assert run.inertia_estimate[:, 0].max() > 0.5

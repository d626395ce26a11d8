"""flrac_aafc in the ROS-free closed loop (issue 12): converges, is not diverged, beats IN = 0.1,
and its IN estimate is recorded and within the time-delay-estimation bound of the path."""

import numpy as np

from rrr3_bringup.closed_loop import run_closed_loop
from rrr3_bringup.scenario import make_scenario, plant_robot
from rrr3_control.afc import tde_inertia_bound


def _run(mode, **over):
    return run_closed_loop(make_scenario(mode=mode, disturbance="harmonic", duration=1.5,
                                         controller_overrides=over))


def test_flrac_aafc_converges_and_beats_the_papers_in():
    """1.5 s, harmonic, start IN 0.1: not diverged, IN near the path's bound, converged early."""
    tr, m = _run("flrac_aafc")
    assert not m["diverged"] and m["saturated_steps"] == 0
    assert tr.inertia_estimate.shape == (len(tr.t), 3)
    assert abs(tr.inertia_estimate[0, 0] - 0.1) < 1e-12  # starts at afc_inertia
    # the bound the estimate must respect, from the plant's M along the path (the test knows M,
    # the controller does not)
    from rrr3_model.model import Rrr3Model

    model = Rrr3Model(plant_robot(make_scenario(mode="flrac_aafc")))
    masses = [model.joint_space_dynamics(p, v)[0]
              for p, v in zip(tr.actual_pose[::50], tr.actual_velocity[::50])]
    bound = tde_inertia_bound(np.array(masses))
    assert 0.8 * bound <= m["inertia_final"] <= 1.1 * bound
    assert m["inertia_convergence_s"] < 0.3 and m["inertia_outside_fraction"] < 0.2
    _, m_fixed = _run("flrac_afc")
    assert m["rms_pos_err_m"] < 0.5 * m_fixed["rms_pos_err_m"]

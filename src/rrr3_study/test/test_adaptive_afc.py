"""flrac_aafc in the ROS-free closed loop: converges, is not diverged, beats IN = 0.1,
and its IN estimate is recorded and within the time-delay-estimation bound of the path."""

import numpy as np

from rrr3_control.afc import tde_inertia_bound
from rrr3_study.closed_loop import run_closed_loop
from rrr3_study.scenario import make_scenario, plant_robot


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
              for p, v in zip(tr.actual_pose[::50], tr.actual_velocity[::50], strict=True)]
    bound = tde_inertia_bound(np.array(masses))
    assert 0.8 * bound <= m["inertia_final"] <= 1.1 * bound
    assert m["inertia_convergence_s"] < 0.3 and m["inertia_outside_fraction"] < 0.2
    _, m_fixed = _run("flrac_afc")
    assert m["rms_pos_err_m"] < 0.5 * m_fixed["rms_pos_err_m"]


def test_the_schedule_reference_is_the_fixed_in_it_switches_to():
    """aafc_estimator 'schedule' (the hindsight reference of docs/adaptive-afc.md): switched at
    the first sample it is the classic AFC at that fixed IN, bit for bit (flrac_aafc's law with
    IN from the schedule against flrac_afc's with afc_inertia, two code paths); switched after K
    samples its IN is the start for K samples, then the given one. Not covered by the compiled
    loop (fast_supported), so 'fast' runs the reference and gives the same numbers."""
    d = {"model": "harmonic", "joint": 1, "amplitude": 20.0, "omega": 200.0, "phase": 0.0}
    fixed, _ = run_closed_loop(make_scenario(mode="flrac_afc", disturbance=d, duration=0.3,
                                             controller_overrides={"afc_inertia": 0.6}))
    sched = {"afc_inertia": 0.1, "aafc_estimator": "schedule", "aafc_schedule_inertia": 0.6}
    for engine in ("reference", "fast"):
        tr, m = run_closed_loop(make_scenario(mode="flrac_aafc", disturbance=d, duration=0.3,
                                              controller_overrides={**sched,
                                                                    "aafc_schedule_steps": 0}),
                                engine=engine)
        assert not m["diverged"]
        for key in ("actual_pose", "torque", "applied_torque", "disturbance_estimate"):
            assert np.array_equal(getattr(tr, key), getattr(fixed, key)), (engine, key)
    tr, m = run_closed_loop(make_scenario(mode="flrac_aafc", disturbance=d, duration=0.3,
                                          controller_overrides={**sched,
                                                                "aafc_schedule_steps": 12}))
    assert tr.inertia_estimate is not None
    assert np.array_equal(tr.inertia_estimate[:12], np.full((12, 3), 0.1))
    assert np.array_equal(tr.inertia_estimate[12:], np.full((len(tr.t) - 12, 3), 0.6))
    assert not np.array_equal(tr.actual_pose, fixed.actual_pose)

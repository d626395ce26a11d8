"""Robustness of the ROS-free closed loop: the stray-torque burst (AFC bounds and anti-windup), the
divergence verdict, the plant's robot, sensor models."""

from typing import Any

import numpy as np
import pytest

from rrr3_sim.errors import PlantStateError
from rrr3_study.closed_loop import run_closed_loop
from rrr3_study.scenario import make_scenario
from rrr3_study.stray_burst import PAPER_BURST, StrayBurst


@pytest.mark.parametrize("mode", ["flrac", "flrac_afc"])
def test_stray_burst_is_ridden_out_by_both_modes(mode):
    """10 ms of (+1e6, -1e6, +1e6) N m (clipped to 200 N m) at t = 1 s, harmonic disturbance."""
    trace, m = run_closed_loop(
        make_scenario(mode=mode, disturbance="harmonic", duration=2.0), stray=PAPER_BURST
    )
    k0 = PAPER_BURST.start_step
    np.testing.assert_array_equal(
        trace.applied_torque[k0 : k0 + 10], np.tile([200.0, -200.0, 200.0], (10, 1))
    )
    assert np.all(np.abs(trace.torque) <= 200.0)
    assert m["max_pos_err_m"] < 0.07  # FLRAC 63 mm, FLRAC-AFC 40 mm
    err = np.hypot(*(trace.desired_pose[-1, :2] - trace.actual_pose[-1, :2]))
    assert err < 0.01  # recovering: 7.5 mm (FLRAC), 7.0 mm (FLRAC-AFC) 1 s later


def test_stray_burst_without_the_anti_windup_band_ends_in_a_singularity():
    """The same burst with the band opened (the unbounded Eq. 32 estimate) stops the plant: the AFC
    applies the stray torque again, decaying only by 1 - IN/M per step."""
    sc = make_scenario(
        mode="flrac_afc",
        disturbance="harmonic",
        duration=1.4,
        controller_overrides={"afc_torque_band": 1e6},
    )
    with pytest.raises(PlantStateError):
        run_closed_loop(sc, stray=PAPER_BURST, stop_on_divergence=False)
    # by default the divergence monitor stops it first, with the verdict
    trace, m = run_closed_loop(sc, stray=PAPER_BURST)
    assert m["diverged"] and "position error" in m["diverged_reason"]
    assert trace.t[-1] < 1.4 - 1e-9


def test_in_08_is_diverged_and_stopped():
    """FLRAC-AFC with IN = 0.8 at the default home pose (time-delay estimation needs IN < 0.66
    here): diverged, stopped, and the table says so instead of numbers."""
    from rrr3_study.metrics import format_metrics_table

    sc = make_scenario(
        mode="flrac_afc", disturbance="harmonic", controller_overrides={"afc_inertia": [0.8] * 3}
    )
    trace, m = run_closed_loop(sc)
    assert m["diverged"] is True and "saturated" in m["diverged_reason"]
    assert len(trace.t) < 5000  # stopped
    assert int(np.count_nonzero(trace.saturated[-200:])) >= 180
    ok_trace, ok = run_closed_loop(
        make_scenario(mode="flrac_afc", disturbance="harmonic", duration=0.5)
    )
    assert ok["diverged"] is False and ok["diverged_reason"] == ""
    table = format_metrics_table({"in08": m, "ok": ok})
    row = [r for r in table.splitlines() if r.startswith("| in08 ")][0]
    assert (
        row.count("diverged") == 7
        and "diverged" not in [r for r in table.splitlines() if r.startswith("| ok ")][0]
    )


def test_stray_burst_validation_and_commands():
    b = StrayBurst(5, 2, (1.0, 2.0, 3.0))
    assert b.torque_at(4) is None and b.torque_at(7) is None
    np.testing.assert_array_equal(b.torque_at(6), [1.0, 2.0, 3.0])
    assert [t for t, _ in b.commands(0.001)] == [0.005, 0.006]
    from rrr3_study.errors import ScenarioError

    bads: tuple[dict[str, Any], ...] = (
        dict(start_step=-1, steps=1, torque=(0, 0, 0)),
        dict(start_step=0, steps=0, torque=(0, 0, 0)),
        dict(start_step=0, steps=1, torque=(0, np.nan, 0)),
    )
    for bad in bads:
        with pytest.raises(ScenarioError):
            StrayBurst(**bad)


# docs/home-pose.md
MIRROR: dict[str, Any] = {"home_pose": [0.5083, 0.2895, 1.9635], "working_modes": [-1, -1, -1]}


def test_home_pose_alone_on_the_trajectory_is_refused():
    """Moving the path alone would keep robot.yaml's working modes (another robot): refused."""
    from rrr3_study.errors import ScenarioError

    with pytest.raises(ScenarioError, match="plant_robot_overrides"):
        make_scenario(mode="rac", trajectory_overrides={"home_pose": MIRROR["home_pose"]})
    with pytest.raises(ScenarioError, match="working_modes"):
        make_scenario(mode="rac", controller_model_overrides={"working_modes": [-1, -1, -1]})
    with pytest.raises(ScenarioError, match="unknown robot key"):
        make_scenario(mode="rac", plant_robot_overrides={"platform_weight": 1.0})
    with pytest.raises(ScenarioError, match="payload_mass"):
        make_scenario(mode="rac", plant_robot_overrides={"payload_mass": -1.0})


def test_plant_robot_sets_path_start_and_model_consistently():
    from rrr3_study.scenario import (
        controller_robot,
        plant_robot,
        scenario_trajectory,
        start_state,
    )

    sc = make_scenario(
        mode="rac",
        disturbance="harmonic",
        duration=1.0,
        plant_robot_overrides=MIRROR,
        controller_model_overrides={"platform_mass": 9.0},
    )
    plant, model = plant_robot(sc), controller_robot(sc)
    assert plant.working_modes == model.working_modes == (-1, -1, -1)
    assert plant.home_pose == model.home_pose == tuple(MIRROR["home_pose"])
    assert model.platform_mass == 9.0 and plant.platform_mass == 8.0
    assert scenario_trajectory(sc).params.home_pose == tuple(MIRROR["home_pose"])
    pose, _ = start_state(sc)
    assert pose[0] == pytest.approx(MIRROR["home_pose"][0] + 0.1)  # x = x_p0 + A at t = 0
    trace, m = run_closed_loop(sc)
    assert not m["diverged"] and m["rms_pos_err_m"] < 2e-3
    np.testing.assert_allclose(trace.actual_pose[:, 2], MIRROR["home_pose"][2], atol=0.05)


def test_plant_payload_is_a_model_mismatch_unless_the_model_knows_it():
    """Payload 4 kg on the platform: the exact computed torque tracks to micrometres only when the
    controller's model carries the same payload."""
    payload = {"payload_mass": 4.0, "payload_inertia": 0.02}
    base = dict(mode="rac", disturbance="none", duration=1.0)
    _, nominal = run_closed_loop(make_scenario(**base))
    _, mismatch = run_closed_loop(make_scenario(**base, plant_robot_overrides=payload))
    _, known = run_closed_loop(
        make_scenario(**base, plant_robot_overrides=payload, controller_model_overrides=payload)
    )
    assert nominal["max_pos_err_m"] < 2e-5 and known["max_pos_err_m"] < 2e-5
    assert mismatch["max_pos_err_m"] > 10 * known["max_pos_err_m"]


def test_flrac_afc_finite_difference_acceleration_matches_the_hand_computation():
    """With acceleration = (v_k - v_(k-1)) / dt, Eq. 32 reads
    tau_d*_k = Q_(k-1) - IN (v_k - v_(k-1)) / dt
    (Q_(k-1): the torque applied over the last step, the controller's own command): the estimate
    the controller reports (-tau_d*) is that formula on the plant's joint velocities, at every step
    (docs/robustness.md, "Finite-difference acceleration")."""
    from rrr3_control.controllers import ActuatorSample, load_controller_config, make_controller
    from rrr3_model.model import Rrr3Model
    from rrr3_study.closed_loop import _make_plant
    from rrr3_study.scenario import controller_robot, plant_robot, scenario_trajectory

    sc = make_scenario(
        mode="flrac_afc",
        disturbance="harmonic",
        duration=0.5,
        sensor_overrides={"acceleration": "finite_difference"},
    )
    cfg = load_controller_config()
    plant = _make_plant(sc, cfg.control_period, plant_robot(sc))
    ctl = make_controller("flrac_afc", Rrr3Model(controller_robot(sc)), cfg)
    traj = scenario_trajectory(sc)
    dt, inertia = cfg.control_period, np.asarray(cfg.afc_inertia)
    v_prev = q_prev = None
    for k in range(500):
        s = plant.sensors()
        out = ctl.update(
            k * dt,
            ActuatorSample(
                s.joint_position, s.joint_velocity, s.joint_acceleration, s.joint_effort
            ),
            traj.setpoint(k * dt),
        )
        if k >= 1:
            hand = q_prev - inertia * (s.joint_velocity - v_prev) / dt
            np.testing.assert_allclose(-out.disturbance_estimate, hand, rtol=0, atol=1e-9)
            np.testing.assert_array_equal(s.joint_effort, q_prev)
        v_prev, q_prev = s.joint_velocity.copy(), out.torque.copy()
        plant.step(out.torque)
    # and the whole run: 5 s, FLRAC-AFC harmonic, exact vs finite-difference acceleration
    _, exact = run_closed_loop(make_scenario(mode="flrac_afc", disturbance="harmonic"))
    _, fd = run_closed_loop(
        make_scenario(
            mode="flrac_afc",
            disturbance="harmonic",
            sensor_overrides={"acceleration": "finite_difference"},
        )
    )
    assert (
        1.05 < fd["rms_phi_err_rad"] / exact["rms_phi_err_rad"] < 1.25
    )  # +15 % (0.573 -> 0.658 mrad)
    assert 1.0 < fd["rms_pos_err_m"] / exact["rms_pos_err_m"] < 1.1  # +5 % (0.580 -> 0.611 mm)


def test_robot_yaml_overrides_for_the_nodes():
    """What the graph's nodes need as robot.* parameters: robot.yaml keys, payload folded in."""
    from rrr3_study.scenario import controller_robot, plant_robot, robot_yaml_overrides

    sc = make_scenario(mode="rac", plant_robot_overrides={**MIRROR, "payload_mass": 2.0},
                       controller_model_overrides={"payload_inertia": 0.01})
    assert robot_yaml_overrides(plant_robot(make_scenario(mode="rac"))) == {}
    plant = robot_yaml_overrides(plant_robot(sc))
    assert plant == {"working_modes": [-1, -1, -1], "home_pose": MIRROR["home_pose"],
                     "platform_mass": 10.0}
    ctl = robot_yaml_overrides(controller_robot(sc))
    assert ctl == {"working_modes": [-1, -1, -1], "home_pose": MIRROR["home_pose"],
                   "platform_inertia": pytest.approx(0.0917)}

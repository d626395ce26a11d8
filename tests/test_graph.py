"""The ROS graph in one process (rrr3_bringup.cell.run_cell): private rclpy.Context per run,
bounded spin loops, no sleeps.

* lockstep graph == ROS-free closed loop (closed_loop.run_closed_loop) from the same classes, 1e-9;
* two graph runs are identical; the result does not depend on the executor;
* the closed loop tracks the butterfly in every mode (short runs);
* a run-time mode switch through the real parameter service takes effect; an unknown mode is
  refused by the service with the list of valid modes;
* a setpoint stream that stops: the controller holds the last setpoint and flags it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from rrr3_bringup.cell import run_cell
from rrr3_control.controllers import CONTROLLERS
from rrr3_control.registry import mode_names
from rrr3_study.closed_loop import HARMONIC, run_closed_loop
from rrr3_study.scenario import Scenario, make_scenario

TRACE_FIELDS = ("actual_pose", "actual_velocity", "estimated_pose", "pose_error", "velocity_error",
                "torque",
                "applied_torque", "disturbance", "disturbance_estimate", "desired_pose",
                "desired_velocity")


def _scenario(mode="flrac_afc", disturbance=None, duration=0.3, **kw) -> Scenario:
    return make_scenario(mode=mode, disturbance=dict(disturbance or {"model": "none"}),
                         duration=duration,
                    name=f"test_{mode}", **kw)


def _max_diff(a, b) -> float:
    return max(float(np.max(np.abs(getattr(a, f) - getattr(b, f)))) for f in TRACE_FIELDS)


@pytest.mark.parametrize("executor", ["single_threaded", "events"])
def test_lockstep_graph_equals_the_ros_free_closed_loop(executor):
    sc = _scenario("flrac_afc", HARMONIC, duration=0.6)
    ref, ref_metrics = run_closed_loop(sc)
    res = run_cell(sc, executor=executor)
    assert res.steps == len(ref.t) == 600
    assert np.array_equal(res.trace.t, ref.t)
    diff = _max_diff(res.trace, ref)
    assert diff <= 1e-9, f"graph differs from the closed loop by {diff}"
    assert res.metrics["rms_pos_err_m"] == pytest.approx(ref_metrics["rms_pos_err_m"], abs=1e-12)
    # the run is not trivial: the disturbance acted and the AFC estimated it
    assert np.max(np.abs(res.trace.disturbance[:, 0])) > 19.0
    assert np.max(np.abs(res.trace.disturbance_estimate[:, 0])) > 5.0
    assert res.simulator_status["rejected_commands"] == 0
    assert res.controller["stale_samples"] == 0


def test_two_graph_runs_are_identical():
    sc = _scenario("flrac", HARMONIC, duration=0.3)
    a, b = run_cell(sc), run_cell(sc)
    assert _max_diff(a.trace, b.trace) == 0.0


@pytest.mark.parametrize("mode", sorted(CONTROLLERS))
def test_the_graph_tracks_the_butterfly_in_every_mode(mode):
    res = run_cell(_scenario(mode, duration=0.5))
    m = res.metrics
    # path amplitude 0.1 m; started on the path: errors stay far below a millimetre
    assert m["rms_pos_err_m"] < 2e-4, m
    assert m["max_pos_err_m"] < 5e-4, m
    assert m["saturated_steps"] == 0
    moved = np.ptp(res.trace.actual_pose[:, 1])
    assert moved > 0.08 * 0.5, f"the platform hardly moved ({moved} m in y)"


def test_afc_rejects_the_harmonic_disturbance_in_the_graph():
    """FLRAC-AFC tracks the disturbed butterfly better than FLRAC (claim 3, short run)."""
    fl = run_cell(_scenario("flrac", HARMONIC, duration=0.5)).metrics
    afc = run_cell(_scenario("flrac_afc", HARMONIC, duration=0.5)).metrics
    assert afc["rms_pos_err_m"] < fl["rms_pos_err_m"], (afc, fl)


def _call_service(exe, future, bound=400):
    for _ in range(bound):
        if future.done():
            return future.result()
        exe.spin_once(timeout_sec=0.05)
    raise AssertionError("parameter service did not answer")


def test_run_time_mode_switch_through_the_parameter_service():
    sc = _scenario("flrac_afc", HARMONIC, duration=0.5)
    state: dict[str, Any] = {"client": None, "refused": None, "accepted": None, "switch_step": None}

    def on_step(nodes, exe):
        ctl = nodes["controller"]
        if state["client"] is None:
            from rclpy.node import Node

            helper = Node("param_client", context=ctl.context, use_global_arguments=False)
            exe.add_node(helper)
            nodes["param_client"] = helper
            state["client"] = AsyncParameterClient(helper, "controller")
        if state["refused"] is None and nodes["simulator"].plant.step_index >= 100:
            fut = state["client"].set_parameters([Parameter("mode", value="pid")])
            state["refused"] = _call_service(exe, fut).results[0]
            fut = state["client"].set_parameters([Parameter("mode", value="rac")])
            state["accepted"] = _call_service(exe, fut).results[0]
            state["switch_step"] = nodes["simulator"].plant.step_index

    res = run_cell(sc, on_step=on_step)
    refused, accepted = state["refused"], state["accepted"]
    assert not refused.successful
    assert "pid" in refused.reason
    assert f"valid modes: {', '.join(mode_names())}" in refused.reason
    assert accepted.successful, accepted.reason
    modes = res.controller_history["mode"]
    ks = int(np.argmax(modes == "rac"))
    assert ks > 0 and np.all(modes[:ks] == "flrac_afc") and np.all(modes[ks:] == "rac")
    assert ks >= 100 and ks <= state["switch_step"] + 1
    # An independent ROS-free replica with the switch at the same sample: the graph's torques are
    # exactly what the new law asks from the kept state (no extra jump, no reset).
    replica = _replica_with_switch(sc, ks, "rac")
    assert np.max(np.abs(res.trace.torque - replica)) <= 1e-9
    jump = np.abs(res.trace.torque[ks] - res.trace.torque[ks - 1])
    assert np.max(jump) > 1.0  # the laws differ (AFC cancels the disturbance, RAC does not)


def _replica_with_switch(sc: Scenario, ks: int, new_mode: str) -> np.ndarray:
    from rrr3_control.controllers import ActuatorSample, load_controller_config, make_controller
    from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params
    from rrr3_model.model import Rrr3Model
    from rrr3_sim.plant import Plant, load_plant_config

    cfg = load_controller_config()
    plant = Plant(load_plant_config(disturbance=dict(sc.disturbance), dt=cfg.control_period))
    traj = ButterflyTrajectory(load_trajectory_params())
    ctl = make_controller(sc.mode, Rrr3Model(), cfg)
    sp0 = traj.setpoint(0.0)
    plant.reset(sp0.pose, sp0.velocity)
    n = int(round(sc.duration / cfg.control_period))
    out = np.zeros((n, 3))
    for k in range(n):
        if k == ks:
            ctl.switch_mode(new_mode)
        s = plant.sensors()
        o = ctl.update(k * cfg.control_period,
                       ActuatorSample(s.joint_position, s.joint_velocity, s.joint_acceleration,
                                      s.joint_effort),
                       traj.setpoint(k * cfg.control_period))
        out[k] = o.torque
        plant.step(o.torque)
    return out


def test_stopped_setpoint_stream_holds_the_last_setpoint_and_flags_it():
    sc = _scenario("flrac_afc", duration=0.4)
    removed = {}

    statuses: list[Any] = []

    def on_step(nodes, exe):
        traj = nodes["trajectory"]
        if "probe" not in nodes:
            from rclpy.node import Node

            from rrr3_msgs.msg import ControllerStatus

            probe = Node("status_probe", context=traj.context, use_global_arguments=False)
            probe.create_subscription(ControllerStatus, "/controller/status", statuses.append, 1000)
            exe.add_node(probe)
            nodes["probe"] = probe
        if "at" not in removed and nodes["simulator"].plant.step_index >= 100:
            exe.remove_node(traj)  # the stream stops; ~lookahead setpoints are already out
            removed["at"] = nodes["simulator"].plant.step_index
            removed["published"] = traj.published

    res = run_cell(sc, on_step=on_step, controller_parameters={"setpoint_timeout": 0.05})
    stale = res.controller_history["setpoint_stale"]
    last = int(np.argmax(stale)) - 1  # the last sample that had its own setpoint
    assert not stale[: last + 1].any() and stale[last + 1:].all()
    # the setpoints already out when the stream stopped (lookahead) were used, then the hold began
    # (the EventsExecutor may still run one queued /clock callback after remove_node)
    assert removed["published"] - 1 <= last <= removed["published"] + 2
    assert res.controller["stale_samples"] == res.steps - 1 - last
    tr = res.trace
    # desired pose frozen at the last setpoint after the stream stopped
    assert np.all(tr.desired_pose[last + 1:] == tr.desired_pose[last])
    assert np.all(np.isfinite(tr.torque))
    # ... and it is reported on /controller/status (published on every flag change)
    assert any(m.setpoint_stale and m.step == last + 1 for m in statuses)
    ref, _ = run_closed_loop(sc)
    assert np.array_equal(tr.desired_pose[: last + 1], ref.desired_pose[: last + 1])


def test_the_realtime_graph_runs_to_the_end_and_reports_its_counters():
    """Realtime timing through the whole graph: it finishes, the controller answered, every
    torque is finite. (The counts of misses depend on the machine's load: only the relations
    between them that hold under any load are asserted.)"""
    res = run_cell(_scenario("flrac_afc", duration=0.2), timing="realtime")
    st = res.simulator_status
    assert res.steps == 200
    assert res.controller["samples"] > 0
    # every step without a miss used a fresh command, and the controller answers each sample once
    assert res.steps - st["missed_commands"] <= res.controller["samples"] <= res.steps
    assert st["deadline_misses"] <= res.steps and st["rejected_commands"] == 0
    assert np.all(np.isfinite(res.trace.applied_torque))


def test_the_cell_stops_a_diverged_run_like_the_ros_free_loop():
    """In the graph: FLRAC-AFC with IN = 0.8 at the default home pose diverges
    (time-delay estimation needs IN < 0.66); the cell halts the simulator at the step the
    divergence monitor flags, its trace ends there and its verdict, reason and stop step equal
    the ROS-free loop's."""
    sc = make_scenario(mode="flrac_afc", disturbance="harmonic", duration=1.0,
                       controller_overrides={"afc_inertia": [0.8] * 3}, name="in_0.8")
    ref, ref_metrics = run_closed_loop(sc)
    assert ref_metrics["diverged"] and len(ref.t) < 1000, ref_metrics  # stopped early
    res = run_cell(sc)
    assert res.metrics["diverged"] is True
    assert res.metrics["diverged_reason"] == ref_metrics["diverged_reason"] != ""
    assert res.steps == len(ref.t)
    assert np.array_equal(res.trace.t, ref.t)
    assert _max_diff(res.trace, ref) <= 1e-9
    assert res.simulator_status["diverged"] is True
    assert res.simulator_status["diverged_reason"] == ref_metrics["diverged_reason"]
    for key in ("rms_pos_err_m", "saturated_steps"):
        assert res.metrics[key] == pytest.approx(ref_metrics[key], abs=1e-12), key


def test_a_sound_run_is_not_cut_by_the_divergence_watch():
    sc = _scenario("flrac_afc", HARMONIC, duration=0.3)
    res = run_cell(sc)
    assert res.steps == 300 and res.metrics["diverged"] is False
    assert res.simulator_status["diverged"] is False


def test_two_robots_and_sensor_models_through_the_graph_equal_the_ros_free_loop():
    """In the ROS graph: the plant's robot (a payload, lighter active links),
    the controller's own model, and non-exact sensors (encoder quantisation, velocity by
    differencing, accelerometer noise, noisy torque) reach the simulator's robot.* / sensors.*
    and the controller's robot.* (rrr3_bringup.graph_parameters); the lockstep graph equals the
    ROS-free loop."""
    sc = _scenario("flrac_afc", HARMONIC, duration=0.4,
                   plant_robot_overrides={"payload_mass": 2.0, "payload_inertia": 0.02,
                                          "active_link_mass": [1.5, 1.5, 1.5]},
                   controller_model_overrides={"payload_mass": 0.5},
                   sensor_overrides={"encoder_counts_per_rev": 2 ** 20, "velocity": "difference",
                                     "acceleration": "accelerometer",
                                     "accelerometer_noise_density": 0.01,
                                     "torque": "noisy", "torque_noise_std": 0.05, "seed": 7})
    ref, ref_metrics = run_closed_loop(sc)
    nominal, _ = run_closed_loop(_scenario("flrac_afc", HARMONIC, duration=0.4))
    # the overrides act (not the packaged robot, not exact sensors)
    assert float(np.max(np.abs(ref.torque - nominal.torque))) > 1e-3
    res = run_cell(sc)
    assert res.steps == len(ref.t) == 400
    diff = _max_diff(res.trace, ref)
    assert diff <= 1e-9, f"graph differs from the closed loop by {diff}"
    assert res.metrics["rms_pos_err_m"] == pytest.approx(ref_metrics["rms_pos_err_m"], abs=1e-12)

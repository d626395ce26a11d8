"""A control rate below the plant's (the simulator's control_rate_hz: a sampled-data run,
rrr3_sim.control_rate), one process, a private rclpy.Context, every loop bounded:

* lockstep at plant rate / 4: a sample every 4 plant steps, each command held over exactly the
  4 plant steps that follow it; the plant's own outputs (/clock, /platform/state) stay per
  plant step;
* realtime at plant rate / 4: one due time, one watchdog check and at most one missed command
  per control period, the torque constant over each period;
* the cell executable (its control_rate_hz parameter) answers every 4th plant step;
* the node path (the one-process cell) equals the ROS-free closed loop at the same control rate
  exactly; the graph's values derive the controller's control_period and the trajectory's
  period from the rate; a rate that does not divide the plant rate is refused with a package
  error (simulator, graph values, launch arguments);
* with batching on, the live platform/state and disturbance go out at the live decimation only.
"""

from __future__ import annotations

import json
import time
from functools import partial
from typing import Any

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg

from rrr3_bringup.cell import main as cell_main
from rrr3_bringup.cell import run_cell
from rrr3_bringup.graph_parameters import (
    graph_parameter_values,
    launch_parameter_values,
    process_parameter_values,
)
from rrr3_common.stamps import msg_stamp_ns
from rrr3_msgs.msg import ActuatorState, Disturbance, PlatformState, TorqueCommand
from rrr3_sim.errors import ControlRateError
from rrr3_sim.simulator_node import SimulatorNode
from rrr3_study.closed_loop import HARMONIC, run_closed_loop
from rrr3_study.errors import ScenarioError
from rrr3_study.scenario import make_scenario

EVERY = 4
RATE_HZ = 250.0  # the plant's 1 kHz / EVERY
TRACE_FIELDS = ("actual_pose", "actual_velocity", "applied_torque", "disturbance",
                "desired_pose", "desired_velocity")
#: the controller's columns, defined at the sample steps of a graph trace
SAMPLE_FIELDS = ("torque", "estimated_pose", "pose_error", "velocity_error",
                 "disturbance_estimate")


def _answer(step: int) -> list[float]:
    """The torque a HoldController answers sample ``step`` with: a different one each sample."""
    return [0.5 + 0.01 * step, -0.3 - 0.005 * step, 0.2]


def spin_until(exe, cond, bound_s: float = 30.0, what: str = "condition") -> None:
    deadline = time.monotonic() + bound_s
    while not cond():
        assert time.monotonic() < deadline, f"{what} not reached within {bound_s} s"
        exe.spin_once(timeout_sec=0.01)


class HoldController(Node):
    """Answers each ActuatorState with ``_answer(step)`` (step, stamp and session echoed);
    records the samples and the plant-side topics' stamps [ns]."""

    def __init__(self, ctx):
        super().__init__("hold_controller", context=ctx)
        self.pub = self.create_publisher(TorqueCommand, "actuators/command", 10)
        self.states: list[Any] = []
        self.stamps: dict[str, list[int]] = {"clock": [], "platform": [], "disturbance": []}
        self.create_subscription(ActuatorState, "actuators/state", self._on_state, 100)
        self.create_subscription(ClockMsg, "clock", self._on_clock, 100)
        self.create_subscription(PlatformState, "platform/state",
                                 partial(self._on_stamped, "platform"), 1000)
        self.create_subscription(Disturbance, "disturbance",
                                 partial(self._on_stamped, "disturbance"), 1000)

    def _on_clock(self, msg: ClockMsg) -> None:
        self.stamps["clock"].append(msg_stamp_ns(msg.clock))

    def _on_stamped(self, key: str, msg: Any) -> None:
        self.stamps[key].append(msg_stamp_ns(msg.header.stamp))

    def _on_state(self, msg):
        self.states.append(msg)
        cmd = TorqueCommand(step=msg.step, session=msg.session, effort=_answer(msg.step))
        cmd.header.stamp = msg.header.stamp
        self.pub.publish(cmd)


def _sim(ctx, **params) -> SimulatorNode:
    return SimulatorNode(context=ctx, keep_history=True,
                         parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def _distinct(values) -> list[int]:
    return sorted(set(values))


def test_lockstep_at_a_quarter_of_the_plant_rate_holds_each_command_for_four_steps(graph):
    ctx, exe, add = graph
    ctl = add(HoldController(ctx))
    sim = add(_sim(ctx, duration=0.04, control_rate_hz=RATE_HZ, status_decimation=1000))
    assert sim.rate.every == EVERY and sim.dt == 1e-3
    spin_until(exe, lambda: sim.stopped)
    assert sim.done and sim.error is None, sim.error
    spin_until(exe, lambda: all(len(set(v)) >= 41 for v in ctl.stamps.values()), 5.0,
               "the last plant outputs")
    # the samples: plant steps 0, 4, ..., 36 (40 is the end), stamped at their plant time
    steps = _distinct(m.step for m in ctl.states)
    assert steps == list(range(0, 40, EVERY))
    assert all(msg_stamp_ns(m.header.stamp) == m.step * 1_000_000 for m in ctl.states)
    # the plant's command sequence: each answer held over exactly the 4 plant steps after it
    h = sim.history()
    assert len(h["t"]) == 40 and np.allclose(np.diff(h["t"]), 1e-3)
    expected = np.array([_answer(EVERY * (k // EVERY)) for k in range(40)])
    np.testing.assert_array_equal(h["applied_torque"], expected)
    # the plant's own outputs stay per plant step (decimation 1), samples or not
    for key in ("clock", "platform", "disturbance"):
        assert _distinct(ctl.stamps[key]) == [k * 1_000_000 for k in range(41)], key
    s = sim.summary()
    assert s["samples"] == 10 and s["steps"] == 40 and s["control_rate_hz"] == pytest.approx(250)
    assert s["missed_commands"] == 0 and s["rejected_commands"] == 0


def test_realtime_at_a_quarter_of_the_plant_rate_runs_per_control_period(graph):
    """Each control period's 4 plant steps run together under one torque; a period has its own
    sample's answer unless it is a missed command (counted once per period)."""
    ctx, exe, add = graph
    ctl = add(HoldController(ctx))
    sim = add(_sim(ctx, timing="realtime", duration=0.2, control_rate_hz=RATE_HZ,
                   status_decimation=1000, watchdog_timeout=0.5))
    spin_until(exe, lambda: sim.stopped)
    assert sim.done and sim.error is None, sim.error
    h = sim.history()
    periods = 200 // EVERY
    assert len(h["t"]) == 200 and sim.schedule.steps == periods  # one due time per period
    tau = h["applied_torque"].reshape(periods, EVERY, 3)
    assert np.all(tau == tau[:, :1, :]), "the torque changed inside a control period"
    own = np.array([np.array_equal(tau[m, 0], _answer(EVERY * m)) for m in range(periods)])
    assert own[0]  # the clock starts with the answer to sample 0
    assert sim.watchdog_trips == 0
    assert int(np.sum(~own)) == sim.missed_commands
    assert sim.summary()["samples"] == periods
    assert _distinct(m.step for m in ctl.states)[:5] == [0, 4, 8, 12, 16]


def test_the_node_path_equals_the_ros_free_loop_at_a_quarter_of_the_plant_rate():
    sc = make_scenario(mode="flrac_afc", disturbance=dict(HARMONIC), duration=0.2,
                       name="test_control_rate")
    ref, ref_metrics = run_closed_loop(sc, control_rate_hz=RATE_HZ, engine="reference")
    assert ref_metrics["engine"] == "reference" and ref_metrics["engine_fallback"] == ""
    res = run_cell(sc, control_rate_hz=RATE_HZ)
    assert res.steps == len(ref.t) == 200 and res.controller["samples"] == 200 // EVERY
    assert res.controller["stale_samples"] == 0 and res.simulator_status["missed_commands"] == 0
    for f in TRACE_FIELDS:
        np.testing.assert_array_equal(getattr(res.trace, f), getattr(ref, f), err_msg=f)
    idx = np.arange(0, 200, EVERY)
    for f in SAMPLE_FIELDS:
        np.testing.assert_array_equal(getattr(res.trace, f)[idx], getattr(ref, f)[idx],
                                      err_msg=f)
    # the ROS-free loop holds the controller's output between samples; the run is not trivial
    np.testing.assert_array_equal(ref.torque, np.repeat(ref.torque[idx], EVERY, axis=0))
    assert np.max(np.abs(ref.disturbance_estimate[:, 0])) > 5.0
    # a slower control rate is a sampled-data system: not the plant-rate run
    plant_rate, _ = run_closed_loop(sc, engine="reference")
    assert np.max(np.abs(plant_rate.applied_torque - ref.applied_torque)) > 1e-3


def test_the_cell_executable_at_a_quarter_of_the_plant_rate_answers_every_fourth_step(tmp_path):
    """``ros2 run rrr3_bringup cell --ros-args -p control_rate_hz:=250.0`` (cell.main, in this
    process): the controller answers 10 samples in 40 plant steps (40 at the plant rate), none
    stale or missed, and cell_summary.json names the rate; a rate that does not divide the
    plant rate fails the run (exit 1) and writes nothing."""
    def run(out, *params: str) -> int:
        args = ["-p", "duration:=0.04", "-p", f"output_dir:={out}", "-p", "record:=false"]
        for p in params:
            args += ["-p", p]
        return cell_main(["cell", "--ros-args", *args])

    assert run(tmp_path / "sampled", f"control_rate_hz:={RATE_HZ}") == 0
    s = json.loads((tmp_path / "sampled" / "cell_summary.json").read_text())
    assert s["steps"] == 40 and s["controller"]["samples"] == 40 // EVERY
    assert s["controller"]["stale_samples"] == 0 and s["simulator"]["missed_commands"] == 0
    assert s["control_rate_hz"] == RATE_HZ
    assert run(tmp_path / "plant") == 0
    s = json.loads((tmp_path / "plant" / "cell_summary.json").read_text())
    assert s["steps"] == s["controller"]["samples"] == 40 and s["control_rate_hz"] == 1000.0
    assert run(tmp_path / "refused", "control_rate_hz:=300.0") == 1
    assert not (tmp_path / "refused").exists()


def test_the_graph_values_derive_the_controllers_period_from_the_rate():
    plain = graph_parameter_values("demo")
    v = graph_parameter_values("demo", control_rate_hz=RATE_HZ)
    assert "control_rate_hz" not in plain["simulator"]
    assert v["simulator"]["control_rate_hz"] == RATE_HZ
    assert v["simulator"]["dt"] == plain["simulator"]["dt"] == 1e-3  # the plant keeps its step
    assert v["controller"]["control_period"] == pytest.approx(4e-3, rel=1e-12)
    assert v["trajectory"]["period"] == pytest.approx(4e-3, rel=1e-12)
    launched = launch_parameter_values(control_rate_hz="250", timing="realtime")
    assert launched["simulator"]["control_rate_hz"] == RATE_HZ
    assert launched["controller"]["control_period"] == v["controller"]["control_period"]
    assert launch_parameter_values(control_rate_hz="") == launch_parameter_values()
    with pytest.raises(ScenarioError, match="not a whole number"):
        graph_parameter_values("demo", control_rate_hz=300.0)
    with pytest.raises(ScenarioError, match="not a whole number"):  # before anything starts
        process_parameter_values("demo", "realtime", control_rate_hz=300.0)
    processes = process_parameter_values("demo", "realtime", control_rate_hz=RATE_HZ)
    assert processes["controller"]["control_period"] == v["controller"]["control_period"]
    assert processes["simulator"]["control_rate_hz"] == RATE_HZ
    with pytest.raises(ScenarioError, match="control_rate_hz must be a number"):
        launch_parameter_values(control_rate_hz="fast")
    with pytest.raises(ScenarioError, match="not a whole number"):
        run_closed_loop(make_scenario(duration=0.01, name="x"), control_rate_hz=300.0)


def test_a_simulator_whose_rate_does_not_divide_the_plant_rate_refuses_to_start(graph):
    ctx, _exe, _add = graph
    with pytest.raises(ControlRateError, match="control_rate_hz = 300 Hz"):
        _sim(ctx, control_rate_hz=300.0).destroy_node()
    with pytest.raises(ControlRateError, match="watchdog_timeout"):  # realtime: > one period
        _sim(ctx, timing="realtime", control_rate_hz=10.0, watchdog_timeout=0.05).destroy_node()


def test_with_batching_the_live_platform_state_and_disturbance_follow_the_live_decimation(graph):
    ctx, exe, add = graph
    ctl = add(HoldController(ctx))
    sim = add(_sim(ctx, duration=0.1, record_batch_steps=10, batch_live_decimation=10,
                   status_decimation=1000))
    spin_until(exe, lambda: sim.stopped)
    assert sim.done, sim.error
    spin_until(exe, lambda: all(100 * 1_000_000 in ctl.stamps[k] for k in ("platform",
                                                                         "disturbance")),
               5.0, "the last ones")
    for key in ("platform", "disturbance"):
        steps = [ns // 1_000_000 for ns in _distinct(ctl.stamps[key])]
        # every 10th step live, and the run's first and last (the start's and the end's
        # forced messages)
        assert steps == list(range(0, 101, 10)), (key, steps)
    assert len(_distinct(m.step for m in ctl.states)) == 100  # the samples stay per step

"""The stray burst at node level: huge torques from a SEPARATE publisher process.

The stray (tests/stray_controller.py) is a buggy second controller in its own OS process on the
test's DDS domain: it copies each sample's stamp, step and session from ``actuators/state`` (the
simulator's session check cannot tell it from the real controller) and answers the samples of
``rrr3_study.stray_burst.PAPER_BURST`` (10 ms of (+1e6, -1e6, +1e6) N m from t = 1 s, clipped by
the actuators to +-200 N m) before the real controller does. The graph is the one-process lockstep
cell (``run_cell``) in this process.

Who answers a sample first steps the simulator (lockstep; the later answer is stale). To make the
stray win every burst step, and the run comparable with the ROS-free loop, the cell's on_step hook
holds the graph once a burst sample is out, until a probe (a node in a context of its own) has seen
the stray's answer for it on the command topic (bounded); the real controller's answer then comes
after the stray's in the simulator's queue. Checked, for flrac and flrac_afc (harmonic
disturbance): every burst step applied the clipped stray torque, the run survived (simulator not
stopped, not diverged), the trace equals the ROS-free loop's with the same burst
(``run_closed_loop(stray=PAPER_BURST)``, 1e-9), the simulator saw the intruder's commands (stale
answers of the real controller), and flrac_afc's AFC estimate stayed within the torque limit.
Every wait is bounded; only the process started here is stopped.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest
from process_support import Probe, Processes, wait_until

from rrr3_bringup.cell import run_cell
from rrr3_study.closed_loop import run_closed_loop
from rrr3_study.scenario import make_scenario
from rrr3_study.stray_burst import PAPER_BURST

STRAY = Path(__file__).with_name("stray_controller.py")
READY_S = 60.0      # the stray process's imports and endpoints [s wall]
ANSWER_S = 10.0     # the stray's answer to one burst sample [s wall]
EXIT_S = 15.0
DURATION_S = 2.0    # the burst at 1.00-1.01 s, then a second to recover
TRACE_FIELDS = ("actual_pose", "actual_velocity", "torque", "applied_torque", "disturbance",
                "disturbance_estimate", "desired_pose")


def _start_stray(procs: Processes) -> None:
    """The stray process as child ``stray`` of ``procs``, waited for until it is ready."""
    burst = PAPER_BURST
    cmd = [sys.executable, str(STRAY), str(burst.start_step), str(burst.steps),
           *[repr(v) for v in burst.torque], "300"]
    procs.start("stray", cmd)
    procs.wait_line("stray", lambda ln: ln.strip() == "ready", READY_S)


class _Probe(Probe):
    """A node in a context of its own that sees the stray's commands (|effort| > 1e5 N m)."""

    def __init__(self):
        from rrr3_msgs.msg import TorqueCommand

        super().__init__("stray_burst_probe")
        self.seen: set = set()
        self.subscribe(TorqueCommand, "/actuators/command", self._on)
        self.waited: set = set()

    def _on(self, msg) -> None:
        if len(msg.effort) == 3 and max(abs(v) for v in msg.effort) > 1e5:
            self.seen.add(int(msg.step))

    def on_step(self, nodes, _executor) -> None:
        """run_cell's hook: a burst sample out -> wait for the stray's answer to it."""
        k = nodes["simulator"].plant.step_index
        burst = PAPER_BURST
        if not (burst.start_step <= k < burst.start_step + burst.steps) or k in self.waited:
            return
        self.waited.add(k)
        wait_until(lambda: k in self.seen, ANSWER_S, self.spin, step=0.01)
        time.sleep(0.005)  # the simulator's reader got it too (same host, same writer)


@pytest.mark.parametrize("mode", ["flrac", "flrac_afc"])
def test_a_stray_burst_from_another_process_is_survived(mode):
    sc = make_scenario(mode=mode, disturbance="harmonic", duration=DURATION_S,
                       name=f"stray_{mode}")
    ref, ref_metrics = run_closed_loop(sc, stray=PAPER_BURST)
    assert ref_metrics["diverged"] is False, ref_metrics  # the ROS-free verdict: survived
    with Processes(exit_s=EXIT_S) as procs:
        try:
            _start_stray(procs)
            with _Probe() as probe:
                res = run_cell(sc, executor="single_threaded", on_step=probe.on_step)
        finally:
            procs.interrupt_all()  # SIGINT, a bounded wait; then the group killed if still there
    out = "\n".join(procs.logs["stray"])
    burst = range(PAPER_BURST.start_step, PAPER_BURST.start_step + PAPER_BURST.steps)
    assert set(burst) <= probe.seen, f"the stray's answers seen: {sorted(probe.seen)}\n{out}"
    # every burst step applied the stray torque, clipped by the actuators
    limit = 200.0
    applied = res.trace.applied_torque[list(burst)]
    np.testing.assert_allclose(applied, np.tile([limit, -limit, limit], (len(burst), 1)))
    # survived: the run went to its end, no singular stop (run_cell raises on one), not diverged
    assert res.steps == len(ref.t) == round(DURATION_S / 1e-3)
    assert res.metrics["diverged"] is False, res.metrics
    # the same run as the ROS-free loop's with the same burst
    diff = max(float(np.max(np.abs(getattr(res.trace, f) - getattr(ref, f))))
               for f in TRACE_FIELDS)
    assert diff <= 1e-9, f"the graph with the stray differs from the ROS-free loop by {diff}"
    # the burst was felt (tens of mm) and ridden out (back under 10 mm a second later)
    err = np.linalg.norm(res.trace.desired_pose[:, :2] - res.trace.actual_pose[:, :2], axis=1)
    assert err[PAPER_BURST.start_step:].max() > 0.01
    assert err[-1] < 0.01, err[-1]
    if mode == "flrac_afc":
        est = np.abs(res.controller_history["disturbance_estimate"])
        assert float(np.max(est)) <= limit, float(np.max(est))

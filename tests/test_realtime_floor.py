"""The cell across processes at the real rate, judged against the machine's floor.

``cell_processes`` in real time at 1 kHz (dt 1 ms, the default), without the recorder, under
SCHED_FIFO (``realtime_priority:=40``), for ``RUN_S`` simulated seconds; its missed fraction
(steps whose command had not arrived when the next step was due, over the steps made) against
the floor measured in the same session (the ``realtime_floor`` fixture of conftest.py:
bench_round_trip's ping / echo pair under the same scheduling, on the session's DDS domain; the
cell runs on a domain locked for the test). A ratio to the floor, never a fixed time. Serial:
judges real-time behaviour (docs/testing.md).
"""
from __future__ import annotations

import json
import os

import pytest
from process_support import finish, start_in_group
from ros2run import find_executable

RUN_S = 3.0       # simulated (= wall) seconds at 1 kHz
BOUND_S = 120.0   # start-up (four Python processes on two shared cores) and the run
#: The allowance: missed <= FLOOR_FACTOR x floor + MISSED_MARGIN. The target is 2 x floor + 0.2
#: percentage points (MISSED_MARGIN 0.002), which the benchmark judges (bench_cell_vs_floor.py,
#: 10 s: 0.1-0.5 % beside a floor of 0.02-0.2 % on a quiet hour, 0.9-1.6 % with two other jobs on
#: the machine, docs/processes.md, "Viewer topics in real time"). This test's 3 s include the
#: start's first periods and share the machine with whatever runs beside it (0.6-2.1 % at load
#: 1.2-1.4), so it asserts 5 points over twice the floor.
FLOOR_FACTOR = 2.0
MISSED_MARGIN = 0.05


def _domain_env() -> dict:
    """The environment with a DDS domain locked for the calling test (held while it runs)."""
    from rrr3_bringup.isolation import isolate

    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    isolate(environ=env)
    return {**env, "PYTHONUNBUFFERED": "1"}


@pytest.mark.serial  # 1 kHz across processes against the floor of the same session
def test_a_1khz_realtime_cell_misses_within_a_ratio_of_the_floor(tmp_path, realtime_floor):
    """The missed fraction of a 1 kHz real-time cell across processes (no recorder, SCHED_FIFO)
    is at most FLOOR_FACTOR x the floor's + MISSED_MARGIN (5 percentage points over twice the
    floor: the benchmark judges the target of 0.2 points). The run itself is whole: exit 0,
    every step made, no error."""
    if not realtime_floor["fifo"]:
        pytest.skip("the OS refuses SCHED_FIFO here: the bound is measured under it (normal "
                    "scheduling missed 43 % beside a floor of 0.65 %, docs/processes.md)")
    out = tmp_path / "run"
    cmd = [find_executable("rrr3_bringup", "cell_processes"), "--ros-args",
           "-p", f"duration:={RUN_S}", "-p", "timing:=realtime", "-p", "record:=false",
           "-p", "realtime_priority:=40", "-p", f"output_dir:={out}"]
    log = tmp_path / "cell_processes.log"
    with open(log, "w") as fh:
        rc = finish([start_in_group(cmd, _domain_env(), stdout=fh)], BOUND_S)[0]
    text = log.read_text()
    assert rc == 0, text[-4000:]
    run = json.loads((out / "run.json").read_text())
    sim = run["simulator"]
    assert sim["error"] is None and sim["done"] is True, (sim, text[-4000:])
    assert sim["steps"] == round(RUN_S * 1000), sim
    missed = sim["missed_commands"] / sim["steps"]
    floor = realtime_floor["missed_fraction"]
    bound = FLOOR_FACTOR * floor + MISSED_MARGIN
    print(f"realtime floor (fifo {realtime_floor['fifo']}): cell missed {missed:.4f} "
          f"(p99 lateness {sim['lateness_p99_ms']} ms, "
          f"RTF {sim['real_time_factor']:.4f}), floor missed {floor:.4f} (p99 lateness "
          f"{realtime_floor['late_p99_ms']:.3f} ms), bound {bound:.4f}, "
          f"loadavg {os.getloadavg()}")
    assert missed <= bound, (missed, floor, bound, sim)

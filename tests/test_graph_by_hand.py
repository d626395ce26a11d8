"""The graph started by hand, as the README shows it: trajectory, controller, recorder and
simulator, four executables started at once with their own defaults (no supervisor ordering
them), the simulator waiting for the trajectory on /clock and for the recorder on every topic.

* One message per step, as in the cell_processes graph: the simulator starts only once the
  controller takes samples (it subscribes after its start-up name check, and a required
  recorder's subscription to the samples does not count as the controller's: rrr3_sim.start_gate),
  so sample 0 is not re-sent while nobody answers it, and no copy is recorded or answered
  again: the bag holds /clock steps + 1 times (the last at the end), /actuators/state and
  /actuators/command and /controller/status steps times; the summary counts no resend and no
  stale command; no "stale" warning.
* They end with the run (exit_on_done, their default): after the simulator's done the trajectory,
  the controller and the recorder exit 0 by themselves, the recorder with its bag finalised.

``resend_period`` is 1 s here instead of 0.2 s, so that a controller that the shared machine
stalls for a moment after it subscribed does not make a copy; a start before the controller
takes samples (its name check alone lasts 3 s) still would. Every wait bounded; only the process
groups started here are killed (tests/process_support.py); a DDS domain of its own."""
from __future__ import annotations

import json

import yaml
from process_support import Processes, node_command

from rrr3_bringup.isolation import isolate

DURATION = 0.3   # [s of simulation] lockstep, dt 1 ms: 300 steps
STEPS = 300
RUN_S = 120.0    # four processes started at once on two shared cores, and the run
END_S = 30.0     # after the simulator: each node's exit (ack wait 4 s, teardown)
DOMAIN_ID = isolate(environ={}).domain_id  # locked for this session (rrr3_bringup.isolation)


def test_a_graph_started_by_hand_records_one_message_per_step_and_ends_with_the_run(tmp_path):
    bag, summary = tmp_path / "bag", tmp_path / "summary.json"
    with Processes({"ROS_DOMAIN_ID": str(DOMAIN_ID)}) as procs:
        procs.start("trajectory", node_command("rrr3_control", "trajectory", "trajectory"))
        procs.start("controller", node_command("rrr3_control", "controller", "controller", "",
                                               "-p", "mode:=flrac_afc"))
        procs.start("recorder", node_command("rrr3_recording", "recorder", "recorder", "",
                                             "-p", f"output_dir:={bag}"))
        procs.start("simulator", node_command(
            "rrr3_sim", "simulator", "simulator", "", "-p", f"duration:={DURATION}",
            "-p", "initial_pose:=[0.5917, 0.2895, -1.9635]",
            "-p", "initial_velocity:=[0.0, 0.2513274, 0.0]",
            "-p", "start_after_clock_subscriber:=true",
            "-p", "required_clock_subscribers:=['trajectory']",
            "-p", "required_subscribers:=['recorder']", "-p", "resend_period:=1.0",
            "-p", f"summary_path:={summary}"))
        code = procs.wait_exit("simulator", RUN_S)
        assert code == 0, procs.report()
        codes = {n: procs.wait_exit(n, END_S) for n in ("trajectory", "controller", "recorder")}
        assert codes == {"trajectory": 0, "controller": 0, "recorder": 0}, (codes, procs.report())
        procs.wait_output_end(10.0)
        for name in ("trajectory", "controller", "recorder"):
            assert any("the run is over" in ln for ln in procs.logs[name]), procs.report()
        assert not [ln for ln in procs.logs["simulator"] if ": stale (" in ln], procs.report()
        assert not [ln for n, log in procs.logs.items() for ln in log if "Traceback" in ln], \
            procs.report()
    data = json.loads(summary.read_text())
    assert data["done"] and data["steps"] == STEPS, data
    assert data["resends"] == 0 and data["stale_commands"] == 0, data
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["topics_with_message_count"]}
    assert counts["/clock"] == STEPS + 1, counts
    for topic in ("/actuators/state", "/actuators/command", "/controller/status"):
        assert counts[topic] == STEPS, (topic, counts)
    assert "rrr3_recorder.coverage" in meta["custom_data"]   # finalised by the recorder itself

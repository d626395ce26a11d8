"""Two controllers of one fully qualified name: the second refuses to start with a clear
message and exit code 2; one in another namespace starts. Installed executables as separate
processes (own process groups, a DDS domain of this test's own), every wait bounded, only the
processes started here are killed."""
from __future__ import annotations

import signal

from process_support import Processes
from ros2run import find_executable

from rrr3_bringup.isolation import isolate

DOMAIN = isolate(environ={}).domain_id  # locked for this session (rrr3_bringup.isolation)
READY_S = 60.0
EXIT_S = 20.0


def _ready(line: str) -> bool:
    return line.endswith("]: ready")


def test_a_second_controller_of_the_same_name_refuses_to_start():
    controller = find_executable("rrr3_control", "controller")
    with Processes({"ROS_DOMAIN_ID": str(DOMAIN)}, EXIT_S) as procs:
        procs.start("first", [controller, "--ros-args", "-p", "name_check_wait:=0.5"])
        procs.wait_line("first", _ready, READY_S)
        # default name_check_wait (3 s): discovery across processes
        procs.start("second", [controller, "--ros-args"])
        rc = procs.wait_exit("second", READY_S)
        procs.wait_output_end(2.0, names=["second"])
        text = "\n".join(procs.logs["second"])
        assert rc == 2, text
        assert "refused to start: another node named /controller is already on the graph" in text
        assert "Traceback" not in text and "]: ready" not in text
        # the same node name in another namespace is fine
        procs.start("other", [controller, "--ros-args", "-r", "__ns:=/cell2"])
        procs.wait_line("other", _ready, READY_S)
        for name, sig in (("other", signal.SIGTERM), ("first", signal.SIGINT)):
            procs.signal(name, sig)
            assert procs.wait_exit(name, EXIT_S) == 0, procs.logs[name]
            procs.wait_output_end(2.0, names=[name])
            assert not [ln for ln in procs.logs[name] if "Traceback" in ln], procs.logs[name]

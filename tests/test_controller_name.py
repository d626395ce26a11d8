"""Two controllers of one fully qualified name (issue 8): the second refuses to start with a clear
message and exit code 2; one in another namespace starts. Installed executables as separate
processes (own process groups, a DDS domain of this test's own), every wait bounded, only the
processes started here are killed."""
from __future__ import annotations

import os
import queue
import signal
import subprocess
import threading
import time

from ros2run import find_executable

DOMAIN = 1 + (os.getpid() + 33) % 100
READY_S = 60.0
EXIT_S = 20.0


class Proc:
    def __init__(self, *ros_args: str):
        cmd = [find_executable("rrr3_control", "controller"), "--ros-args", *ros_args]
        env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN), "PYTHONUNBUFFERED": "1"}
        self.p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                  env=env, start_new_session=True)
        self.lines: queue.Queue = queue.Queue()
        self.log: list = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.p.stdout:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)

    def wait_for(self, pred, bound: float) -> bool:
        end = time.monotonic() + bound
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=max(0.01, end - time.monotonic()))
            except queue.Empty:
                break
            if line is None:
                return False
            self.log.append(line)
            if pred(line):
                return True
        return False

    def finish(self, bound: float = EXIT_S) -> int:
        rc = self.p.wait(timeout=bound)
        self.wait_for(lambda _: False, 2.0)
        return rc

    def kill(self) -> None:
        if self.p.poll() is None:
            os.killpg(self.p.pid, signal.SIGKILL)
            self.p.wait(timeout=EXIT_S)


def test_a_second_controller_of_the_same_name_refuses_to_start():
    procs = []
    try:
        first = Proc("-p", "name_check_wait:=0.5")
        procs.append(first)
        assert first.wait_for(lambda ln: ln.endswith("]: ready"), READY_S), first.log
        second = Proc()  # default name_check_wait (3 s): discovery across processes
        procs.append(second)
        rc = second.finish(READY_S)
        text = "\n".join(second.log)
        assert rc == 2, text
        assert "refused to start: another node named /controller is already on the graph" in text
        assert "Traceback" not in text and "]: ready" not in text
        other = Proc("-r", "__ns:=/cell2")  # the same node name in another namespace is fine
        procs.append(other)
        assert other.wait_for(lambda ln: ln.endswith("]: ready"), READY_S), other.log
        for p, sig in ((other, signal.SIGTERM), (first, signal.SIGINT)):
            p.p.send_signal(sig)
            assert p.finish() == 0, p.log
            assert not [ln for ln in p.log if "Traceback" in ln], p.log
    finally:
        for p in procs:
            p.kill()

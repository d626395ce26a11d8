"""``cell_processes`` killed with SIGKILL leaves no child behind, and a second run into the same
``output_dir`` is refused before it starts anything.

One lockstep run with the recorder (long enough not to end by itself) is SIGKILLed by PID once
the simulator has paired with the controller; the PIDs of its four children are read from its own
log (``started <node> (pid N)``). Each child gets SIGTERM from the kernel (the parent-death
signal, rrr3_common.parent_watch) and must be gone (ended, at most a zombie waiting for its new
parent) within ORPHAN_S; the recorder closed its bag as after SIGINT: metadata.yaml with the live
coverage it writes when it finalises, opened by rosbags' AnyReader. Then ``cell_processes`` run
again into the same output_dir (the bag is there, no run.json: a killed run writes none) exits 1
without starting a child, writes no run.json and leaves the bag as it was.

The test kills only what it started, by PID: cell_processes, and in the end any child still there
(checked by its command line first). A DDS domain of its own (tests/conftest.py per worker, and one
locked for this module)."""
from __future__ import annotations

import contextlib
import os
import re
import signal
import time
from pathlib import Path

import pytest
import yaml
from process_support import finish, start_in_group
from ros2run import find_executable

#: the killed run is one module fixture: its tests stay on one worker (docs/testing.md)
pytestmark = pytest.mark.xdist_group("cell_processes_orphans")

START_S = 120.0   # four children ready (numba caches, discovery on two shared cores), paired
ORPHAN_S = 60.0   # after the parent's death: each child's exit waits (acks 4 s, drain 5 s,
#                   teardown 5 s) with room for a loaded machine
REFUSE_S = 60.0   # the refused run: its imports and parameters only
STARTED = re.compile(r"started (\w+) \(pid (\d+)\)")
CHILDREN = {"trajectory", "controller", "recorder", "simulator"}


def _domain_env() -> dict:
    from rrr3_bringup.isolation import isolate

    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    isolate(environ=env)
    return {**env, "PYTHONUNBUFFERED": "1"}


def _gone(pid: int) -> bool:
    """No such process, or a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _command(out: Path) -> list[str]:
    return [find_executable("rrr3_bringup", "cell_processes"), "--ros-args",
            "-p", "duration:=60.0", "-p", "mode:=rac", "-p", "timing:=lockstep",
            "-p", f"output_dir:={out}"]


@pytest.fixture(scope="module")
def killed_run(tmp_path_factory):
    """(output_dir, {child: pid}, {child: gone within ORPHAN_S}, the parent's log)."""
    tmp = tmp_path_factory.mktemp("orphans")
    out, log = tmp / "run", tmp / "cell_processes.log"
    env = _domain_env()
    with open(log, "w") as fh:  # the child has its own copy of the descriptor
        proc = start_in_group(_command(out), env, stdout=fh)
    pids: dict[str, int] = {}
    try:
        deadline = time.monotonic() + START_S
        text = ""
        while proc.poll() is None and time.monotonic() < deadline:
            text = log.read_text()
            if "[simulator]" in text and "paired with" in text:
                break
            time.sleep(0.1)
        pids = {m.group(1): int(m.group(2)) for m in STARTED.finditer(text)}
        assert proc.poll() is None and set(pids) == CHILDREN, text[-4000:]
        os.kill(proc.pid, signal.SIGKILL)   # the parent only: its children are in groups of own
        proc.wait(timeout=10.0)
        deadline = time.monotonic() + ORPHAN_S
        while not all(map(_gone, pids.values())) and time.monotonic() < deadline:
            time.sleep(0.1)
        gone = {name: _gone(pid) for name, pid in pids.items()}
        yield out, pids, gone, log.read_text()
    finally:
        finish([proc], 10.0)
        for name, pid in pids.items():  # a child still there: this test's, by PID
            if not _gone(pid) and name in _cmdline(pid):
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(pid, signal.SIGKILL)


def test_every_child_ends_once_cell_processes_is_killed(killed_run):
    _out, pids, gone, log = killed_run
    assert set(pids) == CHILDREN
    left = {n: _cmdline(p) for n, p in pids.items() if not gone[n]}
    assert not left, f"still running {ORPHAN_S} s after the parent's SIGKILL: {left}\n{log[-3000:]}"


def test_the_recorder_closed_its_bag_as_after_sigint(killed_run):
    from rosbags.highlevel import AnyReader

    out, _pids, _gone, _log = killed_run
    bag = out / "bag"
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert "rrr3_recorder.coverage" in (meta.get("custom_data") or {}), meta.get("custom_data")
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["topics_with_message_count"]}
    assert counts.get("/clock", 0) > 0 and counts.get("/actuators/command", 0) > 0, counts
    with AnyReader([bag]) as reader:
        assert reader.message_count == meta["message_count"] > 0
        assert sum(1 for _ in reader.messages()) == reader.message_count
    assert not (out / "run.json").exists()   # a killed cell_processes writes no result


def test_a_second_run_into_the_same_output_dir_starts_nothing(killed_run, tmp_path):
    out, _pids, _gone, _log = killed_run
    before = (out / "bag" / "metadata.yaml").stat().st_mtime_ns
    log = tmp_path / "again.log"
    with open(log, "w") as fh:
        proc = start_in_group(_command(out), _domain_env(), stdout=fh)
    rc = finish([proc], REFUSE_S)[0]
    text = log.read_text()
    assert rc == 1, text[-3000:]
    assert "holds a previous run's bag; not overwriting it" in text, text[-3000:]
    assert not STARTED.search(text), text[-3000:]
    assert not (out / "run.json").exists()
    assert (out / "bag" / "metadata.yaml").stat().st_mtime_ns == before


def test_previous_run_names_what_a_run_would_replace(tmp_path):
    from rrr3_bringup.cell_processes import BAG_DIR, RUN_FILE, previous_run

    assert previous_run(tmp_path, record=True) == []
    (tmp_path / BAG_DIR).mkdir()
    assert previous_run(tmp_path, record=True) == [BAG_DIR]
    assert previous_run(tmp_path, record=False) == []  # a run without recorder leaves it alone
    (tmp_path / RUN_FILE).write_text("{}")
    assert previous_run(tmp_path, record=True) == [RUN_FILE, BAG_DIR]
    assert previous_run(tmp_path, record=False) == [RUN_FILE]

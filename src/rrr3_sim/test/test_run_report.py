"""RunReport: the status fields are exactly SimulatorStatus's (but header, session, timing), the
diagnostics values DIAGNOSTIC_KEYS, the summary's values come from the cores that keep them;
write_summary writes whole files only."""

import json
import os
import re
from pathlib import Path
from types import SimpleNamespace

import pytest

from rrr3_sim.counters import CommandCounters
from rrr3_sim.intruder_verdict import IntruderVerdict, Writer
from rrr3_sim.run_report import DIAGNOSTIC_KEYS, RunReport, write_summary
from rrr3_sim.run_state import RunState
from rrr3_sim.step_schedule import StepSchedule
from rrr3_sim.watchdog import Watchdog

MSG = Path(__file__).resolve().parents[2] / "rrr3_msgs" / "msg" / "SimulatorStatus.msg"
DT = 1e-3


def _report(timing="realtime"):
    counters = CommandCounters(rejected_commands=1, refused_commands=2, stale_commands=3,
                               missed_commands=4, resends=5)
    run = RunState(timing, 5.0, 0.2, False, counters, now=10.0)
    schedule = StepSchedule(DT, tolerance=5e-4)
    watchdog = Watchdog(0.05)
    verdict = IntruderVerdict()
    plant = SimpleNamespace(saturated_steps=6)
    report = RunReport(dt=DT, session=77, run=run, counters=counters, schedule=schedule,
                       watchdog=watchdog, verdict=verdict, plant=plant)
    return report, run, schedule, watchdog, verdict


def _msg_fields():
    fields = []
    for line in MSG.read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            fields.append(line.split()[1])
    return fields


def test_the_status_fields_are_the_messages():
    report, *_ = _report()
    status = report.status(12, [0.4, 0.2], True, "hello")
    assert set(status) | {"header", "session", "timing"} == set(_msg_fields())
    assert status["step"] == 12 and status["singularity_margin"] == 0.2
    assert status["saturated"] is True and status["message"] == "hello"
    assert (status["rejected_commands"], status["refused_commands"], status["stale_commands"],
            status["missed_commands"], status["saturated_steps"]) == (1, 2, 3, 4, 6)
    assert status["clock_running"] is False and status["watchdog_tripped"] is False


def test_the_diagnostics_values_and_states():
    report, run, *_ = _report("lockstep")
    values = report.diagnostics([0.3, 0.5])
    assert tuple(values) == DIAGNOSTIC_KEYS
    assert values["state"] == "waiting" and values["error"] == "" and values["intruders"] is False
    run.start(11.0)
    assert report.diagnostics([0.3])["state"] == "running"
    run.stop("broken", 12.0)
    assert report.diagnostics([0.3])["state"] == "stopped"
    assert report.diagnostics([0.3])["error"] == "broken"


def test_the_summary_gathers_the_cores_values():
    report, run, schedule, watchdog, verdict = _report()
    s = report.summary(0, now=11.0)
    assert s["wall_time"] is None and s["real_time_factor"] is None and s["started"] is False
    assert s["lateness_p50_ms"] is None and s["first_watchdog_trip_time"] is None
    run.start(10.5)
    run.start_clock(11.0)
    schedule.start(11.0)
    for k in range(100):
        schedule.record(k, 11.0 + (k + 1) * DT + (2e-3 if k == 50 else 0.0))
    watchdog.feed(11.0)
    watchdog.check(11.2, 0.05)
    verdict.note_session_command()
    verdict.pair([Writer("/", "controller", (1,))])
    verdict.check([Writer("/", "controller", (1,)), Writer("/", "stray", (2,))])
    run.finish(11.2)
    s = report.summary(100, now=99.0)
    assert s["steps"] == 100 and s["sim_time"] == pytest.approx(0.1)
    assert s["wall_time"] == pytest.approx(0.2) and s["real_time_factor"] == pytest.approx(0.5)
    assert s["deadline_misses"] == 1 and s["lateness_max_ms"] == pytest.approx(2.0)
    assert (s["watchdog_trips"], s["first_watchdog_trip_time"]) == (1, 0.05)
    assert s["intruders"] == ["/stray"] and s["command_publishers"] == ["/controller", "/stray"]
    assert s["done"] is True and s["error"] is None and s["halted"] is None
    assert (s["session"], s["timing"], s["dt"], s["clock_running"]) == (77, "realtime", DT, True)
    assert (s["missed_commands"], s["resends"], s["saturated_steps"]) == (4, 5, 6)
    json.dumps(s)  # every value is JSON


def test_the_done_message():
    report, *_ = _report()
    assert report.done_message(300, 0.3) == (
        "done: 300 steps, t = 0.300000 s; rejected commands 1, saturated steps 6, deadline "
        "misses 0, missed commands 4, refused commands 2, stale commands 3, watchdog trips 0")


def test_write_summary_replaces_the_file_whole_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "deep" / "folder" / "summary.json"
    assert write_summary(str(path), {"steps": 1}) == str(path)
    assert json.loads(path.read_text()) == {"steps": 1}
    write_summary(str(path), {"steps": 2, "done": True})
    assert json.loads(path.read_text()) == {"steps": 2, "done": True}
    assert os.listdir(path.parent) == ["summary.json"]
    assert not [f for f in os.listdir(path.parent) if re.match(r"\.summary_", f)]

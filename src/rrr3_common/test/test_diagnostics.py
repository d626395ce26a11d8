"""rrr3_common.diagnostics: level logic and the DiagnosticArray it writes."""
from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from rrr3_common.diagnostics import (
    ERROR,
    OK,
    WARN,
    CountRule,
    DiagnosticsMonitor,
    ErrorTextRule,
    FlagRule,
    MarginRule,
    TextRule,
    counter_level,
    fill_diagnostic_array,
    level_of,
    margin_level,
)
from rrr3_common.stamps import msg_stamp_ns


def test_levels_of_counts_and_margins():
    assert [counter_level(n, 1, 10) for n in (0, 1, 9, 10, 500)] == [OK, WARN, WARN, ERROR, ERROR]
    assert [counter_level(n, 5, 5) for n in (4, 5)] == [OK, ERROR]
    assert [margin_level(m, 0.2, 0.05) for m in (0.9, 0.2, 0.19, 0.05, 0.049, 0.0)] == \
        [OK, OK, WARN, WARN, ERROR, ERROR]
    assert margin_level(math.nan, 0.2, 0.05) == ERROR
    assert margin_level(math.inf, 0.2, 0.05) == OK
    assert tuple(level_of(DiagnosticStatus(level=lv)) for lv in
                                      (DiagnosticStatus.OK, DiagnosticStatus.WARN,
                                       DiagnosticStatus.ERROR)) == (OK, WARN, ERROR)


def _monitor():
    return DiagnosticsMonitor({
        "timing": [CountRule("deadline_misses", 1, 10), FlagRule("watchdog_tripped", ERROR)],
        "singularity": [MarginRule("singularity_margin", 0.2, 0.05)],
        "mode": [TextRule("timing"), ErrorTextRule("error")],
    })


def _values(**kw):
    base = {"deadline_misses": 0, "watchdog_tripped": False, "singularity_margin": 0.66,
            "timing": "realtime", "error": ""}
    return {**base, **kw}


def test_a_fault_raises_the_level_for_the_period_it_happens_in_only():
    mon = _monitor()
    checks = {c.name: c for c in mon.evaluate(_values())}
    assert [c.level for c in checks.values()] == [OK, OK, OK]
    assert checks["timing"].message == "ok"
    c = {c.name: c for c in mon.evaluate(_values(deadline_misses=3))}["timing"]
    assert c.level == WARN and "deadline_misses +3" in c.message
    assert (("deadline_misses", "3") in c.values
            and ("deadline_misses (last period)", "3") in c.values)
    c = {c.name: c for c in mon.evaluate(_values(deadline_misses=40))}["timing"]
    assert c.level == ERROR and "+37" in c.message
    c = {c.name: c for c in mon.evaluate(_values(deadline_misses=40))}["timing"]
    assert c.level == OK and ("deadline_misses", "40") in c.values   # total still shown
    c = {c.name: c for c in mon.evaluate(_values(deadline_misses=40, watchdog_tripped=True))}
    assert c["timing"].level == ERROR and c["timing"].message == "watchdog_tripped"


def test_margin_flag_and_stop_reason():
    mon = _monitor()
    c = {c.name: c for c in mon.evaluate(_values(singularity_margin=0.1, error="plant failed"))}
    assert c["singularity"].level == WARN and "0.1 < 0.2" in c["singularity"].message
    assert c["mode"].level == ERROR and c["mode"].message == "plant failed"
    assert ("timing", "realtime") in c["mode"].values
    c = {c.name: c for c in mon.evaluate(_values(singularity_margin=0.01))}
    assert c["singularity"].level == ERROR


def test_bad_thresholds_are_refused():
    with pytest.raises(ValueError, match="warn <= error"):
        DiagnosticsMonitor({"t": [CountRule("a", 10, 1)]})
    with pytest.raises(ValueError, match="warn <= error"):
        DiagnosticsMonitor({"t": [CountRule("a", 0, 1)]})
    with pytest.raises(ValueError, match="error <= warn"):
        DiagnosticsMonitor({"t": [MarginRule("m", 0.05, 0.2)]})


def test_diagnostic_array_message():
    mon = _monitor()
    msg = fill_diagnostic_array(DiagnosticArray(), mon.evaluate(_values(deadline_misses=50)),
                                3_000_000_000, "simulator")
    assert msg_stamp_ns(msg.header.stamp) == 3_000_000_000
    assert [s.name for s in msg.status] == ["simulator: timing", "simulator: singularity",
                                           "simulator: mode"]
    assert [level_of(s) for s in msg.status] == [ERROR, OK, OK]
    assert msg.status[0].hardware_id == "rrr3"
    assert {kv.key: kv.value for kv in msg.status[0].values}["deadline_misses"] == "50"

"""RunState: the run's course and what the steady timer asks for in each timing (start-up,
resends, the command timeout, the realtime start hold and smoke test), the stop messages, the
ends and the wall time."""

import pytest

from rrr3_sim.counters import CommandCounters
from rrr3_sim.errors import SimError
from rrr3_sim.run_state import RunState, Tick


def _run(timing="lockstep", smoke_test=False, now=100.0):
    counters = CommandCounters()
    return RunState(timing, command_timeout=5.0, resend_period=0.2, smoke_test=smoke_test,
                    counters=counters, now=now), counters


def test_lockstep_ticks_start_up_then_resend_after_the_period_then_time_out():
    run, c = _run()
    assert run.tick(100.2) is Tick.STARTUP and run.state == "waiting"
    run.start(100.3)
    assert run.started and run.t_run == 100.3 and run.state == "running" and run.clock_shown
    assert run.tick(100.4) is Tick.IDLE  # within resend_period of the sample
    assert run.tick(100.5) is Tick.RESEND and c.resends == 1
    run.progress(101.0)  # the next sample went out
    assert run.tick(101.1) is Tick.IDLE
    assert run.tick(105.99) is Tick.RESEND and c.resends == 2
    assert run.tick(106.0) is Tick.TIMEOUT and c.resends == 2


def test_realtime_holds_sample_0_resending_every_tick_until_the_clock_runs():
    run, c = _run("realtime")
    assert run.tick(100.1) is Tick.STARTUP
    run.start(100.2)
    assert run.t_run is None and not run.clock_shown  # the origin is the clock start
    assert [run.tick(100.2 + 0.01 * i) for i in range(3)] == [Tick.RESEND] * 3
    assert c.resends == 3
    assert run.tick(105.2) is Tick.TIMEOUT
    run.start_clock(103.0)
    assert run.clock_running and run.t_run == 103.0 and run.clock_shown
    assert run.tick(110.0) is Tick.IDLE  # the clock runs: the dt timer or own loop steps


def test_the_realtime_smoke_test_starts_at_once_lockstep_ignores_it():
    run, _ = _run("realtime", smoke_test=True)
    assert run.tick(100.0) is Tick.SMOKE
    run_l, _ = _run("lockstep", smoke_test=True)
    assert run_l.tick(100.0) is Tick.STARTUP


def test_timeout_reasons_name_the_step_the_bound_and_the_subscribers():
    run, c = _run()
    text = run.timeout_reason(7, 0.007, "/actuators/state", 0)
    assert text == ("lockstep: no command for step 7 (t = 0.007000 s) within command_timeout = "
                    "5.0 s (nothing subscribes to /actuators/state): is the controller running, "
                    "and does it receive setpoints? Stopping.")
    assert "a subscriber exists but no TorqueCommand with that step arrived" in \
        run.timeout_reason(7, 0.007, "/actuators/state", 1)
    rt, c = _run("realtime")
    c.refused_commands = 4
    assert rt.timeout_reason(0, 0.0, "/cell2/actuators/state", 2) == (
        "realtime: no command for step 0 within command_timeout = 5.0 s of holding the start "
        "state (2 subscriber(s) of /cell2/actuators/state; refused 4): is the controller "
        "running, does it echo the session and receive setpoints? Stopping.")


@pytest.mark.parametrize("end", ["finish", "stop", "halt"])
def test_each_end_stops_the_ticks_and_fixes_the_wall_time(end):
    run, _ = _run()
    assert run.wall_time(100.0) is None
    run.start(101.0)
    assert run.wall_time(103.5) == 2.5  # running: up to now
    if end == "finish":
        run.finish(104.0)
        assert run.done and run.state == "done"
    elif end == "stop":
        run.stop("broken", 104.0)
        assert run.error == "broken" and run.state == "stopped"
    else:
        assert run.halt("diverged", 104.0)
        assert run.halted == "diverged" and run.error is None and not run.done
        assert not run.halt("again", 105.0) and run.halted == "diverged"  # once only
    assert run.stopped and run.tick(200.0) is Tick.IDLE
    run.close(300.0)  # the node goes later: the end stays
    assert run.wall_time(400.0) == 3.0


def test_close_ends_a_run_still_going_and_a_bad_timing_is_refused():
    run, _ = _run()
    run.start(101.0)
    run.close(102.0)
    assert run.wall_time(500.0) == 1.0 and not run.stopped
    with pytest.raises(SimError, match="timing"):
        _run("fast")

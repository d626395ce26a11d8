"""Clean stop: SIGINT or SIGTERM at a random moment of a running multi-process
cell makes every executable exit 0 without a traceback, in lockstep and in real time.

Each trial starts the installed executables (resolved as ``ros2 run`` does) as separate OS
processes, each in its own process group, with the launch file's parameters
(``rrr3_bringup.graph_parameters.launch_parameter_values``) on a DDS domain of the trial's own: the
trajectory, the controller, the simulator and the recorder (bag in a temporary folder). Once the run
is under way (a probe in this process has seen ``/controller/status`` for a step > 0), every process
gets SIGINT or SIGTERM after its own uniformly random delay, independently of the others, so the
signal lands in a callback, in the executor's wait, while a peer is already gone, or in the teardown
of a peer. Checks per process: exit code 0 within EXIT_S of its signal, no ``Traceback`` and none of
the two known failures (``context is invalid``, ``failed to initialize wait set``) in its output.

TRIALS_PER_TIMING trials per timing (lockstep, realtime), two at a time (each on its own domain):
every executable is interrupted 2 x TRIALS_PER_TIMING times, half with SIGINT, half with SIGTERM.
Run parameters chosen so that only the signal ends a process: a long simulation (``duration``
DURATION_S), the lockstep ``command_timeout`` longer than the test (an interrupted controller
must not make the simulator stop with an error first), and in real time the robot at rest at its
home pose without disturbance (amplitude 0, disturbance none: an interrupted controller leaves
nothing that coasts or is pushed into a singularity; seen with the demo's harmonic disturbance: the
realtime simulator stopped at a singular pose, exit 1, before its own signal).
The controller's and the trajectory's ``name_check_wait`` is cut to 0.5 s to keep the test's wall
time down (one of each per domain). Every wait is bounded; only the process groups started here
are killed.
"""
from __future__ import annotations

import random
import signal
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from process_support import Probe, Processes, domain_env, own_domain

#: (package, executable, node name), in start order.
NODES = (("rrr3_control", "trajectory", "trajectory"), ("rrr3_control", "controller", "controller"),
         ("rrr3_sim", "simulator", "simulator"), ("rrr3_recording", "recorder", "recorder"))
TIMINGS = ("lockstep", "realtime")
TRIALS_PER_TIMING = 5
PARALLEL = 2
DURATION_S = 600.0   # [s of simulation]: the run never ends by itself during a trial
READY_S = 90.0       # all processes ready and the run under way (numba cache loading, 2 busy cores)
DELAY_S = (0.0, 2.0)  # each process's signal delay after the run is under way [s wall]
EXIT_S = 15.0        # after a process's signal
KNOWN_FAILURES = ("Traceback (most recent call last)", "context is invalid",
                  "failed to initialize wait set")


def _params(timing: str, tmp) -> dict:
    from rrr3_bringup.cell import launch_parameter_values

    values = launch_parameter_values(duration=str(DURATION_S), timing=timing)
    values["simulator"]["command_timeout"] = 1.0e4
    values["controller"]["name_check_wait"] = 0.5
    values["trajectory"]["name_check_wait"] = 0.5
    if timing == "realtime":
        from rrr3_model.params import load_robot_params

        home = [float(v) for v in load_robot_params().home_pose]
        values["trajectory"]["amplitude"] = 0.0
        values["trajectory"]["home_pose"] = home
        values["simulator"]["initial_pose"] = home
        values["simulator"]["initial_velocity"] = [0.0, 0.0, 0.0]
        values["simulator"]["disturbance.model"] = "none"  # nothing pushes a robot left alone
    values["recorder"] = {"output_dir": str(tmp / "bag"), "use_sim_time": False}
    return values


def _trial(timing: str, index: int, tmp_root) -> list:
    """One graph, each process interrupted once at its own random moment; returns a row per
    process: (name, signal, delay, step seen when signalled, exit code, output tail)."""
    from rrr3_msgs.msg import ControllerStatus

    rng = random.Random(1000 * TIMINGS.index(timing) + index)
    tmp = tmp_root / f"{timing}_{index}"
    tmp.mkdir()
    values = _params(timing, tmp)
    rows = []
    # a DDS domain of its own per trial, locked while the trial runs (rrr3_bringup.isolation)
    with own_domain() as domain, Probe(f"clean_stop_probe_{timing}_{index}", domain) as probe, \
            Processes(domain_env(domain), EXIT_S) as procs:
        last_step = probe.latest_step(ControllerStatus, "/controller/status")
        for pkg, exe_name, name in NODES:
            procs.node(tmp, pkg, exe_name, name, values[name])
        procs.wait_until(lambda: last_step() >= 1, READY_S, probe.spin, alive=procs.procs)
        codes = [(n, p.poll()) for n, p in procs.procs.items()]
        assert last_step() >= 1, (f"{timing} trial {index}: the run never got under way "
                                   f"(exit codes {codes}):\n" + procs.report(12))
        t0 = time.monotonic()
        plan = sorted((rng.uniform(*DELAY_S), name,
                       signal.SIGINT if (index + j) % 2 == 0 else signal.SIGTERM)
                      for j, (_, _, name) in enumerate(NODES))
        sent = {}
        for delay, name, sig in plan:
            probe.spin_for(t0 + delay - time.monotonic())
            assert procs.running(name), (
                f"{timing} trial {index}: {name} ended (exit {procs.procs[name].poll()}) before "
                f"its signal:\n" + procs.report(12))
            procs.signal(name, sig)
            sent[name] = (sig, delay, last_step(), time.monotonic())
        for name, (sig, delay, step, at) in sent.items():
            rc = procs.wait_exit(name, at + EXIT_S - time.monotonic(), probe.spin)
            rows.append([name, signal.Signals(sig).name, round(delay, 3), step, rc])
        procs.wait_output_end(5.0, probe.spin)  # the last lines of every process
        for row in rows:
            log = procs.logs[str(row[0])]
            row.append("\n".join(log[-15:]))
            row.append([k for k in KNOWN_FAILURES if any(k in ln for ln in log)])
    return rows


def test_every_executable_stops_cleanly_on_sigint_or_sigterm_at_random_moments(tmp_path):
    trials = [(timing, i) for timing in TIMINGS for i in range(TRIALS_PER_TIMING)]
    with ThreadPoolExecutor(max_workers=PARALLEL) as pool:
        results = list(pool.map(lambda t: (t, _trial(t[0], t[1], tmp_path)), trials))
    bad: list[Any] = []
    per_exe: dict[str, Any] = {}
    for (timing, i), rows in results:
        for name, sig, delay, step, rc, tail, failures in rows:
            per_exe.setdefault(name, []).append((timing, sig))
            if rc != 0 or failures:
                bad.append(f"{timing} trial {i}: {name} got {sig} {delay} s in (controller at step "
                           f"{step}): exit {rc}, {failures}\n{tail}")
    assert not bad, f"{len(bad)} unclean stop(s):\n" + "\n\n".join(bad)
    for name in (n for _, _, n in NODES):
        got = per_exe.get(name, [])
        assert len(got) == 2 * TRIALS_PER_TIMING, (name, got)
        assert {s for _, s in got} == {"SIGINT", "SIGTERM"} and {t for t, _ in got} == set(TIMINGS)

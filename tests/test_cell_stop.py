"""Clean stop of the one-process ``cell`` executable and of ``reproduce``:
SIGINT or SIGTERM mid-run exits 0 with ``interrupted`` logged and no traceback.

Before the fix, the cell's run was interrupted by Python's KeyboardInterrupt wherever it landed (a
callback of the executor: ``RCLError ... publisher's context is invalid``, exit 1, in 4 of 6 tries)
and SIGTERM killed it (-15). Now ``cell.main`` installs rrr3_common.entry_point.StopRequest for the
job and ``cell_run.run_cell`` polls it between two spins (rrr3_bringup.cell_run).

TRIALS runs of the installed ``cell`` (a long lockstep run: only the signal ends it), half of them
recorded (the bag must be finalised), SIGINT and SIGTERM alternately, each at a random moment once a
probe on the run's own DDS domain has seen the controller's status for a step > 0. Every wait is
bounded; only the process groups started here are killed.
"""
from __future__ import annotations

import random
import signal
from concurrent.futures import ThreadPoolExecutor

from process_support import Probe, Processes, domain_env, own_domain
from ros2run import find_executable

TRIALS = 6
PARALLEL = 2
DURATION_S = 600.0   # [s of simulation]: never done during a trial
READY_S = 90.0       # imports, numba caches, graph set-up on 2 busy cores [s wall]
DELAY_S = (0.0, 1.5)  # the signal's delay once the run is under way [s wall]
EXIT_S = 20.0        # after the signal
KNOWN_FAILURES = ("Traceback (most recent call last)", "context is invalid",
                  "failed to initialize wait set")


def _trial(index: int, tmp_root, executable: str = "cell") -> dict:
    """One run of ``executable`` ('cell' or 'reproduce') interrupted once; returns what
    happened."""
    from rrr3_msgs.msg import ControllerStatus

    rng = random.Random(index)
    sig = signal.SIGINT if index % 2 == 0 else signal.SIGTERM
    record = index % 4 >= 2
    out = tmp_root / f"cell_{index}"
    if executable == "reproduce":  # its runs are always recorded
        record = True
        cmd = [find_executable("rrr3_bringup", "reproduce"), "--duration", str(DURATION_S),
               "--ros-args", "-p", f"output_dir:={out}"]
    else:
        cmd = [find_executable("rrr3_bringup", "cell"), "--ros-args",
               "-p", f"duration:={DURATION_S}", "-p", "scenario:=demo", "-p", "report:=false"]
        if record:
            cmd += ["-p", f"output_dir:={out}", "-p", "record:=true"]
    # a domain of the trial's own, locked while the trial runs (rrr3_bringup.isolation)
    with own_domain() as domain, Probe(f"{executable}_stop_probe_{index}", domain) as probe, \
            Processes(domain_env(domain), EXIT_S) as procs:
        step = probe.latest_step(ControllerStatus, "/controller/status")
        procs.start(executable, cmd)
        lines = procs.logs[executable]
        procs.wait_until(lambda: step() >= 1, READY_S, probe.spin, alive=[executable])
        assert step() >= 1, f"trial {index}: the run never got under way:\n" + "\n".join(lines)
        delay = rng.uniform(*DELAY_S)
        probe.spin_for(delay)
        assert procs.running(executable), \
            f"trial {index}: cell ended before its signal:\n" + "\n".join(lines)
        seen = step()
        procs.signal(executable, sig)
        rc = procs.wait_exit(executable, EXIT_S)
        procs.wait_output_end(5.0, names=[executable])
    text = "\n".join(lines)
    return {"index": index, "signal": signal.Signals(sig).name, "record": record,
            "delay": round(delay, 3), "step": seen, "rc": rc, "text": text,
            "failures": [k for k in KNOWN_FAILURES if k in text],
            "bag_final": any(out.glob("**/bag/metadata.yaml")) if record else None}


def test_cell_exits_0_on_sigint_or_sigterm_mid_run(tmp_path):
    with ThreadPoolExecutor(max_workers=PARALLEL) as pool:
        rows = list(pool.map(lambda i: _trial(i, tmp_path), range(TRIALS)))
    bad = [f"trial {r['index']} ({r['signal']} {r['delay']} s in, at step {r['step']}, recorded "
           f"{r['record']}): exit {r['rc']}, {r['failures']}, bag finalised {r['bag_final']}\n"
           + r["text"][-3000:]
           for r in rows
           if r["rc"] != 0 or r["failures"] or "interrupted" not in r["text"]
           or r["bag_final"] is False]
    assert not bad, f"{len(bad)} unclean stop(s) of cell:\n" + "\n\n".join(bad)
    assert {r["signal"] for r in rows} == {"SIGINT", "SIGTERM"}
    assert {r["record"] for r in rows} == {True, False}


def test_reproduce_exits_0_on_sigint_or_sigterm_mid_run(tmp_path):
    """The same for ``reproduce`` (its runs go through the same run_cell and StopRequest):
    'interrupted; metrics.json not written', exit 0, the interrupted run's bag finalised."""
    with ThreadPoolExecutor(max_workers=PARALLEL) as pool:
        rows = list(pool.map(lambda i: _trial(i, tmp_path, "reproduce"), range(2)))
    bad = [f"trial {r['index']} ({r['signal']}): exit {r['rc']}, {r['failures']}, bag finalised "
           f"{r['bag_final']}\n" + r["text"][-3000:]
           for r in rows
           if r["rc"] != 0 or r["failures"] or "interrupted" not in r["text"]
           or not r["bag_final"]]
    assert not bad, f"{len(bad)} unclean stop(s) of reproduce:\n" + "\n\n".join(bad)
    assert {r["signal"] for r in rows} == {"SIGINT", "SIGTERM"}

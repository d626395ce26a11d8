"""The cell as separate processes in real time, with the recorder (not a test).

``cell_processes`` (the installed executable, resolved through the ament index) runs the demo
scenario's graph (flrac_afc, harmonic disturbance) with ``timing:=realtime`` at 1 kHz (dt = the
control period, 1 ms) for BENCH_PROCESSES_DURATION s of simulation (default 30), the recorder
included (output_dir in a temporary folder), in a DDS domain of its own (rrr3_bringup.isolation).
The numbers are the simulator's own summary (summary_path), copied by cell_processes into
run.json.

Merges into results/bench/bench.json:
  processes_realtime_missed_commands     steps without a fresh command
  processes_realtime_missed_fraction     the same / steps
  processes_realtime_deadline_misses     steps started later than due + deadline_tolerance
  processes_realtime_lateness_p50_ms     step start lateness, median [ms]
  processes_realtime_lateness_p99_ms     ... 99th percentile [ms]
  processes_realtime_lateness_max_ms     ... maximum [ms]
  processes_realtime_rtf                 simulated / wall time of the stepping
  processes_realtime_watchdog_trips      zero-torque trips of the simulator's watchdog
  processes_realtime_info                steps, exit codes, ok, duration, load (uptime before and
                                         after), cpus, time
Target (quiet 2-core machine): missed < 0.1 %, RTF 1.00 +/- 0.01, p99 lateness < 0.5 ms.
One run (30 s of wall time): the machine's load shows in the numbers; the info says how loaded.
"""

from __future__ import annotations

import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rrr3_bringup.cell_processes import RUN_FILE, find_executable
from rrr3_bringup.isolation import isolate

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

from bench_results import BENCH_JSON, merge_bench_keys  # noqa: E402  (tools/ is not a package)

OUT = BENCH_JSON
DURATION = float(os.environ.get("BENCH_PROCESSES_DURATION", "30.0"))
MODE = "flrac_afc"
#: start-up and stop on top of the run [s wall]
MARGIN_S = 180.0
PREFIX = "processes_realtime_"


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return f"load average {os.getloadavg()}"


def main() -> int:
    """Run and measure (module docstring), merge the keys into results/bench/bench.json."""
    iso = isolate()
    print(f"bench_processes: {iso.describe()}", flush=True)
    before = _uptime()
    with tempfile.TemporaryDirectory(prefix="rrr3_bench_processes_") as tmp:
        out = Path(tmp) / "run"
        cmd = [find_executable("rrr3_bringup", "cell_processes"), "--ros-args",
               "-p", "timing:=realtime", "-p", f"duration:={DURATION}", "-p", f"mode:={MODE}",
               "-p", "scenario:=demo", "-p", f"output_dir:={out}"]
        log = Path(tmp) / "cell_processes.log"
        t0 = time.monotonic()
        with open(log, "w") as fh:
            proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT,
                                    start_new_session=True)
            try:
                rc = proc.wait(timeout=DURATION + MARGIN_S)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGINT)
                rc = proc.wait(timeout=60)
            finally:
                if proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait(timeout=10)
        wall = time.monotonic() - t0
        after = _uptime()
        run_file = out / RUN_FILE
        if not run_file.is_file():
            print(log.read_text()[-4000:])
            print(f"bench_processes: no {run_file} (exit code {rc})")
            return 1
        run = json.loads(run_file.read_text())
        bag_messages = None
        coverage = None
        meta = out / "bag" / "metadata.yaml"
        if meta.is_file():
            import yaml

            info = yaml.safe_load(meta.read_text()).get("rosbag2_bagfile_information", {})
            bag_messages = info.get("message_count")
            # the recorder's live coverage (rrr3_recorder.coverage, GapTracker summaries): per topic
            # the steps held, the highest and how many below it are missing
            raw = (info.get("custom_data") or {}).get("rrr3_recorder.coverage")
            if raw:
                cov = json.loads(raw)
                coverage = {"missing": cov.get("missing"), "gaps": cov.get("gaps"),
                            "topics": {t: {k: c.get(k) for k in ("count", "highest", "missing",
                                                                 "gap_count")}
                                       for t, c in (cov.get("topics") or {}).items()}}
    sim = run.get("simulator") or {}
    if not sim:
        print(f"bench_processes: no simulator summary: {run.get('simulator_summary_missing')}")
        return 1
    steps = int(sim.get("steps", 0))
    results = {
        PREFIX + "missed_commands": sim.get("missed_commands"),
        PREFIX + "missed_fraction": (sim["missed_commands"] / steps) if steps else None,
        PREFIX + "deadline_misses": sim.get("deadline_misses"),
        PREFIX + "lateness_p50_ms": sim.get("lateness_p50_ms"),
        PREFIX + "lateness_p99_ms": sim.get("lateness_p99_ms"),
        PREFIX + "lateness_max_ms": sim.get("lateness_max_ms"),
        PREFIX + "rtf": sim.get("real_time_factor"),
        PREFIX + "watchdog_trips": sim.get("watchdog_trips"),
        PREFIX + "info": {
            "scenario": "demo (flrac_afc, harmonic), cell_processes, realtime, 1 kHz, recorder",
            "duration_s": DURATION, "steps": steps, "done": sim.get("done"),
            "error": sim.get("error"), "ok": run.get("ok"), "exit_code": rc,
            "exit_codes": {n: c["exit_code"] for n, c in run["children"].items()},
            "scheduling": {n: c.get("scheduling") for n, c in run["children"].items()},
            "bag_messages": bag_messages, "bag_coverage": coverage, "wall_s": round(wall, 1),
            "domain": iso.domain_id, "uptime_before": before, "uptime_after": after,
            "cpus": os.cpu_count(), "python": platform.python_version(),
            "time": time.strftime("%Y-%m-%dT%H:%M:%S")},
    }
    for key, value in results.items():
        if key != PREFIX + "info":
            print(f"{key:40s} {value}", flush=True)
    print(f"load: before [{before}], after [{after}]", flush=True)
    merge_bench_keys(results, OUT)
    print(f"merged into {OUT}")
    if not run.get("ok"):
        # a measurement, not a test: the failed run is in the keys (info.ok, info.error), and the
        # other benchmarks of `make bench` still run
        print("bench_processes: the run did not end cleanly (see processes_realtime_info)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

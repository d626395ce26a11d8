"""tools/bench_report.py: docs/benchmarks.md is the page of docs/benchmarks.json, a record keeps the
time of its run, and the page's verdicts follow the numbers (tools/ is on sys.path: conftest)."""

from __future__ import annotations

import datetime as dt
import json
import os

import bench_report


def test_the_committed_page_is_the_committed_records():
    """docs/benchmarks.md is what the tool writes from docs/benchmarks.json."""
    assert bench_report.main(["--check"]) == 0, (
        "docs/benchmarks.md differs from what tools/bench_report.py writes from "
        "docs/benchmarks.json: run python tools/bench_report.py --page-only")


def test_the_committed_record_states_when_its_run_was():
    """The record has the run's start and end, and the page prints them in UTC."""
    record = json.loads(bench_report.RECORD.read_text())
    run = record[bench_report.RUN_KEY]
    assert run["start_utc"] <= run["end_utc"]
    page = bench_report.PAGE.read_text()
    assert "UTC" in page.split("## The run")[1].split("##")[0]


def _local(text: str) -> float:
    return dt.datetime.strptime(text, bench_report.BENCH_TIME_FORMAT).astimezone().timestamp()


def test_a_record_takes_the_runs_times_machine_and_load_from_the_benches(tmp_path):
    """A fresh bench.json becomes a record with the run's span, machine and load; --check sees a
    page that is not the record's."""
    bench = {
        "plant_rtf": 99.0,
        "graph_rtf": 1.7,
        "graph_bench_info": {"time": "2030-01-02T03:04:05", "cpus": 2, "python": "3.12.3",
                             "load_avg_1min": 2.5},
        "recorder_bench_info": {"time": "2030-01-02T03:01:00", "cpus": 2},
        "sweep_bench_meta": {"loadavg_1min_start_end": [0.5, 1.0]},
        "a_new_key": 1,
    }
    path = tmp_path / "bench.json"
    path.write_text(json.dumps(bench))
    mtime = _local("2030-01-02T03:06:00")
    os.utime(path, (mtime, mtime))
    record_path, page_path = tmp_path / "record.json", tmp_path / "page.md"
    assert bench_report.main([str(path), "--record", str(record_path), "--page",
                              str(page_path)]) == 0
    record = json.loads(record_path.read_text())
    run = record[bench_report.RUN_KEY]
    utc = dt.datetime.fromtimestamp(_local("2030-01-02T03:01:00"), dt.UTC)
    assert run["start_utc"] == utc.strftime("%Y-%m-%dT%H:%M:%SZ")
    assert run["end_utc"] == dt.datetime.fromtimestamp(mtime, dt.UTC).strftime(
        "%Y-%m-%dT%H:%M:%SZ")
    assert run["cpus"] == [2] and run["python"] == ["3.12.3"]
    assert run["load_avg_1min"] == [0.5, 2.5]
    assert {k: v for k, v in record.items() if k != bench_report.RUN_KEY} == bench
    page = page_path.read_text()
    assert page == bench_report.render_page(record)
    rows = {line.split(" | ")[0]: line for line in page.splitlines() if line.startswith("| `")}
    assert rows["| `plant_rtf` ..."].endswith(">= 100: not met |")
    assert rows["| `graph_rtf` ..."].endswith(">= 1.5: met |")
    assert "`a_new_key`" in page.split("## Other keys of the record")[1]
    assert bench_report.main(["--check", "--record", str(record_path), "--page",
                              str(page_path)]) == 0
    page_path.write_text(page.replace("not met", "met"))
    assert bench_report.main(["--check", "--record", str(record_path), "--page",
                              str(page_path)]) == 1


def test_the_realtime_targets_follow_the_numbers():
    """Each target of the cell against the floor is judged from its own verdict."""
    c = "cell_vs_floor_"
    rec = {c + "cell_missed_fraction": 0.004, c + "missed_bound": 0.005,
           c + "floor_missed_fraction": 0.0015, c + "cell_rtf": 1.02,
           c + "cell_lateness_p99_ms": 0.4, c + "p99_bound_ms": 0.29, c + "missed_ok": True,
           c + "rtf_ok": False, c + "p99_ok": False, c + "slow_rate_hz": 250.0,
           c + "slow_samples": 7500, c + "slow_missed_commands": 0, c + "slow_ok": True,
           c + "meta": {"seconds": 10.0, "slow_seconds": 30.0}}
    line = next(x for x in bench_report.render_page(rec).splitlines()
                if x.startswith("| `cell_vs_floor_cell_missed_fraction`"))
    assert "0 of 7500 commands missed" in line, line
    assert line.endswith("missed <= 2 x floor + 0.2 pp: met; RTF 1.00 +/- 0.01: not met; "
                         "p99 <= floor p99 + 0.2 ms: not met; 250 Hz: none missed: met |"), line


def test_a_missing_bench_json_is_a_clear_refusal(tmp_path, capsys):
    """No bench.json: exit 1 with the reason, no record written."""
    assert bench_report.main([str(tmp_path / "nothing.json"), "--record",
                              str(tmp_path / "r.json"), "--page", str(tmp_path / "p.md")]) == 1
    assert "no such file" in capsys.readouterr().err
    assert not (tmp_path / "r.json").exists()


def test_the_nodes_work_is_related_to_the_floor_measured_in_the_same_run():
    """With the floor's CPU per step and the nodes' per-step work in one bench.json, the record
    carries each ratio (the controller's costliest mode, the simulator's step with sensors) and
    the page its verdict; without the floor, no ratio."""
    bench = {"round_trip_plain_cpu_us_per_step_ping": 300.0,
             "round_trip_plain_cpu_us_per_step_echo": 240.0,
             "controller_update_cpu_us": {"rac": 20.0, "flrac_aafc": 30.0},
             "plant_step_sensors_cpu_us": 90.0}
    r = bench_report.make_record(bench)[bench_report.FLOOR_RATIO_KEY]
    assert r["floor_cpu_us_per_step"] == 240.0
    assert r["controller_update_us"] == 30.0 and r["controller_update_ratio"] == 0.125
    assert r["simulator_step_sensors_ratio"] == 0.375
    page = bench_report.render_page(bench_report.make_record(bench))
    assert "not met" in page.split(bench_report.FLOOR_RATIO_KEY)[1].splitlines()[0]
    bench["plant_step_sensors_cpu_us"] = 50.0
    page = bench_report.render_page(bench_report.make_record(bench))
    assert ": met" in page.split(bench_report.FLOOR_RATIO_KEY)[1].splitlines()[0]
    del bench["round_trip_plain_cpu_us_per_step_echo"]
    assert bench_report.FLOOR_RATIO_KEY not in bench_report.make_record(bench)

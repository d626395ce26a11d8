"""Runs that nobody watches keep to themselves (rrr3_bringup.isolation).

* the domain choice: the environment's ROS_DOMAIN_ID or an explicit one wins; otherwise a free
  domain of its own, locked for the life of the process: a second process never gets the same
  one while the first lives, and gets it once the first is gone;
* two ``reproduce`` runs at once (no ROS_DOMAIN_ID given: each takes its own) give metrics
  equal to a solo run's, bit for bit (lockstep is deterministic): every metric of the table
  (rrr3_study.metrics.METRIC_KEYS, and the divergence verdict where there is one), not the
  bag's bookkeeping (coverage, notes);
* two namespaced cells (``cell_processes -r __ns:=/cellA`` and ``/cellB``, lockstep) side by
  side on ONE domain (one locked for this test, so no other session's graph is on it): each
  ends by itself with exactly its own steps and nothing refused.
Every process is started in its own process group and only those groups are killed.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from process_support import finish, start_in_group
from ros2run import find_executable

REPRODUCE_S = 600.0   # six short recorded runs with their reports, two at once on 2 shared cores
CELL_S = 180.0
DURATION = "0.1"      # [s of simulation] per reproduce run


def _env_without_domain() -> dict:
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    return {**env, "PYTHONUNBUFFERED": "1"}


def _popen(cmd: list, log: Path, env: dict) -> subprocess.Popen:
    return start_in_group(cmd, env, stdout=open(log, "w"))


# ------------------------------------------------------------------------ the choice itself

def test_the_users_choice_wins(tmp_path):
    from rrr3_bringup.isolation import isolate

    env = {"ROS_DOMAIN_ID": "42"}
    iso = isolate(environ=env, lock_dir=str(tmp_path))
    assert (iso.domain_id, iso.source, env["ROS_DOMAIN_ID"]) == (42, "environment", "42")
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    iso = isolate(7, environ=env, lock_dir=str(tmp_path))
    assert (iso.domain_id, iso.source, env["ROS_DOMAIN_ID"]) == (7, "parameter", "7")
    assert not list(tmp_path.iterdir())  # nothing locked for a given domain


_HOLDER = """
import sys
from rrr3_bringup.isolation import isolate
iso = isolate(environ={}, lock_dir=sys.argv[1], pid=0)
print(iso.domain_id, flush=True)
sys.stdin.read()
"""


def test_a_locked_domain_is_not_handed_out_twice(tmp_path, monkeypatch):
    from rrr3_bringup import isolation
    from rrr3_bringup.isolation import DOMAINS, isolate

    # the domains this pytest process already holds for earlier tests' cells (isolation._HELD,
    # whatever their lock folder) are skipped by isolate; which ones depends on the PIDs, so
    # the test starts from none of them (it failed in one full run of ~5: domain 115, not 101)
    monkeypatch.setattr(isolation, "_HELD", {})
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(tmp_path)], text=True,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    assert holder.stdin is not None and holder.stdout is not None
    try:
        held = int(holder.stdout.readline())
        assert held == DOMAINS[0]  # pid 0: the first candidate
        env: dict = {}
        mine = isolate(environ=env, lock_dir=str(tmp_path), pid=0)
        assert mine.source == "own" and mine.domain_id != held and mine.domain_id in DOMAINS
        assert env["ROS_DOMAIN_ID"] == str(mine.domain_id)
        # the same process asks again (a second run): not the domain it already uses
        again = isolate(environ={}, lock_dir=str(tmp_path), pid=0)
        assert again.domain_id not in (held, mine.domain_id)
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
    # the holder is gone: its domain is free again (the kernel dropped the lock)
    assert isolate(environ={}, lock_dir=str(tmp_path), pid=0).domain_id == held


# -------------------------------------------------------------- two reproduce runs at once

def _reproduce(out: Path, log: Path) -> subprocess.Popen:
    # the figures are left out: this test compares the numbers (domains, metrics), and figures
    # are ~2/3 of a short reproduce run's CPU (tests/test_reproduction.py checks them)
    cmd = [find_executable("rrr3_bringup", "reproduce"), "--ros-args", "-p",
           f"output_dir:={out}", "-p", f"duration:={DURATION}", "-p", "figures:=false"]
    return _popen(cmd, log, _env_without_domain())


def test_two_reproduce_runs_at_once_give_the_solo_results(tmp_path):
    solo = _reproduce(tmp_path / "solo", tmp_path / "solo.log")
    assert finish([solo], REPRODUCE_S) == [0], (tmp_path / "solo.log").read_text()[-3000:]
    pair = [_reproduce(tmp_path / f"run{i}", tmp_path / f"run{i}.log") for i in (1, 2)]
    codes = finish(pair, REPRODUCE_S)
    logs = [(tmp_path / f"run{i}.log").read_text() for i in (1, 2)]
    assert codes == [0, 0], "\n----\n".join(t[-3000:] for t in logs)
    domains = [re.search(r"DDS domain (\d+) \(a domain of its own", t) for t in logs]
    first, second = domains
    assert first and second, logs
    assert first.group(1) != second.group(1)
    from rrr3_study.metrics import METRIC_KEYS

    keys = (*METRIC_KEYS, "diverged", "diverged_reason")

    def table(folder: Path) -> dict:
        data = json.loads((folder / "metrics.json").read_text())
        return {run: {k: m[k] for k in keys if k in m} for run, m in data.items()}

    assert not sorted((tmp_path / "solo").rglob("*.png")), "figures:=false wrote figures"
    reference = table(tmp_path / "solo")
    assert len(reference) == 6 and all(set(METRIC_KEYS) <= set(m) for m in reference.values())
    for i in (1, 2):
        assert table(tmp_path / f"run{i}") == reference


# ------------------------------------------------------- two namespaced cells on one domain

def test_two_namespaced_cells_side_by_side_on_one_domain(tmp_path):
    from rrr3_bringup.isolation import isolate

    env = _env_without_domain()
    shared = isolate(environ=env)   # one domain, locked for this test: both cells on it
    assert shared.source == "own"
    cells = {}
    for ns in ("cellA", "cellB"):
        cmd = [find_executable("rrr3_bringup", "cell_processes"), "--ros-args", "-r",
               f"__ns:=/{ns}", "-p", "timing:=lockstep", "-p", "duration:=0.3",
               "-p", f"output_dir:={tmp_path / ns}"]
        cells[ns] = _popen(cmd, tmp_path / f"{ns}.log", env)
    codes = finish(list(cells.values()), CELL_S)
    logs = {ns: (tmp_path / f"{ns}.log").read_text() for ns in cells}
    assert codes == [0, 0], "\n----\n".join(f"{ns}:\n{t[-3000:]}" for ns, t in logs.items())
    for ns, text in logs.items():
        run = json.loads((tmp_path / ns / "run.json").read_text())
        assert run["ok"] and run["namespace"] == f"/{ns}", run
        assert run["domain_id"] == str(shared.domain_id)
        done = re.findall(r"\[simulator\].*done: (\d+) steps.*rejected commands (\d+)", text)
        assert done == [("300", "0")], f"{ns}: {done}\n{text[-3000:]}"
        sim = run["simulator"]
        assert sim["steps"] == 300 and sim["refused_commands"] == 0, sim
        assert sim["intruders"] == [] and sim["missed_commands"] == 0, sim


@pytest.mark.parametrize("given", [None, "own"])
def test_cell_takes_its_own_domain_unless_one_is_given(given):
    """``cell`` (make demo) picks a domain of its own when ROS_DOMAIN_ID is unset, and keeps the
    environment's when it is set; it says which on stderr, before any context exists."""
    env = _env_without_domain()
    if given is None:
        env["ROS_DOMAIN_ID"] = os.environ["ROS_DOMAIN_ID"]
    cmd = [find_executable("rrr3_bringup", "cell"), "--ros-args", "-p", "smoke_test:=true"]
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          env=env, timeout=CELL_S)
    assert proc.returncode == 0, proc.stdout[-3000:]
    if given is None:
        assert (f"cell: DDS domain {os.environ['ROS_DOMAIN_ID']} (ROS_DOMAIN_ID from the "
                "environment)") in proc.stdout, proc.stdout[-3000:]
    else:
        found = re.search(r"cell: DDS domain (\d+) \(a domain of its own, locked by "
                          r"/tmp/rrr3_dds_domain_(\d+)\.lock\)", proc.stdout)
        assert found and found.group(1) == found.group(2), proc.stdout[-3000:]
        from rrr3_bringup.isolation import DOMAINS

        assert int(found.group(1)) in DOMAINS


@pytest.mark.parametrize("executable, code, line", [
    ("cell", 2, "cell: refused to start: ROS_DOMAIN_ID='abc' is not a number"),
    ("reproduce", 2, "reproduce: refused to start: ROS_DOMAIN_ID='abc' is not a number"),
    ("isolation", 1, "isolation: ROS_DOMAIN_ID='abc' is not a number")])
def test_a_domain_refused_before_start_exits_with_the_executables_code(executable, code, line):
    """The one domain choice of ``cell``, ``reproduce`` and ``python -m rrr3_bringup.isolation``
    (isolation.choose_domain): a ROS_DOMAIN_ID that is not a number is refused with the
    executable's message and exit code, before anything runs."""
    env = {**_env_without_domain(), "ROS_DOMAIN_ID": "abc"}
    if executable == "isolation":
        cmd = [sys.executable, "-m", "rrr3_bringup.isolation", "true"]
    else:
        cmd = [find_executable("rrr3_bringup", executable)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=CELL_S)
    assert (proc.returncode, proc.stderr.strip(), proc.stdout) == (code, line, ""), proc


def test_choose_domain_says_which_domain_and_returns_none(capfd, monkeypatch):
    from rrr3_bringup.isolation import choose_domain

    monkeypatch.setenv("ROS_DOMAIN_ID", "42")
    assert choose_domain("x", 9) is None
    assert capfd.readouterr().err == "x: DDS domain 42 (ROS_DOMAIN_ID from the environment)\n"
    monkeypatch.setenv("ROS_DOMAIN_ID", "4 2")
    assert choose_domain("x", 9, refusal="no: ") == 9
    assert capfd.readouterr().err == "x: no: ROS_DOMAIN_ID='4 2' is not a number\n"

"""A recording at a control rate below the plant rate (docs/recording.md, "Coverage"), one
process: a lockstep run at 250 Hz with dt = 1 ms (a sample every 4 plant steps) recorded by the
recorder gives a bag whose coverage, live (the recorder's, in metadata.yaml) and read back
(bag_io.read_run), is complete: the per-sample topics counted against the samples, the
per-plant-step topics against the steps. The same bag with one sample taken out reports exactly
that sample missing; reindexed after its metadata.yaml is gone it reads back complete again.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

from rrr3_bringup.cell_run import run_cell
from rrr3_recording.bag_io import read_messages, read_run, run_coverage
from rrr3_recording.recording import COVERAGE_KEY
from rrr3_recording.reindex import reindex
from rrr3_study.scenario import resolve

EVERY = 4
RATE_HZ = 250.0     # the plant's 1 kHz / EVERY
STEPS = 60
SAMPLED = ("/actuators/state", "/actuators/command", "/controller/status", "/setpoint")
PLANT = ("/clock", "/platform/state", "/disturbance")


def _custom(bag: Path) -> dict[str, str]:
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return meta.get("custom_data") or {}


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("rate")
    res = run_cell(resolve("demo", duration=STEPS / 1000), output_dir=root, record=True,
                   wall_timeout=120, control_rate_hz=RATE_HZ)
    assert res.controller["samples"] == STEPS // EVERY and res.bag is not None
    return Path(res.bag)


def test_a_complete_sampled_data_recording_reports_no_gap(bag):
    live = json.loads(_custom(bag)[COVERAGE_KEY])
    assert live["period_ns"] == 1_000_000 and live["sample_every"] == EVERY
    assert live["missing"] == 0 and live["gaps"] == 0
    assert set(live["topics"]) == set(SAMPLED) | set(PLANT)
    for topic in SAMPLED:
        s = live["topics"][topic]
        assert s["every"] == EVERY and s["missing"] == 0 and s["off_sample"] == 0, topic
    for topic in PLANT:
        assert live["topics"][topic]["every"] == 1 and live["topics"][topic]["missing"] == 0
    run = read_run(bag)
    cov = run.coverage
    assert cov["complete"] and cov["sample_every"] == EVERY and cov["period_ns"] == 1_000_000
    last = cov["last"]                       # the last sample's step
    assert last == STEPS - EVERY
    for topic in SAMPLED:
        c = cov["topics"][topic]
        assert (c["every"], c["expected"], c["count"], c["missing"]) == (
            EVERY, last // EVERY + 1, last // EVERY + 1, 0), topic
    for topic in PLANT:
        c = cov["topics"][topic]
        assert (c["every"], c["expected"], c["missing"]) == (1, last + 1, 0), topic


def test_one_sample_taken_out_is_reported_as_exactly_that_gap(bag):
    msgs = read_messages(bag, resent={})
    gone = 5 * EVERY
    msgs["/actuators/state"] = [(t, m) for t, m in msgs["/actuators/state"] if m.step != gone]
    cov = run_coverage(msgs)
    assert not cov["complete"] and cov["sample_every"] == EVERY
    state = cov["topics"]["/actuators/state"]
    assert state["gaps"] == [[gone, gone]] and state["missing"] == 1
    others = [t for t in cov["topics"] if t != "/actuators/state"]
    assert all(cov["topics"][t]["missing"] == 0 for t in others)


def test_a_reindexed_sampled_data_bag_reads_back_complete(bag, tmp_path):
    copy = tmp_path / "bag"
    shutil.copytree(bag, copy)
    (copy / "metadata.yaml").unlink()        # what a recorder killed before finalising leaves
    info = reindex(copy)
    assert info["error"] is None and COVERAGE_KEY in info["kept_custom_data"]
    cov = read_run(copy).coverage
    assert cov["complete"] and cov["sample_every"] == EVERY
    assert json.loads(_custom(copy)[COVERAGE_KEY]) == json.loads(_custom(bag)[COVERAGE_KEY])

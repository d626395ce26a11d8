"""Shortened reproduction end to end: six runs through the ROS graph (lockstep cell), each recorded,
read back by rosbags and by the independent mcap + mcap_ros2 reader, reported; the metrics file
has the six keys and the tracking metrics; the figures exist; every bag holds every message
of every step (nothing lost at the start, in the run or at the end)."""

import json
import signal

import numpy as np
import pytest

from rrr3_bringup.reproduce import DISTURBANCES, MODES, _agree, _missing_steps, main, reproduce
from rrr3_common.stamps import msg_stamp_ns
from rrr3_recording.bag_io import read_messages
from rrr3_study.metrics import METRIC_KEYS, REASON_KEY

# one xdist worker runs this module: its tests share the module fixture ``reproduction`` (one
# shortened reproduction, six recorded runs)
pytestmark = pytest.mark.xdist_group("reproduction")

DURATION = 0.56   # s per run: past the 0.5 s settling time of the AFC estimate metric
STEPS = 560
DT_NS = 1_000_000  # control period 1 ms
#: one message per control step k = 0..STEPS-1 (the simulator's sample and the controller's answers)
PER_STEP = ("/actuators/state", "/actuators/command", "/controller/status")
#: also the final state at t = STEPS * dt, published when the simulator reports done
PER_STATE = ("/platform/state", "/disturbance", "/clock")


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction")
    table = reproduce(out, DURATION, log=lambda _s: None)
    return out, table


def test_metrics_file_has_the_six_runs_and_every_metric(reproduction):
    out, table = reproduction
    data = json.loads((out / "metrics.json").read_text())
    assert data == table
    assert sorted(data) == sorted(f"{m}/{d}" for m in MODES for d in DISTURBANCES)
    for key, m in data.items():
        # the metrics with the divergence verdict, plus what the report says of its data (9.4)
        assert set(METRIC_KEYS) | {REASON_KEY} <= set(m), key
        assert m["diverged"] is False and m[REASON_KEY] == "", key
        assert m["data_complete"] is True and m["coverage"]["complete"] is True, (key,
                                                                                  m["data_note"])
        assert m["modes"] == [key.split("/")[0]] and m["segments"] == [], key
        assert len(m["peak_torque_nm"]) == 3 and len(m["rms_torque_nm"]) == 3
        assert all(np.isfinite(m[k]) for k in ("rms_pos_err_m", "max_pos_err_m", "rms_phi_err_rad"))
        assert 0 < m["rms_pos_err_m"] <= m["max_pos_err_m"] < 0.05, key     # tracks the butterfly
        assert (m["dist_est_rms_err_nm"] is not None) == key.startswith("flrac_afc/"), key
        if key.endswith("/harmonic"):   # 20 sin 50t on joint 1: RMS 20/sqrt(2) over whole periods
            assert m["dist_rms_nm"] == pytest.approx(20 / np.sqrt(2), rel=0.02)
        else:
            assert m["dist_rms_nm"] == 0.0


def test_every_bag_is_read_by_the_independent_mcap_reader(reproduction):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from rrr3_recording.bag_io import read_messages

    out, _ = reproduction
    for m in MODES:
        for d in DISTURBANCES:
            bag = out / f"{m}_{d}" / "bag"
            (mcap_file,) = bag.glob("*.mcap")
            with open(mcap_file, "rb") as fh:
                reader = make_reader(fh, decoder_factories=[DecoderFactory()])
                poses = [list(dec.pose)
                         for _, ch, _, dec in reader.iter_decoded_messages(topics=[
                                 "/platform/state"])]
                modes = {dec.mode
                         for _, _, _, dec in reader.iter_decoded_messages(topics=[
                                 "/controller/status"])}
            assert len(poses) == STEPS + 1 and modes == {m}
            ours = [list(msg.pose)
                    for _, msg in read_messages(bag, ["/platform/state"])["/platform/state"]]
            assert ours == poses     # both readers decode identical values


def _stamps(msgs):
    return sorted(msg_stamp_ns(msg.clock if hasattr(msg, "clock") else msg.header.stamp)
                  for _, msg in msgs)


def test_every_bag_holds_every_message_of_every_step(reproduction):
    out, _ = reproduction
    runs = json.loads((out / "runs.json").read_text())["runs"]
    for m in MODES:
        for d in DISTURBANCES:
            key = f"{m}/{d}"
            assert runs[key]["steps"] == STEPS, key
            # a lockstep re-send (an unanswered sample published again after resend_period, its
            # /clock, the second answer: byte for byte the previous message of the topic) is
            # left out and counted; any other message of a step already seen stays and fails
            resent: dict[str, int] = {}
            msgs = read_messages(out / f"{m}_{d}" / "bag", PER_STEP + PER_STATE + ("/setpoint",),
                                 resent)
            for topic in PER_STEP:      # exactly once per step: none lost, none twice
                assert _stamps(msgs[topic]) == [k * DT_NS for k in range(STEPS)], (key, topic)
            for topic in PER_STATE:
                assert _stamps(msgs[topic]) == [k * DT_NS for k in range(STEPS + 1)], (key, topic)
            # the setpoints from t = 0 (the trajectory's transient-local start window, published
            # before the recorder existed) to the lookahead past the end, each once
            sp = _stamps(msgs["/setpoint"])
            assert sp == [k * DT_NS for k in range(len(sp))] and len(sp) > STEPS, key
            for topic in ("/actuators/command", "/controller/status", "/platform/state",
                          "/setpoint"):
                # the report's counts are of the same messages (re-sends left out the same way)
                assert runs[key]["messages"][topic] == len(msgs[topic]), (key, topic)


def test_recorder_backlog_stays_far_below_its_queue_depth(tmp_path):
    """During a recorded run, published minus recorded messages per topic (the recorder's queue
    fill) stays a few messages: the keep-last depth cannot overflow."""
    from rrr3_bringup.cell import run_cell
    from rrr3_recording.recorder import QUEUE_DEPTH
    from rrr3_study.scenario import make_scenario

    backlog = {"/setpoint": 0, "/platform/state": 0}

    def on_step(nodes, _exe):
        rec, sim = nodes["recorder"], nodes["simulator"]
        backlog["/setpoint"] = max(backlog["/setpoint"],
                                   nodes["trajectory"].published - rec.counts["/setpoint"])
        if sim.started:   # the simulator has published the states of steps 0..step_index
            backlog["/platform/state"] = max(backlog["/platform/state"],
                                             sim.plant.step_index + 1
                                                 - rec.counts.get("/platform/state", 0))

    result = run_cell(make_scenario(mode="flrac", disturbance={"model": "none"}, duration=0.1,
                                    name="backlog"),
                      output_dir=tmp_path, record=True, on_step=on_step)
    assert result.steps == 100
    assert 0 <= max(backlog.values()) <= 8 < QUEUE_DEPTH, backlog


def test_consistency_checks_are_exact():
    t = np.arange(5) * 1e-3
    assert _missing_steps(t, t) == []
    assert _missing_steps(np.delete(t, 2), t) == pytest.approx([2e-3])
    assert _missing_steps(np.append(t, 5e-3), t) == pytest.approx([5e-3])
    a = {"rms_pos_err_m": 3.652e-6, "max_pos_err_m": 1e-5, "rms_phi_err_rad": 0.0,
         "peak_torque_nm": [1.0, 2.0, 3.0],
         "rms_torque_nm": [1.0, 1.0, 1.0], "saturated_steps": 0, "dist_rms_nm": 0.0,
         "dist_est_rms_err_nm": None}
    assert _agree(a, dict(a)) is None
    assert _agree(a, {**a, "rms_pos_err_m": 3.652e-6 * (1 + 1e-13)}) is None
    assert _agree(a, {**a, "rms_pos_err_m": 3.698e-6}) == "rms_pos_err_m"        # the flaky case
    # no absolute slack
    assert _agree(a, {**a, "rms_pos_err_m": 3.652e-6 + 1e-13}) == "rms_pos_err_m"
    assert _agree(a, {**a, "dist_rms_nm": 1e-300}) == "dist_rms_nm"
    assert _agree(a, {**a, "saturated_steps": 1}) == "saturated_steps"
    assert _agree(a, {**a, "dist_est_rms_err_nm": 0.0}) == "dist_est_rms_err_nm"


def test_reports_and_figures_exist(reproduction):
    out, table = reproduction
    for m in MODES:
        for d in DISTURBANCES:
            rep = out / f"{m}_{d}" / "report"
            assert json.loads((rep / "metrics.json").read_text()) == table[f"{m}/{d}"]
            for fig in ("path", "torques", "error"):
                assert (rep / f"{fig}.png").stat().st_size > 5000
    for prefix in ("none", "harmonic", "afc"):
        for fig in ("path", "torques", "error"):
            assert (out / f"{prefix}_{fig}.png").stat().st_size > 5000
    assert (out / "harmonic_disturbance.png").is_file() and (out / "afc_disturbance.png").is_file()
    assert (out / "table.md").read_text().count("\n") == 8


def test_the_disturbance_hurts_without_afc(reproduction):
    _, t = reproduction
    for m in ("rac", "flrac"):
        assert t[f"{m}/harmonic"]["rms_pos_err_m"] > 10 * t[f"{m}/none"]["rms_pos_err_m"]


def test_smoke_test_contract_does_a_tiny_reproduction(capfd):
    """smoke_test: one 0.02 s run recorded, checked against the bag and reported, then 'ready'
    (the ROS log, on the process's stderr)."""
    previous = signal.getsignal(signal.SIGINT)   # the smoke test ignores SIGINT: restore it here
    try:
        assert main(["reproduce", "--ros-args", "-p", "smoke_test:=true"]) == 0
    finally:
        signal.signal(signal.SIGINT, previous)
    err = capfd.readouterr().err
    assert "reproduce: flrac_afc/harmonic: rms_pos_err" in err and "(20 steps" in err
    assert err.strip().endswith("ready")


@pytest.mark.parametrize("args, why", [(["-p", "duration:=abc"], "duration"),
                                       (["-p", "duration:=-1.0"], "duration"),
                                       (["-p", "ouput_dir:=/tmp/x"], "ouput_dir")])
def test_a_bad_or_unknown_parameter_is_refused_without_a_run(capfd, args, why):
    assert main(["reproduce", "--ros-args", *args]) == 2
    err = capfd.readouterr().err
    assert "refused to start" in err and why in err and "Traceback" not in err

"""The report on synthetic bags written here with rosbags (as ``ros2 bag record`` would: CDR,
msgdefs, both storages): metrics checked against values computed in the test from the known
signals, stamp pairing, figures, overlay, errors."""

import json
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from rrr3_bringup.report import main, report
from rrr3_recording.bag_io import message_definition, read_run
from rrr3_recording.errors import BagReadError
from rrr3_study.errors import ReportError

N = 900            # samples, dt = 1 ms
DT_NS = 1_000_000
TYPES = {"/setpoint": "rrr3_msgs/msg/CartesianSetpoint",
         "/platform/state": "rrr3_msgs/msg/PlatformState",
         "/controller/status": "rrr3_msgs/msg/ControllerStatus",
         "/disturbance": "rrr3_msgs/msg/Disturbance",
         "/simulator/status": "rrr3_msgs/msg/SimulatorStatus"}


def _store():
    store = get_typestore(Stores.ROS2_JAZZY)
    for typ in TYPES.values():
        store.register(get_types_from_msg(message_definition(typ), typ))
    return store


def _msg(store, typ, **given):
    """A message of ``typ`` with the given fields, every other base field zero / False / '' and
    every sequence empty (fields other engineers add to the status messages need no edit here)."""
    _consts, fields = store.fielddefs[typ]
    values = {}
    for name, (kind, detail) in fields:
        if name in given:
            values[name] = given[name]
        elif kind.name == "BASE":
            base = detail[0]
            values[name] = "" if base == "string" else (False if base == "bool" else
                                                        (0.0 if base.startswith("float") else 0))
        elif kind.name == "SEQUENCE":
            values[name] = [] if detail[0][1][0] == "string" else np.zeros(0)
        elif kind.name == "ARRAY":
            values[name] = np.zeros(detail[1])
        else:
            raise AssertionError(f"{typ}.{name}: give it")
    return store.types[typ](**values)


def _signals(offset=0.0):
    t = np.arange(N) * 1e-3
    des = np.stack([0.5 + 0.1 * np.cos(0.4 * np.pi * t), 0.3 + 0.1 * np.sin(0.8 * np.pi * t),
                    np.full(N, 1.3)], 1)
    err = np.stack([2e-3 * np.sin(7 * t) + offset, -1e-3 * np.cos(3 * t), 5e-3 * np.sin(11 * t)], 1)
    act = des - err
    tau = np.stack([20 * np.sin(50 * t) + 5, -3 * t, np.full(N, 0.5)], 1)
    dist = np.stack([20 * np.sin(50 * t), np.zeros(N), np.zeros(N)], 1)
    est = dist + np.stack([np.cos(9 * t), 0.2 * np.ones(N), np.zeros(N)], 1)
    sat = np.zeros(N, bool)
    sat[[100, 101, 500]] = True
    return dict(t=t, des=des, act=act, tau=tau, dist=dist, est=est, sat=sat)


def _write_bag(path: Path, sig, storage=StoragePlugin.MCAP, mode="flrac_afc", drop_platform=(),
               plant_sat=(),
               drop_all=(), repeat_status=(), resend_status=()):
    """A bag of the cell's topics, stamped t_k = k ms; the plant clips the steps in ``plant_sat``
    (SimulatorStatus published every 100 steps and on every change, as the simulator does).
    mode: a string, or a function of k (run-time switches); drop_all: steps absent from every
    topic; repeat_status: steps whose /controller/status is recorded twice, first with another
    effort (a duplicate); resend_status: steps whose /controller/status is recorded twice, the
    same bytes (a lockstep re-send)."""
    store = _store()
    T = store.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    with Writer(path, version=9, storage_plugin=storage) as w:
        conns = {topic: w.add_connection(topic, typ, msgdef=message_definition(typ),
                                         rihs01=store.hash_rihs01(typ))
                                             for topic, typ in TYPES.items()}

        def put(topic, k, msg):
            w.write(conns[topic], 10**18 + k * DT_NS + 1234, store.serialize_cdr(msg, TYPES[topic]))

        prev_sat = False
        for k in range(N):
            if k in drop_all:
                continue
            hdr = Header(stamp=Time(sec=(k * DT_NS) // 10**9, nanosec=(k * DT_NS) % 10**9),
                         frame_id="")
            z = np.zeros(3)
            put("/setpoint", k,
                T[TYPES["/setpoint"]](header=hdr, pose=sig["des"][k], velocity=z, acceleration=z))
            if k not in drop_platform:
                put("/platform/state", k,
                    T[TYPES["/platform/state"]](header=hdr, pose=sig["act"][k], velocity=z,
                                                                        acceleration=z))
            put("/disturbance", k,
                T[TYPES["/disturbance"]](header=hdr, effort=sig["dist"][k], model="harmonic"))
            copies = [1.0] if k in repeat_status else []
            copies += [0.0, 0.0] if k in resend_status else [0.0]
            for shift in copies:   # the last copy is the step's own status
                put("/controller/status", k, _msg(
                    store, TYPES["/controller/status"], header=hdr, step=k,
                    mode=mode(k) if callable(mode) else mode, pose_error=z, velocity_error=z,
                    disturbance_estimate=sig["est"][k], effort=sig["tau"][k] + shift,
                    saturated=bool(sig["sat"][k]), singularity_margin=1.0))
            sat_now = (k - 1) in plant_sat          # the step that ended at t_k
            if k % 100 == 0 or sat_now != prev_sat:
                put("/simulator/status", k, _msg(store, TYPES["/simulator/status"], header=hdr,
                                                 step=k,
                                                 timing="lockstep", saturated=sat_now,
                                                 singularity_margin=1.0))
            prev_sat = sat_now


def _expected(sig, keep=None, plant_sat=()):
    keep = np.ones(N, bool) if keep is None else keep
    t, des, act, tau = sig["t"][keep], sig["des"][keep], sig["act"][keep], sig["tau"][keep]
    exy = np.sqrt((des[:, 0] - act[:, 0]) ** 2 + (des[:, 1] - act[:, 1]) ** 2)
    sat = sig["sat"].copy()
    sat[list(plant_sat)] = True
    late = t >= 0.5
    d_err = sig["est"][keep][late] - sig["dist"][keep][late]
    return {"rms_pos_err_m": np.sqrt(np.mean(exy**2)), "max_pos_err_m": exy.max(),
            "rms_phi_err_rad": np.sqrt(np.mean((des[:, 2] - act[:, 2]) ** 2)),
            "peak_torque_nm": np.abs(tau).max(axis=0),
            "rms_torque_nm": np.sqrt(np.mean(tau**2, axis=0)),
            "saturated_steps": int(sat[keep].sum()),
            "dist_rms_nm": np.sqrt(np.mean(np.sum(sig["dist"][keep] ** 2, axis=1))),
            "dist_est_rms_err_nm": np.sqrt(np.mean(np.sum(d_err**2, axis=1))) if late.any()
                else None}


def _check(metrics, exp):
    for key, value in exp.items():
        if key == "saturated_steps" or value is None:
            assert metrics[key] == value
        else:
            assert np.allclose(metrics[key], value, rtol=1e-12, atol=0), key


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3],
                         ids=["mcap", "sqlite3"])
def test_single_bag_metrics_and_figures(tmp_path, storage):
    sig = _signals()
    bag = tmp_path / "run"
    _write_bag(bag, sig, storage=storage, plant_sat=(300, 301, 302))
    out = tmp_path / "report"
    metrics = report([bag], out)
    _check(metrics, _expected(sig, plant_sat=(300, 301, 302)))
    assert metrics["saturated_steps"] == 6
    assert json.loads((out / "metrics.json").read_text()) == metrics
    for name in ("path", "torques", "error", "disturbance"):
        img = mpimg.imread(out / f"{name}.png")
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300
        assert img.std() > 0.01    # not blank


def test_samples_are_paired_by_stamp_not_by_order(tmp_path):
    sig = _signals()
    bag = tmp_path / "run"
    dropped = set(range(200, 260))
    _write_bag(bag, sig, drop_platform=dropped)
    run = read_run(bag)
    keep = np.array([k not in dropped for k in range(N)])
    assert len(run.t) == keep.sum()
    assert np.array_equal(run.actual_pose, sig["act"][keep])
    _check(report([bag], tmp_path / "rep"), _expected(sig, keep=keep))


def test_no_afc_gives_no_estimate_error(tmp_path):
    sig = _signals()
    _write_bag(tmp_path / "rac", sig, mode="rac")
    m = report([tmp_path / "rac"], tmp_path / "rep")
    assert (m["dist_est_rms_err_nm"] is None
            and m["dist_rms_nm"] == pytest.approx(_expected(sig)["dist_rms_nm"]))


def test_overlay_of_several_bags(tmp_path):
    bags = []
    for i, off in enumerate((0.0, 1e-3, 3e-3)):
        bags.append(tmp_path / f"run{i}")
        _write_bag(bags[-1], _signals(off))
    table = report(bags, tmp_path / "out", labels=["a", "b", "c"], overlay="modes")
    assert list(table) == ["a", "b", "c"]
    assert table["a"]["rms_pos_err_m"] < table["b"]["rms_pos_err_m"] < table["c"]["rms_pos_err_m"]
    for name in ("path", "torques", "error", "disturbance"):
        assert (tmp_path / "out" / f"modes_{name}.png").is_file()
        assert (tmp_path / "out" / "b" / f"{name}.png").is_file()
    assert json.loads((tmp_path / "out" / "metrics.json").read_text()) == table


def test_errors_are_clear(tmp_path):
    with pytest.raises(BagReadError, match="no metadata.yaml"):
        read_run(tmp_path)
    with pytest.raises(ReportError, match="at least one bag"):
        report([], tmp_path)
    sig = _signals()
    _write_bag(tmp_path / "x", sig)
    with pytest.raises(ReportError, match="one distinct label per bag"):
        report([tmp_path / "x", tmp_path / "x"], tmp_path / "o", labels=["same", "same"])
    assert main(["report", str(tmp_path / "missing")]) == 1


def test_command_line(tmp_path, capsys):
    _write_bag(tmp_path / "bag", _signals())
    assert main(["report", str(tmp_path / "bag"), "-o", str(tmp_path / "cli")]) == 0
    assert json.loads(capsys.readouterr().out)["saturated_steps"] == 3


def test_complete_bag_has_a_full_coverage_section(tmp_path):
    _write_bag(tmp_path / "bag", _signals())
    m = report([tmp_path / "bag"], tmp_path / "rep")
    cov = m["coverage"]
    assert m["data_complete"] is True and m["data_note"] == "" and cov["complete"] is True
    assert cov["first"] == 0 and cov["last"] == N - 1 and cov["period_ns"] == DT_NS
    assert (set(cov["topics"]) == {"/setpoint", "/platform/state", "/controller/status",
                                   "/disturbance"})
    for c in cov["topics"].values():
        assert (c["fraction"] == 1.0 and c["gaps"] == [] and not c["missing_start"]
                and c["duplicates"] == 0)


def test_a_lockstep_resend_is_left_out_and_counted_not_held_against_completeness(tmp_path):
    sig = _signals()
    _write_bag(tmp_path / "bag", sig, resend_status=(0, 7))
    warnings: list[str] = []
    m = report([tmp_path / "bag"], tmp_path / "rep", warn=warnings.append)
    cov = m["coverage"]
    assert m["data_complete"] is True and cov["complete"] is True and warnings == [], warnings
    assert cov["resent"] == {"/controller/status": 2}
    assert cov["topics"]["/controller/status"]["duplicates"] == 0
    _check(m, _expected(sig))


def test_incomplete_bag_is_labelled_and_warned_about(tmp_path):
    sig = _signals()
    dropped = set(range(0, 5)) | set(range(200, 260))
    _write_bag(tmp_path / "bag", sig, drop_all=dropped, repeat_status=(400,))
    warnings: list[str] = []
    m = report([tmp_path / "bag"], tmp_path / "rep", warn=warnings.append)
    cov = m["coverage"]
    assert m["data_complete"] is False and cov["complete"] is False
    for topic in ("/setpoint", "/platform/state", "/disturbance", "/controller/status"):
        c = cov["topics"][topic]
        assert c["gaps"] == [[0, 4], [200, 259]] and c["missing_start"] is True, (topic, c)
        assert c["missing"] == 65 and c["fraction"] == pytest.approx((N - 65) / N)
    assert cov["topics"]["/controller/status"]["duplicates"] == 1
    assert cov["topics"]["/setpoint"]["duplicates"] == 0
    assert "incomplete data" in m["data_note"] and "start missing" in m["data_note"]
    assert len(warnings) == 1 and "metrics over incomplete data" in warnings[0], warnings
    # the metrics are still those of the steps present
    keep = np.array([k not in dropped for k in range(N)])
    _check(m, _expected(sig, keep=keep))


def test_mode_switches_give_segments_labels_and_marks(tmp_path):
    sig = _signals()

    def mode(k):
        return "rac" if k < 300 else ("flrac" if k < 600 else "flrac_afc")

    _write_bag(tmp_path / "bag", sig, mode=mode)
    run = read_run(tmp_path / "bag")
    assert run.modes == ["rac", "flrac", "flrac_afc"] and run.label == "rac -> flrac -> flrac_afc"
    assert run.segments == [("rac", 0, 300), ("flrac", 300, 600), ("flrac_afc", 600, N)]
    m = report([tmp_path / "bag"], tmp_path / "rep")
    assert m["modes"] == ["rac", "flrac", "flrac_afc"]
    seg = m["segments"]
    assert ([(s["mode"], s["steps"]) for s in seg] == [("rac", 300), ("flrac", 300),
                                                       ("flrac_afc", 300)])
    assert [v for s in seg for v in (s["t_start"], s["t_end"])] == pytest.approx(
        [0.0, 0.299, 0.3, 0.599, 0.6, N * 1e-3 - 1e-3], abs=1e-12)
    for s, (i0, i1) in zip(seg, ((0, 300), (300, 600), (600, N)), strict=True):
        keep = np.zeros(N, bool)
        keep[i0:i1] = True
        exp = _expected(sig, keep=keep)
        for key in ("rms_pos_err_m", "max_pos_err_m", "peak_torque_nm", "rms_torque_nm"):
            assert np.allclose(s[key], exp[key], rtol=1e-12, atol=0), key
        assert (s["dist_est_rms_err_nm"] is None) == (s["mode"] != "flrac_afc")
    assert (tmp_path / "rep" / "torques.png").is_file()


def test_figures_mark_switches_and_keep_legends_off_the_data(tmp_path):
    from rrr3_study import plots

    sig = _signals()
    _write_bag(tmp_path / "bag", sig, mode=lambda k: "rac" if k < 450 else "flrac_afc")
    run = read_run(tmp_path / "bag")
    import matplotlib.pyplot as plt

    captured = {}

    def keep_open(fig, path):          # plots._save without closing the figure
        fig.savefig(path, dpi=plots.DPI)
        captured[Path(path).stem] = fig
        return Path(path)

    real_save, plots._save = plots._save, keep_open
    try:
        plots.torque_figure({"r": run}, tmp_path / "torques.png")
        plots.error_figure({"r": run}, tmp_path / "error.png")
        plots.disturbance_figure({"r": run}, tmp_path / "disturbance.png")
        plots.path_figure({"r": run}, tmp_path / "path.png")
    finally:
        plots._save = real_save
    assert set(captured) == {"torques", "error", "disturbance", "path"}
    for name, fig in captured.items():
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        for ax in fig.axes:
            leg = ax.get_legend()
            if leg is None:
                continue
            box = leg.get_window_extent(renderer)
            for other in fig.axes:
                if other.get_label() == "<colorbar>":
                    continue
                assert not box.overlaps(other.get_window_extent(renderer).shrunk(0.999, 0.999)), \
                    f"{name}: a legend overlaps the data area"
        if name != "path":
            # a vertical line at the switch, t = 0.45 s, on every time axis
            for ax in fig.axes:
                xs = [line.get_xdata() for line in ax.get_lines()]
                assert any(len(x) == 2 and x[0] == x[1] == pytest.approx(0.45) for x in xs), name
        plt.close(fig)


def test_path_error_is_magnified_to_be_visible():
    from rrr3_study.plots import error_magnification
    from rrr3_study.run_data import RunData

    t = np.arange(100) * 1e-3
    des = np.stack([0.1 * np.cos(t * 60), 0.1 * np.sin(t * 60), np.zeros(100)], 1)   # 200 mm circle
    act = des.copy()
    act[:, 0] += 1e-3                                                                 # 1 mm error
    run = RunData(t, des, act, np.zeros((100, 3)), np.zeros(100, bool))
    mag = error_magnification({"r": run})
    assert mag == 20.0          # 0.15 * 200 mm / 1 mm = 30 -> the 1-2-5 number below: 20
    assert (error_magnification({"r": RunData(t, des, des, np.zeros((100, 3)),
                                              np.zeros(100, bool))}) == 1.0)


def test_report_reindexes_a_bag_without_metadata(tmp_path):
    bag = tmp_path / "bag"
    _write_bag(bag, _signals())
    (bag / "metadata.yaml").unlink()
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) - 100])      # cut in the summary, as a kill -9 at close would
    warnings: list[str] = []
    m = report([bag], tmp_path / "rep", warn=warnings.append)
    assert (bag / "metadata.yaml").is_file()
    assert any("no metadata.yaml" in w and "reindexing" in w for w in warnings), warnings
    assert any("reindexed" in w and "cut" in w for w in warnings), warnings
    assert m["data_complete"] and m["coverage"]["last"] == N - 1
    _check(m, _expected(_signals()))


def test_time_plots_break_at_missing_samples():
    from rrr3_study.plots import _broken

    t = np.array([0.0, 0.001, 0.002, 0.010, 0.011])
    tb, yb = _broken(t, t * 2)
    assert np.isnan(tb[3]) and np.isnan(yb[3]) and len(tb) == 6
    assert np.array_equal(_broken(t[:3], t[:3])[0], t[:3])      # nothing missing: unchanged

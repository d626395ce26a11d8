"""Tests of the ROS-free closed loop (plant + trajectory + controller, lockstep at 1 kHz)."""

import numpy as np
import pytest

from rrr3_control.controllers import CONTROLLERS, load_controller_config
from rrr3_control.fuzzy import LINEAR_PEAKS, derive_error_ranges
from rrr3_sim.disturbance import named_disturbance
from rrr3_study.closed_loop import (
    HARMONIC,
    PAPER_DISTURBANCES,
    Trace,
    compute_metrics,
    run_closed_loop,
)
from rrr3_study.errors import ScenarioError
from rrr3_study.scenario import load_scenario, make_scenario

SHORT = 1.0  # [s] per run: keeps the suite fast; the 5 s table is in docs/control.md

# one xdist worker runs this module: its tests share the module fixture ``runs`` (12 runs)
pytestmark = pytest.mark.xdist_group("closed_loop")


@pytest.fixture(scope="module")
def runs():
    """Every mode with and without the paper's harmonic disturbance, SHORT seconds each."""
    out = {}
    for mode in sorted(CONTROLLERS):
        for name in PAPER_DISTURBANCES:  # named in rrr3_sim config/disturbances.yaml
            out[(mode, name)] = run_closed_loop(make_scenario(mode=mode, disturbance=name,
                                                              duration=SHORT))
    return out


@pytest.mark.parametrize("mode", sorted(CONTROLLERS))
def test_every_mode_tracks_the_butterfly(runs, mode):
    trace, m = runs[(mode, "none")]
    assert trace.t.shape == (1000,) and np.all(np.isfinite(trace.torque))
    # measured (5 s): 2.8e-6 .. 1.1e-4 m RMS; the path itself spans 0.2 m
    assert m["rms_pos_err_m"] < 3e-4 and m["max_pos_err_m"] < 5e-4
    assert m["rms_phi_err_rad"] < 1e-3
    assert m["saturated_steps"] == 0
    # the estimate is direct kinematics of the joint sensors: equal to the ground truth here
    np.testing.assert_allclose(trace.estimated_pose, trace.actual_pose, atol=1e-9)


@pytest.mark.parametrize("mode", sorted(CONTROLLERS))
def test_harmonic_disturbance_is_felt_and_bounded(runs, mode):
    _, m0 = runs[(mode, "none")]
    _, m1 = runs[(mode, "harmonic")]
    assert m1["dist_rms_nm"] == pytest.approx(20.0 / np.sqrt(2), rel=0.02)
    assert m1["rms_pos_err_m"] > 3 * m0["rms_pos_err_m"]
    assert m1["max_pos_err_m"] < 5e-3


def test_afc_reduces_the_disturbed_error(runs):
    for outer in ("rac", "flrac"):
        plain = runs[(outer, "harmonic")][1]["rms_pos_err_m"]
        afc = runs[(outer + "_afc", "harmonic")][1]["rms_pos_err_m"]
        assert afc < 0.9 * plain, (outer, afc, plain)


def test_claim_1_flrac_tracks_better_than_rac_without_disturbance_at_the_same_torques(runs):
    """README claim 1 on the 1 s runs. Measured: FLRAC/RAC RMS 0.59 (1 s) and 0.58 (5 s); peak and
    RMS torques equal to 6e-5 relative (the path's inverse dynamics dominate both)."""
    rac, fl = runs[("rac", "none")][1], runs[("flrac", "none")][1]
    assert fl["rms_pos_err_m"] < 0.8 * rac["rms_pos_err_m"], (fl["rms_pos_err_m"],
                                                              rac["rms_pos_err_m"])
    assert fl["max_pos_err_m"] < rac["max_pos_err_m"]
    np.testing.assert_allclose(fl["peak_torque_nm"], rac["peak_torque_nm"], rtol=1e-3)
    np.testing.assert_allclose(fl["rms_torque_nm"], rac["rms_torque_nm"], rtol=1e-3)


def test_claim_2_the_harmonic_disturbance_distorts_rac_and_flrac_flrac_somewhat_less(runs):
    """README claim 2 on the 1 s runs. Measured: the RMS error grows 456x (RAC) and 574x (FLRAC)
    at 1 s (250x, 360x at 5 s); FLRAC/RAC disturbed RMS 0.75 (1 s), 0.84 (5 s)."""
    for mode in ("rac", "flrac"):
        clean, hit = runs[(mode, "none")][1], runs[(mode, "harmonic")][1]
        assert hit["rms_pos_err_m"] > 100 * clean["rms_pos_err_m"], mode
        assert hit["max_pos_err_m"] > 1e-3, mode  # millimetres on a 0.2 m path: visibly distorted
    rac, fl = runs[("rac", "harmonic")][1], runs[("flrac", "harmonic")][1]
    assert fl["rms_pos_err_m"] < 0.9 * rac["rms_pos_err_m"], (fl["rms_pos_err_m"],
                                                              rac["rms_pos_err_m"])
    assert fl["max_pos_err_m"] < rac["max_pos_err_m"]


def test_harmonic_is_the_yaml_disturbance():
    assert (dict(HARMONIC) == named_disturbance("harmonic")
            == make_scenario(disturbance="harmonic").disturbance)
    with pytest.raises(TypeError):
        HARMONIC["amplitude"] = 0.0  # type: ignore[index]  # a read-only view of the one source


def test_runs_repeat_exactly():
    a, ma = run_closed_loop(make_scenario(mode="flrac_afc", disturbance="harmonic", duration=0.2))
    b, mb = run_closed_loop(make_scenario(mode="flrac_afc", disturbance="harmonic", duration=0.2))
    np.testing.assert_array_equal(a.torque, b.torque)
    np.testing.assert_array_equal(a.actual_pose, b.actual_pose)
    assert ma == mb


def test_level1_flrac_reproduces_rac_on_the_run_that_defined_its_ranges():
    cfg = load_controller_config()
    sc = make_scenario(mode="rac", disturbance="harmonic", duration=0.5)
    rac_trace, _ = run_closed_loop(sc, cfg)
    e_max = derive_error_ranges(rac_trace.pose_error, rac_trace.velocity_error, cfg.kp, cfg.kd)
    lin = cfg.replace(fuzzy_e_max=tuple(e_max), fuzzy_peaks_e=LINEAR_PEAKS,
                      fuzzy_peaks_de=LINEAR_PEAKS)
    fl_trace, _ = run_closed_loop(make_scenario(mode="flrac", disturbance="harmonic", duration=0.5),
                                  lin)
    np.testing.assert_allclose(fl_trace.torque, rac_trace.torque, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fl_trace.actual_pose, rac_trace.actual_pose, rtol=0, atol=1e-12)


# classic: 1.8e-5 measured at 3 s
@pytest.mark.parametrize("combination, tol", [("classic", 1e-4), ("model_based", 1e-9)])
def test_afc_estimate_converges_to_a_constant_disturbance(combination, tol):
    """Hold the home pose (amplitude 0: a constant setpoint) against a step disturbance from t = 0.1
    s."""
    d0 = np.array([3.0, -2.0, 1.0])
    sc = make_scenario(
        mode="rac_afc", duration=3.0, initial_state="rest",
        disturbance={"model": "step", "time": 0.1, "value": d0.tolist()},
        trajectory_overrides={"amplitude": 0.0},
        controller_overrides={"afc_combination": combination},
    )
    trace, m = run_closed_loop(sc)
    np.testing.assert_allclose(trace.disturbance[-1], d0)
    err = np.abs(trace.disturbance_estimate[-1] - d0)
    assert np.all(err < tol), err
    # before the step: nothing to estimate
    assert np.abs(trace.disturbance_estimate[50]).max() < 1e-6


def test_metrics_on_a_known_trace():
    n = 1000
    t = np.arange(n) * 1e-3
    z = np.zeros((n, 3))
    des = z.copy()
    act = z.copy()
    act[:, 0] = 3e-3
    act[:, 1] = 4e-3  # position error norm 5 mm everywhere
    act[:, 2] = -2e-3
    tau = np.tile([1.0, -2.0, 0.5], (n, 1))
    tau[10, 1] = -7.0
    dist = np.zeros((n, 3))
    dist[:, 0] = 2.0
    est = dist.copy()
    est[:, 0] += 0.5
    sat = np.zeros(n, bool)
    sat[:4] = True
    tr = Trace(t, des, act, act, z, z, des - act, z, tau, tau, dist, est, sat, np.zeros(n, bool),
               np.ones(n))
    m = compute_metrics(tr, afc=True)
    assert m["rms_pos_err_m"] == pytest.approx(5e-3) and m["max_pos_err_m"] == pytest.approx(5e-3)
    assert m["rms_phi_err_rad"] == pytest.approx(2e-3)
    assert m["peak_torque_nm"] == pytest.approx([1.0, 7.0, 0.5])
    assert m["rms_torque_nm"][1] == pytest.approx(np.sqrt((999 * 4 + 49) / 1000))
    assert m["saturated_steps"] == 4
    assert m["dist_rms_nm"] == pytest.approx(2.0) and m["dist_est_rms_err_nm"] == pytest.approx(0.5)
    assert compute_metrics(tr, afc=False)["dist_est_rms_err_nm"] is None


def test_scenario_from_yaml(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("mode: rac\nduration: 0.05\ndisturbance: {model: harmonic, joint: 1, amplitude: "
                 "20.0, omega: 50.0}\n")
    sc = load_scenario(p)
    assert sc.mode == "rac" and sc.duration == 0.05 and sc.disturbance["model"] == "harmonic"
    trace, _ = run_closed_loop(sc)
    assert trace.t.shape == (50,)
    p.write_text("mode: rac\nduraton: 1.0\n")
    with pytest.raises(ScenarioError, match="unknown"):
        load_scenario(p)
    with pytest.raises(ScenarioError):
        make_scenario(initial_state="flying")


def test_the_fast_engine_is_the_default_and_the_metrics_name_the_engine():
    """run_closed_loop runs the compiled loop unless asked for the reference; trace and metrics
    say which ran, and the two give the same numbers."""
    sc = make_scenario(mode="flrac_afc", disturbance="harmonic", duration=0.2)
    fast, ref = run_closed_loop(sc), run_closed_loop(sc, engine="reference")
    assert fast[0].engine == fast[1]["engine"] == "fast" and fast[1]["engine_fallback"] == ""
    assert ref[0].engine == ref[1]["engine"] == "reference" and ref[1]["engine_fallback"] == ""
    np.testing.assert_allclose(fast[0].actual_pose, ref[0].actual_pose, rtol=0, atol=1e-12)
    assert fast[1]["rms_pos_err_m"] == pytest.approx(ref[1]["rms_pos_err_m"], rel=1e-9)


def test_the_cli_table_states_the_engine(capsys):
    """``closed_loop table`` prints an engine column: fast by default, reference when asked."""
    from rrr3_study.closed_loop import main

    assert main(["table", "--duration", "0.05"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    rows = [r for r in lines if r.startswith("| ") and "/" in r.split("|")[1]]
    assert lines[0].startswith("| run |") and lines[0].endswith("| engine |")
    assert len(rows) == 8 and all(r.endswith("| fast |") for r in rows)  # 4 modes x 2
    assert main(["table", "--duration", "0.05", "--engine", "reference"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [r for r in lines if r.startswith("| ") and "/" in r.split("|")[1]]
    assert len(rows) == 8 and all(r.endswith("| reference |") for r in rows)


def test_the_cli_run_says_when_the_reference_stood_in(tmp_path, capsys):
    """A run the fast engine does not cover (the rls IN estimator) is run by the reference,
    and the printed metrics say so and why."""
    import json

    from rrr3_study.closed_loop import main

    p = tmp_path / "rls.yaml"
    p.write_text("mode: flrac_aafc\nduration: 0.05\ncontroller_overrides: {aafc_estimator: rls}\n")
    assert main(["run", str(p)]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["engine"] == "reference" and "aafc_estimator 'rls'" in m["engine_fallback"]
    assert main(["run", str(p), "--engine", "reference"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["engine"] == "reference" and m["engine_fallback"] == ""

"""The compiled closed loop (rrr3_study.fast_loop, ``run_closed_loop(engine="fast")``) equals
the reference loop (the controller, plant, sensor and monitor classes step by step) to 1e-12 in
every mode, with and without the harmonic disturbance, with exact and with modelled sensors, with
min_max inference; a stray burst, a divergence stop, the contraction tuner's back-off, the diagonal
tuner and the runs
the driver does not cover give the reference's result or exception (and the metrics say the
reference ran, and why); the sweep's fast rows equal its reference rows.

Both engines also equal the traces stored in data/closed_loop_pinned.npz to 1e-12: the six
modes (modelled sensors) and three other configurations (min_max inference, the rls estimator,
the model_based AFC), recorded before the controller's sequence became one compiled step
(rrr3_control.controllers.control_step) that both engines run. Regenerate them only for an
intended change of the results: ``python tests/test_fast_loop.py --write``.

One module compiles the driver (numba, cached on disk): the first test pays the compile."""

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from rrr3_control.controllers import CONTROLLERS
from rrr3_sim.errors import PlantStateError
from rrr3_study.closed_loop import Trace, run_closed_loop
from rrr3_study.errors import ScenarioError
from rrr3_study.scenario import make_scenario
from rrr3_study.stray_burst import PAPER_BURST

TOL = 1e-12
MODES = sorted(CONTROLLERS)
#: the contraction tuner without its start options (first stairs, pooled measurement, first
#: growth: on by default)
PLAIN = {"aafc_start_stair_samples": 6, "aafc_pool_forgetting": 0.0, "aafc_start_step_factor": 0.0}
PINNED = Path(__file__).resolve().parent / "data" / "closed_loop_pinned.npz"
#: sensor models: finite-difference acceleration; all of them at once (encoder,
#: velocity by difference, accelerometer with noise and bias, noisy torque)
SENSORS = {
    "exact": {},
    "finite_difference": {"acceleration": "finite_difference"},
    "all": {
        "encoder_counts_per_rev": 2**16,
        "velocity": "difference",
        "acceleration": "accelerometer",
        "accelerometer_noise_density": 0.02,
        "accelerometer_bias": [0.01, 0.0, -0.01],
        "torque": "noisy",
        "torque_noise_std": 0.05,
        "seed": 3,
    },
}


#: the metrics that name the engine that ran, not a result
ENGINE_KEYS = ("engine", "engine_fallback")


def _assert_equal_runs(ref, fast, tol=TOL):
    (tr_a, m_a), (tr_b, m_b) = ref, fast
    assert len(tr_a.t) == len(tr_b.t)
    for f in dataclasses.fields(Trace):
        a, b = getattr(tr_a, f.name), getattr(tr_b, f.name)
        if isinstance(a, np.ndarray):
            assert a.shape == b.shape, f.name
            if a.dtype == bool:
                np.testing.assert_array_equal(a, b, err_msg=f.name)
            else:
                np.testing.assert_allclose(b, a, rtol=0, atol=tol, err_msg=f.name)
        elif f.name != "engine":
            assert a == b, f.name
    assert tr_a.engine == m_a["engine"] == "reference" and m_a["engine_fallback"] == ""
    assert tr_b.engine == m_b["engine"]
    assert m_a.keys() == m_b.keys()
    for key, va in m_a.items():
        if key in ENGINE_KEYS:
            continue
        vb = m_b[key]
        if isinstance(va, (float, list)) and va is not None:
            np.testing.assert_allclose(vb, va, rtol=0, atol=tol, err_msg=key)
        else:
            assert va == vb, key


@pytest.mark.parametrize("sensors", sorted(SENSORS))
@pytest.mark.parametrize("disturbance", ["none", "harmonic"])
@pytest.mark.parametrize("mode", MODES)
def test_fast_loop_equals_the_reference(mode, disturbance, sensors):
    """0.6 s (600 steps: the aafc tuner's first stairs, the harmonic's 5 periods)."""
    sc = make_scenario(
        mode=mode, disturbance=disturbance, duration=0.6, sensor_overrides=SENSORS[sensors]
    )
    ref = run_closed_loop(sc, engine="reference")
    fast = run_closed_loop(sc, engine="fast")
    _assert_equal_runs(ref, fast)
    assert fast[0].engine == fast[1]["engine"] == "fast"  # the compiled loop ran (no fallback)
    assert fast[1]["engine_fallback"] == ""
    assert np.any(ref[0].torque != 0.0)


def test_fast_loop_equals_the_reference_over_the_whole_path():
    """The paper's run (FLRAC-AFC, harmonic disturbance, the path's 5 s)."""
    sc = make_scenario(mode="flrac_afc", disturbance="harmonic")
    ref, fast = run_closed_loop(sc, engine="reference"), run_closed_loop(sc, engine="fast")
    _assert_equal_runs(ref, fast)
    assert len(fast[0].t) == 5000 and fast[0].engine == "fast"


#: a sampled-data run: the controller every 4th plant step (plant 1 kHz, rrr3_sim.control_rate)
EVERY, RATE_HZ = 4, 250.0


@pytest.mark.parametrize("sensors", ["exact", "all"])
@pytest.mark.parametrize("mode", MODES)
def test_fast_loop_equals_the_reference_at_a_quarter_of_the_plant_rate(mode, sensors):
    """At control_rate_hz = plant rate / 4 both engines ask the controller (built at the 4 ms
    control period) every 4th plant step and hold its output between; 0.6 s, harmonic."""
    sc = make_scenario(mode=mode, disturbance="harmonic", duration=0.6,
                       sensor_overrides=SENSORS[sensors])
    ref = run_closed_loop(sc, engine="reference", control_rate_hz=RATE_HZ)
    fast = run_closed_loop(sc, engine="fast", control_rate_hz=RATE_HZ)
    _assert_equal_runs(ref, fast)
    assert fast[1]["engine"] == "fast" and fast[1]["engine_fallback"] == ""
    assert len(fast[0].t) == 600
    # held: the command changes only at the samples; and not the plant-rate run
    tau = fast[0].torque
    np.testing.assert_array_equal(tau, np.repeat(tau[::EVERY], EVERY, axis=0))
    assert np.any(tau[::EVERY][1:] != tau[::EVERY][:-1])
    plant_rate, _ = run_closed_loop(sc, engine="fast")
    assert np.max(np.abs(plant_rate.torque - tau)) > 1e-6


def test_stray_burst_and_divergence_stop_are_the_references():
    """The burst without the anti-windup band: both stop at the same step with the same verdict;
    the IN = 0.8 run stops on saturation at the same step."""
    sc = make_scenario(
        mode="flrac_afc", disturbance="harmonic", duration=1.4,
        controller_overrides={"afc_torque_band": 1e6},
    )
    ref = run_closed_loop(sc, stray=PAPER_BURST, engine="reference")
    fast = run_closed_loop(sc, stray=PAPER_BURST, engine="fast")
    _assert_equal_runs(ref, fast)
    assert fast[0].engine == "fast"
    assert fast[1]["diverged"] and "position error" in fast[1]["diverged_reason"]
    sc = make_scenario(
        mode="flrac_afc", disturbance="harmonic", controller_overrides={"afc_inertia": [0.8] * 3}
    )
    ref, fast = run_closed_loop(sc, engine="reference"), run_closed_loop(sc, engine="fast")
    _assert_equal_runs(ref, fast)
    assert fast[0].engine == "fast"
    assert fast[1]["diverged"] and "saturated" in fast[1]["diverged_reason"]
    assert len(fast[0].t) < 5000


def test_contraction_back_off_is_the_references():
    """The tuner's back-off (aafc_backoff < 1) is in contraction_kernel, so the compiled loop
    covers it: equal to the reference, and it acts on the tuner without its start options (the
    IN differs from the run without it)."""
    over = {**PLAIN, "aafc_backoff": 0.7, "aafc_backoff_release": 1.02}
    sc = make_scenario(mode="flrac_aafc", disturbance="harmonic", duration=0.6,
                       controller_overrides=over)
    ref, fast = run_closed_loop(sc, engine="reference"), run_closed_loop(sc, engine="fast")
    _assert_equal_runs(ref, fast)
    assert fast[0].engine == "fast"
    off = run_closed_loop(make_scenario(mode="flrac_aafc", disturbance="harmonic", duration=0.6,
                                        controller_overrides=PLAIN), engine="fast")
    assert off[0].inertia_estimate is not None and fast[0].inertia_estimate is not None
    assert np.abs(off[0].inertia_estimate - fast[0].inertia_estimate).max() > 0.05


@pytest.mark.parametrize("acc", ["exact", "finite_difference"])
def test_diagonal_tuner_is_the_references(acc):
    """The diagonal tuner (aafc_estimator: diagonal) is estimator_kernel's: the compiled loop runs
    it (no fallback), equal to the reference, with a per-joint IN that is not c I."""
    sc = make_scenario(mode="flrac_aafc", disturbance="harmonic", duration=0.6,
                       controller_overrides={"aafc_estimator": "diagonal",
                                             "afc_inertia": [0.1, 0.2, 0.3]},
                       sensor_overrides=SENSORS[acc])
    ref, fast = run_closed_loop(sc, engine="reference"), run_closed_loop(sc, engine="fast")
    _assert_equal_runs(ref, fast)
    assert fast[0].engine == "fast" and fast[1]["engine_fallback"] == ""
    est = fast[0].inertia_estimate
    assert est is not None and np.ptp(est[-1]) > 1e-3


@pytest.mark.parametrize("over", [
    {"aafc_estimator": "climb", "afc_inertia": 0.05, "aafc_schedule_inertia": 0.65},
    {"aafc_estimator": "schedule", "afc_inertia": [0.1, 0.2, 0.3], "aafc_schedule_steps": 12,
     "aafc_schedule_inertia": 0.6},
])
def test_climb_and_schedule_references_are_the_references(over):
    """The hindsight references (aafc_estimator climb, schedule) are estimator_kernel's: the
    compiled loop runs them (no fallback), equal to the reference, with the IN they prescribe
    (the climb: 0.05 for 6 samples, then 0.1, 0.2, 0.4 for 4 each, then 0.65; the schedule: the
    start per joint for 12 samples, then 0.6)."""
    sc = make_scenario(mode="flrac_aafc", disturbance="harmonic", duration=0.3,
                       controller_overrides=over)
    ref, fast = run_closed_loop(sc, engine="reference"), run_closed_loop(sc, engine="fast")
    _assert_equal_runs(ref, fast)
    assert fast[0].engine == "fast" and fast[1]["engine_fallback"] == ""
    est = fast[0].inertia_estimate
    assert est is not None
    if over["aafc_estimator"] == "climb":
        want = np.r_[[0.05] * 6, [0.1] * 4, [0.2] * 4, [0.4] * 4, [0.65] * (len(est) - 18)]
        np.testing.assert_allclose(est, np.repeat(want[:, None], 3, axis=1), rtol=1e-15)
    else:
        np.testing.assert_array_equal(est[:12], np.tile([0.1, 0.2, 0.3], (12, 1)))
        np.testing.assert_array_equal(est[12:], np.full((len(est) - 12, 3), 0.6))


def test_runs_the_driver_does_not_cover_are_the_references():
    """A plant stopped at a singularity raises the reference's PlantStateError (same message);
    the rls estimator runs the reference loop; min_max inference is control_step's (compiled):
    the fast loop runs it, equal to the reference."""
    sc = make_scenario(
        mode="flrac_afc", disturbance="harmonic", duration=1.4,
        controller_overrides={"afc_torque_band": 1e6},
    )
    with pytest.raises(PlantStateError) as ref_exc:
        run_closed_loop(sc, stray=PAPER_BURST, stop_on_divergence=False, engine="reference")
    with pytest.raises(PlantStateError) as fast_exc:
        run_closed_loop(sc, stray=PAPER_BURST, stop_on_divergence=False, engine="fast")
    assert str(fast_exc.value) == str(ref_exc.value)
    sc = make_scenario(mode="flrac_aafc", disturbance="harmonic", duration=0.1,
                       controller_overrides={"aafc_estimator": "rls"})
    ref, fast = run_closed_loop(sc, engine="reference"), run_closed_loop(sc)  # the default
    _assert_equal_runs(ref, fast, tol=0.0)
    assert fast[0].engine == fast[1]["engine"] == "reference"  # not covered: the reference ran
    assert "fast engine does not cover" in fast[1]["engine_fallback"], fast[1]
    assert "aafc_estimator 'rls'" in fast[1]["engine_fallback"], fast[1]
    sc = make_scenario(mode="flrac_aafc", disturbance="harmonic", duration=0.3,
                       controller_overrides={"fuzzy_inference": "min_max"})
    ref, fast = run_closed_loop(sc, engine="reference"), run_closed_loop(sc)
    _assert_equal_runs(ref, fast)
    assert fast[0].engine == fast[1]["engine"] == "fast" and fast[1]["engine_fallback"] == ""


def test_unknown_engine_is_refused():
    with pytest.raises(ScenarioError, match="engine"):
        run_closed_loop(make_scenario(mode="rac", duration=0.01), engine="turbo")


def test_sweep_rows_fast_equal_reference(tmp_path):
    """The sweep's default engine (fast) gives the reference's rows (metrics to 1e-12); each row
    names the engine that ran it."""
    from rrr3_study.sweep import SweepSpec, run_sweep

    spec = SweepSpec(
        name="engines",
        base={"mode": "flrac_aafc", "disturbance": "harmonic", "duration": 0.3},
        grid={"controller_overrides.afc_inertia": [0.1, 0.8]},
    )
    fast = run_sweep(spec, tmp_path / "fast", workers=1, progress=False, figures=False)
    ref = run_sweep(spec, tmp_path / "ref", workers=1, progress=False, figures=False,
                    engine="reference")
    assert list(fast["run_id"]) == list(ref["run_id"]) and len(fast) == 2
    assert list(fast["engine"]) == ["fast"] * 2 and list(ref["engine"]) == ["reference"] * 2
    for col in ref.columns:
        if col in ("wall_s", "engine"):
            continue
        a, b = ref[col].to_numpy(), fast[col].to_numpy()
        if a.dtype.kind == "f":
            np.testing.assert_allclose(b, a, rtol=0, atol=TOL, err_msg=col)
        else:
            assert list(a) == list(b), col


def test_contraction_first_stairs_and_pool_are_the_references():
    """The first stairs (aafc_start_stair_samples) and the pooled measurement
    (aafc_pool_forgetting) are in contraction_kernel: the compiled loop equals
    the reference with them on, with accelerometer noise, and they act."""
    over = {"aafc_start_stair_samples": 4, "aafc_pool_forgetting": 0.95,
            "aafc_start_step_factor": 0.0, "afc_inertia": 0.05}
    sens = {"acceleration": "accelerometer", "accelerometer_noise_density": 0.01, "seed": 1}
    sc = make_scenario(mode="flrac_aafc", disturbance="harmonic", duration=0.6,
                       controller_overrides=over, sensor_overrides=sens)
    ref, fast = run_closed_loop(sc, engine="reference"), run_closed_loop(sc, engine="fast")
    _assert_equal_runs(ref, fast)
    assert fast[0].engine == "fast"
    off = run_closed_loop(make_scenario(mode="flrac_aafc", disturbance="harmonic", duration=0.6,
                                        controller_overrides={**PLAIN, "afc_inertia": 0.05},
                                        sensor_overrides=sens), engine="fast")
    assert off[0].inertia_estimate is not None and fast[0].inertia_estimate is not None
    assert np.abs(off[0].inertia_estimate - fast[0].inertia_estimate).max() > 0.05


def test_contraction_first_growth_is_the_reference():
    """The first growth (aafc_start_step_factor) is in contraction_kernel: the
    compiled loop equals the reference with it and the other start options on, from a small
    start, exact and finite-difference acceleration, and it acts (reaches the bound's region
    sooner than without it)."""
    over = {"aafc_start_stair_samples": 4, "aafc_pool_forgetting": 0.95, "afc_inertia": 0.05}
    for sens in ({}, {"acceleration": "finite_difference"}):
        sc = make_scenario(mode="flrac_aafc", disturbance="harmonic", duration=0.3,
                           controller_overrides={**over, "aafc_start_step_factor": 2.0},
                           sensor_overrides=sens)
        ref, fast = run_closed_loop(sc, engine="reference"), run_closed_loop(sc, engine="fast")
        _assert_equal_runs(ref, fast)
        off = run_closed_loop(make_scenario(mode="flrac_aafc", disturbance="harmonic",
                                            duration=0.3,
                                            controller_overrides={**over,
                                                                  "aafc_start_step_factor": 0.0},
                                            sensor_overrides=sens), engine="fast")
        assert off[0].inertia_estimate is not None and fast[0].inertia_estimate is not None
        first = int(np.argmax(fast[0].inertia_estimate[:, 0] > 0.3))
        first_off = int(np.argmax(off[0].inertia_estimate[:, 0] > 0.3))
        assert 0 < first < first_off


#: the pinned runs: name -> (mode, duration [s], controller overrides, sensor overrides); the
#: online IN (estimated in every mode) by the tuner without its start options (PLAIN) and with
#: the contraction margin the traces were recorded with (0.9; the default is 0.95)
PINNED_TUNER = {**PLAIN, "aafc_contraction_margin": 0.9}
PINNED_RUNS = {
    **{m: (m, 0.25, PINNED_TUNER, SENSORS["all"]) for m in MODES},
    "flrac_min_max": ("flrac", 0.1, {**PINNED_TUNER, "fuzzy_inference": "min_max"}, {}),
    "flrac_aafc_rls": ("flrac_aafc", 0.1, {**PINNED_TUNER, "aafc_estimator": "rls"}, {}),
    "rac_afc_model_based": ("rac_afc", 0.1, {**PINNED_TUNER, "afc_combination": "model_based"},
                            {}),
}
#: the Trace fields pinned
PINNED_FIELDS = ("actual_pose", "estimated_pose", "velocity_error", "torque",
                 "disturbance_estimate", "inertia_estimate", "singularity_margin", "saturated",
                 "near_singularity")


def _pinned_run(name, engine):
    mode, duration, ctl, sens = PINNED_RUNS[name]
    sc = make_scenario(mode=mode, disturbance="harmonic", duration=duration,
                       controller_overrides=ctl, sensor_overrides=sens)
    trace, _ = run_closed_loop(sc, engine=engine)
    return trace


@pytest.mark.parametrize("name", sorted(PINNED_RUNS))
def test_both_engines_give_the_pinned_traces(name):
    with np.load(PINNED) as data:
        pinned = {k: data[k] for k in data.files if k.startswith(name + "/")}
    assert len(pinned) == len(PINNED_FIELDS)
    for engine in ("reference", "fast"):
        trace = _pinned_run(name, engine)
        for field in PINNED_FIELDS:
            np.testing.assert_allclose(getattr(trace, field).astype(float),
                                       pinned[f"{name}/{field}"], rtol=0, atol=TOL,
                                       err_msg=f"{name} {engine} {field}")
    assert np.abs(pinned[f"{name}/torque"]).max() > 1.0


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(f"usage: python {Path(__file__).name} --write  (stores the traces in {PINNED})")
    PINNED.parent.mkdir(exist_ok=True)
    arrays = {}
    for run_name in sorted(PINNED_RUNS):
        tr = _pinned_run(run_name, "reference")
        for field in PINNED_FIELDS:
            arrays[f"{run_name}/{field}"] = getattr(tr, field).astype(float)
    np.savez_compressed(PINNED, **arrays)
    print(f"wrote {len(arrays)} arrays to {PINNED}")

"""Sweeps: the same rows from a local process pool and a Dask LocalCluster,
resumable, seeded Monte Carlo, the diverged verdict in the rows, figures, bad specs refused.
Every sweep here is tiny (0.05-0.3 s runs) and bounded."""

import numpy as np
import pandas as pd
import pytest

from rrr3_study.errors import SweepError
from rrr3_study.sweep import (
    SweepSpec,
    list_sweeps,
    load_sweep_spec,
    read_sweep,
    run_sweep,
    sweep_runs,
)

SMALL = SweepSpec(
    name="small",
    base={"disturbance": "harmonic", "duration": 0.1},
    grid={"mode": ["rac", "flrac_afc"], "controller_overrides.afc_inertia": [0.1, 0.8]},
)


def _comparable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=["wall_s"]).sort_values("run_index").reset_index(drop=True)


def test_local_pool_and_dask_localcluster_give_the_same_rows(tmp_path):
    distributed = pytest.importorskip("distributed")
    local = run_sweep(SMALL, tmp_path / "local", workers=2, progress=False)
    assert len(local) == 4 and list(local["run_index"]) == [0, 1, 2, 3]
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        remote = run_sweep(
            SMALL, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False
        )
    pd.testing.assert_frame_equal(_comparable(local), _comparable(remote))
    inproc = run_sweep(SMALL, tmp_path / "inproc", workers=1, progress=False)
    pd.testing.assert_frame_equal(_comparable(local), _comparable(inproc))
    assert set(local["mode"]) == {"rac", "flrac_afc"}
    for col in (
        "run_id",
        "rms_pos_err_m",
        "peak_torque_nm_1",
        "diverged",
        "diverged_reason",
        "steps",
    ):
        assert col in local.columns
    on_disk = pd.read_parquet(tmp_path / "local" / "sweep.parquet")
    pd.testing.assert_frame_equal(on_disk, local)


def test_sweep_resumes_and_skips_done_rows(tmp_path):
    spec = SweepSpec(
        name="resume",
        base={"mode": "rac", "duration": 0.05},
        grid={"controller_overrides.kp": [50.0, 60.0, 70.0]},
    )
    first = run_sweep(
        SweepSpec(name="resume", base=spec.base, grid={"controller_overrides.kp": [50.0, 70.0]}),
        tmp_path,
        workers=1,
        progress=False,
    )
    assert len(first) == 2
    again = run_sweep(spec, tmp_path, workers=1, progress=False, chunk=1)
    assert len(again) == 3 and list(again["controller_overrides.kp"]) == [50.0, 60.0, 70.0]
    # the two rows of the first sweep were not run again: their wall times are the first run's
    kept = again.set_index("run_id").loc[first["run_id"], "wall_s"].to_numpy()
    np.testing.assert_array_equal(kept, first["wall_s"].to_numpy())
    assert len(read_sweep(tmp_path)) == 3


def test_monte_carlo_is_seeded_and_combines_with_the_grid():
    mc = {
        "runs": 3,
        "seed": 5,
        "keys": {
            "plant_robot_overrides.payload_mass": {"uniform": [0.0, 8.0]},
            "sensor_overrides.seed": {"choice": [1, 2, 3]},
        },
    }
    spec = SweepSpec(
        name="mc", base={"duration": 0.05}, grid={"mode": ["rac", "flrac"]}, monte_carlo=mc
    )
    a, b = sweep_runs(spec), sweep_runs(spec)
    assert [r["run_id"] for r in a] == [r["run_id"] for r in b] and len(a) == 6
    masses = [r["swept"]["plant_robot_overrides.payload_mass"] for r in a]
    assert (
        masses[:3] == masses[3:] and len(set(masses[:3])) == 3 and all(0 <= m <= 8 for m in masses)
    )
    other = sweep_runs(
        SweepSpec(name="mc", base=spec.base, grid=spec.grid, monte_carlo={**mc, "seed": 6})
    )
    assert [r["run_id"] for r in other] != [r["run_id"] for r in a]


def test_diverged_rows_and_figures(tmp_path):
    """IN = 0.8 is diverged (and stopped), IN = 0.1 not; the heatmap and the curve are written."""
    spec = SweepSpec(
        name="fig",
        base={"mode": "flrac_afc", "disturbance": "harmonic", "duration": 0.3},
        grid={"controller_overrides.afc_inertia": [0.1, 0.8], "disturbance.omega": [50.0, 100.0]},
        figures=[
            {
                "kind": "heatmap",
                "x": "disturbance.omega",
                "y": "controller_overrides.afc_inertia",
                "bound": "tde",
                "file": "map.png",
            },
            {
                "kind": "curve",
                "x": "disturbance.omega",
                "by": "controller_overrides.afc_inertia",
                "file": "curve.png",
            },
        ],
    )
    df = run_sweep(spec, tmp_path, workers=1, progress=False)
    div = dict(
        zip(zip(df["controller_overrides.afc_inertia"], df["disturbance.omega"], strict=True),
            df["diverged"], strict=True)
    )
    assert div == {(0.1, 50.0): False, (0.1, 100.0): False, (0.8, 50.0): True, (0.8, 100.0): True}
    assert all(df.loc[df["diverged"], "steps"] < 300)
    assert all("saturated" in r for r in df.loc[df["diverged"], "diverged_reason"])
    assert (tmp_path / "map.png").stat().st_size > 5000 and (
        tmp_path / "curve.png"
    ).stat().st_size > 5000


def test_tde_bound_along_the_default_path():
    from rrr3_study.sweep_plots import path_tde_bound

    b = path_tde_bound({"mode": "flrac_afc"})
    assert 0.6 < b < 0.7  # eigenvalues of M along the path 0.33-1.27, IN < 0.66


@pytest.mark.parametrize(
    "data",
    [
        {"base": {"mode": "rac"}},  # no grid, no monte carlo
        {"grid": {"mode": []}},  # empty axis
        {"grid": {"mode": ["pid"]}},  # bad scenario value
        {"grid": {"controller_overrides.kp": [1.0]}, "gird": {}},  # unknown spec key
        {"grid": {"name.x": [1]}},  # not a scenario mapping
        {"grid": {"zip": {"mode": ["rac"], "duration": [1.0, 2.0]}}},  # zip of unequal lengths
        {"grid": {"mode": ["rac", "rac"]}},  # the same run twice
        {
            "monte_carlo": {"runs": 2, "keys": {"duration": {"beta": [1, 2]}}}
        },  # unknown distribution
    ],
)
def test_bad_specs_are_refused(data):
    with pytest.raises(SweepError):
        sweep_runs(SweepSpec.from_dict(data, name="bad"))


def test_shipped_specs_load_and_stay_small():
    assert {"rejection_map", "payload", "accelerometer_noise", "model_mismatch_mc"} <= set(
        list_sweeps()
    )
    for name in list_sweeps():
        runs = sweep_runs(load_sweep_spec(name))
        sim_s = sum(r["scenario"].get("duration", 5.0) for r in runs)
        assert len(runs) <= 60 and sim_s <= 300, name  # a few minutes on 2 cores


def test_interrupted_sweep_keeps_the_finished_rows(tmp_path, monkeypatch):
    """Ctrl-C in the 3rd run (in-process): the two finished rows are on disk, the rerun adds the
    rest and does not run those two again."""
    import rrr3_study.sweep as sweep_mod

    spec = SweepSpec(name="int", base={"mode": "rac", "duration": 0.05},
                     grid={"controller_overrides.kp": [40.0, 50.0, 60.0, 70.0]})
    real = sweep_mod.run_sweep_row
    calls = []

    def flaky(run):
        calls.append(run["run_id"])
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(run)

    monkeypatch.setattr(sweep_mod, "run_sweep_row", flaky)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path, workers=1, progress=False)
    assert len(read_sweep(tmp_path)) == 2
    monkeypatch.setattr(sweep_mod, "run_sweep_row", real)
    calls.clear()

    def counted(run):
        calls.append(run)
        return real(run)

    monkeypatch.setattr(sweep_mod, "run_sweep_row", counted)
    df = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert len(df) == 4 and len(calls) == 2

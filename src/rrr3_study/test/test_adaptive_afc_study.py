"""The online-IN study (rrr3_study.adaptive_afc_study): per case the best fixed IN (diverged runs
left out), over the whole run and after 0.5 s, the adaptive runs within 20 % of it and better than
it, the ratios; the criterion's verdict on synthetic tables that meet it and miss it; the back-off's
case sets take their adaptive runs from the back-off sweeps and their fixed runs from the plain
ones; the case sets match the shipped sweep specs and every case holds the fine grid of fixed IN;
a set without an ideal shows "-"; a set whose sweeps are missing is left out."""

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from rrr3_study import adaptive_afc_study as st
from rrr3_study.sweep import load_sweep_spec, sweep_runs

_IN, _OM, _AMP = st._IN, st._OM, st._AMP


def _rows(mode, rms_by_in, omega=50.0, diverged=(), after=None):
    """Sweep rows of one mode at one frequency: {IN: rms [m]}, and {IN: rms after 0.5 s [m]}
    (None: the whole run's)."""
    after = rms_by_in if after is None else after
    return pd.DataFrame({
        "mode": mode, _IN: list(rms_by_in), _OM: omega,
        "rms_pos_err_m": list(rms_by_in.values()),
        st.AFTER: [after[i] for i in rms_by_in],
        "diverged": [i in diverged for i in rms_by_in],
        "inertia_final": 0.65, "inertia_convergence_s": 0.04, "inertia_outside_fraction": 0.1,
    })


def test_case_summary_counts_the_starts_within_20_percent_of_the_best_fixed_in():
    """The best fixed IN among the runs not diverged; within (<= 1.2 x), better (< 1 x)."""
    # fixed: 1.0 diverged (its small rms must not count), best 0.6 at 1.0 mm
    fixed = _rows("flrac_afc", {0.1: 5e-3, 0.6: 1e-3, 1.0: 1e-4}, diverged=(1.0,))
    # adaptive: 0.9 (better), 1.19 (within), 1.3 (outside)
    ad = _rows("flrac_aafc", {0.1: 1.19e-3, 0.6: 0.9e-3, 1.0: 1.3e-3})
    rows = pd.concat([fixed, ad], ignore_index=True)
    rows[_AMP] = 20.0
    ideal = pd.DataFrame({_AMP: [20.0, 20.0], _OM: [50.0, 100.0],
                          "rms_pos_err_m": [4e-4, 9e-4], st.AFTER: [3e-4, 8e-4]})
    s = st.case_summary(rows, ideal, (_AMP, _OM))
    assert len(s) == 1
    r = s.iloc[0]
    assert r.best_in == 0.6 and r.rms_best_mm == pytest.approx(1.0)
    assert r.rms_in01_mm == pytest.approx(5.0)
    assert (r.starts, r.within, r.better) == (3, 2, 1)
    assert r.rms_aafc_worst_mm == pytest.approx(1.3) and r.worst_start == 1.0
    assert r.ratio_worst == pytest.approx(1.3) and r.ratio_median == pytest.approx(1.19)
    assert r.rms_ideal_mm == pytest.approx(0.4)  # the ideal of this case, not of omega 100
    assert r.rms_ideal_after_mm == pytest.approx(0.3)
    assert r.fixed_diverged == 1 and r.aafc_diverged == 0
    # no ideal (the rac ablation): nan, shown as "-"
    s = st.case_summary(rows.replace({"flrac_afc": "rac_afc", "flrac_aafc": "rac_aafc"}), None,
                        (_AMP, _OM), "rac_afc", "rac_aafc")
    assert math.isnan(s.iloc[0].rms_ideal_mm) and s.iloc[0].within == 2
    table = st.markdown_table({"rac": s})
    assert table.splitlines()[2].endswith("| - / - |") and "| 2/3 / 2/3 |" in table


def test_the_best_fixed_in_after_the_start_is_chosen_on_the_later_rms():
    """After 0.5 s another fixed IN may be best: the ratios and counts after 0.5 s are against
    it, the whole-run ones against the whole run's best."""
    fixed = _rows("flrac_afc", {0.1: 5e-3, 0.55: 1.1e-3, 0.6: 1e-3},
                  after={0.1: 4e-3, 0.55: 0.5e-3, 0.6: 0.8e-3})
    ad = _rows("flrac_aafc", {0.1: 1.1e-3, 0.6: 1.0e-3}, after={0.1: 0.7e-3, 0.6: 0.55e-3})
    rows = pd.concat([fixed, ad], ignore_index=True)
    r = st.case_summary(rows, None, (_OM,)).iloc[0]
    assert (r.best_in, r.best_in_after) == (0.6, 0.55)
    assert r.rms_best_after_mm == pytest.approx(0.5)
    assert r.ratio_after_worst == pytest.approx(1.4) and r.worst_start_after == 0.1
    assert (r.within, r.within_after, r.better_after) == (2, 1, 0)
    assert not r.meets
    with pytest.raises(st.StudyError, match=st.AFTER):
        st.case_summary(rows.drop(columns=st.AFTER), None, (_OM,))


def _summary(after_ratios, diverged=()):
    """A case summary of one case per entry: {omega: the starts' ratios after 0.5 s}."""
    frames = []
    for om, ratios in after_ratios.items():
        frames.append(_rows("flrac_afc", {0.1: 5e-3, 0.6: 1e-3}, omega=om))
        ins = [0.05, 0.1, 0.6, 0.7, 1.0][: len(ratios)]
        frames.append(_rows("flrac_aafc", dict(zip(ins, [2e-3] * len(ins), strict=True)),
                            omega=om, after=dict(zip(ins, [q * 1e-3 for q in ratios], strict=True)),
                            diverged=[i for i in ins if (om, i) in diverged]))
    return st.case_summary(pd.concat(frames, ignore_index=True), None, (_OM,))


def test_the_criterion_verdict_on_a_table_that_meets_it_and_on_one_that_does_not():
    """Every start within 20 % after 0.5 s and none diverged: met (1.2 x exactly is within);
    one start at 1.21 x, or one diverged start, misses; the worst cases come first."""
    good = _summary({1.0: [0.9, 1.0, 1.2, 1.1, 0.95], 50.0: [1.05, 1.19, 1.0, 1.0, 1.0]})
    assert list(st.meets_criterion(good)) == [True, True] and good.meets.all()
    bad = _summary({1.0: [0.9, 1.0, 1.2, 1.1, 0.95], 50.0: [1.21, 1.0, 1.0, 1.0, 1.0],
                    200.0: [3.5, 1.5, 1.0, 1.0, 1.0], 5.0: [1.0, 1.0, 1.0, 1.0, 1.0]},
                   diverged=[(5.0, 0.7)])
    by_om = dict(zip(bad[_OM], st.meets_criterion(bad), strict=True))
    assert by_om == {1.0: True, 5.0: False, 50.0: False, 200.0: False}
    assert list(st.worst_cases(bad, 2)[_OM]) == [200.0, 50.0]
    assert st.worst_cases(bad, 1).iloc[0].ratio_after_worst == pytest.approx(3.5)
    st.CASE_SETS["_test"] = st.CaseSet(("x",), None, (_OM,))
    try:
        table = st.criterion_table({"_test": bad})
    finally:
        del st.CASE_SETS["_test"]
    assert "| _test | 1 of 4 | 16 of 20 |" in table and "3.50 (omega 200.0, IN0 0.05)" in table


def test_back_off_case_sets_take_fixed_runs_from_the_plain_sweep(tmp_path):
    """backoff_frequency: the fixed runs of aafc_frequency_20, the adaptive ones of the back-off."""
    plain = pd.concat([_rows("flrac_afc", {0.1: 5e-3, 0.6: 1e-3}),
                       _rows("flrac_aafc", {0.1: 9e-3, 0.6: 9e-3})], ignore_index=True)
    backoff = _rows("flrac_aafc", {0.1: 1.1e-3, 0.6: 0.8e-3}).drop(columns="mode")
    grid = _rows("flrac_afc", {0.3: 2e-3})
    for name, df in (("aafc_frequency_20", plain), ("aafc_backoff_frequency", backoff),
                     ("aafc_grid_frequency_20", grid)):
        (tmp_path / name).mkdir()
        df.to_parquet(tmp_path / name / "sweep.parquet")
    cs = st.CASE_SETS["backoff_frequency"]
    rows = st.case_rows(tmp_path, cs)
    assert sorted(rows["mode"]) == ["flrac_aafc"] * 2 + ["flrac_afc"] * 3  # with the grid's
    assert np.all(rows[_AMP] == 20.0)  # the specs' base amplitude
    r = st.case_summary(rows, None, cs.keys).iloc[0]
    assert (r.within, r.better) == (2, 1)  # the back-off's runs, not the plain 9 mm ones
    plain_r = st.case_summary(st.case_rows(tmp_path, st.CASE_SETS["disturbance"]._replace(
        rows=("aafc_frequency_20",), grid=())), None, cs.keys).iloc[0]
    assert plain_r.within == 0


@pytest.mark.parametrize("name", sorted(st.CASE_SETS))
def test_case_sets_match_the_shipped_specs(name):
    """Every case key is swept by every spec of the set or fixed by its base (_FIXED_COLUMNS, equal
    to the spec's base); fixed and adaptive runs share the starting INs; the back-off sets run the
    adaptive mode with aafc_backoff < 1, the diagonal sets with aafc_estimator diagonal (one of
    the two), and the ideal sweeps hold every case's keys."""
    cs = st.CASE_SETS[name]
    ins = []
    for spec_name in cs.rows + (cs.adaptive_rows or ()) + cs.grid:
        spec = load_sweep_spec(spec_name)
        grid = set(spec.grid) | set(spec.grid.get("zip", {}))
        fixed = st._FIXED_COLUMNS.get(spec_name, {})
        for key in cs.keys:
            assert key in grid or key in fixed, (spec_name, key)
        for key, v in fixed.items():
            base = spec.base
            for part in key.split(".")[:-1]:
                base = base[part]
            assert base[key.split(".")[-1]] == v, (spec_name, key)
        modes = spec.grid.get("mode", [spec.base.get("mode")])
        if spec_name in (cs.adaptive_rows or ()):
            assert modes == [cs.adaptive_mode]
            over = spec.base["controller_overrides"]
            assert (over.get("aafc_backoff", 1.0) < 1.0) != (
                over.get("aafc_estimator") == "diagonal"), spec_name
        elif spec_name in cs.grid:
            assert modes == [cs.fixed_mode]
            continue  # the fine grid's other INs (test below)
        else:
            assert set(modes) == {cs.fixed_mode, cs.adaptive_mode}
        ins.append(spec.grid[_IN])
    assert all(v == ins[0] for v in ins)
    if cs.ideal is not None:
        spec = load_sweep_spec(cs.ideal)
        grid = set(spec.grid) | set(spec.grid.get("zip", {}))
        assert set(cs.keys) <= grid
        assert spec.base["controller_overrides"]["afc_combination"] == "model_based"


def test_figures_of_the_sets_that_are_there(tmp_path):
    """Only the rac set: its own figure and no payload / frequency figure (no KeyError)."""
    rows = pd.concat([_rows("rac_afc", {0.1: 5e-3, 0.6: 1e-3}, omega=w) for w in (1.0, 50.0)]
                     + [_rows("rac_aafc", {0.1: 1e-3, 0.6: 1e-3}, omega=w) for w in (1.0, 50.0)],
                     ignore_index=True)
    rows[_AMP] = 20.0
    s = st.case_summary(rows, None, (_AMP, _OM), "rac_afc", "rac_aafc")
    paths = st.sweep_figures({"rac": s}, tmp_path)
    assert [p.name for p in paths] == ["error_vs_frequency_rac.png"] and paths[0].stat().st_size


def test_the_start_options_are_the_defaults_and_the_specs_do_not_repeat_them():
    """The tuner's start options (first stairs, pooled measurement, first growth) are the
    controller's defaults, in the configuration and in the estimator's own parameters; the
    study's aafc_* specs run on them without repeating them; the back-off specs turn them off."""
    from rrr3_control.controllers import load_controller_config
    from rrr3_control.inertia_estimation import InertiaEstimatorParams

    cfg = load_controller_config()
    assert {k: getattr(cfg, k) for k in st.START_OPTIONS} == st.START_OPTIONS
    fields = {f.name: f.default for f in dataclasses.fields(InertiaEstimatorParams)}
    assert {k: fields[k.removeprefix("aafc_")] for k in st.START_OPTIONS} == st.START_OPTIONS
    for name in ("aafc_payload", "aafc_frequency_20", "aafc_frequency_40", "aafc_undisturbed",
                 "aafc_sensors", "aafc_rac"):
        over = load_sweep_spec(name).base.get("controller_overrides", {})
        assert not set(st.START_OPTIONS) & set(over), name
    for name in ("aafc_backoff_frequency", "aafc_backoff_sensors"):
        over = load_sweep_spec(name).base["controller_overrides"]
        assert {k: over[k] for k in st.START_OPTIONS_OFF} == st.START_OPTIONS_OFF, name


@pytest.mark.parametrize("name", sorted(st.CASE_SETS))
def test_every_case_holds_the_fine_grid_of_fixed_in(name):
    """FIXED_GRID is 0.05-0.65 in steps of 0.05; the fixed runs of every case of a set (its
    specs' and its fine-grid specs' runs) hold all of it, each IN once, diagonal (one scalar
    afc_inertia), and the fine-grid specs sweep the same cases as the set's specs."""
    assert np.allclose(st.FIXED_GRID, np.arange(1, 14) * 0.05, rtol=0.0, atol=1e-12)
    assert len(st.FIXED_GRID) == 13
    cs = st.CASE_SETS[name]
    assert cs.grid, name

    def cases(spec_names):
        """{case: [fixed INs]} over the fixed runs of the specs."""
        out: dict = {}
        for spec_name in spec_names:
            spec = load_sweep_spec(spec_name)
            fixed = st._FIXED_COLUMNS.get(spec_name, {})
            for run in sweep_runs(spec):
                sc = run["scenario"]
                if sc.get("mode") != cs.fixed_mode:
                    continue
                vals = {**run["swept"], **fixed}
                key = tuple(vals[k] for k in cs.keys)
                assert isinstance(sc["controller_overrides"]["afc_inertia"], float)
                out.setdefault(key, []).append(sc["controller_overrides"]["afc_inertia"])
        return out

    main, grid = cases(cs.rows), cases(cs.grid)
    if cs.adaptive_rows is None:
        assert set(grid) == set(main), name
    else:
        assert set(grid) <= set(main), name
    for key in grid:
        ins = main[key] + grid[key]
        assert len(set(ins)) == len(ins), (name, key)  # no IN run twice
        assert {round(v, 2) for v in st.FIXED_GRID} <= {round(v, 2) for v in ins}, (name, key)


def test_case_rows_join_the_grid_and_keep_a_run_once(tmp_path):
    """A case set's rows: its specs' and its fine grid's; a run in both (one run_id) once."""
    a = _rows("flrac_afc", {0.1: 5e-3, 0.6: 1e-3})
    a["run_id"] = ["r01", "r06"]
    g = _rows("flrac_afc", {0.3: 2e-3, 0.6: 1e-3})
    g["run_id"] = ["r03", "r06"]
    for name, df in (("s", a), ("g", g)):
        (tmp_path / name).mkdir()
        df.to_parquet(tmp_path / name / "sweep.parquet")
    rows = st.case_rows(tmp_path, st.CaseSet(("s",), None, (_OM,), grid=("g",)))
    assert sorted(rows["run_id"]) == ["r01", "r03", "r06"]


def test_paper_case_table_from_synthetic_rows():
    """paper_case_table: per case the ideal, the best fixed IN after 0.5 s among the runs that did
    not diverge, both tuners' median and worst start and the diagonal's ratio to the ideal."""
    rows = []
    for label, _, _ in st.PAPER_CASES:
        rows.append(dict(case=label, kind="ideal", inertia=np.nan, after=0.02e-3, whole=0.02e-3,
                         diverged=False, final_1=np.nan, final_2=np.nan, final_3=np.nan))
        for c, v, div in ((0.6, 0.05e-3, False), (0.65, 0.048e-3, False), (0.7, 1e-6, True)):
            rows.append(dict(case=label, kind="fixed", inertia=c, after=v, whole=v, diverged=div,
                             final_1=np.nan, final_2=np.nan, final_3=np.nan))
        for kind, base in (("contraction", 0.05e-3), ("diagonal", 0.06e-3)):
            for n, c in enumerate(st.STARTS):
                v = base * (1 + 0.1 * n)
                rows.append(dict(case=label, kind=kind, inertia=c, after=v, whole=v,
                                 diverged=False, final_1=0.5 + n, final_2=0.6, final_3=0.7))
    table = st.paper_case_table(pd.DataFrame(rows))
    lines = table.splitlines()
    assert len(lines) == 2 + len(st.PAPER_CASES)
    cells = [c.strip() for c in lines[2].split("|")[1:-1]]
    assert cells[1] == "0.0200" and cells[2] == "0.0480 (0.65)"
    assert cells[3] == "0.0600 / 0.0700" and cells[4] == "0.0720 / 0.0840"
    assert cells[5] == "2.50, 0.60, 0.70" and cells[6] == "3.60 / 4.20" and cells[7] == "0"


def test_oracle_rows_climb_to_the_best_fixed_in_of_the_case():
    """The hindsight oracle on one case (undisturbed, start 0.1, two fixed INs): the best fixed
    IN is the lower after 0.5 s; the climb to it is the best climb over the targets (the same
    run), none diverged, and the jump at 4 samples, sooner than any climb the argument admits
    (the best IN at sample 14 from 0.1), has less error than the climb."""
    rows = st.oracle_rows(specs=("aafc_undisturbed",), starts=(0.1,), fixed=(0.3, 0.65),
                          steps=(4,), targets=(0.3, 0.65))
    assert len(rows) == 1
    r = rows.iloc[0]
    assert r.best_in == 0.65 and r.case == "-" and r.start == 0.1 and r.diverged == 0
    assert r.climb_best_in == 0.65 and r.climb_best_after == r.climb_after
    assert r.schedule_4_after < r.climb_after
    assert r.climb_ratio == pytest.approx(r.climb_after / r.best_after)
    assert r.tuner_ratio == pytest.approx(r.tuner_after / r.best_after)


def test_oracle_table_shows_the_missed_runs_and_counts_all():
    """oracle_table: only the rows where the tuner is outside 20 % (worst first), the counts
    within 20 % over every row."""
    base = dict(spec="s", best_in=0.65, best_after=1e-3, best_whole=1e-3, tuner_whole=1e-3,
                climb_whole=1e-3, climb_best_in=0.65, schedule_4_whole=1e-3, diverged=0)
    recs = []
    for case, tuner, climb, jump in (("a", 1.1, 1.0, 1.0), ("b", 3.0, 2.5, 1.1),
                                     ("c", 1.3, 1.15, 1.0)):
        recs.append({**base, "case": case, "start": 0.05, "tuner_after": tuner * 1e-3,
                     "climb_after": climb * 1e-3, "climb_best_after": climb * 1e-3,
                     "schedule_4_after": jump * 1e-3, "tuner_ratio": tuner, "climb_ratio": climb,
                     "climb_best_ratio": climb, "schedule_4_ratio": jump})
    text = st.oracle_table(pd.DataFrame(recs))
    lines = [ln for ln in text.splitlines() if ln.startswith("| ") and "(s)" in ln]
    assert [ln.split(" (s)")[0] for ln in lines] == ["| b", "| c"]
    assert "3.00 | 2.50 | 2.50 | 1.10 |" in lines[0]
    assert ("of 3 runs: tuner 1, oracle climb 2, best climb 2, jump at K = 4 3; diverged 0"
            in text)

"""The online-IN study (docs/adaptive-afc.md): from the rows of the aafc_* sweeps, per case the
best fixed IN of the fine grid (``FIXED_GRID`` and the specs' 0.7 and 1.0), over the whole run and
after the start transient (``rms_pos_err_after_m``, from 0.5 s), FLRAC-AFC at the paper's
IN = 0.1, FLRAC-AAFC from every starting IN, the model-based ideal; the divergence count and the
convergence time; the criterion (``meets_criterion``); the figures and the tables.

    python -m rrr3_study.adaptive_afc_study <sweeps folder> <figures folder> [--table out.md]

The sweeps folder holds the folders of the aafc_* specs (aafc_payload, aafc_frequency_20,
aafc_frequency_40, aafc_undisturbed, aafc_sensors, aafc_ideal, aafc_ideal_payload,
aafc_ideal_sensors; aafc_rac for the RAC ablation; aafc_backoff_frequency, aafc_backoff_sensors for
the tuner's back-off; the fine grid's aafc_grid_payload, aafc_grid_undisturbed,
aafc_grid_frequency_20, aafc_grid_frequency_40, aafc_grid_sensors, aafc_grid_rac; the diagonal
tuner's aafc_diagonal_payload, _frequency_20, _frequency_40, _undisturbed, _sensors), written by
``python -m rrr3_study.sweep <spec> -o <sweeps folder>/<spec>``. A case set (``CASE_SETS``) whose
sweeps are not all there is left out (said on stdout). Pure (no rclpy).

    python -m rrr3_study.adaptive_afc_study - <figures folder> --paper-case

runs the paper case's comparison of the diagonal tuner itself (``paper_case_rows``: the ideal,
the fixed INs, both tuners from every start; no sweeps folder is read) and draws its figure.

    python -m rrr3_study.adaptive_afc_study - <figures folder> --oracle [--table oracle.md]

runs the hindsight oracle against the tuner (``oracle_rows``: per case of the five main specs
and the starts 0.05 and 0.1, the fastest climb the contraction argument admits, told the best
fixed IN; no sweeps folder is read) and prints its table (``oracle_table``); --table writes it
and the rows (.csv).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .errors import StudyError

__all__ = ["WITHIN", "FIXED_GRID", "AFTER", "CaseSet", "CASE_SETS", "case_rows", "case_summary",
           "meets_criterion", "worst_cases", "markdown_table", "criterion_table",
           "inertia_path_figure", "diagonal_path_figure", "paper_case_rows",
           "paper_case_table", "PAPER_CASES", "ORACLE_SPECS", "ORACLE_STARTS",
           "ORACLE_STEPS", "ORACLE_TARGETS", "oracle_rows", "oracle_table", "main"]

#: the study's criterion: the adaptive run's RMS after the start transient (AFTER) at most
#: WITHIN x that of the case's best fixed IN, from every start, and no adaptive run diverged
WITHIN = 1.2
#: the fine grid of fixed IN = c I [kg m^2] every case's fixed runs hold (0.05-0.65 in steps of
#: 0.05: the aafc_* specs' 0.05, 0.1, 0.6 and the aafc_grid_* specs' others; the specs add 0.7, 1.0)
FIXED_GRID: tuple[float, ...] = tuple(round(0.05 * k, 2) for k in range(1, 14))
#: the sweep column of the RMS position error after the start transient (rrr3_study.metrics,
#: t >= RMS_AFTER_S = 0.5 s) [m]
AFTER = "rms_pos_err_after_m"
_WHOLE = "rms_pos_err_m"

_IN = "controller_overrides.afc_inertia"
_PAY = "plant_robot_overrides.payload_mass"
_OM = "disturbance.omega"
_AMP = "disturbance.amplitude"
_ACC = "sensor_overrides.acceleration"
_DEN = "sensor_overrides.accelerometer_noise_density"

class CaseSet(NamedTuple):
    """A set of cases: the sweeps with the fixed and the adaptive runs, the sweep of the ideal
    (None: no ideal), the columns that make a case, the fixed and the adaptive mode, the
    sweeps whose adaptive runs replace those of ``rows`` (None: ``rows``' own; the back-off), and
    the sweeps of the fine grid's other fixed INs (their fixed runs join ``rows``')."""

    rows: tuple[str, ...]
    ideal: str | None
    keys: tuple[str, ...]
    fixed_mode: str = "flrac_afc"
    adaptive_mode: str = "flrac_aafc"
    adaptive_rows: tuple[str, ...] | None = None
    grid: tuple[str, ...] = ()


#: the case sets of the study (payload, disturbance, sensors: the main ones; rac: the ablation;
#: backoff_*: the contraction tuner with aafc_backoff on against the same fixed runs; diagonal_*:
#: the diagonal tuner, aafc_estimator: diagonal, against the same fixed runs)
_GRID_DISTURBANCE = ("aafc_grid_undisturbed", "aafc_grid_frequency_20", "aafc_grid_frequency_40")
CASE_SETS: dict[str, CaseSet] = {
    "payload": CaseSet(("aafc_payload",), "aafc_ideal_payload", (_PAY,),
                       grid=("aafc_grid_payload",)),
    "disturbance": CaseSet(("aafc_undisturbed", "aafc_frequency_20", "aafc_frequency_40"),
                           "aafc_ideal", (_AMP, _OM), grid=_GRID_DISTURBANCE),
    "sensors": CaseSet(("aafc_sensors",), "aafc_ideal_sensors", (_ACC, _DEN),
                       grid=("aafc_grid_sensors",)),
    "rac": CaseSet(("aafc_rac",), None, (_AMP, _OM), "rac_afc", "rac_aafc",
                   grid=("aafc_grid_rac",)),
    "backoff_frequency": CaseSet(("aafc_frequency_20",), "aafc_ideal", (_AMP, _OM),
                                 adaptive_rows=("aafc_backoff_frequency",),
                                 grid=("aafc_grid_frequency_20",)),
    "backoff_sensors": CaseSet(("aafc_sensors",), "aafc_ideal_sensors", (_ACC, _DEN),
                               adaptive_rows=("aafc_backoff_sensors",),
                               grid=("aafc_grid_sensors",)),
    "diagonal_payload": CaseSet(("aafc_payload",), "aafc_ideal_payload", (_PAY,),
                                adaptive_rows=("aafc_diagonal_payload",),
                                grid=("aafc_grid_payload",)),
    "diagonal_disturbance": CaseSet(("aafc_undisturbed", "aafc_frequency_20", "aafc_frequency_40"),
                                    "aafc_ideal", (_AMP, _OM),
                                    adaptive_rows=("aafc_diagonal_undisturbed",
                                                   "aafc_diagonal_frequency_20",
                                                   "aafc_diagonal_frequency_40"),
                                    grid=_GRID_DISTURBANCE),
    "diagonal_sensors": CaseSet(("aafc_sensors",), "aafc_ideal_sensors", (_ACC, _DEN),
                                adaptive_rows=("aafc_diagonal_sensors",),
                                grid=("aafc_grid_sensors",)),
}
#: the disturbance (and the mode) of a spec that does not sweep it (aafc_undisturbed:
#: amplitude 0)
_FIXED_COLUMNS: dict[str, dict[str, Any]] = {"aafc_undisturbed": {_AMP: 0.0, _OM: 1.0},
                  "aafc_frequency_20": {_AMP: 20.0}, "aafc_frequency_40": {_AMP: 40.0},
                  "aafc_rac": {_AMP: 20.0},
                  "aafc_backoff_frequency": {_AMP: 20.0, "mode": "flrac_aafc"},
                  "aafc_backoff_sensors": {"mode": "flrac_aafc"},
                  "aafc_grid_undisturbed": {_AMP: 0.0, _OM: 1.0},
                  "aafc_grid_frequency_20": {_AMP: 20.0}, "aafc_grid_frequency_40": {_AMP: 40.0},
                  "aafc_grid_rac": {_AMP: 20.0},
                  "aafc_diagonal_payload": {"mode": "flrac_aafc"},
                  "aafc_diagonal_undisturbed": {_AMP: 0.0, _OM: 1.0, "mode": "flrac_aafc"},
                  "aafc_diagonal_frequency_20": {_AMP: 20.0, "mode": "flrac_aafc"},
                  "aafc_diagonal_frequency_40": {_AMP: 40.0, "mode": "flrac_aafc"},
                  "aafc_diagonal_sensors": {"mode": "flrac_aafc"}}


def _read(sweeps: Path, names: Any) -> Any:
    import pandas as pd

    names = (names,) if isinstance(names, str) else names
    frames = []
    for name in names:
        df = pd.read_parquet(sweeps / name / "sweep.parquet")
        for col, v in _FIXED_COLUMNS.get(name, {}).items():
            df[col] = v
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


def case_rows(sweeps: Path, cs: CaseSet) -> Any:
    """The rows of a case set: ``rows``' and ``grid``'s runs, with the adaptive runs taken from
    ``adaptive_rows`` when given; a run in two sweeps (the same ``run_id``) once."""
    import pandas as pd

    rows = _read(sweeps, cs.rows + cs.grid)
    if cs.adaptive_rows is not None:
        fixed = rows[rows["mode"] == cs.fixed_mode]
        rows = pd.concat([fixed, _read(sweeps, cs.adaptive_rows)], ignore_index=True)
    if "run_id" in rows.columns:
        rows = rows.drop_duplicates("run_id").reset_index(drop=True)
    return rows


def case_summary(rows: Any, ideal: Any, keys: Sequence[str], fixed_mode: str = "flrac_afc",
                 adaptive_mode: str = "flrac_aafc") -> Any:
    """One row per case (the ``keys`` columns), rms in mm. Over the whole run: rms at IN = 0.1,
    the best fixed IN and its rms, the adaptive mode's worst and median rms over the starting
    INs, worst / best-fixed ratio, the starts within 20 % of the best fixed (``within``, of
    ``starts``) and better than it. After the start transient (column AFTER), the same with the
    suffix ``_after`` (the best fixed IN after 0.5 s may be another IN). Besides: the fixed INs
    run (``fixed_ins``), diverged counts, the largest convergence time, the final IN, the
    ideal's rms (both; ideal None gives nan) and ``meets`` (``meets_criterion``). A diverged
    fixed run is never the best; a diverged adaptive run is never within. Raises StudyError when
    the rows have no AFTER column (sweeps written before the metric)."""
    import pandas as pd

    if AFTER not in rows.columns:
        raise StudyError(f"adaptive_afc_study: the sweep rows have no {AFTER} column: run the "
                         "aafc_* sweeps again into empty folders")
    out = []
    for case, g in rows.groupby(list(keys), sort=True):
        case = case if isinstance(case, tuple) else (case,)
        fixed = g[g["mode"] == fixed_mode]
        ok = fixed[~fixed["diverged"].astype(bool)]
        paper = fixed[np.isclose(fixed[_IN], 0.1)]
        ad = g[g["mode"] == adaptive_mode]
        ad_ok = ~ad["diverged"].astype(bool)
        sel = np.ones(0 if ideal is None else len(ideal), dtype=bool)
        if ideal is not None:
            for k, v in zip(keys, case, strict=True):
                sel &= (ideal[k] == v).to_numpy()
        rec: dict[str, Any] = dict(zip(keys, case, strict=True))
        rec.update({
            "rms_in01_mm": 1e3 * float(paper[_WHOLE].iloc[0]),
            "fixed_ins": tuple(sorted(float(v) for v in fixed[_IN].unique())),
            "fixed_diverged": int(fixed["diverged"].astype(bool).sum()),
            "aafc_diverged": int((~ad_ok).sum()),
            "starts": int(len(ad)),
            "conv_max_s": float(ad["inertia_convergence_s"].max()),
            "in_final": float(ad["inertia_final"].median()),
            "outside_max": float(ad["inertia_outside_fraction"].max()),
        })
        for col, sfx in ((_WHOLE, ""), (AFTER, "_after")):
            vals = ok[col].astype(float)
            best = ok.loc[vals.idxmin()]
            best_rms = float(best[col])
            a = ad[col].astype(float)
            rec.update({
                f"best_in{sfx}": float(best[_IN]),
                f"rms_best{sfx}_mm": 1e3 * best_rms,
                f"rms_aafc{sfx}_worst_mm": 1e3 * float(a.max()),
                f"worst_start{sfx}": float(ad.loc[a.idxmax(), _IN]),
                f"rms_aafc{sfx}_median_mm": 1e3 * float(a.median()),
                f"within{sfx}": int(((a <= WITHIN * best_rms) & ad_ok).sum()),
                f"better{sfx}": int(((a < best_rms) & ad_ok).sum()),
                f"rms_ideal{sfx}_mm": 1e3 * float(ideal.loc[sel, col].iloc[0])
                if ideal is not None and sel.any() else float("nan"),
            })
            rec[f"ratio{sfx}_worst"] = rec[f"rms_aafc{sfx}_worst_mm"] / rec[f"rms_best{sfx}_mm"]
            rec[f"ratio{sfx}_median"] = rec[f"rms_aafc{sfx}_median_mm"] / rec[f"rms_best{sfx}_mm"]
        out.append(rec)
    df = pd.DataFrame(out)
    if len(df):
        df["meets"] = meets_criterion(df)
    return df


def meets_criterion(summary: Any) -> Any:
    """Per case (a row of ``case_summary``): True when every start's RMS after the start transient
    is within WITHIN x the best fixed IN's (``within_after == starts``) and no adaptive run
    diverged (pandas Series of bool)."""
    return (summary["within_after"] == summary["starts"]) & (summary["aafc_diverged"] == 0)


def worst_cases(summary: Any, n: int = 5) -> Any:
    """The ``n`` cases with the largest worst-start ratio after the start transient, largest
    first (rows of ``case_summary``)."""
    return summary.sort_values("ratio_after_worst", ascending=False).head(n)


def _mm(x: float) -> str:
    return "-" if np.isnan(x) else f"{x:.4f}"


def _label(r: Any, keys: Sequence[str]) -> str:
    return ", ".join(f"{k.split('.')[-1]} {r[k]}" for k in keys)


def _one_row_per_case(df: Any, keys: Sequence[str]) -> Any:
    """``df`` without the repeats of the undisturbed case (amplitude 0: its frequency does not
    matter, one row)."""
    if _AMP not in keys:
        return df
    return df[~((df[_AMP] == 0) & (df[_OM] != df[_OM].min()))]


def markdown_table(summaries: dict[str, Any]) -> str:
    """The per-case table of docs/adaptive-afc.md from the case summaries (mm, kg m^2, s; "5 s":
    the whole run, "0.5 s": after the start transient; "-": no model-based run for the case
    set)."""
    lines = [
        "| case | IN 0.1, 5 s | best fixed IN: 5 s / 0.5 s | best fixed: 5 s / 0.5 s | "
        "AAFC median / worst start, 5 s | AAFC median / worst start, 0.5 s | "
        "worst / best: 5 s / 0.5 s | within 20 %: 5 s / 0.5 s | AAFC final IN | "
        "conv. max [s] | model-based: 5 s / 0.5 s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, df in summaries.items():
        keys = CASE_SETS[name].keys
        for _, r in _one_row_per_case(df, keys).iterrows():
            n = int(r.starts)
            lines.append(
                f"| {_label(r, keys)} | {r.rms_in01_mm:.4f} | "
                f"{r.best_in:g} / {r.best_in_after:g} | "
                f"{r.rms_best_mm:.4f} / {r.rms_best_after_mm:.4f} | "
                f"{r.rms_aafc_median_mm:.4f} / {r.rms_aafc_worst_mm:.4f} | "
                f"{r.rms_aafc_after_median_mm:.4f} / {r.rms_aafc_after_worst_mm:.4f} "
                f"(IN0 {r.worst_start_after:g}) | "
                f"{r.ratio_worst:.2f} / {r.ratio_after_worst:.2f} | "
                f"{int(r.within)}/{n} / {int(r.within_after)}/{n} | "
                f"{r.in_final:.3f} | {r.conv_max_s:.3f} | "
                f"{_mm(r.rms_ideal_mm)} / {_mm(r.rms_ideal_after_mm)} |")
    return "\n".join(lines)


def criterion_table(summaries: dict[str, Any]) -> str:
    """One row per case set: the cases that meet the criterion (``meets_criterion``), the
    adaptive runs within 20 % of the best fixed IN after the start transient and over the whole
    run, the diverged adaptive runs, and the worst case's ratio after 0.5 s."""
    lines = [
        "| case set | cases meeting the criterion | runs within 20 %, after 0.5 s | "
        "runs within 20 %, 5 s | adaptive diverged | worst / best after 0.5 s (case, start) |",
        "|---|---|---|---|---|---|",
    ]
    for name, df in summaries.items():
        keys = CASE_SETS[name].keys
        d = _one_row_per_case(df, keys)
        w = worst_cases(d, 1).iloc[0]
        lines.append(
            f"| {name} | {int(d.meets.sum())} of {len(d)} | {int(d.within_after.sum())} of "
            f"{int(d.starts.sum())} | {int(d.within.sum())} of {int(d.starts.sum())} | "
            f"{int(d.aafc_diverged.sum())} | {w.ratio_after_worst:.2f} ({_label(w, keys)}, "
            f"IN0 {w.worst_start_after:g}) |")
    return "\n".join(lines)


def _curves(ax: Any, x: Any, df: Any, log_x: bool = False) -> None:
    ax.plot(x, df["rms_in01_mm"], "o-", label="FLRAC-AFC, IN = 0.1 (paper)")
    ax.plot(x, df["rms_best_mm"], "s-", label="FLRAC-AFC, best fixed IN of the sweep")
    ax.plot(x, df["rms_aafc_median_mm"], "^-", label="FLRAC-AAFC (online IN), median start")
    ax.plot(x, df["rms_aafc_worst_mm"], "v--", label="FLRAC-AAFC, worst start IN")
    ax.plot(x, df["rms_ideal_mm"], "k:", label="model-based combination (ideal)")
    ax.set_yscale("log")
    if log_x:
        ax.set_xscale("log")
    ax.set_ylabel("RMS position error [mm]")
    ax.grid(True, which="both", alpha=0.3)


def sweep_figures(summaries: dict[str, Any], out: Path) -> list[Path]:
    """error_vs_payload.png, error_vs_frequency.png (with the back-off when its summary is
    there) and error_vs_frequency_rac.png (when the rac summary is there) in ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    if "payload" in summaries:
        df = summaries["payload"]
        fig, ax = plt.subplots(figsize=(7, 4.5))
        _curves(ax, df[_PAY], df)
        ax.set_xlabel("payload on the platform [kg] (8 kg = +100 %), harmonic 20 sin 50t N m")
        ax.legend(fontsize=8)
        fig.tight_layout()
        paths.append(out / "error_vs_payload.png")
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
    if "disturbance" in summaries:
        df = summaries["disturbance"]
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
        for ax, amp in zip(axes, (20.0, 40.0), strict=True):
            d = df[np.isclose(df[_AMP], amp)].sort_values(_OM)
            _curves(ax, d[_OM], d, log_x=True)
            ax.set_xlabel(f"disturbance frequency [rad/s], {amp:g} N m on joint 1")
        if "backoff_frequency" in summaries:  # the back-off (aafc_backoff), the 20 N m cases
            b = summaries["backoff_frequency"]
            b = b[np.isclose(b[_AMP], 20.0)].sort_values(_OM)
            axes[0].plot(b[_OM], b["rms_aafc_median_mm"], "^-", color="tab:purple",
                         label="FLRAC-AAFC with back-off, median start")
            axes[0].plot(b[_OM], b["rms_aafc_worst_mm"], "v--", color="tab:purple",
                         label="FLRAC-AAFC with back-off, worst start")
        axes[0].legend(fontsize=7)
        fig.tight_layout()
        paths.append(out / "error_vs_frequency.png")
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
    if "rac" in summaries:  # the ablation: the linear outer loop
        d = summaries["rac"].sort_values(_OM)
        fig, ax = plt.subplots(figsize=(7, 4.5))
        ax.plot(d[_OM], d["rms_in01_mm"], "o-", label="RAC-AFC, IN = 0.1")
        ax.plot(d[_OM], d["rms_best_mm"], "s-", label="RAC-AFC, best fixed IN of the sweep")
        ax.plot(d[_OM], d["rms_aafc_median_mm"], "^-", label="RAC-AAFC (online IN), median start")
        ax.plot(d[_OM], d["rms_aafc_worst_mm"], "v--", label="RAC-AAFC, worst start IN")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("disturbance frequency [rad/s], 20 N m on joint 1")
        ax.set_ylabel("RMS position error [mm]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        paths.append(out / "error_vs_frequency_rac.png")
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
    return paths


#: the contraction tuner's start options (first stairs, pooled measurement, first growth;
#: docs/adaptive-afc.md): the controller's defaults, which the study's aafc_* specs and the IN
#: figure run with; the back-off specs turn them off (START_OPTIONS_OFF)
START_OPTIONS: dict[str, Any] = {"aafc_start_stair_samples": 4, "aafc_pool_forgetting": 0.95,
                                 "aafc_start_step_factor": 2.0}
START_OPTIONS_OFF: dict[str, Any] = {"aafc_start_stair_samples": 6, "aafc_pool_forgetting": 0.0,
                                     "aafc_start_step_factor": 0.0}


def inertia_path_figure(out: Path, starts: Sequence[float] = (0.05, 0.1, 0.4, 1.0),
                        payload: float = 0.0,
                        overrides: dict[str, Any] | None = None) -> Path:
    """inertia_vs_eig.png: the online IN over time from several starting INs (harmonic, 5 s)
    against the eigenvalues of the plant's M along the path and the bound 2 lambda_min; the
    tuner with ``overrides`` (default: none, the controller's defaults, as the specs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rrr3_model.model import Rrr3Model

    from .closed_loop import run_closed_loop
    from .scenario import resolve

    over = {"plant_robot_overrides": {"payload_mass": payload,
                                      "payload_inertia": payload / 8.0 * 0.0817}}
    fig, ax = plt.subplots(figsize=(8, 4.5))
    eig: np.ndarray | None = None
    t_e = np.zeros(0)
    for s in starts:
        sc = resolve(dict(mode="flrac_aafc", disturbance="harmonic",
                          controller_overrides={**(overrides or {}), "afc_inertia": s},
                          **over))
        tr, _ = run_closed_loop(sc)
        est = tr.inertia_estimate
        assert est is not None, "an adaptive mode records its IN"
        ax.plot(tr.t, est[:, 0], lw=0.8, label=f"online IN, start {s:g}")
        if eig is None:
            model = Rrr3Model(sc.plant_robot)
            idx = np.arange(0, len(tr.t), 10)
            masses: list[Any] = [model.joint_space_dynamics(tr.actual_pose[k],
                                                             tr.actual_velocity[k])[0]
                                 for k in idx]
            eig = np.array([np.linalg.eigvalsh(m) for m in masses])
            t_e = tr.t[idx]
    assert eig is not None, "no starting IN"
    for i in range(3):
        ax.plot(t_e, eig[:, i], "k-", lw=1.2, alpha=0.6,
                label="eigenvalues of M along the path" if i == 0 else None)
    ax.plot(t_e, 2 * eig[:, 0], "r--", lw=1.2, label="2 lambda_min(M): TDE stability bound")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[kg m^2]")
    ax.set_ylim(0, 1.6)
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "inertia_vs_eig.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


#: the paper case's four runs of the diagonal tuner's comparison: (label, payload [kg], the
#: acceleration sensor); harmonic 20 sin 50t on joint 1, 5 s
PAPER_CASES: tuple[tuple[str, float, str], ...] = (
    ("nominal, exact", 0.0, "exact"), ("nominal, finite difference", 0.0, "finite_difference"),
    ("+100 % payload, exact", 8.0, "exact"),
    ("+100 % payload, finite difference", 8.0, "finite_difference"))
#: the fixed INs of the paper-case comparison: the fine grid and 0.7
PAPER_FIXED: tuple[float, ...] = FIXED_GRID + (0.7,)
#: the starting INs of the adaptive runs (the specs')
STARTS: tuple[float, ...] = (0.05, 0.1, 0.6, 0.7, 1.0)


def _paper_scenario(payload: float, acceleration: str, mode: str,
                    controller: dict[str, Any]) -> dict[str, Any]:
    """The scenario keys of a paper-case run (harmonic, payload in the plant only)."""
    return dict(mode=mode, disturbance="harmonic", controller_overrides=controller,
                plant_robot_overrides={"payload_mass": payload,
                                       "payload_inertia": payload / 8.0 * 0.0817},
                sensor_overrides={"acceleration": acceleration})


def paper_case_rows() -> Any:
    """The paper case's comparison (PAPER_CASES, the fast engine): per case the model-based ideal,
    the fixed INs PAPER_FIXED, and the scalar and the diagonal tuner from every start; one row
    per run (case, kind, IN or start, RMS after 0.5 s and over the run [m], diverged, the
    median IN per joint over the last 0.5 s)."""
    import pandas as pd

    from .closed_loop import run_closed_loop

    rows = []
    for label, payload, acc in PAPER_CASES:
        runs: list[tuple[str, float, str, dict[str, Any]]] = [
            ("ideal", math.nan, "flrac_afc", {"afc_combination": "model_based"})]
        runs += [("fixed", c, "flrac_afc", {"afc_inertia": c}) for c in PAPER_FIXED]
        runs += [(est, c, "flrac_aafc", {"afc_inertia": c, "aafc_estimator": est})
                 for est in ("contraction", "diagonal") for c in STARTS]
        for kind, c, mode, ctl in runs:
            tr, m = run_closed_loop(_paper_scenario(payload, acc, mode, ctl))
            final = (np.median(tr.inertia_estimate[tr.t >= tr.t[-1] - 0.5], axis=0)
                     if tr.inertia_estimate is not None and kind != "fixed"
                     and kind != "ideal" else np.full(3, math.nan))
            rows.append(dict(case=label, kind=kind, inertia=c, after=m[AFTER], whole=m[_WHOLE],
                             diverged=bool(m["diverged"]), final_1=final[0], final_2=final[1],
                             final_3=final[2]))
    return pd.DataFrame(rows)


def paper_case_table(rows: Any) -> str:
    """The markdown table of ``paper_case_rows``: per case the ideal, the best fixed IN (after
    0.5 s), the scalar and the diagonal tuner (median and worst start after 0.5 s, the median
    start's final IN per joint) and the ratios to the ideal."""
    head = ("| case | model-based ideal [mm] | best fixed IN (c) [mm] | scalar tuner: median / "
            "worst start [mm] | diagonal tuner: median / worst start [mm] | diagonal final IN "
            "(median start) [kg m^2] | diagonal / ideal: median / worst | diverged |\n"
            "|---|---|---|---|---|---|---|---|\n")
    out = []
    for label, _, _ in PAPER_CASES:
        r = rows[rows.case == label]
        ideal = float(r[r.kind == "ideal"].after.iloc[0])
        fixed = r[(r.kind == "fixed") & ~r.diverged]
        best = fixed.loc[fixed.after.idxmin()]
        cells = []
        for kind in ("contraction", "diagonal"):
            a = r[r.kind == kind].sort_values("after")
            cells.append((float(a.after.median()), float(a.after.max()), a))
        (sm, sw, _), (dm, dw, d) = cells
        mid = d.iloc[len(d) // 2]
        fin = ", ".join(f"{mid[f'final_{j}']:.2f}" for j in (1, 2, 3))
        div = int(r[r.kind.isin(("contraction", "diagonal"))].diverged.sum())
        out.append(f"| {label} | {1e3 * ideal:.4f} | {1e3 * best.after:.4f} ({best.inertia:g}) "
                   f"| {1e3 * sm:.4f} / {1e3 * sw:.4f} | {1e3 * dm:.4f} / {1e3 * dw:.4f} "
                   f"| {fin} | {dm / ideal:.2f} / {dw / ideal:.2f} | {div} |")
    return head + "\n".join(out)


def diagonal_path_figure(out: Path, starts: Sequence[float] = (0.1, 0.6)) -> Path:
    """inertia_diagonal.png: the diagonal tuner's IN per joint over time (the paper case, from
    ``starts``) against M's diagonal M_ii along the path, with the scalar tuner's c and the
    scalar bound 2 lambda_min(M)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rrr3_model.model import Rrr3Model

    from .closed_loop import run_closed_loop
    from .scenario import resolve

    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    colors = ("C0", "C1", "C2", "C3")
    diag: np.ndarray | None = None
    lam = np.zeros(0)
    t_m = np.zeros(0)
    for n, s in enumerate(starts):
        sc = resolve(_paper_scenario(0.0, "exact", "flrac_aafc",
                                     {"afc_inertia": s, "aafc_estimator": "diagonal"}))
        tr, _ = run_closed_loop(sc)
        scalar, _ = run_closed_loop(_paper_scenario(0.0, "exact", "flrac_aafc",
                                                    {"afc_inertia": s}))
        est, est_c = tr.inertia_estimate, scalar.inertia_estimate
        assert est is not None and est_c is not None, "an adaptive mode records its IN"
        for j, ax in enumerate(axes):
            ax.plot(tr.t, est[:, j], color=colors[n], lw=0.9, label=f"diagonal tuner, start {s:g}")
            ax.plot(scalar.t, est_c[:, 0], color=colors[n], lw=0.7, ls=":",
                    label=f"scalar tuner c, start {s:g}")
        if diag is None:
            model = Rrr3Model(sc.plant_robot)
            idx = np.arange(0, len(tr.t), 10)
            masses = [model.joint_space_dynamics(tr.actual_pose[k], tr.actual_velocity[k])[0]
                      for k in idx]
            diag = np.array([np.diag(m) for m in masses])
            lam = np.array([np.linalg.eigvalsh(m)[0] for m in masses])
            t_m = tr.t[idx]
    assert diag is not None, "no starting IN"
    for j, ax in enumerate(axes):
        ax.plot(t_m, diag[:, j], "k-", lw=1.3, label=f"M_{j + 1}{j + 1} along the path")
        ax.plot(t_m, 2 * lam, "r--", lw=1.0, label="2 lambda_min(M): bound of c I")
        ax.set_ylabel(f"joint {j + 1} [kg m^2]")
        ax.set_ylim(0, 1.2)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right", ncol=2)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("IN per joint (20 sin 50t, nominal, exact sensors) against M's diagonal",
                 fontsize=10)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "inertia_diagonal.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


#: the hindsight oracle's cases: those of the study's five main specs (a case in several specs
#: once), and the starts where the tuner misses the criterion (docs/adaptive-afc.md)
ORACLE_SPECS: tuple[str, ...] = ("aafc_payload", "aafc_frequency_20", "aafc_frequency_40",
                                 "aafc_undisturbed", "aafc_sensors")
ORACLE_STARTS: tuple[float, ...] = (0.05, 0.1)
#: the schedule reference's samples at the start before the jump to the best fixed IN (beyond
#: the argument: what the criterion would need)
ORACLE_STEPS: tuple[int, ...] = (4, 8, 12)
#: the climb's targets of the best climb (the fixed INs near the bound)
ORACLE_TARGETS: tuple[float, ...] = (0.5, 0.55, 0.6, 0.65, 0.7)


_OracleCase = tuple[str, str, dict[str, Any], dict[float, dict[str, Any]]]


def _oracle_runs(specs: Sequence[str]) -> list[_OracleCase]:
    """(spec, case label, the flrac_afc scenario fields, {start: flrac_aafc fields}) per case of
    ``specs`` (a spec's runs but the mode and the IN; a case in several specs once per spec, as
    the study counts it: the paper case is in three)."""
    import copy

    from .sweep import load_sweep_spec, sweep_runs

    cases: dict[tuple[str, str], _OracleCase] = {}
    for name in specs:
        for r in sweep_runs(load_sweep_spec(name)):
            f = r["scenario"]
            sw = {k.split(".")[-1]: v for k, v in r["swept"].items() if k not in ("mode", _IN)}
            label = ", ".join(f"{k} {v}" for k, v in sw.items()) or "-"
            _, _, fixed, starts = cases.setdefault((name, label), (name, label, {}, {}))
            if f["mode"] == "flrac_afc" and not fixed:
                fixed.update(copy.deepcopy(f))
            elif f["mode"] == "flrac_aafc":
                starts[float(f["controller_overrides"]["afc_inertia"])] = f
    return list(cases.values())


def _with(fields: dict[str, Any], **controller: Any) -> dict[str, Any]:
    import copy

    g = copy.deepcopy(fields)
    g.setdefault("controller_overrides", {}).update(controller)
    return g


def _metrics_of(runs: list[dict[str, Any]], workers: int) -> list[tuple[float, float, bool]]:
    """(RMS after 0.5 s [m], RMS over the run [m], diverged) of each scenario (fields) of
    ``runs``, in order: ``sweep.run_sweep_row`` (the fast engine), in ``workers`` processes."""
    import concurrent.futures

    from .sweep import run_sweep_row

    rows = [{"run_index": i, "run_id": str(i), "swept": {}, "scenario": f}
            for i, f in enumerate(runs)]
    if workers <= 1:
        out = [run_sweep_row(r) for r in rows]
    else:
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers) as pool:
            out = list(pool.map(run_sweep_row, rows))
    return [(math.nan if o[AFTER] is None else float(o[AFTER]),
             math.nan if o[_WHOLE] is None else float(o[_WHOLE]), bool(o["diverged"]))
            for o in out]


def oracle_rows(specs: Sequence[str] = ORACLE_SPECS, starts: Sequence[float] = ORACLE_STARTS,
                fixed: Sequence[float] = PAPER_FIXED, steps: Sequence[int] = ORACLE_STEPS,
                targets: Sequence[float] = ORACLE_TARGETS, workers: int = 1) -> Any:
    """The hindsight oracle against the tuner (docs/adaptive-afc.md, "The oracle after 0.5 s"):
    per case of ``specs`` (``_oracle_runs``) the fixed INs ``fixed`` (flrac_afc), the best of
    them after 0.5 s, and from each start of ``starts``: the tuner (the spec's flrac_aafc run),
    the ``climb`` reference to that best IN (the fastest climb the contraction argument admits,
    told where to stop: the first stair of stair_samples at the start, then x the first growth
    per start_stair_samples samples), the best climb over the targets ``targets``
    (``climb_best``, its target ``climb_best_in``) and the ``schedule`` reference that jumps to the
    best IN after each K of ``steps`` samples. One row per (case, start); RMS in m, after 0.5 s
    (``<kind>_after``) and over the run (``<kind>_whole``), the diverged runs of the tuner, the
    climb and the schedules (``diverged``; a climb to another target may diverge, it is then
    not the best). The compiled loop runs them all (estimator_kernel); ``workers`` > 1: in a
    process pool."""
    import pandas as pd

    cases = _oracle_runs(specs)
    first: list[dict[str, Any]] = []
    for _, _, f, st in cases:
        first += [_with(f, afc_inertia=c) for c in fixed]
        first += [st[s] for s in starts]
    m1 = iter(_metrics_of(first, workers))
    plan: list[tuple[dict[str, Any], list[tuple[str, dict[str, Any]]]]] = []
    for spec, label, _, st in cases:
        fx = {c: next(m1) for c in fixed}
        tuner = {s: next(m1) for s in starts}
        ok = {c: v for c, v in fx.items() if not v[2] and v[0] == v[0]}
        best = min(ok, key=lambda c: ok[c][0])
        for s in starts:
            rec: dict[str, Any] = {
                "spec": spec, "case": label, "start": s, "best_in": best,
                "best_after": ok[best][0], "best_whole": ok[best][1],
                "tuner_after": tuner[s][0], "tuner_whole": tuner[s][1],
                "tuner_diverged": tuner[s][2]}
            runs = [("climb", _with(st[s], aafc_estimator="climb", aafc_schedule_inertia=best))]
            runs += [(f"climb_to_{c:g}", _with(st[s], aafc_estimator="climb",
                                               aafc_schedule_inertia=c)) for c in targets]
            runs += [(f"schedule_{k}", _with(st[s], aafc_estimator="schedule",
                                             aafc_schedule_steps=k, aafc_schedule_inertia=best))
                     for k in steps]
            plan.append((rec, runs))
    m2 = iter(_metrics_of([f for _, runs in plan for _, f in runs], workers))
    out = []
    for rec, runs in plan:
        div = int(rec.pop("tuner_diverged"))
        climbs: dict[float, float] = {}
        for kind, _ in runs:
            after, whole, diverged = next(m2)
            if kind.startswith("climb_to_"):  # a target past the bound may diverge
                climbs[float(kind.removeprefix("climb_to_"))] = math.inf if diverged else after
            else:
                div += int(diverged)
                rec[f"{kind}_after"], rec[f"{kind}_whole"] = after, whole
        c_best = min(climbs, key=lambda c: climbs[c])
        rec.update(climb_best_after=climbs[c_best], climb_best_in=c_best, diverged=div)
        for kind in ("tuner", "climb", "climb_best", *(f"schedule_{k}" for k in steps)):
            rec[f"{kind}_ratio"] = rec[f"{kind}_after"] / rec["best_after"]
        out.append(rec)
    return pd.DataFrame(out)


def oracle_table(rows: Any, only_missed: bool = True) -> str:
    """The markdown table of ``oracle_rows`` (mm, after 0.5 s; ratios to the best fixed IN): the
    rows where the tuner misses the criterion (``only_missed``; else all), worst tuner first,
    then the counts within WITHIN of all rows."""
    steps = sorted(int(c.split("_")[1]) for c in rows.columns
                   if c.startswith("schedule_") and c.endswith("_ratio"))
    head = ("| case | start | tuner [mm] | oracle climb [mm] | best climb (target) [mm] | "
            "best fixed (IN) [mm] | tuner / best | oracle / best | best climb / best | "
            + " | ".join(f"jump at K = {k} / best" for k in steps) + " |\n"
            + "|---" * (9 + len(steps)) + "|\n")
    sel = rows[rows.tuner_ratio > WITHIN] if only_missed else rows
    lines = []
    for _, r in sel.sort_values("tuner_ratio", ascending=False).iterrows():
        lines.append(
            f"| {r.case} ({r.spec}) | {r.start:g} | {1e3 * r.tuner_after:.4f} | "
            f"{1e3 * r.climb_after:.4f} | {1e3 * r.climb_best_after:.4f} "
            f"({r.climb_best_in:g}) | {1e3 * r.best_after:.4f} ({r.best_in:g}) | "
            f"{r.tuner_ratio:.2f} | {r.climb_ratio:.2f} | {r.climb_best_ratio:.2f} | "
            + " | ".join(f"{r[f'schedule_{k}_ratio']:.2f}" for k in steps) + " |")
    n = len(rows)
    counts = ", ".join(
        f"{name} {int((rows[f'{col}_ratio'] <= WITHIN).sum())}"
        for name, col in (("tuner", "tuner"), ("oracle climb", "climb"),
                          ("best climb", "climb_best"),
                          *((f"jump at K = {k}", f"schedule_{k}") for k in steps)))
    return (head + "\n".join(lines) + f"\n\nwithin {WITHIN:g} x of the best fixed IN after "
            f"0.5 s, of {n} runs: {counts}; diverged {int(rows.diverged.sum())}")


def main(argv: Sequence[str] = ()) -> int:
    """The command line of the module docstring: the tables on stdout (and --table), the
    criterion per case set and its worst cases, the figures (--no-figures: none)."""
    ap = argparse.ArgumentParser(prog="python -m rrr3_study.adaptive_afc_study")
    ap.add_argument("sweeps", type=Path)
    ap.add_argument("figures", type=Path)
    ap.add_argument("--table", type=Path, default=None)
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--paper-case", action="store_true",
                    help="only the paper case's comparison of the diagonal tuner (its own runs; "
                         "the sweeps folder is not read) and its figure")
    ap.add_argument("--oracle", action="store_true",
                    help="only the hindsight oracle against the tuner (oracle_rows: its own runs; "
                         "the sweeps folder is not read); --table writes its table")
    ap.add_argument("--workers", type=int, default=1, help="local processes of --oracle")
    args = ap.parse_args(list(argv))
    if args.oracle:
        rows = oracle_rows(workers=args.workers)
        print(oracle_table(rows))
        if args.table:
            rows.to_csv(args.table.with_suffix(".csv"), index=False)
            args.table.write_text(oracle_table(rows) + "\n")
        return 0
    if args.paper_case:
        print(paper_case_table(paper_case_rows()))
        if not args.no_figures:
            print(f"figure {diagonal_path_figure(args.figures)}")
        return 0
    summaries = {}
    tables = {}
    for name, cs in CASE_SETS.items():
        if not all((args.sweeps / n / "sweep.parquet").exists()
                   for n in cs.rows + (cs.adaptive_rows or ()) + cs.grid):
            print(f"{name}: not all of its sweeps are in {args.sweeps}: left out")
            continue
        ideal = _read(args.sweeps, cs.ideal) if cs.ideal is not None else None
        summaries[name] = case_summary(case_rows(args.sweeps, cs), ideal, cs.keys,
                                       cs.fixed_mode, cs.adaptive_mode)
        tables[name] = markdown_table({name: summaries[name]})
    table = "\n\n".join(f"{name}:\n\n{t}" for name, t in tables.items())
    if summaries:
        table += "\n\ncriterion:\n\n" + criterion_table(summaries)
    print(table)
    for name, df in summaries.items():
        print(f"{name}: {len(df)} cases, meeting the criterion {int(df.meets.sum())}; AAFC runs "
              f"within 20 % after 0.5 s {int(df.within_after.sum())} of {int(df.starts.sum())} "
              f"(better {int(df.better_after.sum())}), over the whole run "
              f"{int(df.within.sum())} (better {int(df.better.sum())}); "
              f"AAFC diverged {int(df.aafc_diverged.sum())}, fixed "
              f"diverged {int(df.fixed_diverged.sum())}; worst ratio after 0.5 s "
              f"{df.ratio_after_worst.max():.2f}, whole run {df.ratio_worst.max():.2f}; "
              f"convergence max {df.conv_max_s.max():.3f} s")
        for _, r in worst_cases(df[~df.meets], 3).iterrows():
            print(f"  misses: {_label(r, CASE_SETS[name].keys)}: after 0.5 s "
                  f"{r.rms_aafc_after_worst_mm:.4f} mm (start {r.worst_start_after:g}) against "
                  f"{r.rms_best_after_mm:.4f} (IN {r.best_in_after:g}), "
                  f"{r.ratio_after_worst:.2f} x; {int(r.within_after)} of {int(r.starts)} "
                  f"starts within")
    if args.table:
        args.table.write_text(table + "\n")
    if not args.no_figures:
        for p in sweep_figures(summaries, args.figures):
            print(f"figure {p}")
        print(f"figure {inertia_path_figure(args.figures)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""The golden regression: the reproduction table (the paper's six runs), the demo row and points of
the shipped robustness and adaptive-AFC sweeps, run ROS-free with each engine, equal to the values
pinned in tests/golden/*.json at 1e-9 relative (integers, booleans, strings and None exactly).

The cases and the comparison are tools/regen_golden.py's; ``make golden`` regenerates the files
when a change of the numbers is meant (and prints what changed)."""

import json
import math

import pytest
from regen_golden import (
    ENGINES,
    GOLDEN_DIR,
    GROUPS,
    PAPER_MODES,
    RTOL,
    case_ids,
    differences,
    load_golden,
    pinned,
    run_case,
)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("group, name", case_ids(), ids=[f"{g}:{n}" for g, n in case_ids()])
def test_the_run_equals_its_golden_values(group: str, name: str, engine: str) -> None:
    """The case, run by the engine asked for (no fallback: it covers every case), gives its
    file's record (scenario, steps, metrics)."""
    golden = load_golden(group)["cases"][name]
    record = run_case(GROUPS[group][1][name], engine)
    assert record["ran"] == {"engine": engine, "engine_fallback": ""}, record["ran"]
    diff = differences(golden, pinned(record))
    assert not diff, f"{group}: {name} ({engine}) departs from tests/golden:\n" + "\n".join(diff)


def test_the_files_hold_exactly_the_cases() -> None:
    """One file per group, its cases those of regen_golden (no stale or missing case), at RTOL;
    no other file in tests/golden/."""
    assert sorted(p.name for p in GOLDEN_DIR.iterdir()) == sorted(f"{g}.json" for g in GROUPS)
    for group, (about, cases) in GROUPS.items():
        doc = load_golden(group)
        assert doc["about"] == about and doc["rtol"] == RTOL, group
        assert list(doc["cases"]) == list(cases), group


def test_the_reproduction_cases_are_the_reproductions_runs() -> None:
    """The reproduction group is reproduce's modes x the paper's disturbances."""
    from rrr3_bringup.reproduce import MODES
    from rrr3_study.closed_loop import PAPER_DISTURBANCES

    assert tuple(MODES) == PAPER_MODES
    assert sorted(GROUPS["reproduction"][1]) == sorted(
        f"{m}/{d}" for m in MODES for d in PAPER_DISTURBANCES
    )


def test_the_golden_values_are_not_trivial() -> None:
    """The pinned runs ran (5000 steps of the path, or a divergence stop) and differ from each
    other: a table of copies or zeros would pass the comparison vacuously."""
    rms = []
    for group in GROUPS:
        for name, rec in load_golden(group)["cases"].items():
            m = rec["metrics"]
            assert rec["steps"] > 0 and math.isfinite(m["rms_pos_err_m"]), (group, name)
            assert m["diverged"] == (rec["steps"] < rec.get("scenario", {}).get("duration", 5.0)
                                     * 1000), (group, name)
            rms.append(m["rms_pos_err_m"])
    assert min(rms) > 0.0 and len(set(rms)) >= len(rms) - 2  # demo = flrac_afc/harmonic
    repro = load_golden("reproduction")["cases"]
    assert repro["flrac_afc/harmonic"]["metrics"]["dist_est_rms_err_nm"] is not None
    assert repro["rac/harmonic"]["metrics"]["dist_rms_nm"] == pytest.approx(20 / math.sqrt(2),
                                                                            rel=0.01)


@pytest.mark.parametrize(
    "golden, actual, departs",
    [
        (1.0, 1.0 + 0.5 * RTOL, False),
        (1.0, 1.0 + 2.0 * RTOL, True),
        (-3e-6, -3e-6 * (1 + 2 * RTOL), True),
        (0.0, 0.0, False),
        (0.0, 1e-300, True),       # no absolute slack
        (5000, 5000, False),
        (5000, 4999, True),
        (False, False, False),
        (False, 0, True),          # a bool is not a number
        (None, None, False),
        (None, 0.0, True),
        ("", "torque saturated", True),
        ([1.0, 2.0], [1.0, 2.0 * (1 + 2 * RTOL)], True),
        ([1.0, 2.0], [1.0], True),
        ({"a": 1.0}, {"a": 1.0, "b": 2.0}, True),
        ({"a": 1.0, "b": 2.0}, {"a": 1.0}, True),
    ],
)
def test_the_comparison_can_fail(golden: object, actual: object, departs: bool) -> None:
    """Each kind of departure is reported, and a float within RTOL is not."""
    assert bool(differences(golden, actual)) == departs


def test_a_changed_number_in_a_file_is_reported() -> None:
    """A golden record with one metric moved by 1e-8 relative is reported, with its key."""
    group, name = "reproduction", "rac/harmonic"
    golden = json.loads(json.dumps(load_golden(group)["cases"][name]))
    golden["metrics"]["rms_pos_err_m"] *= 1 + 1e-8
    record = run_case(GROUPS[group][1][name], "fast")
    diff = differences(golden, pinned(record))
    assert len(diff) == 1 and diff[0].startswith(".metrics.rms_pos_err_m:"), diff

"""StepSchedule: due times t0 + (k + 1) dt, lateness, deadline misses beyond the tolerance, and
the histogram percentiles (pure core, no ROS)."""

from typing import Any

import numpy as np
import pytest

from rrr3_sim.step_schedule import StepSchedule


def test_a_step_on_time_is_no_miss_and_the_first_step_is_due_one_period_after_t0():
    sc = StepSchedule(dt=1e-3, tolerance=5e-4)
    sc.start(10.0)
    assert sc.due(0) == pytest.approx(10.001) and sc.due(4) == pytest.approx(10.005)
    # every step exactly 0.1 ms after its due time: no miss (the old count, from t0 + k dt, made
    # each of them one period late)
    for k in range(5000):
        assert sc.record(k, sc.due(k) + 1e-4) == pytest.approx(1e-4)
    assert sc.misses == 0 and sc.steps == 5000
    assert sc.percentile(50) == pytest.approx(1e-4, abs=1.01e-6)
    assert sc.summary()["lateness_max_ms"] == pytest.approx(0.1)


def test_misses_count_only_beyond_the_tolerance_and_percentiles_follow_the_data():
    sc = StepSchedule(dt=1e-3, tolerance=5e-4)
    sc.start(0.0)
    rng = np.random.default_rng(7)
    late = rng.uniform(0.0, 1e-3, 10_000)
    late[::1000] = 0.02  # ten 20 ms hiccups
    for k, d in enumerate(late):
        sc.record(k, sc.due(k) + d)
    assert sc.misses == int(np.sum(late > 5e-4))
    for q in (50, 99):
        assert sc.percentile(q) == pytest.approx(np.percentile(late, q), abs=2e-6)
    assert sc.max_lateness == pytest.approx(0.02)
    s: dict[str, Any] = sc.summary()
    assert s["lateness_p99_ms"] < s["lateness_max_ms"] == pytest.approx(20.0)


def test_beyond_the_histogram_range_the_exact_maximum_is_kept():
    sc = StepSchedule(dt=1e-3, tolerance=0.0, max_s=0.01)
    sc.start(0.0)
    sc.record(0, sc.due(0) + 0.5)
    sc.record(1, sc.due(1) - 1e-4)  # early (a timer that fired early): lateness < 0, no miss
    assert sc.misses == 1 and sc.percentile(100) == pytest.approx(0.5)
    assert StepSchedule(1e-3, 0.0).summary() == {"lateness_p50_ms": None, "lateness_p99_ms": None,
                                                 "lateness_max_ms": None}


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="dt > 0"):
        StepSchedule(dt=0.0, tolerance=1e-4)
    with pytest.raises(ValueError, match="tolerance >= 0"):
        StepSchedule(dt=1e-3, tolerance=-1.0)

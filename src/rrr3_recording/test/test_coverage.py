"""coverage (pure): step coverage of a topic, the report's section, the recorder's GapTracker."""

import pytest

from rrr3_recording.coverage import (
    GapTracker,
    coverage_section,
    infer_period_ns,
    step_coverage,
    steps_from_stamps,
)


def test_complete_steps():
    c = step_coverage(range(10), 0, 9)
    assert (c["count"], c["expected"], c["fraction"], c["missing"]) == (10, 10, 1.0, 0)
    assert (
        c["gaps"] == [] and c["gap_count"] == 0 and not c["missing_start"] and c["duplicates"] == 0
    )


def test_gaps_missing_start_duplicates_and_out_of_range():
    steps = [3, 4, 4, 5, 9, 10, 10, 10, 14, 20, 21]  # expected 0..15
    c = step_coverage(steps, 0, 15)
    assert c["gaps"] == [[0, 2], [6, 8], [11, 13], [15, 15]] and c["gap_count"] == 4
    assert c["missing_start"] is True and c["missing"] == 3 + 3 + 3 + 1
    assert c["count"] == 6 and c["fraction"] == pytest.approx(6 / 16)
    assert c["duplicates"] == 3 and c["out_of_range"] == 2


def test_empty_topic_and_default_last():
    c = step_coverage([], 0, 4)
    assert c["count"] == 0 and c["gaps"] == [[0, 4]] and c["missing_start"] and c["fraction"] == 0.0
    assert step_coverage([0, 1, 3])["last"] == 3


def test_section_and_completeness():
    sec = coverage_section({"/a": range(5), "/b": [0, 1, 2, 3, 4, 5, 6]}, 0, 4)
    assert sec["complete"] is True  # /b's steps beyond the range (published ahead) are fine
    assert sec["topics"]["/b"]["out_of_range"] == 2
    sec = coverage_section({"/a": [0, 1, 1, 2]}, 0, 2)
    assert sec["complete"] is False  # a duplicate
    assert coverage_section({"/a": [0, 2]})["last"] == 2


def test_stamps_and_period():
    assert steps_from_stamps([0, 1_000_000, 2_999_999, 5_000_001], 1_000_000) == [0, 1, 3, 5]
    assert infer_period_ns([(0, 0), (5_000_000, 5), (2_000_000, 2)]) == 1_000_000
    assert infer_period_ns([(0, 0)]) is None
    with pytest.raises(ValueError):
        steps_from_stamps([0], 0)


def test_gap_tracker_matches_the_offline_coverage():
    steps = [0, 1, 2, 5, 6, 6, 3, 7, 12, 13]
    g = GapTracker(0)
    new = [gap for gap in (g.add(k) for k in steps) if gap]
    assert new == [[3, 4], [8, 11]]
    s = g.summary()
    assert s["highest"] == 13 and s["missing"] == 6 and s["gap_count"] == 2 and s["repeats"] == 2
    assert s["count"] == len(steps)
    late = GapTracker(0)
    assert late.add(40) == [0, 39]  # a recording that starts late: the start is a gap


def test_step_coverage_learns_dt_places_early_stamps_and_reports_gaps_as_they_open():
    from rrr3_recording.coverage import StepCoverage

    cov = StepCoverage()
    cov.watch("/clock")
    cov.watch("/cmd")
    assert cov.add("/clock", 0, None) == [] and cov.add("/clock", 3_000_000, None) == []
    assert cov.period_ns is None                           # buffered: dt not known yet
    assert cov.add("/cmd", 0, 0) == []                     # step 0 tells no dt
    gaps = cov.add("/cmd", 2_000_000, 2)                   # dt = 1 ms: the buffer is placed
    assert cov.period_ns == 1_000_000
    assert [(g.topic, g.first, g.last) for g in gaps] == [("/clock", 1, 2), ("/cmd", 1, 1)]
    assert (gaps[1].topic_gaps, gaps[1].topic_missing, gaps[1].gaps_seen) == (1, 1, 2)
    assert cov.add("/clock", 5_000_000, None)[0].describe() == (
        "/clock: steps 4..4 missing (1 messages; 2 gaps, 3 steps missing on this topic; "
        "3 gaps in all)")
    summary = cov.summary()
    assert summary["period_ns"] == 1_000_000 and summary["gaps"] == 3 and summary["missing"] == 4
    assert list(summary["topics"]) == ["/clock", "/cmd"]
    assert summary["topics"]["/clock"]["gaps"] == [[1, 2], [4, 4]]
    cov.watch("/quiet")
    assert "/quiet" not in cov.summary()["topics"]         # no message yet: not listed


def test_step_coverage_keeps_at_most_early_limit_stamps_before_dt_is_known():
    from rrr3_recording.coverage import StepCoverage

    cov = StepCoverage()
    cov.EARLY_LIMIT = 3
    cov.watch("/clock")
    cov.watch("/cmd")
    for k in range(5):
        cov.add("/clock", k * 1_000_000, None)
    cov.add("/cmd", 1_000_000, 1)
    assert cov.trackers["/clock"].count == 3                # the two beyond the limit untracked

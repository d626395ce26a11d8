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


def test_per_sample_coverage_counts_the_samples_only():
    every = 4
    c = step_coverage(range(0, 41, every), 0, 40, every)      # samples 0, 4 ... 40
    assert (c["every"], c["expected"], c["count"], c["missing"], c["gaps"]) == (4, 11, 11, 0, [])
    # one sample removed: exactly that gap; a step off the samples is neither a gap nor counted
    steps = [k for k in range(0, 41, every) if k != 20] + [21]
    c = step_coverage(steps, 0, 40, every)
    assert c["gaps"] == [[20, 20]] and c["missing"] == 1 and c["gap_count"] == 1
    assert c["off_sample"] == 1 and c["count"] == 10 and c["fraction"] == pytest.approx(10 / 11)
    # a range whose ends are no samples: only the samples inside are expected
    c = step_coverage([4, 8], 1, 11, every)
    assert (c["expected"], c["missing"], c["missing_start"]) == (2, 0, False)
    assert step_coverage([8], 0, 8, every)["gaps"] == [[0, 4]]
    with pytest.raises(ValueError):
        step_coverage([0], 0, 0, 0)


def test_a_section_counts_each_topic_at_its_own_stride():
    sec = coverage_section({"/state": range(0, 49, 4), "/clock": range(51)}, 0, 48,
                           {"/state": 4})
    assert sec["complete"] is True
    assert sec["topics"]["/state"]["expected"] == 13 and sec["topics"]["/clock"]["expected"] == 49
    sec = coverage_section({"/state": [0, 4, 12], "/clock": range(13)}, 0, 12, {"/state": 4})
    assert sec["complete"] is False and sec["topics"]["/state"]["gaps"] == [[8, 8]]
    # the same steps counted per plant step: what a sampled-data run is not
    assert coverage_section({"/state": range(0, 13, 4)}, 0, 12)["topics"]["/state"]["missing"] == 9


def test_sample_every_is_the_divisor_of_the_samples_steps():
    from rrr3_recording.coverage import sample_every

    assert sample_every(range(0, 100, 4)) == 4
    assert sample_every([0, 8, 12, 20]) == 4       # a sample lost: still 4
    assert sample_every([0, 1, 2]) == 1 and sample_every([0]) is None and sample_every([]) is None


def test_gap_tracker_at_a_stride_and_restrided():
    g = GapTracker(0, 4)
    assert [g.add(k) for k in (0, 4, 5, 12)] == [None, None, None, [8, 8]]
    assert (g.missing, g.gap_count, g.off_sample, g.repeats) == (1, 1, 1, 0)
    # a stride found too coarse: steps 8, 16, 32 seen at stride 8, then recounted at 4
    g = GapTracker(0, 8)
    for k in (8, 16, 32):
        g.add(k)
    assert g.gaps == [[0, 0], [24, 24]] and g.missing == 2
    assert g.restride(4) == [[0, 4], [12, 12], [20, 28]]
    assert (g.missing, g.gap_count, g.every) == (6, 3, 4)
    assert g.add(36) is None and g.add(44) == [40, 40]
    # the recount equals the offline coverage of the same steps at the new stride
    offline = step_coverage([8, 16, 32, 36, 44], 0, 44, 4)
    assert offline["gaps"] == g.gaps and offline["missing"] == g.missing
    with pytest.raises(ValueError):
        g.restride(3)


def test_step_coverage_learns_the_stride_from_the_samples_own_topics():
    from rrr3_recording.coverage import StepCoverage

    cov = StepCoverage()
    cov.watch("/actuators/state", sampled=True, source=True)
    cov.watch("/actuators/command", sampled=True)
    cov.watch("/clock")
    assert cov.add("/actuators/state", 0, 0) == [] and cov.add("/clock", 0, None) == []
    assert cov.add("/actuators/command", 0, 0) == []
    # a stray command's step does not set the stride; it waits like the rest
    assert cov.add("/actuators/command", 7_000_000, 7) == [] and cov.every is None
    assert cov.period_ns == 1_000_000
    for k in (1, 2, 3, 4):
        assert cov.add("/clock", k * 1_000_000, None) == []
    assert cov.add("/actuators/state", 4_000_000, 4) == [] and cov.every == 4
    assert cov.trackers["/actuators/command"].off_sample == 1     # step 7 placed: no sample
    # samples 8 and 12 complete; sample 16 lost on the state topic: exactly that gap
    for k in (4, 8, 12, 16, 20):
        cov.add("/actuators/command", k * 1_000_000, k)
    gaps = []
    for k in (8, 12, 20):
        gaps += cov.add("/actuators/state", k * 1_000_000, k)
    assert [(g.topic, g.first, g.last, g.every) for g in gaps] == [
        ("/actuators/state", 16, 16, 4)]
    assert gaps[0].describe().startswith(
        "/actuators/state: samples at steps 16..16 (every 4) missing (1 messages;")
    s = cov.summary()
    assert s["sample_every"] == 4 and s["topics"]["/actuators/command"]["gap_count"] == 0
    assert s["topics"]["/clock"]["every"] == 1 and s["topics"]["/clock"]["missing"] == 0


def test_step_coverage_restrides_when_the_first_sample_was_lost():
    from rrr3_recording.coverage import StepCoverage

    cov = StepCoverage()
    cov.watch("/actuators/state", sampled=True, source=True)
    for k in (0, 8):                                 # sample 4 lost: the stride looks like 8
        cov.add("/actuators/state", k * 1_000_000, k)
    assert cov.every == 8 and cov.summary()["missing"] == 0
    gaps = cov.add("/actuators/state", 12_000_000, 12)   # 12: the samples are every 4
    assert cov.every == 4 and [(g.first, g.last) for g in gaps] == [(4, 4)]
    assert cov.summary()["missing"] == 1 and cov.summary()["gaps"] == 1


def test_the_live_coverage_equals_the_offline_one_at_the_learnt_stride():
    """Random sampled-data recordings (strides 1..10, losses from none to most, restrides and
    more gaps than are listed among them): the recorder's trackers and step_coverage agree on
    missing, gap_count and the listed gaps."""
    import random

    from rrr3_recording.coverage import StepCoverage, sample_every

    rng = random.Random(3)
    checked = 0
    for _ in range(500):
        k, n = rng.choice([1, 2, 3, 4, 5, 10]), rng.randint(2, 400)
        loss = rng.choice([0.0, 0.05, 0.5, 0.9])
        kept = [m * k for m in range(n) if rng.random() >= loss]
        if not kept or max(kept) == 0:
            continue
        cov = StepCoverage()
        cov.watch("/s", sampled=True, source=True)
        for s in kept:
            cov.add("/s", s * 1000, s)
        assert cov.every is not None and cov.every == sample_every(kept)
        offline = step_coverage(kept, 0, max(kept), cov.every)
        tracker = cov.trackers["/s"]
        assert (tracker.missing, tracker.gap_count, tracker.gaps) == (
            offline["missing"], offline["gap_count"], offline["gaps"])
        checked += 1
    assert checked > 400

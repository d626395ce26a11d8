"""Coverage of a recording: which control steps each topic holds (pure, no ROS).

A step k is the simulator's step index (t_k = k * dt). Topics of the cell carry it either as a
field (ActuatorState.step, TorqueCommand.step, ControllerStatus.step) or as the header stamp on
the dt grid (setpoint, platform state, disturbance, joint states, clock): ``steps_from_stamps``.

    step_coverage(steps, first, last)   one topic over the expected steps first..last:
        count (distinct steps present in the range), expected, fraction, gaps [[a, b], ...]
        (inclusive ranges of missing steps), missing_start (the range's first step is absent),
        duplicates (messages repeating a step already seen), out_of_range (steps outside)
    coverage_section(per_topic, first, last) the report's metrics.json section (+ complete flag)
    GapTracker                          the recorder's incremental form (gaps as they happen)
    StepCoverage                        GapTrackers of every per-step topic of a recording, dt
                                        learnt from the first stepped message (the recorder's)
    infer_period_ns(pairs)              dt [ns] from (stamp_ns, step) pairs of a stepped topic
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, NamedTuple

__all__ = [
    "step_coverage",
    "coverage_section",
    "steps_from_stamps",
    "infer_period_ns",
    "GapTracker",
    "Gap",
    "StepCoverage",
    "MAX_LISTED_GAPS",
]

#: At most this many gap ranges are listed per topic (the count and the missing steps stay exact).
MAX_LISTED_GAPS = 100


def _gap_ranges(present: Sequence[int], first: int, last: int) -> list[list[int]]:
    """Inclusive ranges [a, b] of first..last not in ``present`` (sorted, distinct, in range)."""
    gaps, expect = [], first
    for k in present:
        if k > expect:
            gaps.append([expect, k - 1])
        expect = k + 1
    if expect <= last:
        gaps.append([expect, last])
    return gaps


def step_coverage(
    steps: Iterable[int], first: int = 0, last: int | None = None
) -> dict[str, Any]:
    """Coverage of one topic's ``steps`` (any order, repeats allowed) over first..last inclusive
    (last None: the largest step seen). Returns the dict described in the module docstring;
    fraction is count / expected (1.0 for an empty expected range with nothing missing)."""
    counts = Counter(int(k) for k in steps)
    if last is None:
        last = max(counts) if counts else first - 1
    present = sorted(k for k in counts if first <= k <= last)
    expected = max(0, last - first + 1)
    gaps = _gap_ranges(present, first, last)
    return {
        "first": first,
        "last": last,
        "expected": expected,
        "count": len(present),
        "fraction": (len(present) / expected) if expected else 1.0,
        "missing": expected - len(present),
        "gaps": gaps[:MAX_LISTED_GAPS],
        "gap_count": len(gaps),
        "missing_start": expected > 0 and (not present or present[0] > first),
        "duplicates": int(sum(c - 1 for c in counts.values())),
        "out_of_range": int(sum(c for k, c in counts.items() if not first <= k <= last)),
    }


def coverage_section(
    per_topic: Mapping[str, Iterable[int]], first: int = 0, last: int | None = None
) -> dict[str, Any]:
    """metrics.json's coverage: {"first", "last", "complete", "topics": {topic: step_coverage}}.

    last None: the largest step any topic holds. complete: every topic has every step of the
    range and no duplicate (a topic published ahead, like the setpoints, may hold steps beyond
    ``last``: counted in out_of_range, not held against completeness)."""
    lists = {t: [int(k) for k in s] for t, s in per_topic.items()}
    if last is None:
        last = max((max(s) for s in lists.values() if s), default=first - 1)
    topics = {t: step_coverage(s, first, last) for t, s in sorted(lists.items())}
    complete = all(c["missing"] == 0 and c["duplicates"] == 0 for c in topics.values())
    return {"first": first, "last": last, "complete": bool(complete), "topics": topics}


def steps_from_stamps(stamps_ns: Iterable[int], period_ns: int) -> list[int]:
    """Step indices of stamps on the dt grid: round(stamp / period) (period_ns > 0)."""
    if period_ns <= 0:
        raise ValueError(f"steps_from_stamps: period_ns must be > 0, got {period_ns}")
    return [int((int(s) + period_ns // 2) // period_ns) for s in stamps_ns]


def infer_period_ns(pairs: Iterable[tuple[int, int]]) -> int | None:
    """dt [ns] from (stamp_ns, step) pairs of a stepped topic: stamp / step of the largest step
    (rounded), None without a pair with step > 0."""
    best = None
    for stamp, step in pairs:
        if step > 0 and (best is None or step > best[1]):
            best = (int(stamp), int(step))
    return None if best is None else int(round(best[0] / best[1]))


class GapTracker:
    """Incremental coverage of one topic (the recorder's live view; O(1) per message).

    ``add(step)`` returns the newly opened gap [a, b] (inclusive) when ``step`` skips past the
    next expected one, else None; a step at or below the highest seen is counted as a repeat
    (duplicate or late message: it does not close a gap). ``first_expected``: the step the topic
    should start at (0 for a run recorded from its start); a later first step is a gap too.
    """

    def __init__(self, first_expected: int = 0) -> None:
        self.first_expected = int(first_expected)
        self.count = 0
        self.highest: int | None = None
        self.missing = 0
        self.repeats = 0
        self.gaps: list[list[int]] = []
        self.gap_count = 0

    def add(self, step: int) -> list[int] | None:
        """Record one message's step; returns the new gap [a, b] or None."""
        step = int(step)
        self.count += 1
        nxt = self.first_expected if self.highest is None else self.highest + 1
        if self.highest is not None and step <= self.highest:
            self.repeats += 1
            return None
        self.highest = step
        if step > nxt:
            gap = [nxt, step - 1]
            self.missing += step - nxt
            self.gap_count += 1
            if len(self.gaps) < MAX_LISTED_GAPS:
                self.gaps.append(gap)
            return gap
        return None

    def summary(self) -> dict[str, Any]:
        """JSON-ready: first_expected, highest, count, missing, gap_count, gaps, repeats."""
        return {
            "first_expected": self.first_expected,
            "highest": self.highest,
            "count": self.count,
            "missing": self.missing,
            "gap_count": self.gap_count,
            "gaps": list(self.gaps),
            "repeats": self.repeats,
        }


class Gap(NamedTuple):
    """A gap as it opened on one topic: steps first..last (inclusive) missing, with the topic's
    and the recording's counts at that moment."""

    topic: str
    first: int
    last: int
    topic_gaps: int
    topic_missing: int
    gaps_seen: int

    def describe(self) -> str:
        """The recorder's log line for it."""
        return (f"{self.topic}: steps {self.first}..{self.last} missing "
                f"({self.last - self.first + 1} messages; {self.topic_gaps} gaps, "
                f"{self.topic_missing} steps missing on this topic; {self.gaps_seen} gaps in all)")


class StepCoverage:
    """Live step coverage of a recording's per-step topics (the recorder's; O(1) per message).

    ``watch(topic)`` starts a topic's GapTracker (from step 0). ``add(topic, stamp_ns, step)``
    takes one message: ``step`` its step field, or None for a topic whose step is its stamp on the
    dt grid. dt [ns] is learnt from the first message with a step field > 0 (stamp / step); a
    stamped message that arrives before it waits in a buffer of at most ``EARLY_LIMIT`` and is
    placed then. Returns the gaps the message opened (``Gap``; several when the buffered ones
    are placed).
    """

    #: Stamped messages kept while dt is unknown (beyond: not tracked).
    EARLY_LIMIT = 100_000

    def __init__(self) -> None:
        self.trackers: dict[str, GapTracker] = {}
        #: dt [ns] once learnt
        self.period_ns: int | None = None
        #: gaps opened so far, every topic
        self.gaps_seen = 0
        self._early: list[tuple[str, int]] = []

    def watch(self, topic: str) -> None:
        """Track ``topic`` from step 0 (a new tracker)."""
        self.trackers[topic] = GapTracker(0)

    def add(self, topic: str, stamp_ns: int, step: int | None) -> list[Gap]:
        """Take one message of the watched ``topic`` (class docstring)."""
        period = self.period_ns
        if step is None:
            if period is None:
                if len(self._early) < self.EARLY_LIMIT:
                    self._early.append((topic, stamp_ns))
                return []
            return self._add_step(topic, (stamp_ns + period // 2) // period)
        gaps: list[Gap] = []
        if period is None and step > 0:
            period = self.period_ns = int(round(stamp_ns / step))
            early, self._early = self._early, []
            for t, st in early:
                gaps += self._add_step(t, (st + period // 2) // period)
        return gaps + self._add_step(topic, step)

    def _add_step(self, topic: str, step: int) -> list[Gap]:
        tracker = self.trackers[topic]
        gap = tracker.add(step)
        if gap is None:
            return []
        self.gaps_seen += 1
        return [Gap(topic, gap[0], gap[1], tracker.gap_count, tracker.missing, self.gaps_seen)]

    def summary(self) -> dict[str, Any]:
        """JSON-ready: period_ns (None before dt is known), gaps and missing (every topic), and
        per topic that has a message its GapTracker summary (sorted by topic)."""
        topics = {t: tr.summary() for t, tr in sorted(self.trackers.items()) if tr.count}
        return {"period_ns": self.period_ns,
                "gaps": sum(v["gap_count"] for v in topics.values()),
                "missing": sum(v["missing"] for v in topics.values()), "topics": topics}

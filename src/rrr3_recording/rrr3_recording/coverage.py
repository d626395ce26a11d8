"""Coverage of a recording: which plant steps or samples each topic holds (pure, no ROS).

A step k is the simulator's step index (t_k = k * dt). Topics of the cell carry it either as a
field (ActuatorState.step, TorqueCommand.step, ControllerStatus.step) or as the header stamp on
the dt grid (setpoint, platform state, disturbance, joint states, clock): ``steps_from_stamps``.

At a control rate below the plant rate (the simulator's control_rate_hz) the samples are every
``every``-th plant step (0, every, 2 every ...): the per-sample topics (the sensors' samples, the
commands, the controller's statuses, the setpoints) hold one message per sample and are counted
against the samples, the per-plant-step topics (clock, platform state, disturbance) against the
steps. ``every`` comes from the recording itself: the greatest common divisor of the steps the
samples' own topics (actuators/state, controller/status) carry (``sample_every``), since each
sample's step is a multiple of it and two successive samples' steps have it as their divisor.

    step_coverage(steps, first, last, every)  one topic over the expected steps first..last
        (every: only the multiples of it): count (distinct expected steps present), expected,
        fraction, gaps [[a, b], ...] (inclusive ranges of missing expected steps), missing_start
        (the range's first expected step is absent), duplicates (messages repeating a step
        already seen), out_of_range (steps outside), off_sample (steps in the range that are
        not samples: not expected, not held against the topic)
    coverage_section(per_topic, first, last, every) the report's metrics.json section
                                        (+ complete flag)
    sample_every(steps)                 plant steps per sample from the samples' steps
    GapTracker                          the recorder's incremental form (gaps as they happen)
    StepCoverage                        GapTrackers of every per-step and per-sample topic of a
                                        recording, dt learnt from the first stepped message and
                                        every from the samples' own topics (the recorder's)
    infer_period_ns(pairs)              dt [ns] from (stamp_ns, step) pairs of a stepped topic
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, NamedTuple

__all__ = [
    "step_coverage",
    "coverage_section",
    "sample_every",
    "steps_from_stamps",
    "infer_period_ns",
    "GapTracker",
    "Gap",
    "StepCoverage",
    "MAX_LISTED_GAPS",
]

#: At most this many gap ranges are listed per topic (the count and the missing steps stay exact).
MAX_LISTED_GAPS = 100


def _gap_ranges(present: Sequence[int], first: int, last: int,
                every: int = 1) -> list[list[int]]:
    """Inclusive ranges [a, b] of the multiples of ``every`` in first..last (both multiples) not
    in ``present`` (sorted, distinct, multiples, in range)."""
    gaps, expect = [], first
    for k in present:
        if k > expect:
            gaps.append([expect, k - every])
        expect = k + every
    if expect <= last:
        gaps.append([expect, last])
    return gaps


def sample_every(steps: Iterable[int]) -> int | None:
    """Plant steps per sample: the greatest common divisor of the positive ``steps`` of the
    samples' own topics (module docstring); None without a positive step."""
    g = 0
    for k in steps:
        if k > 0:
            g = math.gcd(g, int(k))
    return g or None


def step_coverage(
    steps: Iterable[int], first: int = 0, last: int | None = None, every: int = 1
) -> dict[str, Any]:
    """Coverage of one topic's ``steps`` (any order, repeats allowed) over first..last inclusive
    (last None: the largest step seen), expecting the multiples of ``every`` there (1: every
    step). Returns the dict described in the module docstring; fraction is count / expected (1.0
    for an empty expected range with nothing missing)."""
    if every < 1:
        raise ValueError(f"step_coverage: every must be >= 1, got {every}")
    counts = Counter(int(k) for k in steps)
    if last is None:
        last = max(counts) if counts else first - 1
    lo, hi = -(-first // every) * every, (last // every) * every   # the expected ones' ends
    present = sorted(k for k in counts if first <= k <= last and k % every == 0)
    expected = max(0, (hi - lo) // every + 1)
    gaps = _gap_ranges(present, lo, hi, every)
    return {
        "first": first,
        "last": last,
        "every": every,
        "expected": expected,
        "count": len(present),
        "fraction": (len(present) / expected) if expected else 1.0,
        "missing": expected - len(present),
        "gaps": gaps[:MAX_LISTED_GAPS],
        "gap_count": len(gaps),
        "missing_start": expected > 0 and (not present or present[0] > lo),
        "duplicates": int(sum(c - 1 for c in counts.values())),
        "out_of_range": int(sum(c for k, c in counts.items() if not first <= k <= last)),
        "off_sample": int(sum(c for k, c in counts.items()
                              if first <= k <= last and k % every)),
    }


def coverage_section(
    per_topic: Mapping[str, Iterable[int]], first: int = 0, last: int | None = None,
    every: Mapping[str, int] | None = None,
) -> dict[str, Any]:
    """metrics.json's coverage: {"first", "last", "complete", "topics": {topic: step_coverage}}.

    last None: the largest step any topic holds; every: topic -> plant steps per expected
    message (a per-sample topic's ``sample_every``; a topic not in it: 1). complete: every topic
    has every expected step of the range and no duplicate (a topic published ahead, like the
    setpoints, may hold steps beyond ``last``: counted in out_of_range, not held against
    completeness; nor are off_sample steps)."""
    lists = {t: [int(k) for k in s] for t, s in per_topic.items()}
    every = every or {}
    if last is None:
        last = max((max(s) for s in lists.values() if s), default=first - 1)
    topics = {t: step_coverage(s, first, last, int(every.get(t, 1)))
              for t, s in sorted(lists.items())}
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
    ``every``: only its multiples are expected (a per-sample topic; 1: every step); a step off
    them is counted in ``off_sample`` and is neither a gap nor a repeat. ``restride`` changes
    ``every`` to a divisor of it (the samples turned out denser) and recounts.
    """

    def __init__(self, first_expected: int = 0, every: int = 1) -> None:
        self.first_expected = int(first_expected)
        self.every = int(every)
        self.count = 0
        self.highest: int | None = None
        self.missing = 0
        self.repeats = 0
        self.off_sample = 0
        self.gaps: list[list[int]] = []
        self.gap_count = 0

    def add(self, step: int) -> list[int] | None:
        """Record one message's step; returns the new gap [a, b] or None."""
        step = int(step)
        self.count += 1
        if step % self.every:
            self.off_sample += 1
            return None
        nxt = self.first_expected if self.highest is None else self.highest + self.every
        if self.highest is not None and step <= self.highest:
            self.repeats += 1
            return None
        self.highest = step
        if step > nxt:
            gap = [nxt, step - self.every]
            self.missing += (step - nxt) // self.every
            self.gap_count += 1
            if len(self.gaps) < MAX_LISTED_GAPS:
                self.gaps.append(gap)
            return gap
        return None

    def restride(self, every: int) -> list[list[int]]:
        """Expect the multiples of ``every`` (a divisor of the present ``every``) from now on,
        and recount what was seen at the new stride: each two successive steps seen have a gap
        between them then. Returns the gaps listed at the new stride (those it opened). A step
        counted off_sample before stays so (it is not known which one it was)."""
        every, old = int(every), self.every
        if every < 1 or old % every:
            raise ValueError(f"restride: {every} does not divide the stride {old}")
        self.every = every
        if every == old or self.highest is None:
            return []
        first, listed_all = self.first_expected, self.gap_count <= len(self.gaps)
        seen = _seen_steps(first, self.highest, old, self.gaps)
        distinct = self.count - self.repeats - self.off_sample
        gaps: list[list[int]] = []
        prev = next(seen)
        starts_late = prev > first
        if starts_late:
            gaps.append([first, prev - every])
        for k in seen:
            if len(gaps) >= MAX_LISTED_GAPS or (not listed_all and k > self.gaps[-1][1]):
                break
            gaps.append([prev + every, k - every])
            prev = k
        self.missing = (self.highest - first) // every + 1 - distinct
        self.gap_count = distinct - 1 + int(starts_late)
        self.gaps = gaps
        return [list(g) for g in gaps]

    def summary(self) -> dict[str, Any]:
        """JSON-ready: first_expected, every, highest, count, missing, gap_count, gaps, repeats,
        off_sample."""
        return {
            "first_expected": self.first_expected,
            "every": self.every,
            "highest": self.highest,
            "count": self.count,
            "missing": self.missing,
            "gap_count": self.gap_count,
            "gaps": list(self.gaps),
            "repeats": self.repeats,
            "off_sample": self.off_sample,
        }


def _seen_steps(first: int, highest: int, every: int, gaps: Sequence[Sequence[int]]):
    """The steps first, first + every ... highest not in ``gaps`` (sorted ranges), in order."""
    k, i = first, 0
    while k <= highest:
        if i < len(gaps) and gaps[i][0] == k:
            k = gaps[i][1] + every
            i += 1
            continue
        yield k
        k += every


class Gap(NamedTuple):
    """A gap as it opened on one topic: steps first..last (inclusive; the multiples of
    ``every`` there) missing, with the topic's and the recording's counts at that moment."""

    topic: str
    first: int
    last: int
    topic_gaps: int
    topic_missing: int
    gaps_seen: int
    every: int = 1

    def describe(self) -> str:
        """The recorder's log line for it."""
        n = (self.last - self.first) // self.every + 1
        if self.every == 1:
            what, unit = f"steps {self.first}..{self.last}", "steps"
        else:
            what, unit = (f"samples at steps {self.first}..{self.last} (every {self.every})",
                          "samples")
        return (f"{self.topic}: {what} missing ({n} messages; {self.topic_gaps} gaps, "
                f"{self.topic_missing} {unit} missing on this topic; {self.gaps_seen} gaps in "
                "all)")


class StepCoverage:
    """Live coverage of a recording's per-step and per-sample topics (the recorder's; O(1) per
    message, but for a change of ``every``).

    ``watch(topic, sampled, source)`` starts a topic's GapTracker (from step 0): ``sampled``
    for a per-sample topic (one message every ``every`` plant steps), ``source`` for the
    samples' own topics, whose steps tell ``every`` (module docstring). ``add(topic, stamp_ns,
    step)`` takes one message: ``step`` its step field, or None for a topic whose step is its
    stamp on the dt grid. dt [ns] is learnt from the first message with a step field > 0 (stamp
    / step), ``every`` from the first source message with a step > 0 (its step) and made the
    greatest common divisor of the source steps from then on (a smaller one restrides the
    per-sample trackers: ``GapTracker.restride``). A message that cannot be placed yet (a stamp
    before dt is known, a per-sample message before ``every`` is) waits in a buffer of at most
    ``EARLY_LIMIT`` and is placed then; without a source topic watched the per-sample topics are
    counted per step. Returns the gaps the message opened (``Gap``; several
    when buffered ones are placed or the trackers restrided).
    """

    #: Messages kept while dt or every is unknown (beyond: not tracked).
    EARLY_LIMIT = 100_000

    def __init__(self) -> None:
        self.trackers: dict[str, GapTracker] = {}
        #: dt [ns] once learnt
        self.period_ns: int | None = None
        #: plant steps per sample once learnt (the per-sample topics' stride)
        self.every: int | None = None
        #: gaps opened so far, every topic
        self.gaps_seen = 0
        self._sampled: set[str] = set()
        self._sources: set[str] = set()
        self._early: list[tuple[str, int, int | None]] = []

    def watch(self, topic: str, sampled: bool = False, source: bool = False) -> None:
        """Track ``topic`` from step 0 (a new tracker; class docstring)."""
        self.trackers[topic] = GapTracker(0, (self.every or 1) if sampled else 1)
        (self._sampled.add if sampled else self._sampled.discard)(topic)
        (self._sources.add if source else self._sources.discard)(topic)

    def add(self, topic: str, stamp_ns: int, step: int | None) -> list[Gap]:
        """Take one message of the watched ``topic`` (class docstring)."""
        gaps = None
        if step is not None and step > 0 and (self.period_ns is None or (
                topic in self._sources and (self.every is None or step % self.every))):
            gaps = self._learn(topic, stamp_ns, step)
        placed = self._place(topic, stamp_ns, step)
        return gaps + placed if gaps else placed

    def _learn(self, topic: str, stamp_ns: int, step: int) -> list[Gap]:
        """dt and every from a message with a step > 0 (class docstring); the gaps a restride
        lists and the buffered messages then placed."""
        gaps: list[Gap] = []
        learnt = False
        if self.period_ns is None:
            self.period_ns = int(round(stamp_ns / step))
            learnt = True
        if topic in self._sources:
            every = math.gcd(self.every or 0, int(step))
            if self.every is None:
                self.every, learnt = every, True
                for t in self._sampled:
                    self.trackers[t].every = every
            elif every != self.every:
                self.every = every
                for t in sorted(self._sampled):
                    tracker = self.trackers[t]
                    before = tracker.gap_count
                    listed = tracker.restride(every)
                    self.gaps_seen += tracker.gap_count - before - len(listed)
                    gaps += [self._gap(t, g) for g in listed]
        if learnt and self._early:
            early, self._early = self._early, []
            for t, st, k in early:
                gaps += self._place(t, st, k)
        return gaps

    def _place(self, topic: str, stamp_ns: int, step: int | None) -> list[Gap]:
        if self.every is None and topic in self._sampled and self._sources:
            return self._wait(topic, stamp_ns, step)
        if step is None:
            period = self.period_ns
            if period is None:
                return self._wait(topic, stamp_ns, None)
            step = (stamp_ns + period // 2) // period
        gap = self.trackers[topic].add(step)
        return [] if gap is None else [self._gap(topic, gap)]

    def _wait(self, topic: str, stamp_ns: int, step: int | None) -> list[Gap]:
        if len(self._early) < self.EARLY_LIMIT:
            self._early.append((topic, stamp_ns, step))
        return []

    def _gap(self, topic: str, gap: list[int]) -> Gap:
        tracker = self.trackers[topic]
        self.gaps_seen += 1
        return Gap(topic, gap[0], gap[1], tracker.gap_count, tracker.missing, self.gaps_seen,
                   tracker.every)

    def summary(self) -> dict[str, Any]:
        """JSON-ready: period_ns (None before dt is known), sample_every (None before it is
        known), gaps and missing (every topic), and per topic that has a message its GapTracker
        summary (sorted by topic)."""
        topics = {t: tr.summary() for t, tr in sorted(self.trackers.items()) if tr.count}
        return {"period_ns": self.period_ns, "sample_every": self.every,
                "gaps": sum(v["gap_count"] for v in topics.values()),
                "missing": sum(v["missing"] for v in topics.values()), "topics": topics}

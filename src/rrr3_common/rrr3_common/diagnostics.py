"""Standard diagnostics: OK/WARN/ERROR levels of a node's health, as diagnostic_msgs.

Pure part: a node describes its health as groups of rules (``DiagnosticsMonitor``); each report
(about 1 Hz of simulation time) turns the node's current values into one ``Check`` per group,
whose level is the worst of its rules:

* ``CountRule(key, warn, error)``: a running count (deadline misses, missed commands, rejected
  inputs, saturated steps...); the level is set by its INCREASE since the previous report
  (>= error: ERROR, >= warn: WARN), so an old fault does not keep a node red forever; the total
  is shown as well.
* ``MarginRule(key, warn, error)``: a value that is bad when small (the singularity margin):
  < error: ERROR, < warn: WARN.
* ``FlagRule(key, level)``: a bool that sets ``level`` while true (watchdog tripped, stale).
* ``TextRule(key)``: a string shown as a value (mode, timing); ``ErrorTextRule(key)``: a string
  that is ERROR when not empty (the reason a run stopped).

Thresholds come from the nodes' parameters (config/<node>.yaml, ``diagnostics_*`` entries:
[warn, error] pairs). Message part: ``fill_diagnostic_array`` writes checks into a
diagnostic_msgs/DiagnosticArray (status name '<node>: <group>', hardware_id, key/values).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .stamps import set_stamp

__all__ = [
    "OK", "WARN", "ERROR", "LEVEL_NAMES", "CountRule", "MarginRule", "FlagRule", "TextRule",
    "ErrorTextRule", "Check", "DiagnosticsMonitor", "counter_level", "margin_level",
    "fill_diagnostic_array", "level_of", "count_rule", "margin_rule",
]

OK, WARN, ERROR = 0, 1, 2          # == DiagnosticStatus.OK / WARN / ERROR (bytes on the wire)
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}


def counter_level(increase: int, warn: int, error: int) -> int:
    """Level of a count's increase within one report window: >= error ERROR, >= warn WARN."""
    return ERROR if increase >= error else WARN if increase >= warn else OK


def margin_level(value: float, warn: float, error: float) -> int:
    """Level of a margin (bad when small): < error ERROR, < warn WARN; NaN is ERROR."""
    if not math.isfinite(value) and value != math.inf:
        return ERROR
    return ERROR if value < error else WARN if value < warn else OK


class CountRule(NamedTuple):
    """A running count whose increase per report sets the level (warn <= error, both >= 1)."""

    key: str
    warn: int
    error: int


def count_rule(settings: Mapping[str, Any], key: str) -> CountRule:
    """The CountRule of ``key`` with the node setting ``diagnostics_<key>`` = [warn, error]."""
    warn, error = settings["diagnostics_" + key]
    return CountRule(key, int(warn), int(error))


class MarginRule(NamedTuple):
    """A value that is bad when small (error <= warn)."""

    key: str
    warn: float
    error: float


def margin_rule(settings: Mapping[str, Any], key: str) -> MarginRule:
    """The MarginRule of ``key`` with the node setting ``diagnostics_<key>`` = [warn, error]."""
    warn, error = settings["diagnostics_" + key]
    return MarginRule(key, float(warn), float(error))


class FlagRule(NamedTuple):
    """A bool that sets ``level`` while true."""

    key: str
    level: int


class TextRule(NamedTuple):
    """A string shown as a value, never a fault."""

    key: str


class ErrorTextRule(NamedTuple):
    """A string that is ERROR when not empty (e.g. why the run stopped)."""

    key: str


Rule = CountRule | MarginRule | FlagRule | TextRule | ErrorTextRule


class Check(NamedTuple):
    """One diagnostic status: group name, level (OK/WARN/ERROR), message (the faults, or 'ok'),
    values: (key, text) pairs."""

    name: str
    level: int
    message: str
    values: tuple[tuple[str, str], ...]


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v).lower() if isinstance(v, bool) else str(v)


class DiagnosticsMonitor:
    """The health of one node: groups (name -> rules), evaluated on its current values.

    Validates the rules at construction (ValueError: a count rule needs 1 <= warn <= error, a
    margin rule error <= warn). ``evaluate(values)`` needs every rule's key in values.
    """

    def __init__(self, groups: Mapping[str, Sequence[Rule]]):
        for name, rules in groups.items():
            for r in rules:
                if isinstance(r, CountRule) and not 1 <= r.warn <= r.error:
                    raise ValueError(f"diagnostics {name}/{r.key}: need 1 <= warn <= error, got "
                                     f"[{r.warn}, {r.error}]")
                if isinstance(r, MarginRule) and not r.error <= r.warn:
                    raise ValueError(f"diagnostics {name}/{r.key}: a margin needs error <= warn, "
                                     f"got [{r.warn}, {r.error}]")
        self.groups = {k: tuple(v) for k, v in groups.items()}
        self._previous: dict[str, int] = {}

    def evaluate(self, values: Mapping[str, Any]) -> list[Check]:
        """One ``Check`` per group for the current ``values`` (key -> number, bool or str);
        count increases are taken against the previous call (the first call: against 0)."""
        out = []
        seen: dict[str, int] = {}
        for name, rules in self.groups.items():
            level, faults, shown = OK, [], []
            for r in rules:
                v = values[r.key]
                if isinstance(r, CountRule):
                    inc = int(v) - self._previous.get(r.key, 0)
                    seen[r.key] = int(v)
                    lv = counter_level(inc, r.warn, r.error)
                    shown += [(r.key, _fmt(int(v))), (r.key + " (last period)", _fmt(inc))]
                    if lv:
                        faults.append(f"{r.key} +{inc}")
                elif isinstance(r, MarginRule):
                    lv = margin_level(float(v), r.warn, r.error)
                    shown.append((r.key, _fmt(float(v))))
                    if lv:
                        faults.append(f"{r.key} {float(v):.3g} < "
                                      f"{r.error if lv == ERROR else r.warn:g}")
                elif isinstance(r, FlagRule):
                    lv = r.level if v else OK
                    shown.append((r.key, _fmt(bool(v))))
                    if lv:
                        faults.append(r.key)
                elif isinstance(r, ErrorTextRule):
                    lv = ERROR if v else OK
                    shown.append((r.key, str(v)))
                    if lv:
                        faults.append(str(v))
                else:
                    lv = OK
                    shown.append((r.key, _fmt(v)))
                level = max(level, lv)
            out.append(Check(name, level, "; ".join(faults) if faults else "ok", tuple(shown)))
        self._previous.update(seen)
        return out


def fill_diagnostic_array(msg: DiagnosticArray, checks: Sequence[Check], stamp_ns: int,
                          node_name: str, hardware_id: str = "rrr3") -> DiagnosticArray:
    """Write ``checks`` into msg (header stamp stamp_ns [ns of simulation time]): one
    DiagnosticStatus per check, named '<node_name>: <check name>'; returns msg."""
    set_stamp(msg.header.stamp, stamp_ns)
    msg.status = [DiagnosticStatus(level=bytes([c.level]), name=f"{node_name}: {c.name}",
                                   message=c.message, hardware_id=hardware_id,
                                   values=[KeyValue(key=k, value=v) for k, v in c.values])
                  for c in checks]
    return msg


def level_of(status: DiagnosticStatus) -> int | None:
    """The level of a received DiagnosticStatus as an int (its ``level`` is a byte)."""
    lv = status.level
    return lv[0] if isinstance(lv, (bytes, bytearray)) else int(lv)

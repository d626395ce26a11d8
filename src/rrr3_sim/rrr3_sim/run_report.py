"""What the simulator reports of its run: status, diagnostics, summary (pure core: no ROS).

``RunReport`` reads the cores that keep the run's state and counts (``run_state.RunState``,
``counters.CommandCounters``, ``step_schedule.StepSchedule``, ``watchdog.Watchdog``,
``intruder_verdict.IntruderVerdict``, the plant's saturated steps) and gives, as plain values
by field name:

* ``status``: the fields of rrr3_msgs/SimulatorStatus but header, session and timing (the node
  fills those once);
* ``diagnostics``: the values ``DIAGNOSTIC_KEYS`` names;
* ``summary``: what the ``summary_path`` JSON holds (docs/nodes.md): steps, sim_time [s],
  wall_time [s] (from the first step's origin: lockstep the first sample, realtime the clock
  start; null before), real_time_factor, the command and deadline counters, lateness
  p50/p99/max [ms] (realtime; null otherwise), done, error, halted (the reason of an end from
  outside, else null), session, intruders, command_publishers, timing, dt, started,
  clock_running, resends, saturated_steps, control_rate_hz and samples (the control periods
  begun: commands expected; the missed fraction is missed_commands / samples);
* ``done_message``: the line that ends a run that reached its duration.

``write_summary`` writes a summary atomically (a temporary file in the same folder, then a
rename), so a reader never sees half a file; ``save_summary`` does it for a node's
``summary_path`` ('' = none) and gives the error line of a failed write instead of raising.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from .counters import CommandCounters
from .intruder_verdict import IntruderVerdict
from .run_state import RunState
from .step_schedule import StepSchedule
from .watchdog import Watchdog

__all__ = ["RunReport", "write_summary", "save_summary", "DIAGNOSTIC_KEYS"]

#: the values ``RunReport.diagnostics`` gives (``standard_outputs.SimulatorOutputs`` evaluates
#: them with the node's thresholds)
DIAGNOSTIC_KEYS = ("deadline_misses", "missed_commands", "stale_commands", "watchdog_tripped",
                   "timing", "rejected_commands", "refused_commands", "intruders",
                   "saturated_steps", "singularity_margin", "state", "error")


class RunReport:
    """The reports of one run (module docstring). dt: the plant's step [s]; every: plant steps
    per control period (control_rate.ControlRate); session: the run's token; plant: anything
    with ``saturated_steps`` (``plant.Plant``)."""

    def __init__(self, *, dt: float, session: int, run: RunState, counters: CommandCounters,
                 schedule: StepSchedule, watchdog: Watchdog, verdict: IntruderVerdict,
                 plant: Any, every: int = 1):
        self.dt = dt
        self.every = int(every)
        self.session = int(session)
        self.run = run
        self.counters = counters
        self.schedule = schedule
        self.watchdog = watchdog
        self.verdict = verdict
        self.plant = plant

    def status(self, step: int, margins: Sequence[float], saturated: bool,
               message: str = "") -> dict[str, Any]:
        """The status fields at sample ``step``: ``margins`` its singularity margins (the
        smaller one is reported), ``saturated`` the last step's."""
        c = self.counters
        return {"step": step, "rejected_commands": c.rejected_commands,
                "saturated_steps": self.plant.saturated_steps,
                "deadline_misses": self.schedule.misses, "missed_commands": c.missed_commands,
                "refused_commands": c.refused_commands, "stale_commands": c.stale_commands,
                "watchdog_trips": self.watchdog.trips, "clock_running": self.run.clock_shown,
                "command_publishers": list(self.verdict.command_publishers),
                "intruders": list(self.verdict.intruders), "saturated": bool(saturated),
                "watchdog_tripped": self.watchdog.tripped,
                "singularity_margin": float(min(margins)), "message": message}

    def diagnostics(self, margins: Sequence[float]) -> dict[str, Any]:
        """The diagnostics values (``DIAGNOSTIC_KEYS``) at a sample with
        singularity ``margins``."""
        c = self.counters
        return {"deadline_misses": self.schedule.misses, "missed_commands": c.missed_commands,
                "stale_commands": c.stale_commands, "watchdog_tripped": self.watchdog.tripped,
                "timing": self.run.timing, "rejected_commands": c.rejected_commands,
                "refused_commands": c.refused_commands,
                "intruders": bool(self.verdict.intruders),
                "saturated_steps": self.plant.saturated_steps,
                "singularity_margin": float(min(margins)), "state": self.run.state,
                "error": self.run.error or ""}

    def summary(self, steps: int, now: float) -> dict[str, Any]:
        """The summary at sample ``steps`` and wall time ``now`` [s] (module docstring)."""
        run, c = self.run, self.counters
        wall = run.wall_time(now)
        sim_t = steps * self.dt
        return {"steps": int(steps), "sim_time": sim_t, "wall_time": wall,
                "real_time_factor": (sim_t / wall) if wall else None,
                "missed_commands": c.missed_commands, "deadline_misses": self.schedule.misses,
                "rejected_commands": c.rejected_commands,
                "refused_commands": c.refused_commands, "stale_commands": c.stale_commands,
                "watchdog_trips": self.watchdog.trips,
                "first_watchdog_trip_time": self.watchdog.first_trip_time,
                **self.schedule.summary(),
                "done": bool(run.done), "error": run.error, "halted": run.halted,
                "session": self.session,
                "intruders": list(self.verdict.intruders),
                "command_publishers": list(self.verdict.command_publishers),
                "timing": run.timing, "dt": self.dt, "started": run.started,
                "clock_running": run.clock_shown,
                "resends": c.resends, "saturated_steps": int(self.plant.saturated_steps),
                "control_rate_hz": 1.0 / (self.every * self.dt),
                "samples": -(-int(steps) // self.every)}

    def done_message(self, step: int, t: float) -> str:
        """The line of a run done at sample ``step``, time ``t`` [s]."""
        c = self.counters
        return (f"done: {step} steps, t = {t:.6f} s; rejected commands {c.rejected_commands}, "
                f"saturated steps {self.plant.saturated_steps}, deadline misses "
                f"{self.schedule.misses}, missed commands {c.missed_commands}, refused commands "
                f"{c.refused_commands}, stale commands {c.stale_commands}, watchdog trips "
                f"{self.watchdog.trips}")


def write_summary(path: str, summary: Mapping[str, Any]) -> str:
    """Write ``summary`` as JSON to ``path`` atomically (its folder made if missing); returns the
    path. An OSError is the caller's to report."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".summary_", suffix=".json", dir=folder)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        json.dump(summary, f, indent=2)
    os.replace(tmp, path)
    return path


def save_summary(path: str, summary: Callable[[], Mapping[str, Any]]
                 ) -> tuple[str | None, str | None]:
    """Write ``summary()`` to ``path`` (``write_summary``; nothing is computed when ``path`` is
    ''): (the path written or None, the error line of an OSError or None)."""
    if not path:
        return None, None
    try:
        return write_summary(path, summary()), None
    except OSError as exc:
        return None, f"cannot write summary_path {path!r}: {exc}"

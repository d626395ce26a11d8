"""The simulator's command counters of one run (pure core: no ROS).

One object, shared by the cores that count into it (``command_arbiter.CommandArbiter``: refused,
rejected, stale; ``realtime_hold.RealtimeHold``: missed; ``run_state.RunState``: resends) and read
by the node for the status, the diagnostics and the summary. Every counter only grows during a
run. The other counts of a run live with what counts them: deadline misses in
``step_schedule.StepSchedule``, watchdog trips in ``watchdog.Watchdog``, saturated steps in the
plant.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

__all__ = ["CommandCounters"]


@dataclass
class CommandCounters:
    """Counts of one run [-].

    rejected_commands: commands of this session for a step never sent, or whose torque is not
    three finite numbers (zero torque for that step); refused_commands: commands of another
    session or none (never acting on the plant); stale_commands: commands for a step already
    passed; missed_commands: realtime steps run without the answer to their own sample;
    resends: samples published again because no answer came.
    """

    rejected_commands: int = 0
    refused_commands: int = 0
    stale_commands: int = 0
    missed_commands: int = 0
    resends: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counters by name (the names the status message and the summary use)."""
        return asdict(self)

"""Standard command interfaces: effort commands of ros2_control's stacks as the arbiter's input
(pure core).

The simulator takes its effort commands on one interface, the parameter ``command_interface``:

* ``torque_command`` (default): rrr3_msgs/TorqueCommand on ``actuators/command``; ``step`` and
  ``session`` echo the sample answered (``command_arbiter``).
* ``float64_multi_array``: std_msgs/Float64MultiArray on ``forward_command_topic`` (a
  forward_command_controller's ``<name>/commands``): ``data`` = the three actuated joints'
  efforts in order (active_joint_1..3), the layout ignored. It carries no step: it answers the
  step awaiting a command (the current sample).
* ``joint_state``: sensor_msgs/JointState on ``joint_command_topic`` (topic_based_ros2_control's
  command topic): ``effort`` by joint ``name``, in any order; position and velocity ignored. It
  answers the step of its ``header.stamp`` (the /clock time of the state it was computed for:
  step = round(stamp / dt)), so a stamp already passed is stale and a stamp never sent is a
  future step, as for a TorqueCommand.

Neither standard message carries the session: the command topic in use is trusted, its writers
are judged by the graph (one paired writer; any other is an intruder). Names of the simulator's
other joints (passive, platform: /joint_states) are ignored, so that a controller may answer
with the whole joint state; a name the robot does not have, a name given twice, an actuated
joint missing, or efforts not one per name make the command bad: rejected like a bad
TorqueCommand (counted, zero torque for its step). ``CommandTranslator`` turns each message's
plain fields into a ``Command`` (session, step, effort, why); the node subscribes and calls it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .errors import SimError

__all__ = ["COMMAND_INTERFACES", "Command", "CommandTranslator", "TORQUE_COMMAND",
           "FLOAT64_MULTI_ARRAY", "JOINT_STATE"]

TORQUE_COMMAND = "torque_command"
FLOAT64_MULTI_ARRAY = "float64_multi_array"
JOINT_STATE = "joint_state"
#: The values of the parameter ``command_interface``.
COMMAND_INTERFACES = (TORQUE_COMMAND, FLOAT64_MULTI_ARRAY, JOINT_STATE)


@dataclass(frozen=True)
class Command:
    """A command as the arbiter judges it: ``session`` and ``step`` (``CommandArbiter.judge``),
    ``effort`` (``CommandArbiter.torque``: checked there); ``why`` non-empty: the message itself
    is bad (its effort is None), rejected whatever its step."""

    session: int
    step: int
    effort: Sequence[float] | None
    why: str = ""

    @property
    def bad(self) -> bool:
        return bool(self.why)


class CommandTranslator:
    """Standard command messages as ``Command`` (module docstring).

    session: this run's token (the commands of a trusted topic carry it implicitly); dt: the
    step [s] (JointState stamps -> steps); actuated: the actuated joints' names in the order of
    the torque vector; other_joints: the names that are ignored (the simulator's other joints).
    """

    def __init__(self, session: int, dt: float, actuated: Sequence[str],
                 other_joints: Sequence[str] = ()):
        if not dt > 0:
            raise SimError(f"command interfaces: dt must be > 0, got {dt}")
        self.session = int(session)
        self.dt_ns = float(dt) * 1e9
        self.actuated = tuple(actuated)
        self.ignored = frozenset(other_joints) - set(self.actuated)

    def from_array(self, data: Any, current_step: int) -> Command:
        """A Float64MultiArray's ``data``: the answer to ``current_step``."""
        return Command(self.session, int(current_step), list(data))

    def step_of_stamp(self, stamp_ns: int) -> int:
        """The step whose sample has the stamp ``stamp_ns`` [ns] (nearest: t_k = k dt)."""
        return int(round(int(stamp_ns) / self.dt_ns))

    def from_joint_state(self, names: Sequence[str], effort: Sequence[float],
                         stamp_ns: int) -> Command:
        """A JointState's ``name``, ``effort`` and ``header.stamp`` [ns]: the actuated joints'
        efforts in order, for the step of the stamp (or a bad command: ``why``)."""
        step = self.step_of_stamp(stamp_ns)
        names, effort = list(names), list(effort)
        if len(effort) != len(names):
            return self._bad(step, f"{len(effort)} efforts for {len(names)} names")
        if len(set(names)) != len(names):
            twice = sorted({n for n in names if names.count(n) > 1})
            return self._bad(step, f"joint(s) named twice: {', '.join(twice)}")
        unknown = [n for n in names if n not in self.actuated and n not in self.ignored]
        if unknown:
            return self._bad(step, f"unknown joint(s) {', '.join(unknown)}")
        by_name = dict(zip(names, effort, strict=True))  # lengths checked above
        missing = [n for n in self.actuated if n not in by_name]
        if missing:
            return self._bad(step, f"no effort for {', '.join(missing)}")
        return Command(self.session, step, [by_name[n] for n in self.actuated])

    def _bad(self, step: int, why: str) -> Command:
        return Command(self.session, step, None, why)

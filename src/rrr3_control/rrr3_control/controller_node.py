"""The ``controller`` node: a thin ROS 2 shell around ``rrr3_control.controllers.Controller``.

    ros2 run rrr3_control controller --ros-args -p mode:=flrac_afc

Subscribes ``actuators/state`` (sample k), ``setpoint/window`` (windows of future setpoints) and,
with ``setpoint_stream`` (default true), ``setpoint`` (one setpoint a message), every setpoint
buffered by stamp; publishes
``actuators/command`` (TorqueCommand echoing the sample's ``step``, stamp and ``session``, the
simulator's run token) and ``controller/status``. Topic names are relative: without a namespace
they are ``/actuators/state`` ..., with ``-r __ns:=/cell2`` the whole cell moves. Each sample is
paired with the setpoint of the same stamp, whatever the order in which the two arrive: a sample
whose setpoint has not arrived waits for it. Until one sample has been answered with a setpoint
of its own stamp the node waits without a timeout (it answers a sample only when it has that
sample's setpoint; the simulator's own timeout reports a graph that never starts, and the realtime
simulator holds the robot until step 0 is answered). After that, if no setpoint comes within
``setpoint_timeout`` wall seconds (the stream stopped), the last setpoint is held, the status says
``setpoint_stale``, and later samples without a setpoint are answered at once in the same way
until the stream comes back. Also ``diagnostics`` (diagnostic_msgs, every ``diagnostics_rate`` of
simulation time, rrr3_control.standard_outputs.ControllerHealth). With ``status_batch_samples``
> 0 also ``controller/batch`` (rrr3_msgs/ControllerStatusBatch: the statuses of that many samples,
for a recorder in another process; ``controller/status`` then goes out live every
``status_live_decimation``-th status: docs/recording.md, "Batches").

The pose is estimated by direct kinematics from the joint sensors inside the core (never from
ground truth). ``mode`` is any mode of the controller registry (rrr3_control.registry: the built-in
ones and installed plug-ins, docs/extending.md); a plug-in's own parameters are declared as
``<mode>.<name>`` from its schema (only the start mode's). ``mode`` can change at run time between
built-in modes through the parameter service: the on-set callback refuses unknown modes with the
list of valid ones, and a switch to or from a plug-in (chosen at start); the switch keeps the
controller's state (``Controller.switch_mode``). A plug-in law runs behind the fault boundary
(``rrr3_control.controllers.PluginController``): a step that raises or returns a non-finite torque
or one of the wrong shape is answered with the torque held safe (``plugin_fault_torque``), flagged
in the status's message, counted in ``law_faults`` and logged as a throttled warning. The
published torque is always finite (the core guarantees it; the node checks again and sends zeros
with an error log otherwise). A re-sent sample (same step) is
answered with the same command again, without running the control law twice. The pairing and
stale-state decisions are the pure ``rrr3_control.setpoint_buffer.SetpointBuffer``, the
setpoints' intake (checks on arrival, counts, warnings) the pure
``rrr3_control.setpoint_intake.SetpointIntake``; this node only translates messages, publishes
and runs the wall-clock timer.

Parameters: the robot's (``robot.*``), the ControllerConfig fields (controller.yaml), a plug-in
start mode's own (``<mode>.*``, its schema) and the node's own (config/controller_node.yaml:
setpoint_timeout, status_decimation, setpoint_capacity, setpoint_min_margin, name_check_wait,
name_check_period).

Rejected inputs, each counted in ControllerStatus (``rejected_samples``,
``rejected_setpoints``, ``stale_setpoints``; ``rejected_inputs`` is their sum) and logged as a
throttled warning with the running count: a sensor sample with NaN/inf (the core holds the last good
torque); a setpoint that is non-finite, unreachable or singular for the controller's own model or
has a singularity margin below ``setpoint_min_margin`` (``rrr3_control.setpoint_check``): its
sample is answered with the last good setpoint held, flagged ``setpoint_held`` (and
``setpoint_stale``); a setpoint stamped at or before the last answered sample (it came too late to
be used): dropped.

Windows and the stream (rrr3_control.setpoint_window, docs/processes.md): every setpoint of a
window goes into the same buffer as the stream's, by its own stamp (a window out of stamp order is
taken all the same, counted in ``out_of_order_windows`` and logged; one whose arrays do not hold
three values per stamp is refused whole, ``rejected_windows``). On arrival a window's setpoint
stamped at or before the last answered sample is stale, a non-finite one is rejected (both counted
as the stream's), and one of a stamp the buffer holds already is ignored (``duplicate_setpoints``:
overlapping windows, a window beside the stream); the model check (reachable, singular, margin)
runs for the sample that uses it, so that a window costs one check per sample, not one per
setpoint in one callback: right after a command, for the setpoint the next sample will use
(``SetpointIntake.check_ahead``: off the path from a sample to its command, while the simulator
steps), its result counted and logged when that sample comes. A stream setpoint replaces what
the buffer holds for its stamp (as a repeated stream setpoint does): a live stream corrects a
planned window. ``received`` counts the messages taken
(samples, stream setpoints, windows and their setpoints), logged at exit.

At start-up the executable refuses to run when another node of its fully
qualified name is on the graph, and later warns when one appears (``rrr3_common.unique_name``);
it subscribes to the samples only once that check has passed and it spins (``open_samples``: the
simulator starts when its samples have a subscriber). With ``exit_on_done`` (default true) the
executable ends, as after SIGINT, once the run is over: the simulator's sample writer had matched
and is gone (``run_over``); false keeps it up for the next run.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from rrr3_common.entry_point import run_node
from rrr3_common.own_loop import OwnLoop
from rrr3_common.params import ROBOT_SPECS, NodeParameters, ParamSpec, load_node_settings
from rrr3_common.peer_departure import PeerDeparture
from rrr3_common.qos import (
    BATCH_QOS,
    EXIT_ACK_TIMEOUT_S,
    GRAPH_QOS,
    STREAM_LATE_JOINER_QOS,
    setpoint_qos,
    wait_for_acks_on_exit,
)
from rrr3_common.stamps import decimation, msg_stamp_ns, pairing_key
from rrr3_common.step_batch import StepBatch
from rrr3_common.unique_name import SameNameMonitor, leave_graph_on_failure, wait_for_unique_name
from rrr3_model.errors import ModelError
from rrr3_model.model import Rrr3Model
from rrr3_model.params import RobotParams, load_robot_params
from rrr3_msgs.msg import (
    ActuatorState,
    CartesianSetpoint,
    CartesianSetpointWindow,
    ControllerStatus,
    ControllerStatusBatch,
    TorqueCommand,
)

from .controllers import (
    CONTROLLERS,
    ActuatorSample,
    Controller,
    ControllerConfig,
    controller_schema,
    load_controller_config,
    make_controller,
)
from .conversions import (
    fill_controller_status,
    fill_torque_command,
    sample_from_msg,
    torque_effort,
)
from .errors import ControlConfigError, ControlError
from .inertia_estimation import REFERENCE_ESTIMATORS
from .registry import RegisteredLaw, check_mode
from .sample_history import SampleHistory
from .setpoint_buffer import Action, Pairing, SetpointBuffer
from .setpoint_check import setpoint_rejection
from .setpoint_intake import REFUSED, SetpointIntake
from .setpoint_window import PlannedSetpoint
from .standard_outputs import ControllerHealth
from .trajectory import Setpoint

__all__ = ["ControllerNode", "CONTROLLER_SPECS", "main"]

#: The ControllerConfig parameters' descriptors: rrr3_control/config/controller.yaml.
CONTROLLER_SPECS: Mapping[str, ParamSpec] = controller_schema().specs


#: spin_once without own_loop: the executor's turn [s wall] (run_node's granularity).
SPIN_TIMEOUT_S = 0.5

#: Windows the subscription queues (a window holds 1 / window_rate_hz of setpoints).
WINDOW_DEPTH = 100

def _warm_up(robot: RobotParams, config: ControllerConfig, law: RegisteredLaw,
             law_params: Mapping[str, Any]) -> None:
    """One step of a throwaway controller in every built-in mode (the node can be switched to
    any) and in a plug-in start mode ``law`` (with ``law_params``), at rest on the home pose, so
    that the compiled kernels (numba: loaded from its cache at the first call, or compiled after
    a build, seconds to a minute) are ready before the node says it is ready: the first sample is
    answered within the simulator's command_timeout. The node's own controller is not touched. A
    failure here is left to the real first step."""
    model = Rrr3Model(robot)
    z = np.zeros(3)
    pose = np.asarray(robot.home_pose, dtype=float)
    try:
        sample = ActuatorSample(model.inverse_kinematics(pose), z, z, z)
    except ModelError:
        return
    for mode in sorted(CONTROLLERS):
        with contextlib.suppress(ControlError, ModelError):
            Controller(model, config, mode).update(0.0, sample, Setpoint(pose, z, z))
    if not law.builtin:  # the boundary catches the law's own failures
        with contextlib.suppress(ControlError, ModelError):
            make_controller(law.name, model, config, law_params).update(
                0.0, sample, Setpoint(pose, z, z))


def _of_intake(name: str, doc: str) -> property:
    """A read-only property: the setpoint intake's attribute ``name``."""
    return property(lambda self: getattr(self.intake, name), doc=doc)


class ControllerNode(Node):
    """The controller node (see the module docstring). Keyword arguments go to
    ``rclpy.node.Node``; ``keep_history=True`` keeps per-sample arrays in memory (``history()``)."""

    received = _of_intake("received", "Messages taken: samples, stream setpoints, windows, theirs.")
    rejected_setpoints = _of_intake("rejected_setpoints", "Refused: non-finite or by the model.")
    stale_setpoints = _of_intake("stale_setpoints", "Came after their sample was answered.")
    duplicate_setpoints = _of_intake("duplicate_setpoints", "Window setpoints of a held stamp.")
    rejected_windows = _of_intake("rejected_windows", "Windows refused whole (malformed).")
    out_of_order_windows = _of_intake("out_of_order_windows", "Windows not in stamp order.")

    @leave_graph_on_failure
    def __init__(self, node_name: str = "controller", *, keep_history: bool = False,
                 defer_samples: bool = False, **kwargs: Any):
        super().__init__(node_name, **kwargs)
        params = NodeParameters(self)
        params.declare_dataclass("robot", load_robot_params(), ROBOT_SPECS, prefix="robot.")
        params.declare_dataclass("controller", load_controller_config(), CONTROLLER_SPECS)
        params.declare_schema("own", load_node_settings("rrr3_control", "controller_node"))
        # the registry checks 'mode' first: UnknownModeError, its wording with the valid modes;
        # at run time also no switch to or from a plug-in (_check_mode_switch)
        self._start_law: RegisteredLaw | None = None
        params.add_check("mode", self._check_mode_switch, (ControlError,))
        self.robot = RobotParams(**params.read("robot"))
        self.config = ControllerConfig(**params.read("controller"))
        # the start mode's law; a plug-in's own parameters are declared as '<mode>.<name>'
        law = check_mode(self.config.mode)
        schema = law.schema()
        if schema is not None:
            params.declare_schema("law", schema, prefix=f"{law.name}.")
        params.start()
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self._start_law = law
        self.law_params = law.parameters(params.read("law") if schema is not None else None)
        own = params.read("own")
        self.setpoint_timeout = float(own["setpoint_timeout"])
        self.status_decimation = int(own["status_decimation"])
        self._buffer = SetpointBuffer(int(own["setpoint_capacity"]))
        t_warm = time.monotonic()
        self.get_logger().info("loading the control laws' compiled kernels (numba; after a build "
                               "they compile once, seconds to a minute)")
        _warm_up(self.robot, self.config, law, self.law_params)
        self.get_logger().info(f"kernels ready in {time.monotonic() - t_warm:.2f} s")
        if self.config.aafc_estimator in REFERENCE_ESTIMATORS:
            self.get_logger().warning(
                f"aafc_estimator {self.config.aafc_estimator!r} is a reference for studies: it "
                "measures nothing and sets IN from aafc_schedule_* (counted from the controller's "
                "reset), whatever the robot carries")
        self.controller = make_controller(law.name, Rrr3Model(self.robot), self.config,
                                          self.law_params)
        self._diag_every = decimation(own["diagnostics_rate"], self.config.control_period)
        try:
            self._health = ControllerHealth(own, node_name=self.get_name())
        except ValueError as exc:
            raise ControlError(f"controller: bad diagnostics thresholds: {exc}") from exc
        #: the stream's and the windows' setpoints into the buffer, with the admission test's
        #: own model instance (same parameters as the controller's)
        self.intake = SetpointIntake(self._buffer, Rrr3Model(self.robot),
                                     float(own["setpoint_min_margin"]), self.get_logger())
        # the admission check's kernels too: a window's setpoint is checked when its sample
        # comes, and the first sample must not wait for a compilation (command_timeout)
        z = np.zeros(3)
        setpoint_rejection(self.intake.model, Setpoint(np.asarray(self.robot.home_pose, float),
                                                       z, z), self.intake.min_margin)

        # relative names: `--ros-args -r __ns:=/cell2` moves the whole cell
        #: the per-setpoint stream (``setpoint_stream``) and the windows: both feed the buffer
        self.setpoint_stream = bool(own["setpoint_stream"])
        self._sub_sp = (self.create_subscription(CartesianSetpoint, "setpoint",
                                                 self._on_setpoint, setpoint_qos(1000))
                        if self.setpoint_stream else None)
        self._sub_window = self.create_subscription(CartesianSetpointWindow, "setpoint/window",
                                                    self._on_window, setpoint_qos(WINDOW_DEPTH))
        # writers keep STREAM_DEPTH samples (repairs of a starved separate recorder,
        # rrr3_common.qos)
        # transient local: a separate recorder that matches late still gets them (rrr3_common.qos)
        self._pub_cmd = self.create_publisher(TorqueCommand, "actuators/command",
                                              STREAM_LATE_JOINER_QOS)
        self._pub_status = self.create_publisher(ControllerStatus, "controller/status",
                                                 STREAM_LATE_JOINER_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", GRAPH_QOS)
        # status_batch_samples: the statuses also in batches for a separate recorder
        batch = int(own["status_batch_samples"])
        self._batch = StepBatch(batch, int(own["status_live_decimation"])) if batch else None
        self._pub_batch = (self.create_publisher(ControllerStatusBatch, "controller/batch",
                                                 BATCH_QOS) if batch else None)
        self._m_batch = ControllerStatusBatch()
        self.newest_sample_only = bool(own["newest_sample_only"])
        self.own_loop = bool(own["own_loop"])
        #: the executable: end once the simulator's samples are gone (``run_over``)
        self.exit_on_done = bool(own["exit_on_done"])
        self._simulator = PeerDeparture(on_gone=lambda: self.get_logger().info(
            f"the run is over (no writer of {self._sub_state.topic_name} left): exiting "
            "(exit_on_done)"))
        #: the sample subscription and the own loop (``open_samples``)
        self._sub_state: Any = None
        self._own_loop: Any = None
        #: samples taken from the queue but not answered, a newer one being there (newest policy)
        self.skipped_samples = 0
        self._log_next = 0.0
        self._m_cmd, self._m_status = TorqueCommand(), ControllerStatus()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(self.setpoint_timeout, self._on_setpoint_timeout,
                                        clock=self._steady, autostart=False)
        #: start-up wait of the executable for a same-name node (main: run_node before_ready)
        self.name_check_wait = float(own["name_check_wait"])
        period = float(own["name_check_period"])
        self.name_monitor = SameNameMonitor(self, period, self._steady) if period > 0 else None

        self._last_sp = None
        #: a sample has been answered with a setpoint of its own stamp (before that, never answer)
        self._paired_once = False
        self.samples = 0
        self.stale_samples = 0
        #: rejected sensor samples (the setpoints': ``intake``), samples answered with a held one
        self.rejected_samples = 0
        self.held_samples = 0
        #: samples whose control law gave no usable torque (a plug-in that raised, returned NaN or
        #: the wrong shape; the built-in law's non-finite torque): the torque was held safe
        self.law_faults = 0
        self._last_key: int | None = None
        self._last_step: int | None = None
        self._last_flags: tuple = ()
        self._history = SampleHistory(keep_history)
        if not defer_samples:
            self.open_samples()
        self.get_logger().info(f"controller ready: mode={self.controller.mode}, "
                               f"control period {self.config.control_period} s")

    def open_samples(self) -> None:
        """Subscribe ``actuators/state`` (once). The simulator starts when its sample writer has
        matched a subscriber: the executable (``defer_samples``) subscribes only at its first spin,
        after its start-up name check (``name_check_wait``, 3 s), so that the simulator does not
        start, and re-send sample 0 every resend_period, while nothing takes the samples (a graph
        started by hand recorded the duplicates and the stale answers to them)."""
        if self._sub_state is not None:
            return
        self._sub_state = self.create_subscription(ActuatorState, "actuators/state",
                                                   self._on_state, GRAPH_QOS)
        # the sample first: its command is the deadline, a window (~0.3 ms to take in, 10 a
        # second) is not; a sample whose setpoint is not there yet waits in the buffer and is
        # answered by the setpoint's handler in the same turn. With newest_sample_only _on_state
        # takes the rest of the sample queue itself
        subs = [(self._sub_window, self._on_window, False)]
        if self._sub_sp is not None:
            subs.append((self._sub_sp, self._on_setpoint, False))
        self._own_loop = OwnLoop(self, [(self._sub_state, self._on_state,
                                         self.newest_sample_only), *subs])

    def run_over(self) -> bool:
        """``exit_on_done``: true once a simulator's sample writer had matched and none is left
        (the run ended: done, stopped, or the simulator killed and its DDS lease expired); looks
        at most every PeerDeparture.PERIOD_S. False without ``exit_on_done``."""
        if not self.exit_on_done or self._sub_state is None:
            return False
        return self._simulator.check(time.monotonic(), self._sub_state.get_publisher_count)

    @property
    def rejected_inputs(self) -> int:
        """Every rejected input so far: sensor samples, setpoints, stale setpoints."""
        return self.rejected_samples + self.rejected_setpoints + self.stale_setpoints

    @property
    def stale(self) -> bool:
        """True while the setpoint stream is considered stopped (the last setpoint is held)."""
        return self._buffer.stale

    # ---- parameters ---------------------------------------------------------------------------
    def _check_mode_switch(self, mode: str) -> None:
        """The on-set check of ``mode``: a registered mode (check_mode: UnknownModeError listing
        the valid ones); once started, a switch only between built-in modes (a plug-in is chosen
        at start)."""
        law = check_mode(mode)
        start = self._start_law
        if start is None or mode == self.controller.mode:
            return
        if not (law.builtin and start.builtin):
            plugin = start.name if not start.builtin else mode
            raise ControlConfigError(
                f"mode {mode!r}: controller mode {plugin!r} is a plug-in, chosen at start "
                f"(-p mode:={plugin}); run-time switches are between the built-in modes "
                f"({', '.join(CONTROLLERS)})")

    def _on_parameters_set(self, params: list) -> None:
        for p in params:
            if p.name == "mode" and p.value != self.controller.mode:
                old = self.controller.mode
                self.controller.switch_mode(p.value)
                self.get_logger().info(f"mode switched {old} -> {p.value} at sample "
                                       f"{self._last_step}")
            elif p.name == "setpoint_timeout":
                self.setpoint_timeout = float(p.value)
                self._timer.cancel()
                self.destroy_timer(self._timer)
                self._timer = self.create_timer(self.setpoint_timeout, self._on_setpoint_timeout,
                                                clock=self._steady, autostart=False)
            elif p.name == "status_decimation":
                self.status_decimation = int(p.value)

    # ---- inputs -------------------------------------------------------------------------------
    def _on_setpoint(self, msg: CartesianSetpoint) -> None:
        """The stream (``SetpointIntake.stream``)."""
        self._answer_if_paired(self.intake.stream(msg, self._last_key))

    def _on_window(self, msg: CartesianSetpointWindow) -> None:
        """A window (``SetpointIntake.window``); the model check of its setpoints runs when a
        sample uses one (``_process``)."""
        self._answer_if_paired(self.intake.window(msg, self._last_key))

    def _answer_if_paired(self, pairing: Pairing | None) -> None:
        if pairing is not None:  # a setpoint completed the waiting sample
            self._timer.cancel()
            self._process(pairing)

    def spin_once(self, executor) -> None:
        """One turn of the executable's spin loop (run_node's ``spin_once``). Without
        ``own_loop``: ``executor.spin_once``. With it (rrr3_common.own_loop): wait up to the
        executor's next turn on a wait set holding only the setpoint and sample subscriptions,
        take and handle what is there (the same callbacks), and give the executor a non-blocking
        turn every SERVICE_PERIOD_S (the setpoint timeout, parameter services, the same-name
        check)."""
        self.open_samples()
        if not self.own_loop:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            return
        loop = self._own_loop
        loop.serve(executor)
        loop.wait(loop.next_service - time.monotonic())
        loop.take()

    def _newest_sample(self, msg: ActuatorState) -> ActuatorState:
        """``newest_sample_only``: ``msg`` or, if more samples are already queued behind it, the
        newest of them (taken from the subscription now; the older ones are counted in
        ``skipped_samples`` and never answered: a late controller answers the sample the
        simulator is at, not a backlog of steps it has passed). A queued copy of the same step (a
        re-sent sample) is not a skip."""
        sub = self._sub_state
        while True:
            taken = self._own_loop.take_message(sub)
            if taken is None:
                return msg
            newer = taken[0]
            self.received["samples"] += 1
            if newer.step != msg.step:
                self.skipped_samples += 1
                now = self._steady.now().nanoseconds * 1e-9
                if now >= self._log_next:
                    self._log_next = now + 1.0
                    self.get_logger().info(
                        f"sample {newer.step} came while sample {msg.step} was queued: answering "
                        f"the newest only ({self.skipped_samples} samples skipped so far)")
            msg = newer

    def _on_state(self, msg: ActuatorState) -> None:
        self.received["samples"] += 1
        if self.newest_sample_only:
            msg = self._newest_sample(msg)
        d = self._buffer.offer_sample(pairing_key(msg_stamp_ns(msg.header.stamp)), msg.step, msg)
        if d.action is Action.ANSWER_AGAIN:  # a re-sent sample: the same answer again
            self._pub_cmd.publish(self._m_cmd)
            return
        if d.action is Action.IGNORE:
            return
        self._timer.cancel()  # a wait (if any) ended: answered, superseded or a new one begins
        if d.action is Action.WAIT:
            # Until a sample has been answered with its own setpoint, wait without a timeout: the
            # controller answers a sample only when it has a setpoint for that stamp (the realtime
            # simulator holds the robot until step 0 is answered). Afterwards a missing setpoint
            # times out into the stale hold.
            if self._paired_once:
                self._timer.reset()
            return
        assert d.pairing is not None  # PROCESS carries its pairing
        self._process(d.pairing)

    def _on_setpoint_timeout(self) -> None:
        self._timer.cancel()
        pairing = self._buffer.expire()
        if pairing is not None:
            self._process(pairing)

    # ---- the step -----------------------------------------------------------------------------
    def _process(self, pairing: Pairing) -> None:
        msg, sp = pairing.sample, pairing.setpoint
        ns = msg_stamp_ns(msg.header.stamp)
        if isinstance(sp, PlannedSetpoint):  # from a window: the model check at its use (or the
            sp = self.intake.admitted_planned(sp, ns)  # one check_ahead ran for it)
        if pairing.stale_began:
            self.get_logger().warning(
                f"no setpoint for t = {ns * 1e-9:.6f} s within {self.setpoint_timeout} s: "
                "holding the "
                "last setpoint (setpoint_stale)")
        elif pairing.stale_ended:
            self.get_logger().info("setpoint stream is back")
        held = sp is REFUSED
        stale = sp is None
        if held:  # a refused setpoint: the core holds the last good one (and flags it stale)
            sp = None
        elif not stale:
            self._last_sp = sp
            self._paired_once = True
        rejected_before = self.controller.rejected_inputs
        law_faults_before = self.controller.law_faults
        out = self.controller.update(ns * 1e-9, sample_from_msg(msg), sp,
                                     setpoint_stale=stale or held)
        self._last_key = pairing.key
        if self.controller.rejected_inputs != rejected_before:  # a NaN/inf sensor sample
            self.rejected_samples += self.controller.rejected_inputs - rejected_before
            self.get_logger().warning(
                f"rejected sensor sample for step {msg.step} (NaN or inf): {out.message}; the last "
                f"good torque is held ({self.rejected_samples} rejected samples so far)",
                throttle_duration_sec=1.0)
        if self.controller.law_faults != law_faults_before:  # the law gave no usable torque
            self.law_faults += self.controller.law_faults - law_faults_before
            self.get_logger().warning(
                f"control law fault at step {msg.step}: {out.message} ({self.law_faults} law "
                "faults so far)", throttle_duration_sec=1.0)
        fill_torque_command(self._m_cmd, out, msg.step, msg.header.stamp)
        self._m_cmd.session = msg.session  # echo the run token (the simulator refuses others)
        effort = self._m_cmd.effort
        if not (math.isfinite(effort[0]) and math.isfinite(effort[1])
                and math.isfinite(effort[2])):  # the core guarantees it; never publish one
            self.get_logger().error(f"non-finite torque {list(self._m_cmd.effort)} at step "
                                    f"{msg.step}: zeros sent")
            self._m_cmd.effort = torque_effort(np.zeros(3))
        self._pub_cmd.publish(self._m_cmd)
        self._last_step = msg.step
        self.samples += 1
        self.stale_samples += stale
        self.held_samples += held
        message = "; ".join(filter(None, ["setpoint refused: last good one held" if held else "",
                                          out.message]))
        flags = (out.saturated, out.near_singularity, out.setpoint_stale, held, message, out.mode,
                 self.rejected_inputs)  # a status on every flag change and every new rejection
        batch = self._batch
        if self.samples % self.status_decimation == 0 or flags != self._last_flags:
            m = self._m_status if batch is None else batch.slot("status", ControllerStatus)
            fill_controller_status(m, out, msg.step, msg.header.stamp)
            m.rejected_samples = self.rejected_samples
            m.rejected_setpoints = self.rejected_setpoints
            m.stale_setpoints, m.rejected_inputs = self.stale_setpoints, self.rejected_inputs
            m.setpoint_held, m.message = held, message
            if batch is None or batch.live(self.samples, batch.live_every(self.status_decimation)):
                self._pub_status.publish(m)
        self._last_flags = flags
        if batch is not None:
            batch.note_step(self.samples)
            if batch.due():
                self.flush_batch()
        self._health.observe(out, rejected_inputs=self.rejected_inputs)
        if self._diag_every and self.samples % self._diag_every == 0:
            self._pub_diag.publish(self._health.fill(ns))
        self._history.record(msg.step, ns * 1e-9, self._m_cmd.effort, out, self._last_sp, held)
        # the next sample's setpoint, if a window's: its model check now, while the simulator steps
        self.intake.check_ahead(self._buffer.next_held())

    def flush_batch(self) -> None:
        """Publish the statuses gathered so far (status_batch_samples) as one
        ControllerStatusBatch on controller/batch: every status_batch_samples samples, on exit
        (on_exit, destroy_node) and when a runner asks for it (the one-process cell before its
        recorder drains); nothing without batching, when empty or once the context is gone."""
        batch = getattr(self, "_batch", None)  # None also for a node whose __init__ failed
        if batch is None or self._pub_batch is None or not self.context.ok():
            return
        if not len(batch):
            batch.skip()
            return
        seq, _first, _last, items = batch.take()
        self._m_batch.sequence = seq
        self._m_batch.status = items.get("status", [])
        self._pub_batch.publish(self._m_batch)

    def destroy_node(self) -> None:
        """Publish the partial status batch (if any), then destroy the node."""
        self.flush_batch()
        super().destroy_node()

    def history(self) -> dict[str, np.ndarray]:
        """Per-sample arrays (keep_history=True: ``SampleHistory.arrays``)."""
        return self._history.arrays()

    def history_rows(self) -> Mapping[str, Sequence[Any]]:
        """The live per-sample lists behind ``history()`` (no copy; read them, never change
        them): a watcher of the run (the cell's divergence stop) reads the new rows."""
        return self._history.rows()


def _on_exit(node: ControllerNode, _reason: str) -> None:
    """run_node's on_exit: log what was taken, send the partial status batch, then wait
    (bounded) until the readers acknowledged the last commands and statuses, so that a separate
    recorder gets them (rrr3_common.qos.wait_for_acks_on_exit)."""
    r = node.received
    node.get_logger().info(
        f"received {r['samples']} samples ({node.samples} answered), {r['setpoints']} stream "
        f"setpoints, {r['windows']} windows ({r['window_setpoints']} setpoints, "
        f"{node.duplicate_setpoints} duplicates)")
    node.flush_batch()
    wait_for_acks_on_exit(node, tuple(p for p in (node._pub_cmd, node._pub_status,
                                                  node._pub_batch) if p is not None),
                          EXIT_ACK_TIMEOUT_S)


def main(args: list | None = None) -> int:
    """``ros2 run rrr3_control controller [--ros-args -p mode:=flrac_afc ...]``: spins until
    SIGINT/SIGTERM or, with ``exit_on_done`` (default), until the run is over (``run_over``: the
    simulator's sample writer gone), exit 0 either way; a refused start exits 2 (also when another
    node of its fully qualified name shows up within ``name_check_wait``), a run-time error 1
    (rrr3_common.entry_point.run_node). The sample subscription is made at the first spin, after
    the name check (``open_samples``)."""
    return run_node(lambda: ControllerNode(defer_samples=True), "controller", args,
                    startup_errors=(ControlError, ModelError),
                    runtime_errors=(ControlError, ModelError),
                    before_ready=lambda node, stop: wait_for_unique_name(
                        node, node.name_check_wait, stop=stop), on_exit=_on_exit,
                    spin_once=lambda node, executor: node.spin_once(executor),
                    finished=lambda node: node.run_over())


if __name__ == "__main__":
    raise SystemExit(main())

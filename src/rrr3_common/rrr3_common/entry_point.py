"""``main()`` of every node executable, once: construction apart from spinning (ROS shell module).

    def main(args=None) -> int:
        return run_node(SimulatorNode, "simulator", args, startup_errors=(SimError, ModelError),
                        finished=lambda n: n.stopped,
                        exit_code=lambda n: 0 if n.error is None else 1)

The executables contract (docs/architecture.md): ``rclpy.init(args)`` so ``--ros-args -p`` works;
the node is made and every override checked against the declared parameters (``refuse_undeclared``:
``-p Mode:=rac`` is an error, not an ignored value); a construction error (bad parameter, refused
path...) is logged as ``refused to start: ...`` and exits with ``EXIT_REFUSED`` (2), without a
traceback; ``before_ready(node, stop)`` may refuse too (e.g. a node of the same name is already on
the graph: ``rrr3_common.unique_name``); then ``ready`` is logged and the node spins until
``finished(node)`` (or forever). An error raised while spinning (a package error from a callback)
is logged as ``stopped at run time: ...`` and exits with ``EXIT_FAILED`` (1). SIGINT, SIGTERM or an
external shutdown exit 0.

Clean stop: rclpy's own signal handlers (``rclpy.init``'s default) shut the context down
from the signal, under the callbacks that are still running: a callback then failed with
``RCLError: Failed to publish: publisher's context is invalid`` and the next ``spin_once`` with
``failed to initialize wait set: the given context is not valid`` (seen in 5 of 9 controller
interrupts). ``run_node`` therefore initialises rclpy with ``SignalHandlerOptions.NO`` and installs
its own SIGINT/SIGTERM handlers (``StopRequest``): a signal only records the request; Python runs
the handler in the main thread between two bytecodes, so a callback that is running finishes
normally; the spin loop then ends (within ``SPIN_TIMEOUT_S`` when idle), ``on_exit(node, reason)``
runs with the node and context still valid (a last status, a summary file), and only then are the
executor, the node and the context shut down, in that order, by the one thread that spins. A signal
during construction lets the construction finish and exits 0 without spinning. When ``args`` is
None (an executable: ``sys.argv``) a signal after ``run_node`` returned is ignored until the
process ends (SIG_IGN: Python's finalisation resets a Python-level handler to SIG_DFL, and a
SIGTERM then killed a simulator that was exiting with -15), so a second signal during the teardown
(Ctrl-C in a terminal reaches a whole process group, and a parent such as ``cell_processes``
forwards it once more) is absorbed too; a library call with explicit ``args`` gets its previous
handlers back. Not covered: a signal before ``run_node`` runs (the Python imports
of the executable, ~1 s) has its default effect.

Bounded teardown: the shutdown of the executor, the node and the context is DDS's (Fast DDS
deletes the node's writers and readers and its participant); twice in the recorder's kill -9
test a trajectory whose matched recorder had been SIGKILLed did not come back from it within 20 s
after its ``on_exit`` had ended (the cause inside DDS not found: docs/processes.md). An
executable (``args`` None) therefore arms a watchdog for the teardown: if it has not ended within
``TEARDOWN_TIMEOUT_S`` the process logs ``teardown did not end within ... s; exiting without it``
and every thread's stack on stderr and ends with the run's exit code (``os._exit``). rclpy's
bindings may hold the GIL while they call rcl/DDS, and a Python thread cannot run then;
faulthandler's C watchdog therefore backs it up 1 s later (the stacks, exit code 1). Nothing is
lost by it: ``on_exit`` (last status, acknowledgements) has run, and what is left to do is only
freeing DDS entities, which the process's end frees as well.
``teardown_bound`` is that bound as a context manager. Data that must be safe are made safe
before it, outside the bound: ``finalise(node)`` (the recorder closes its bag there).

Garbage collection: right before ``ready`` the start-up objects (modules, numba
dispatchers, configurations: ~100,000-160,000 objects per node) are collected once and frozen
(``gc.freeze()``: moved to a permanent generation the collector no longer scans). Unfrozen, the
first full (generation-2) collection during a run walked all of them: a 70-110 ms pause of the
controller or the trajectory in a 10 s real-time run across processes here (measured with
``gc.callbacks``), longer than the simulator's 50 ms watchdog. Frozen, the run's collections scan
only what the run itself allocated (none of generation 2 in the same 10 s). Results do not change.

``batch_parameters`` is the parameter side of a batch job without a node of its own (report,
reproduce): the ``--ros-args`` parameters read through a short-lived node in a private context,
declared from the job's settings YAML, validated, unknown names refused. ``run_batch`` is such a
job's ``main()``, once: parameters or ``refused to start`` (exit 2), the ``smoke_test`` tiny job in
a temporary folder, then the job itself with its own (non-ROS) command-line arguments.
"""

from __future__ import annotations

import contextlib
import faulthandler
import gc
import math
import os
import signal
import tempfile
import threading
import traceback
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from .errors import CommonError
from .own_loop import log_profile
from .params import NodeSettings, declare_settings, refuse_undeclared

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_REFUSED", "STOP_SIGNALS", "TEARDOWN_TIMEOUT_S",
           "BACKSTOP_DELAY_S", "StopRequest", "run_node", "teardown_bound",
           "freeze_start_up_objects", "batch_parameters", "run_batch", "EXECUTORS",
           "EXECUTOR_ENV", "make_executor"]

EXIT_OK = 0
#: The node started and then failed (its own error state, or an error raised while spinning).
EXIT_FAILED = 1
#: The node refused to start (bad or unknown parameter, invalid configuration).
EXIT_REFUSED = 2

#: Spin granularity [s wall] while waiting for ``finished`` or a stop request (the longest an idle
#: node takes to notice a signal: Python runs signal handlers only between bytecodes, not inside
#: the executor's wait).
SPIN_TIMEOUT_S = 0.5
#: The signals that ask a node executable to stop.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: The executors an executable can spin, by the name ``RRR3_EXECUTOR`` gives (default
#: ``events``). rclpy's EventsExecutor takes what is ready from callbacks of the middleware
#: instead of building a wait set on every ``spin_once``: across processes in lockstep it costs
#: ~2.5 ms of CPU per 1 kHz step for the four processes where SingleThreadedExecutor costs
#: ~4.5 ms, and ~25 % less to start (docs/processes.md, "Executors").
EXECUTORS: dict[str, Callable[[], Executor]] = {"events": EventsExecutor,
                                                 "single_threaded": SingleThreadedExecutor}
#: The environment variable that picks the executor (one name of EXECUTORS).
EXECUTOR_ENV = "RRR3_EXECUTOR"


def make_executor(environ: Any = None) -> Executor:
    """The executor ``RRR3_EXECUTOR`` names (default ``events``); CommonError for another name."""
    name = (os.environ if environ is None else environ).get(EXECUTOR_ENV, "") or "events"
    if name not in EXECUTORS:
        raise CommonError(f"{EXECUTOR_ENV}={name!r} is not an executor; choose one of "
                          f"{sorted(EXECUTORS)}")
    return EXECUTORS[name]()


#: The longest an executable's teardown (executor, node, context) may take [s wall] before the
#: process ends without it (module docstring, "Bounded teardown"): the executor's own bound (1 s)
#: and a few seconds for DDS to delete its entities (about 0.1 s when it works).
TEARDOWN_TIMEOUT_S = 5.0


class StopRequest:
    """A stop asked by SIGINT/SIGTERM: a flag set by the signal handler, nothing else.

    ``install()`` sets the handlers (main thread only; elsewhere it does nothing and the caller
    keeps the process's handlers), ``restore()`` puts the previous ones back. ``stop()`` (calling
    the object) is true once a signal came; ``signum`` is the first one. ``request(signum)`` is the
    handler's body, callable directly (tests, a parent that wants to stop the node).
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self.count = 0
        self._previous: dict[int, Any] = {}

    def __call__(self) -> bool:
        return self.signum is not None

    def request(self, signum: int, _frame: Any = None) -> None:
        """Record a stop request (the signal handler). Nothing else: no rclpy call from a handler
        (Python runs it between two bytecodes of whatever the main thread does, and only after
        the executor's wait has returned, so waking the executor would gain nothing)."""
        self.count += 1
        if self.signum is None:
            self.signum = signum

    def install(self) -> bool:
        """Install ``request`` for STOP_SIGNALS; False (nothing done) outside the main thread."""
        if threading.current_thread() is not threading.main_thread():
            return False
        for s in STOP_SIGNALS:
            self._previous[s] = signal.signal(s, self.request)
        return True

    def restore(self) -> None:
        """Put back the handlers ``install`` replaced."""
        while self._previous:
            s, h = self._previous.popitem()
            signal.signal(s, h)


def run_node(factory: Callable[[], Any], name: str, args: Sequence[str] | None = None, *,
             startup_errors: tuple[type[BaseException], ...] = (),
             start_failures: tuple[type[BaseException], ...] = (),
             runtime_errors: tuple[type[BaseException], ...] = (),
             finished: Callable[[Any], bool] | None = None,
             exit_code: Callable[[Any], int] | None = None,
             before_ready: Callable[[Any, Callable[[], bool]], None] | None = None,
             on_exit: Callable[[Any, str], None] | None = None,
             finalise: Callable[[Any], None] | None = None,
             keep_signal_handlers: bool | None = None,
             spin_once: Callable[[Any, Any], None] | None = None,
             teardown_timeout: float | None = None) -> int:
    """Run the node ``factory()`` as an executable named ``name``; returns the exit code.

    startup_errors: exception types of a refused construction (besides CommonError, ValueError and
    rclpy's ParameterException); start_failures: exception types of a construction that failed
    for a reason other than its configuration (the recorder's output exists or cannot be
    created): logged as ``could not start: ...``, EXIT_FAILED; runtime_errors: exception types a
    callback may raise that end the run with a logged error (besides the startup ones);
    finished(node): stop spinning when true
    (None: spin until a signal); exit_code(node): the code once finished (default 0).
    before_ready(node, stop): runs after construction, before ``ready`` and before any callback
    (e.g. ``unique_name.wait_for_unique_name``); it may raise a startup error (refused, exit 2) and
    should return early once ``stop()`` is true. on_exit(node, reason): runs once after spinning
    ended, before anything is destroyed (node and context valid), reason one of 'finished',
    'signal', 'failed', 'shutdown'; a runtime/startup error from it is logged and gives exit 1.
    finalise(node): runs once the node was made, after spinning and ``on_exit``, on every way out
    (also after an error, an external shutdown or a signal before ``ready``), before the teardown
    and outside its time bound: for data that must be safe (the recorder closes its bag).
    keep_signal_handlers: leave the SIGINT/SIGTERM handlers installed after returning (default:
    when ``args`` is None, i.e. an executable). See the module docstring for the stop sequence.
    spin_once(node, executor): one turn of the spin loop, returning within about SPIN_TIMEOUT_S
    (default ``executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)``; the realtime simulator waits
    for its commands itself and steps on time).
    teardown_timeout: [s wall] the longest the teardown may take before the process ends with the
    run's code without it (``os._exit``; module docstring, "Bounded teardown"); ``math.inf``:
    unbounded. None (default): TEARDOWN_TIMEOUT_S for an executable (``args`` None), unbounded
    for a library call (a test process must not end from under its caller).
    """
    if teardown_timeout is None:
        teardown_timeout = TEARDOWN_TIMEOUT_S if args is None else math.inf
    stop = StopRequest()
    installed = stop.install()
    keep = (args is None) if keep_signal_handlers is None else bool(keep_signal_handlers)
    try:
        rclpy.init(args=None if args is None else list(args),
                   signal_handler_options=SignalHandlerOptions.NO if installed else None)
        made: dict[str, Any] = {}
        code = EXIT_FAILED  # an unexpected exception from _run propagates
        note = ""
        try:
            code = _run(factory, name, stop, startup_errors, start_failures, runtime_errors,
                        finished, exit_code, before_ready, on_exit, spin_once, made)
            return code
        except BaseException:
            # printed by the interpreter only after the teardown: the watchdog shows it if it
            # ends the process first
            note = "the run ended with:\n" + traceback.format_exc()
            raise
        finally:
            try:
                if finalise is not None and made.get("node") is not None:
                    finalise(made["node"])
            finally:
                _teardown(name, made.get("executor"), made.get("node"), teardown_timeout, code,
                          note)
    finally:
        if not keep:
            stop.restore()
        elif installed:  # kept, as SIG_IGN: the process is ending; a late signal must not kill it
            for s in STOP_SIGNALS:
                signal.signal(s, signal.SIG_IGN)


def freeze_start_up_objects() -> int:
    """Collect once, then ``gc.freeze()`` everything alive (module docstring, "Garbage
    collection"); returns how many objects are frozen."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


#: How much later than the Python watchdog the GIL-free backstop ends the process [s].
BACKSTOP_DELAY_S = 1.0


@contextlib.contextmanager
def teardown_bound(name: str, code: int, timeout: float = TEARDOWN_TIMEOUT_S,
                   note: str = "") -> Iterator[None]:
    """Bound the teardown inside the ``with`` block (module docstring, "Bounded teardown"): if it
    has not ended within ``timeout`` [s wall] (finite), a watchdog thread writes a warning,
    ``note`` (e.g. the error the run ended with) and every thread's stack to stderr and ends the
    process with ``code``. That thread needs the GIL, which a C call of rclpy/DDS may hold for the
    whole hang, so faulthandler's own watchdog (a C thread) backs it up BACKSTOP_DELAY_S later:
    the stacks on stderr and exit code 1. For an executable's last steps only (after its data is
    safe: ``on_exit`` run, a bag closed; faulthandler has one such timer per process, this one
    takes it); ``math.inf``: no bound."""
    watchdog = None
    if math.isfinite(timeout):
        watchdog = threading.Timer(float(timeout), _abandon_teardown,
                                   args=(name, float(timeout), int(code), note))
        watchdog.daemon = True
        watchdog.start()
        faulthandler.dump_traceback_later(float(timeout) + BACKSTOP_DELAY_S, exit=True, file=2)
    try:
        yield
    finally:
        if watchdog is not None:
            faulthandler.cancel_dump_traceback_later()
            watchdog.cancel()


def _teardown(name: str, executor: Any, node: Any, timeout: float, code: int,
              note: str = "") -> None:
    """Shut down ``executor``, destroy ``node``, shut the default context down, in that order
    (the context also when an earlier step raised), within ``teardown_bound``."""
    with teardown_bound(name, code, timeout, note):
        try:
            if executor is not None:
                executor.shutdown(timeout_sec=1.0)
            if node is not None:
                node.destroy_node()
        finally:
            rclpy.try_shutdown()


def _abandon_teardown(name: str, timeout: float, code: int, note: str = "") -> None:
    """The teardown watchdog's end: a line, ``note`` and every thread's Python stack on stderr
    (plain writes to the descriptor: no lock the hung thread could hold), then the process ends
    with ``code``."""
    line = (f"[WARN] [{name}]: teardown did not end within {timeout:g} s (DDS entities still "
            f"being deleted); exiting with {code} without it; where each thread was:\n")
    try:
        os.write(2, line.encode())
        if note:
            os.write(2, note.encode(errors="replace"))
        faulthandler.dump_traceback(file=2, all_threads=True)
    finally:
        os._exit(code)


def _run(factory, name, stop, startup_errors, start_failures, runtime_errors, finished, exit_code,
         before_ready, on_exit, spin_once, made) -> int:
    """run_node's body inside an initialised default context; ``made`` gets the executor and the
    node for the teardown (run_node's ``_teardown``)."""
    logger = rclpy.logging.get_logger(name)
    refused = (CommonError, ValueError, ParameterException, *startup_errors)
    failed = (*refused, *runtime_errors)
    try:
        executor = made["executor"] = make_executor()
    except CommonError as exc:
        logger.error(f"refused to start: {exc}")
        return EXIT_REFUSED
    try:
        node = made["node"] = factory()
        refuse_undeclared(node)
        if before_ready is not None and not stop():
            before_ready(node, stop)
    except refused as exc:
        logger.error(f"refused to start: {exc}")
        return EXIT_REFUSED
    except start_failures as exc:
        logger.error(f"could not start: {exc}")
        return EXIT_FAILED
    if stop():
        logger.info("stopped before ready (signal)")
        return EXIT_OK
    executor.add_node(node)
    freeze_start_up_objects()
    node.get_logger().info("ready")
    reason, code = "shutdown", EXIT_OK
    try:
        while rclpy.ok() and not stop() and (finished is None or not finished(node)):
            if spin_once is None:
                executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            else:
                spin_once(node, executor)
        if stop():
            reason = "signal"
        elif finished is not None and finished(node):
            reason, code = "finished", EXIT_OK if exit_code is None else int(exit_code(node))
    except failed as exc:
        node.get_logger().error(f"stopped at run time: {exc}")
        reason, code = "failed", EXIT_FAILED
    except ExternalShutdownException:
        reason = "shutdown"
    if on_exit is not None and rclpy.ok():
        try:
            on_exit(node, reason)
        except failed as exc:
            node.get_logger().error(f"failed while stopping: {exc}")
            code = EXIT_FAILED
    log_profile(node)  # RRR3_LOOP_PROFILE=1: the own loop's profile (rrr3_common.own_loop)
    return code


def batch_parameters(name: str, settings: NodeSettings, args: Sequence[str]) -> dict:
    """The validated values of ``settings`` for the command line ``args`` (``--ros-args -p
    name:=value``): a node ``name`` in a private context declares them (descriptors), refuses
    undeclared names and bad values (ParameterSpecError / rclpy ParameterException, e.g. a
    string for a double), and is gone again before the job runs."""
    context = rclpy.Context()
    rclpy.init(args=list(args), context=context)
    try:
        node = rclpy.create_node(name, context=context)
        try:
            return declare_settings(node, settings)
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def run_batch(name: str, settings: NodeSettings, argv: Sequence[str],
              job: Callable[[dict, list[str], object], int], *,
              smoke_job: Callable[[str, object], str],
              job_errors: tuple[type[BaseException], ...],
              interrupted: str = "interrupted", stop: StopRequest | None = None,
              ignore_late_signals: bool = False) -> int:
    """``main()`` of a batch executable ``name``; returns the exit code.

    The ``--ros-args`` parameters of ``settings`` are read by ``batch_parameters`` (a bad or unknown
    one: ``refused to start`` and EXIT_REFUSED). With ``smoke_test`` true, ``smoke_job(folder,
    logger)`` runs in a temporary folder, with SIGINT ignored (it ends by itself, soon), and returns
    a summary line; one of ``job_errors`` from it is logged and gives EXIT_FAILED. Otherwise
    ``job(ros_values, own_args, logger)`` runs, ``own_args`` being the command line before
    ``--ros-args`` (without the program name). SIGINT logs ``interrupted`` and exits 0.

    stop: a StopRequest the job polls (a job that spins rclpy executors itself, e.g. the
    one-process cell): it is installed for the job's run (SIGINT/SIGTERM only set the flag, as in
    ``run_node``: Python's KeyboardInterrupt raised inside an executor's callback left a publisher
    on an invalid context), and when it was set the job's return is followed by ``interrupted``
    and EXIT_OK. Without it, SIGINT raises KeyboardInterrupt into the job. ignore_late_signals
    (an executable): after the job, SIGINT/SIGTERM are ignored until the process ends (see
    ``run_node``); otherwise the previous handlers come back.
    """
    logger = rclpy.logging.get_logger(name)
    argv = list(argv)
    try:
        try:
            ros = batch_parameters(name, settings, argv)
        except (CommonError, ValueError, ParameterException) as exc:
            logger.error(f"refused to start: {exc}")
            return EXIT_REFUSED
        if ros["smoke_test"]:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            with tempfile.TemporaryDirectory(prefix=f"rrr3_{name}_smoke_") as tmp:
                try:
                    summary = smoke_job(tmp, logger)
                except job_errors as exc:
                    logger.error(f"smoke test failed: {exc}")
                    return EXIT_FAILED
            logger.info(f"smoke test: {summary}")
            logger.info("ready")
            return EXIT_OK
        own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
        if stop is None:
            return job(ros, own, logger)
        installed = stop.install()
        try:
            code = job(ros, own, logger)
        finally:
            if installed and ignore_late_signals:
                for s in STOP_SIGNALS:
                    signal.signal(s, signal.SIG_IGN)
            elif installed:
                stop.restore()
        if stop():
            logger.warning(interrupted)
            return EXIT_OK
        return code
    except KeyboardInterrupt:
        logger.warning(interrupted)
        return EXIT_OK

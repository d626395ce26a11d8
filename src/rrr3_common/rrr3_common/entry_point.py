"""``main()`` of every node executable, once: construction apart from spinning (ROS shell module).

    def main(args=None) -> int:
        return run_node(SimulatorNode, "simulator", args, startup_errors=(SimError, ModelError),
                        finished=lambda n: n.stopped, exit_code=lambda n: 0 if n.error is None else 1)

The executables contract (docs/architecture.md): ``rclpy.init(args)`` so ``--ros-args -p`` works;
the node is made and every override checked against the declared parameters (``refuse_undeclared``:
``-p Mode:=rac`` is an error, not an ignored value); a construction error (bad parameter, refused
path...) is logged as ``refused to start: ...`` and exits with ``EXIT_REFUSED`` (2), without a
traceback; then ``ready`` is logged and the node spins until ``finished(node)`` (or forever). An
error raised while spinning (a package error from a callback) is logged as ``stopped at run time:
...`` and exits with ``EXIT_FAILED`` (1). SIGINT / external shutdown exit 0.

``batch_parameters`` is the parameter side of a batch job without a node of its own (report,
reproduce): the ``--ros-args`` parameters read through a short-lived node in a private context,
declared from the job's settings YAML, validated, unknown names refused. ``run_batch`` is such a
job's ``main()``, once: parameters or ``refused to start`` (exit 2), the ``smoke_test`` tiny job in
a temporary folder, then the job itself with its own (non-ROS) command-line arguments.
"""

from __future__ import annotations

import signal
import tempfile
from typing import Callable, List, Optional, Sequence, Tuple, Type

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from .errors import CommonError
from .params import NodeSettings, declare_settings, refuse_undeclared

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_REFUSED", "run_node", "batch_parameters", "run_batch"]

EXIT_OK = 0
#: The node started and then failed (its own error state, or an error raised while spinning).
EXIT_FAILED = 1
#: The node refused to start (bad or unknown parameter, invalid configuration).
EXIT_REFUSED = 2

#: Spin granularity [s wall] while waiting for ``finished``.
SPIN_TIMEOUT_S = 0.5


def run_node(factory: Callable[[], object], name: str, args: Optional[Sequence[str]] = None, *,
             startup_errors: Tuple[Type[BaseException], ...] = (),
             runtime_errors: Tuple[Type[BaseException], ...] = (),
             finished: Optional[Callable[[object], bool]] = None,
             exit_code: Optional[Callable[[object], int]] = None,
             spin_once: Optional[Callable[[object, object], None]] = None) -> int:
    """Run the node ``factory()`` as an executable named ``name``; returns the exit code.

    startup_errors: exception types of a refused construction (besides CommonError, ValueError and
    rclpy's ParameterException); runtime_errors: exception types a callback may raise that end the
    run with a logged error (besides the startup ones); finished(node): stop spinning when true
    (None: spin until SIGINT); exit_code(node): the code once finished (default 0);
    spin_once(node, executor): one turn of the spin loop, returning within about SPIN_TIMEOUT_S
    (default ``executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)``; the realtime simulator waits for
    its commands itself).
    """
    rclpy.init(args=None if args is None else list(args))
    logger = rclpy.logging.get_logger(name)
    refused = (CommonError, ValueError, ParameterException, *startup_errors)
    failed = (*refused, *runtime_errors)
    executor = SingleThreadedExecutor()  # made before 'ready': a SIGINT cannot interrupt its set-up
    node = None
    try:
        try:
            node = factory()
            refuse_undeclared(node)
        except refused as exc:
            logger.error(f"refused to start: {exc}")
            return EXIT_REFUSED
        executor.add_node(node)
        node.get_logger().info("ready")  # inside the try: a SIGINT right after it is handled
        try:
            while rclpy.ok() and (finished is None or not finished(node)):
                if spin_once is None:
                    executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
                else:
                    spin_once(node, executor)
        except failed as exc:
            node.get_logger().error(f"stopped at run time: {exc}")
            return EXIT_FAILED
        return EXIT_OK if exit_code is None else int(exit_code(node))
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_OK
    finally:
        executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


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
              job: Callable[[dict, List[str], object], int], *,
              smoke_job: Callable[[str, object], str],
              job_errors: Tuple[Type[BaseException], ...],
              interrupted: str = "interrupted") -> int:
    """``main()`` of a batch executable ``name``; returns the exit code.

    The ``--ros-args`` parameters of ``settings`` are read by ``batch_parameters`` (a bad or unknown
    one: ``refused to start`` and EXIT_REFUSED). With ``smoke_test`` true, ``smoke_job(folder,
    logger)`` runs in a temporary folder, with SIGINT ignored (it ends by itself, soon), and returns
    a summary line; one of ``job_errors`` from it is logged and gives EXIT_FAILED. Otherwise
    ``job(ros_values, own_args, logger)`` runs, ``own_args`` being the command line before
    ``--ros-args`` (without the program name). SIGINT logs ``interrupted`` and exits 0.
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
        return job(ros, own, logger)
    except KeyboardInterrupt:
        logger.warning(interrupted)
        return EXIT_OK

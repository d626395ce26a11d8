"""A buggy second controller, as a separate OS process (tests/test_stray_burst.py; not a test
module): it listens to ``actuators/state`` and, for the samples of a burst's steps, answers with the
burst's torque, copying each sample's stamp, step and session (so the simulator's session check
lets it through, as it would a second controller started by mistake).

    python tests/stray_controller.py START_STEP STEPS TAU1 TAU2 TAU3 [TIMEOUT_S]

Prints ``ready`` once its endpoints exist, ``sent <step>`` per command and ``done`` after the last
burst step; exits 0 then, 1 when TIMEOUT_S (default 300) wall seconds pass first. The DDS domain
is the environment's (ROS_DOMAIN_ID). SIGINT/SIGTERM end it (exit 0).
"""
from __future__ import annotations

import signal
import sys
import time


def main(argv) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from rrr3_common.qos import GRAPH_QOS
    from rrr3_msgs.msg import ActuatorState, TorqueCommand

    start, steps = int(argv[1]), int(argv[2])
    torque = [float(v) for v in argv[3:6]]
    timeout = float(argv[6]) if len(argv) > 6 else 300.0
    stop = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda signum, _frame: stop.append(signum))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("stray_controller", context=ctx)
    pub = node.create_publisher(TorqueCommand, "actuators/command", GRAPH_QOS)
    sent = set()

    def on_state(msg: ActuatorState) -> None:
        if start <= msg.step < start + steps and msg.step not in sent:
            cmd = TorqueCommand()
            cmd.header.stamp = msg.header.stamp
            cmd.step, cmd.session = msg.step, msg.session
            cmd.effort = list(torque)
            pub.publish(cmd)
            sent.add(msg.step)
            print(f"sent {msg.step}", flush=True)

    node.create_subscription(ActuatorState, "actuators/state", on_state, GRAPH_QOS)
    exe = SingleThreadedExecutor(context=ctx)
    exe.add_node(node)
    print("ready", flush=True)
    deadline = time.monotonic() + timeout
    code = 1
    try:
        while not stop and time.monotonic() < deadline:
            if len(sent) == steps:
                pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
                print("done", flush=True)
                code = 0
                break
            exe.spin_once(timeout_sec=0.05)
        if stop:
            code = 0
    finally:
        exe.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv))

"""QoS of the node graph's per-step topics, one definition for every node that uses them.

``GRAPH_QOS``: reliable, keep-last 10, volatile: the *subscriptions* of the per-step topics
(/actuators/state, /actuators/command, /clock ...). Lockstep needs reliable delivery: a lost sample
or command would stall the step pairing until the simulator re-sends.

``STREAM_QOS``: reliable, keep-last ``STREAM_DEPTH`` (1000), volatile: the *publishers* of those
topics (simulator, controller). A reliable keep-last writer is reliable only within its history:
when a reader (a separate recorder starved of CPU) has not acknowledged a sample and the writer's
history is full, the sample is overwritten, and Fast DDS can repair a reader's missing sample only
from that history, after a heartbeat/acknack exchange (the default heartbeat period is 3 s). With
keep last 10 a separate recorder lost runs of 58 consecutive /clock messages under two CPU hogs
(docs/recording.md). 1000 samples cover 4 s of a lockstep run at the real-time factor ~0.25 seen
under contention, 1 s at 1 kHz real time; the history costs memory only (about 1000 x 100-300
bytes per topic), not time per publish. Volatile: a late joiner gets nothing of it.

``setpoint_qos(depth)``: reliable, keep-last ``depth``, **transient local**: the trajectory node
publishes /setpoint with it and the controller subscribes with it, so a controller (or recorder)
that joins late still receives the start window (a volatile publisher is incompatible).

``wait_for_acks(publishers, timeout)``: before a node exits, wait (bounded) until every reader
acknowledged what it published, so a separate recorder gets the run's last samples;
``wait_for_acks_on_exit(node, publishers, timeout)`` the same, with a warning naming what was not
acknowledged (the simulator, the controller and the trajectory on exit).
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["GRAPH_QOS", "STREAM_DEPTH", "STREAM_QOS", "STREAM_LATE_JOINER_QOS", "DESCRIPTION_QOS",
           "BATCH_DEPTH", "BATCH_QOS", "setpoint_qos",
           "wait_for_acks", "wait_for_acks_on_exit", "EXIT_ACK_TIMEOUT_S"]

GRAPH_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)

#: History depth of the per-step publishers [samples] (module docstring).
STREAM_DEPTH = 1000

STREAM_QOS = QoSProfile(depth=STREAM_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                        history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
#: STREAM_QOS, transient-local: the controller's topics. The simulator holds its first step until
#: a separate recorder has matched the simulator's own topics (required_subscribers), but the
#: recorder's match with the controller's writers is a separate discovery that can finish later
#: (a 0.2 s run lost every command in one of ~5 runs); from a transient-local writer a recorder
#: that matches late still gets the samples it missed (the last STREAM_DEPTH). Volatile readers
#: (the simulator) are compatible with it.
STREAM_LATE_JOINER_QOS = QoSProfile(depth=STREAM_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                                    history=HistoryPolicy.KEEP_LAST,
                                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: History depth of the batch publishers (simulator/batch, controller/batch) [batches]: at 10
#: steps a batch, as many steps as STREAM_DEPTH.
BATCH_DEPTH = 100
#: The batch publishers: reliable, transient local (a recorder that matches late still gets the
#: last BATCH_DEPTH batches, as from STREAM_LATE_JOINER_QOS).
BATCH_QOS = QoSProfile(depth=BATCH_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: A latched description (/robot_description, as robot_state_publisher offers it): published once,
#: the last message kept for late subscribers.
DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             history=HistoryPolicy.KEEP_LAST,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


def setpoint_qos(depth: int) -> QoSProfile:
    """Reliable, transient-local, keep-last ``depth`` (>= 1): late joiners get the window."""
    return QoSProfile(depth=max(1, int(depth)), reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.TRANSIENT_LOCAL)


#: How long a node waits on exit for its readers' acknowledgements [s wall]. A Fast DDS reader
#: acknowledges when a heartbeat asks, and the writer's periodic heartbeat comes every 3 s (Fast
#: DDS's default; rmw exposes no setting): measured, wait_for_all_acked after 100 samples to a
#: live reader in another process returned after 2.07-2.63 s in 16 of 16 trials (= 3 s less the
#: time since the last heartbeat), so a bound under 3 s usually ends before any acknowledgement
#: (docs/processes.md). 4 s: the next heartbeat and 1 s to spare.
EXIT_ACK_TIMEOUT_S = 4.0


def wait_for_acks(publishers: Iterable, timeout: float) -> list[str]:
    """Wait until every reader matched by each of ``publishers`` (rclpy Publisher) acknowledged
    all its samples, ``timeout`` [s wall] for all of them together (a reader that died holds a
    wait until DDS declares it gone; the bound keeps an exit prompt). Returns the topic names
    still not acknowledged ([] = everything delivered)."""
    end = time.monotonic() + max(0.0, float(timeout))
    left = []
    for pub in publishers:
        remaining = max(0.0, end - time.monotonic())
        try:
            ok = pub.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9)))
        except RuntimeError:  # rclpy's RCLError / InvalidHandle (context gone): not fatal here
            ok = False
        if not ok:
            left.append(pub.topic_name)
    return left


def wait_for_acks_on_exit(node: Any, publishers: Iterable, timeout: float) -> list[str]:
    """``wait_for_acks`` before ``node`` exits (a process that exits at once takes its unsent or
    unrepaired samples with it: a separate recorder would miss the last ones); a warning on the
    node's logger names the topics still not acknowledged. Returns them."""
    left = wait_for_acks(publishers, timeout)
    if left:
        node.get_logger().warning(f"exit: not every reader acknowledged the last samples within "
                                  f"{timeout} s on {', '.join(left)}")
    return left

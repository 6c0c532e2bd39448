"""What every ITS node shares over ROS: the QoS profiles of its topics and the main loop."""

from __future__ import annotations

import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def _reliable(depth: int, durability: DurabilityPolicy) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=durability,
    )


# The topology and the colliders: the last one reaches late subscribers.
LATCHED = _reliable(1, DurabilityPolicy.TRANSIENT_LOCAL)
# Interactions: latched deep enough that a recorder joining late still gets the session's.
INTERACTIONS = _reliable(1000, DurabilityPolicy.TRANSIENT_LOCAL)
# States: the last frames stay available to late subscribers that ask for transient_local
# (`its status` while paused); those that want only new frames subscribe volatile (LIVE).
# 50 deep: a reader that stalls for up to 50 frames (a recorder compressing a chunk on a busy
# machine) catches up instead of losing them; and a run as fast as possible never gets more
# than ACKNOWLEDGE_EVERY frames ahead of its reliable readers (it waits for their
# acknowledgements, up to ACKNOWLEDGE_TIMEOUT), so that it cannot overwrite frames a recorder
# has not received yet.
STATES = _reliable(50, DurabilityPolicy.TRANSIENT_LOCAL)
ACKNOWLEDGE_EVERY = STATES.depth // 2  # frames
ACKNOWLEDGE_TIMEOUT = 2.0  # [s]
# New frames only: the analysis node's inputs and outputs, and the viewer's.
LIVE = _reliable(100, DurabilityPolicy.VOLATILE)


def spin(node, *, done=lambda: False, period: float = 0.1, linger: float = 0.0) -> None:
    """Run a node until Ctrl-C, the context's shutdown, or done() is true (then on for
    `linger` seconds, for reliable deliveries to complete); then tear it down (the executor,
    the node, rclpy) exactly once."""
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not done():
            executor.spin_once(timeout_sec=period)
        end = time.monotonic() + linger
        while rclpy.ok() and time.monotonic() < end:
            executor.spin_once(timeout_sec=min(period, linger))
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()

"""What rclpy's executor costs a node to take one message, with rclpy's default event
handlers on its per-frame endpoints and without them (its_sim_node/ros/qos.py, QUIET_*).

The node has the analysis node's endpoints for four experiments: eight subscriptions (a state
topic each, twice) and eight publishers (a view and a histogram each). A thousand messages are
queued on one subscription, then taken one per executor wake, as a node that is behind takes
them; the time per message is the executor's (the callback only appends it). The fastest of
five rounds of each, alternating (the machine's speed drifts).
"""

from __future__ import annotations

import time

import rclpy
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Empty

from its_sim_node.ros import middleware
from its_sim_node.ros.qos import QUIET_PUBLISHER, QUIET_SUBSCRIPTION

MESSAGES = 1000
QUEUE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=MESSAGES, reliability=ReliabilityPolicy.RELIABLE
)
DEFAULT = (PublisherEventCallbacks(), SubscriptionEventCallbacks())


def per_message(events, experiments: int = 4) -> float:
    """[us] a message, for a node whose endpoints have these (publisher, subscription) event
    callbacks."""
    publisher_events, subscription_events = events
    context = rclpy.Context()
    middleware.use_profiles()  # as every ITS node
    rclpy.init(context=context)
    try:
        sender = Node("its_bench_sender", context=context)
        node = Node("its_bench_taker", context=context)
        taken = []
        for k in range(2 * experiments):
            node.create_subscription(
                Empty, f"/bench/in{k}", taken.append, QUEUE, event_callbacks=subscription_events
            )
            node.create_publisher(Empty, f"/bench/out{k}", QUEUE, event_callbacks=publisher_events)
        publisher = sender.create_publisher(Empty, "/bench/in0", QUEUE)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 10.0
        while not publisher.get_subscription_count():
            if time.monotonic() > deadline:
                raise RuntimeError("the benchmark's subscription never matched its publisher")
            executor.spin_once(timeout_sec=0.01)
        for _ in range(MESSAGES):
            publisher.publish(Empty())
        start = time.perf_counter()
        while len(taken) < MESSAGES:
            executor.spin_once(timeout_sec=1.0)
        seconds = time.perf_counter() - start
        executor.shutdown()
        return 1e6 * seconds / MESSAGES
    finally:
        rclpy.shutdown(context=context)


def measure(rounds: int = 5) -> dict:
    best = {"default": float("inf"), "none": float("inf")}
    for _ in range(rounds):
        for name, events in (("default", DEFAULT), ("none", (QUIET_PUBLISHER, QUIET_SUBSCRIPTION))):
            best[name] = min(best[name], per_message(events))
    return best


if __name__ == "__main__":
    print(measure())

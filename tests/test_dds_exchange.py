"""Two separate processes exchange an its_msgs message over DDS on loopback."""

import os
import subprocess
import sys
import time
import uuid

import numpy as np
import rclpy
from rclpy.node import Node

from its_msgs.msg import ExperimentState

TALKER = """
import array, sys, time
import rclpy
from its_msgs.msg import ExperimentState
rclpy.init()
node = rclpy.create_node("its_test_talker")
pub = node.create_publisher(ExperimentState, "/its_test/state", 10)
msg = ExperimentState(experiment=sys.argv[1], frame=7)
msg.positions = array.array("f", [0.5, 1.5, 2.5] * 100)
deadline = time.monotonic() + 30.0
while time.monotonic() < deadline:
    pub.publish(msg)
    rclpy.spin_once(node, timeout_sec=0.05)
"""


def test_message_crosses_process_boundary_on_private_domain():
    assert 1 <= int(os.environ["ROS_DOMAIN_ID"]) <= 101
    marker = uuid.uuid4().hex
    talker = subprocess.Popen([sys.executable, "-c", TALKER, marker])
    context = rclpy.Context()
    rclpy.init(context=context)
    received = []
    try:
        node = Node("its_test_listener", context=context)
        node.create_subscription(ExperimentState, "/its_test/state", received.append, 10)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 20.0
        while not any(m.experiment == marker for m in received) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
            assert talker.poll() is None, "talker process died"
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        talker.kill()
        talker.wait()
    mine = [m for m in received if m.experiment == marker]
    assert mine, "no message from the talker process within 20 s"
    assert mine[0].frame == 7
    np.testing.assert_array_equal(
        np.frombuffer(mine[0].positions, np.float32), np.tile(np.float32([0.5, 1.5, 2.5]), 100)
    )

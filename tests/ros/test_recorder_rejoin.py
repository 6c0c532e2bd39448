"""A recorder whose topics are matched but to which nothing is sent, not even the latched
topology, asks for a new participant (and gets one from the runner); one that gets the topology
does not."""

import argparse
import time

import pytest
import rclpy
from rclpy.node import Node

from its_msgs.msg import ExperimentState, MeshTopology
from its_sim_node.recording import recorder
from its_sim_node.recording.bag import BagWriter
from its_sim_node.ros import runner, topics
from its_sim_node.ros.qos import LATCHED, STATES
from waiting import until


class _Publishers:
    """What a simulation offers a recorder, in a context of its own: the topology (latched) and
    one experiment's state topic; the topology sent only if `send`."""

    def __init__(self, send: bool):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("its_test_offer", context=self.context)
        self.topology = self.node.create_publisher(MeshTopology, topics.TOPOLOGY, LATCHED)
        self.state = self.node.create_publisher(ExperimentState, topics.state("a"), STATES)
        if send:
            self.topology.publish(MeshTopology())

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def recorded(tmp_path, monkeypatch):
    monkeypatch.setattr(recorder, "UNSERVED_GRACE", 0.5)
    made = []

    def make(send: bool):
        offer = _Publishers(send)
        context = rclpy.Context()
        rclpy.init(context=context)
        node = recorder.RecorderNode(BagWriter(tmp_path / "r.mcap"), context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        made.append((offer, context, node, executor))
        return node, executor

    yield make
    for offer, context, node, executor in made:
        executor.shutdown()
        node.destroy_node()
        node.writer.close()
        rclpy.try_shutdown(context=context)
        offer.close()


def _spin(executor):
    executor.spin_once(timeout_sec=0.05)


def test_a_recorder_sent_nothing_asks_to_join_again(recorded):
    node, executor = recorded(send=False)
    until(lambda: _spin(executor) or node.rejoin, "the recorder to ask for a new participant")
    assert "not even its latched topology" in node.rejoin and not node.served


def test_a_recorder_sent_the_topology_stays(recorded):
    node, executor = recorded(send=True)
    until(lambda: _spin(executor) or node.served, "the latched topology to reach the recorder")
    start = time.monotonic()
    until(
        lambda: _spin(executor) or time.monotonic() - start > 2 * recorder.UNSERVED_GRACE,
        "twice the grace to pass",
    )
    assert node.rejoin is None


def test_run_builds_the_node_again_in_a_new_context_when_asked():
    built = []

    def build(args):
        node = Node(f"its_test_rebuilt_{len(built)}")
        built.append(node)
        return node

    parser = argparse.ArgumentParser()
    code = runner.run(
        "its test",
        parser,
        build,
        [],
        done=lambda node: len(built) == 2,
        rebuild=lambda node: len(built) == 1,
        after=lambda node: built.index(node) + 10,
    )
    assert code == 11  # after() got the second node
    assert built[0].context is not built[1].context  # a new context: a new participant
    assert not built[1].context.ok()  # torn down


def test_a_state_message_that_never_arrived_is_named_when_the_next_one_comes(tmp_path):
    """The publisher's sequence numbers jump where messages were published and lost (a
    partition longer than the topic's history): the recorder counts and says so at once; a
    lower number is a new publisher (a scene load), not a loss."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = recorder.RecorderNode(BagWriter(tmp_path / "r.mcap"), context=context)
    warned = []
    node.get_logger().warn = warned.append
    try:
        channel = node.writer.channel(topics.state("a"), "its_msgs/msg/ExperimentState", [])
        write = node._writer_for(channel, topics.state("a"))
        for number in (1, 2, 3, 7, 8, 1, 2, 5):
            write(b"\x00\x01\x00\x00", {"publication_sequence_number": number})
        assert node.lost == {topics.state("a"): 3 + 2}
        assert len(warned) == 2 and "3 message(s) of /its/experiments/a/state" in warned[0]
        assert "numbers 4..6" in warned[0] and "numbers 3..4" in warned[1]
        other = node._writer_for(
            node.writer.channel("/its/colliders", "its_msgs/msg/ColliderArray", []),
            "/its/colliders",
        )
        other(b"\x00\x01\x00\x00", {"publication_sequence_number": 9})  # not a state topic
        assert node.lost == {topics.state("a"): 5}
    finally:
        node.destroy_node()
        node.writer.close()
        rclpy.try_shutdown(context=context)

"""spin(): a node that does not settle within the grace period is stopped anyway, and says
what it left undone; one that settles says nothing."""

import rclpy
from rclpy.node import Node

from its_sim_node.ros import runner


def _spin(monkeypatch, unsettled):
    monkeypatch.setattr(runner, "STOP_GRACE", 0.2)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("its_test_runner", context=context)
    runner.spin(node, context=context, done=lambda: True, unsettled=unsettled)
    assert not context.ok()  # torn down


def test_a_node_that_never_settles_says_what_it_left(monkeypatch, capfd):
    _spin(monkeypatch, lambda: "3 frames unacknowledged")
    err = capfd.readouterr().err
    assert "stopping after 0.2 s with 3 frames unacknowledged" in err, err


def test_a_node_that_settles_says_nothing(monkeypatch, capfd):
    asked = []
    _spin(monkeypatch, lambda: asked.append(1) or "")
    assert asked == [1]  # settled at once: asked once, not waited on
    assert "stopping after" not in capfd.readouterr().err

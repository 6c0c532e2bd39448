"""A scene's experiments stepped by several simulation nodes, over ROS (scene/parts.py says
how they stay in lock step).

`its sim SCENE --sim-nodes N` is part 0, the node users talk to (`its_sim`, ros/node.py): it
steps experiments 0, N, 2N, ... and forwards every request it carried out on
/its/parts/command. `its sim SCENE --part J --sim-nodes N` is `PartNode` `its_sim_J`: it steps
experiments J, J + N, ..., publishes their state topics exactly as part 0 publishes its own,
and answers every command on /its/parts/report. Readers (the analysis node, the recorder,
`its resim`, the viewers) see one system: the state topics of all experiments, one topology,
one interaction log.
"""

from __future__ import annotations

import collections
import os
import time

import numpy as np

from its_msgs.msg import PartCommand, PartReport

from ..errors import ITSError, UsageError
from ..scene.parts import Command, Coordinator, carry_out
from ..scene.session import Session
from . import messages, topics
from .state_node import NODE_NAME, StateNode
from .qos import PARTS

LAG_WARNING = 5.0  # [s] part 0 names the parts it has waited for this long
HELLO_PERIOD = 0.1  # [s] how often a part says it is there until it steps its first frame, and
# looks whether its readers changed after that


def node_name(part: int) -> str:
    return NODE_NAME if part == 0 else f"{NODE_NAME}_{part}"


def command_message(command: Command, session: str, interactions, states=()) -> PartCommand:
    """session: the system's name (messages.session_id); interactions: the Interaction
    messages of command.interactions, as published; states: the ExperimentState messages of a
    restore among them."""
    anchors = command.drag_anchors
    return PartCommand(
        session=session,
        sequence=command.sequence,
        interactions=list(interactions),
        states=list(states),
        frame=command.frame,
        publish=command.publish,
        report_anchors=command.report_anchors,
        anchors_for=command.anchors_for,
        drag_anchors=[] if anchors is None else np.asarray(anchors, float).reshape(-1).tolist(),
    )


def command_from_message(msg: PartCommand, vertex_count: int) -> Command:
    states = [messages.state_from_message(s, vertex_count) for s in msg.states]
    anchors = np.asarray(msg.drag_anchors, float).reshape(-1, 3) if len(msg.drag_anchors) else None
    return Command(
        msg.sequence,
        [messages.interaction_from_message(i) for i in msg.interactions],
        msg.frame,
        msg.publish,
        states or None,
        msg.report_anchors,
        msg.anchors_for,
        anchors,
    )


class PartLink:
    """Part 0's end: sends the commands (held back until every part has said it is there),
    takes the reports, says which parts it waits for."""

    def __init__(self, node: StateNode):
        self.node = node
        self.coordinator = Coordinator(node.session)
        self.subscribers = {part: 0 for part in self.coordinator.parts}
        self._backlog: list[PartCommand] = []
        self._waiting_since = None
        self._failed = ""
        self._pub = node.create_publisher(PartCommand, topics.PART_COMMAND, PARTS)
        node.create_subscription(PartReport, topics.PART_REPORT, self._on_report, PARTS)
        # the first command: publish the initial frame (a part names the system's session in
        # every message, and learns it from the commands)
        self.send([], [], frame=node.session.frame, publish=True)

    @property
    def failed(self) -> str:
        """A part's reason for stopping, or empty."""
        return self._failed

    def send(self, interactions, published, *, frame: int, publish: bool, states=()) -> None:
        """interactions: the records the session carried out; published: their messages."""
        session = self.node.session
        vertex_count = session.vertex_count
        command = self.coordinator.command(
            interactions,
            frame=frame,
            publish=publish,
            states=[messages.state_from_message(s, vertex_count) for s in states] or None,
        )
        self._backlog.append(command_message(command, self.node.session_id, published, states))
        self.flush()

    def flush(self) -> None:
        """Send what is held back once every part listens."""
        if not self._backlog or not self.connected:
            return
        for msg in self._backlog:
            self._pub.publish(msg)
        self._backlog = []

    @property
    def connected(self) -> bool:
        parts = self.coordinator.parts
        return self.coordinator.heard and self._pub.get_subscription_count() >= len(parts)

    def ready_for_frame(self) -> bool:
        """Whether every part carried out every command (the next frame may be stepped);
        after LAG_WARNING seconds of waiting, says for which parts it waits."""
        if self._failed:
            return False
        self.flush()
        if self.coordinator.caught_up and not self._backlog:
            self._waiting_since = None
            return True
        now = time.monotonic()
        if self._waiting_since is None:
            self._waiting_since = now
        elif now - self._waiting_since > LAG_WARNING:
            names = ", ".join(node_name(p) for p in self.coordinator.lagging())
            self.node.get_logger().warn(
                f"frame {self.node.session.frame + 1} waits for {names} (no answer to command "
                f"{self.coordinator.sequence} for {now - self._waiting_since:.0f} s)",
                throttle_duration_sec=10.0,
            )
        return False

    def _on_report(self, msg: PartReport) -> None:
        if msg.session and msg.session != self.node.session_id:
            self.node.get_logger().warn(
                f"a report of {msg.node} of another ITS session ({msg.session!r}) ignored: two "
                "ITS systems share this ROS domain",
                throttle_duration_sec=5.0,
            )
            return
        if msg.error:
            self._failed = f"{msg.node}: {msg.error}"
            self.node.get_logger().error(
                f"{msg.node} could not carry out command {msg.sequence + 1}: {msg.error}; the "
                "experiments are out of step, no more frames"
            )
            return
        try:
            self.coordinator.answer(msg.part, msg.sequence, msg.experiments, msg.anchors)
        except ITSError as error:
            self.node.get_logger().warn(f"report ignored: {error}", throttle_duration_sec=5.0)
            return
        self.subscribers[msg.part] = msg.subscribers
        self.flush()


class PartNode(StateNode):
    """Part J (J >= 1) of a scene shared among simulation nodes: carries out part 0's
    commands in its own `Session` of the scene and publishes its experiments' frames."""

    def __init__(self, session: Session, *, context=None):
        part, count = session.part
        if part == 0:
            raise UsageError("part 0 is the simulation node its_sim itself")
        super().__init__(node_name(part), session, context=context)
        self.failed = ""
        self._sequence = -1
        self._stepped = False
        self._queue: collections.deque = collections.deque()
        self._report_pub = self.create_publisher(PartReport, topics.PART_REPORT, PARTS)
        self.create_subscription(PartCommand, topics.PART_COMMAND, self._on_command, PARTS)
        self._reported_subscribers = None
        self._hello = self.create_timer(HELLO_PERIOD, self._say_hello)
        self._retry = self.create_timer(0.002, self._drain)
        self._retry.cancel()  # (frame 0 is published on part 0's first command, named)
        shares = ", ".join(session.sim.experiments[i].name for i in session.own) or "none"
        self.get_logger().info(f"part {part} of {count}: {session.describe()}; steps {shares}")

    @property
    def finished(self) -> bool:
        """A part ends when it cannot go on; otherwise when it is stopped (with its launcher)."""
        return bool(self.failed)

    def _say_hello(self):
        """Until its first frame, a part reports every HELLO_PERIOD; after it, whenever the
        fewest readers of its state topics changed (part 0's first frame waits for as many
        readers on every part, and a reader may join after the last command's report)."""
        if self._stepped and self.fewest_subscribers() == self._reported_subscribers:
            return
        self._report()

    def _report(self, anchors=None, error: str = ""):
        session = self.session
        self._reported_subscribers = self.fewest_subscribers()
        self._report_pub.publish(
            PartReport(
                node=self.get_name(),
                session=self.session_id,
                part=session.part[0],
                sequence=self._sequence,
                frame=session.frame,
                subscribers=self._reported_subscribers,
                experiments=list(session.own),
                anchors=[] if anchors is None else np.asarray(anchors).reshape(-1).tolist(),
                error=error,
            )
        )

    def _on_command(self, msg: PartCommand):
        if self.failed:
            return
        self._queue.append(msg)
        self._drain()

    def _drain(self):
        """Carry out the commands in order; one that steps waits while this node's readers
        lag (as fast as possible, ros/node.py) and is retried shortly."""
        while self._queue and not self.failed:
            msg = self._queue[0]
            steps = msg.frame > self.session.frame
            if steps and not self._readers_caught_up():
                if self._retry.is_canceled():
                    self._retry.reset()
                return
            self._queue.popleft()
            self._carry_out(msg)
        self._retry.cancel()

    def _carry_out(self, msg: PartCommand):
        session = self.session
        try:
            if self.session_id and msg.session != self.session_id:
                raise ITSError(
                    f"a command of ITS session {msg.session!r} reached this part of session "
                    f"{self.session_id!r}: two ITS systems share ROS_DOMAIN_ID "
                    f"{os.environ.get('ROS_DOMAIN_ID', '0')}"
                )
            if msg.sequence != self._sequence + 1:
                raise ITSError(f"command {msg.sequence} came after {self._sequence}; one is lost")
            self.session_id = msg.session
            command = command_from_message(msg, session.vertex_count)
            outcome = carry_out(session, command)
        except ITSError as error:
            self.failed = str(error)
            self.get_logger().error(f"command {msg.sequence}: {error}; stopping")
            self._report(error=self.failed)
            return
        self._sequence = msg.sequence
        if "publishers" in outcome.changes:  # a new scene: a new share of it
            self._make_state_publishers()
        if outcome.publish:
            # the initial conditions go to every state topic, listened to yet or not, as part
            # 0's frame 0 does (its readers may match after the first command: they read it
            # from the topic's history)
            initial = not (self._stepped or outcome.stepped)
            self._publish_states(latch=session.paused or initial)
        self._stepped |= outcome.stepped
        self._report(anchors=outcome.anchors)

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
import copy
import dataclasses
import os
import time

import numpy as np

from its_msgs.msg import ExperimentState, PartCommand, PartReport

from ..errors import ITSError, UsageError
from ..scene.parts import Command, Coordinator, carry_out, catch_up
from ..scene.session import Session
from . import messages, topics
from .state_node import KEPT, NODE_NAME, StateNode
from .qos import PARTS, QUIET_SUBSCRIPTION, RECENT

LAG_WARNING = 5.0  # [s] part 0 names the parts it has waited for this long
WATCH_PERIOD = 0.25  # [s] how often part 0 looks whether every part's node is still there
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


@dataclasses.dataclass(frozen=True)
class Lost:
    """A part whose node DDS no longer sees (its process or its host gone, or cut off longer
    than the participants' lease, ros/fastdds.xml): when, and at which of the session's
    frames."""

    frame: int
    since: float  # [monotonic s]
    wall: float  # [s since the epoch]


class PartLink:
    """Part 0's end: sends the commands (held back until every part has said it is there),
    takes the reports, says which parts it waits for. A part that vanishes holds the session
    (no frame is stepped for the experiments of some parts only) until it is started again,
    when it is caught up from the last frame it published (`catch_up`)."""

    def __init__(self, node: StateNode):
        self.node = node
        self.coordinator = Coordinator(node.session)
        self.subscribers = {part: 0 for part in self.coordinator.parts}
        self._backlog: list[PartCommand] = []
        self._waiting_since = None
        self._failed = ""
        self.lost: dict[int, Lost] = {}
        self._present: set[int] = set()  # parts whose node DDS sees
        self._catching_up: dict[int, int] = {}  # part -> the command its catch-up answers
        self._log: list = []  # every Interaction message sent, for a part started again
        # the other parts' experiments' last few states (CDR), newest last
        self._latest: dict[str, collections.deque] = {}
        self._watched: dict[str, object] = {}  # experiment name -> subscription to its state
        self._pub = node.create_publisher(PartCommand, topics.PART_COMMAND, PARTS)
        node.create_subscription(PartReport, topics.PART_REPORT, self._on_report, PARTS)
        node.create_timer(WATCH_PERIOD, self._watch)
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
        self._log.extend(published)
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
        if self.coordinator.caught_up and not self._backlog and not self.lost:
            self._waiting_since = None
            return True
        now = time.monotonic()
        slow = [p for p in self.coordinator.lagging() if p not in self.lost]  # (gone: named)
        if self._waiting_since is None:
            self._waiting_since = now
        elif now - self._waiting_since > LAG_WARNING and slow:
            names = ", ".join(node_name(p) for p in slow)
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
        answered = self.coordinator.answered.get(msg.part)
        if msg.sequence < 0 and answered is not None and answered >= 0:
            self._catch_up(msg.part)  # started again: it has carried out nothing
            return
        try:
            self.coordinator.answer(msg.part, msg.sequence, msg.experiments, msg.anchors)
        except ITSError as error:
            self.node.get_logger().warn(f"report ignored: {error}", throttle_duration_sec=5.0)
            return
        self.subscribers[msg.part] = msg.subscribers
        if msg.part in self._catching_up and msg.sequence >= self._catching_up[msg.part]:
            del self._catching_up[msg.part]
            lost = self.lost.pop(msg.part, None)
            away = f" after {time.monotonic() - lost.since:.1f} s away" if lost else ""
            self.node.get_logger().info(
                f"{msg.node} is back{away}, caught up at frame {self.node.session.frame}; "
                "the session goes on"
            )
        self.flush()

    # -- parts that vanish and come back ----------------------------------------------------

    def _watch(self) -> None:
        """Name a part whose node DDS no longer sees, and follow the other parts' states (what a
        part started again is restored from)."""
        node, session = self.node, self.node.session
        here = {i.node_name for i in node.get_publishers_info_by_topic(topics.PART_REPORT)}
        for part in self.coordinator.parts:
            if node_name(part) in here:
                self._present.add(part)
            elif part in self._present and part not in self.lost:
                self._present.discard(part)
                self.lost[part] = Lost(session.frame, time.monotonic(), time.time())
                shares = ", ".join(session.experiment_names[i] for i in self.share(part))
                node.get_logger().error(
                    f"{node_name(part)} is gone (DDS no longer sees it: its process or its "
                    f"host lost); the session holds at frame {session.frame} rather than step "
                    f"only some experiments ({shares} are its); start it again with the same "
                    "command to go on from its last frame"
                )
        others = [name for i, name in enumerate(session.experiment_names) if i not in session.own]
        if sorted(others) != sorted(self._watched):  # at the start, and after a scene load
            for subscription in self._watched.values():
                node.destroy_subscription(subscription)
            self._latest = {name: collections.deque(maxlen=KEPT) for name in others}
            self._watched = {
                name: node.create_subscription(
                    ExperimentState,
                    topics.state(name),
                    lambda data, held=self._latest[name]: held.append(data),
                    RECENT,
                    raw=True,
                    event_callbacks=QUIET_SUBSCRIPTION,
                )
                for name in others
            }

    def share(self, part: int) -> range:
        """The experiments `part` steps (positions in the scene)."""
        session = self.node.session
        return range(part, len(session.experiment_names), session.part[1])

    def _catch_up(self, part: int) -> None:
        """A part started again: restore the whole session to the newest frame every experiment
        published (what its own user's restore of states does: an interaction, recorded, that
        `its resim` carries out alike), then send the part its catch-up (scene/parts.py
        catch_up): every interaction so far and those states."""
        from rclpy.serialization import deserialize_message

        from its_msgs.srv import RestoreFrame

        if part in self._catching_up:
            return  # sent already; its hellos until it has carried it out
        node, session = self.node, self.node.session
        kept = {  # experiment -> {frame: its state}, of the frames kept here
            name: {m.frame: m for m in (deserialize_message(d, ExperimentState) for d in held)}
            for name, held in self._latest.items()
        }
        for name, held in node.published.items():
            kept[name] = {m.frame: m for m in held}
        names = session.experiment_names
        common = set.intersection(*(set(kept.get(name, {})) for name in names))
        if not common:
            node.get_logger().error(
                f"{node_name(part)} started again, but no frame of every experiment was "
                "received here to restore the session from; it cannot go on"
            )
            self._failed = f"{node_name(part)}: nothing to catch it up from"
            return
        frame = max(common)  # the newest frame every experiment published
        states = [copy.deepcopy(kept[name][frame]) for name in names]
        node.get_logger().info(
            f"{node_name(part)} started again: the session restored to frame {frame}, the "
            f"last every experiment published, and {node_name(part)} caught up to it "
            f"({len(self._log)} interactions carried out again)"
        )
        reply = node._srv_restore(RestoreFrame.Request(states=states), RestoreFrame.Response())
        if not reply.success:
            self._failed = f"{node_name(part)}: the session could not be restored ({reply.message})"
            node.get_logger().error(self._failed)
            return
        command = Command(  # its interactions and states go as the messages they are
            self.coordinator.sequence,  # the restore's: the part answers it
            [],
            session.frame,
            True,
            report_anchors=self.coordinator.rejoin(part),
        )
        if session.sim.drag is not None:
            command.anchors_for = session.drag_sequence
            command.drag_anchors = session.sim.drag_anchors
        message = command_message(command, node.session_id, self._log, states)
        message.catch_up = part
        self._catching_up[part] = command.sequence
        self._backlog.append(message)  # after the restore, in order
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
        mine = msg.catch_up == session.part[0]
        if (msg.catch_up and not mine) or (not mine and self._sequence < 0 and msg.sequence > 0):
            return  # another part's catch-up; or started again: this one's is coming
        try:
            if self.session_id and msg.session != self.session_id:
                raise ITSError(
                    f"a command of ITS session {msg.session!r} reached this part of session "
                    f"{self.session_id!r}: two ITS systems share ROS_DOMAIN_ID "
                    f"{os.environ.get('ROS_DOMAIN_ID', '0')}"
                )
            if msg.sequence != self._sequence + 1 and not mine:
                raise ITSError(f"command {msg.sequence} came after {self._sequence}; one is lost")
            self.session_id = msg.session
            command = command_from_message(msg, session.vertex_count)
            outcome = (catch_up if mine else carry_out)(session, command)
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

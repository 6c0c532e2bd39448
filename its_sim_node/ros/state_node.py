"""What every simulation node does with its experiments' frames (the one users talk to,
ros/node.py, and the parts that step experiments beside it, ros/parts.py): a state topic per
experiment it steps, each frame published to the topics that have readers, and, running as fast
as possible, the wait for those readers."""

from __future__ import annotations

import collections
import time

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy

from its_msgs.msg import ExperimentState

from ..scene.session import Session
from . import messages, topics
from .qos import ACKNOWLEDGE_EVERY, ACKNOWLEDGE_TIMEOUT, QUIET_PUBLISHER, states

NODE_NAME = "its_sim"
KEPT = 4  # the last states published of each experiment kept (a session restored from them)


class StateNode(Node):
    """What every simulation node does with its experiments' frames: a state topic per
    experiment it steps, publishing each frame to the topics that have readers, and waiting
    for them when running as fast as possible."""

    def __init__(self, name: str, session: Session, *, context=None):
        super().__init__(name, context=context)
        self.session = session
        self.session_id = ""  # the ITS system's name, in every message (messages.session_id)
        self._state_pubs: dict[int, object] = {}  # experiment position -> publisher
        # experiment -> its last KEPT states: what its_sim restores a shared session from when a
        # part comes back (ros/parts.py), so kept by its_sim of a shared scene only
        self.published: dict[str, collections.deque] = {}
        self._keep_published = session.part[0] == 0 and session.part[1] > 1
        self._unacknowledged = 0  # frames published since the readers last acknowledged all
        self._behind_since = None  # when the simulation began waiting for them [monotonic s]
        self._make_state_publishers()

    @property
    def state_topics(self) -> list[str]:
        return [p.topic_name for p in self._state_pubs.values()]

    def fewest_subscribers(self) -> int:
        """The fewest subscribers any of this node's state topics has (0 with none)."""
        counts = [p.get_subscription_count() for p in self._state_pubs.values()]
        return min(counts, default=0)

    def _publish_states(self, *, latch: bool = False):
        """Publish the frame to the experiments' state topics that have subscribers; with
        latch, to all (a paused frame stays available to late subscribers)."""
        session = self.session
        sim = session.sim
        mode = session.options.forces
        listeners = {i: p.get_subscription_count() for i, p in self._state_pubs.items()}
        sent = [i for i in self._state_pubs if listeners[i] > 0 or latch]  # else not even built
        wanted = [i for i in sent if mode == "always" or (mode == "auto" and listeners[i] > 0)]
        forces = dict(zip(wanted, sim.forces_of(wanted)))  # the experiments' side by side
        for index in sent:
            msg = messages.session_state(session, index, forces.get(index), self.session_id)
            self._state_pubs[index].publish(msg)
            if self._keep_published:
                kept = self.published.setdefault(msg.experiment, collections.deque(maxlen=KEPT))
                kept.append(msg)
        self._unacknowledged += 1

    def _readers_caught_up(self) -> bool:
        """Whether the next frame may be stepped. As fast as possible (real_time off), the
        simulation can outrun its readers, and the state topics keep only qos.STATES.depth
        frames for them: so every ACKNOWLEDGE_EVERY frames it waits until the reliable readers (the
        recorder, the analysis node) have acknowledged every frame sent, polling a few
        milliseconds per timer tick so that services stay answered, and after
        ACKNOWLEDGE_TIMEOUT goes on and says which topic lags. In real time the frames come far
        slower than any reader takes them, and a wait would only make the run stutter: the
        topics keep qos.HISTORY_SECONDS of frames instead (qos.states, chosen when they are
        made)."""
        if self._unacknowledged < ACKNOWLEDGE_EVERY or self.session.options.real_time:
            return True
        now = time.monotonic()
        if self._behind_since is None:
            self._behind_since = now
        lagging = self._lagging(Duration(nanoseconds=5_000_000))
        if lagging and now - self._behind_since < ACKNOWLEDGE_TIMEOUT:
            return False
        for topic in lagging:
            self.get_logger().warn(
                f"{self.readers(topic)} has not acknowledged the last {self._unacknowledged} "
                f"frames within {ACKNOWLEDGE_TIMEOUT:g} s; it may miss frames",
                throttle_duration_sec=10.0,
            )
        self._unacknowledged, self._behind_since = 0, None
        return True

    def undelivered(self) -> list[str]:
        """The topics with a reliable reader that has not acknowledged every frame and
        interaction sent: none is what the node waits for when asked to stop, so that a
        recording ends complete."""
        everything = [*self._state_pubs.values(), *self._also_delivered()]
        return self._lagging(Duration(nanoseconds=1_000_000), everything)

    def _also_delivered(self) -> list:
        """Publishers besides the state topics whose readers must have everything at a stop."""
        return []

    def readers(self, topic: str) -> str:
        """The nodes reading `topic` reliably (one of which has not acknowledged), in words:
        rclpy does not tell which of a topic's readers an acknowledgement lacks."""
        names = sorted(
            {
                f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                for i in self.get_subscriptions_info_by_topic(topic)
                if i.qos_profile.reliability == ReliabilityPolicy.RELIABLE
            }
        )
        if not names:
            return f"a reader of {topic}"
        return f"{names[0] if len(names) == 1 else 'one of ' + ', '.join(names)} (of {topic})"

    def _lagging(self, timeout: Duration, publishers=None) -> list[str]:
        """The topics (of `publishers`, the state topics by default) whose reliable readers
        have not acknowledged everything sent within timeout (each waited for in turn)."""
        return [
            p.topic_name
            for p in (self._state_pubs.values() if publishers is None else publishers)
            if p.get_subscription_count() and not p.wait_for_all_acked(timeout)
        ]

    def _make_state_publishers(self):
        """A state topic for each experiment this node steps (again after a scene load)."""
        for publisher in self._state_pubs.values():
            self.destroy_publisher(publisher)
        sim, options = self.session.sim, self.session.options
        names = [e.name for e in sim.experiments]
        rate = options.real_time_factor / sim.settings.time_step if options.real_time else None
        # positions, velocities and the three forces: float32 x 3 per vertex each
        qos = states(rate, 5 * 3 * 4 * sim.model.vertex_count)
        self._state_pubs = {
            index: self.create_publisher(
                ExperimentState, topics.state(names[index]), qos, event_callbacks=QUIET_PUBLISHER
            )
            for index in self.session.own
        }

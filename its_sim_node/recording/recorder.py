"""`its record FILE.mcap`: record every ITS topic into one rosbag2-compatible MCAP file.

Topics are discovered as they appear (every /its/... topic and /parameter_events), subscribed
raw (no deserialization), with the durability their publishers offer so latched topics are
recorded latched. The scene file the simulation runs is attached. Chunks are flushed at least
every second; a write error stops the recorder at once with a non-zero exit.
"""

from __future__ import annotations

import pathlib
import sys
import time

from rcl_interfaces.srv import GetParameters
from rclpy.node import Node
from std_msgs.msg import Empty
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from ..errors import SceneError, UsageError
from ..ros import runner, topics
from ..ros.definitions import message_class
from ..ros.qos import QUIET_SUBSCRIPTION
from . import stores
from .bag import BagWriter, RecordingError, qos_dict

RECORDED_PREFIXES = (topics.PREFIX + "/",)
RECORDED_TOPICS = ("/parameter_events",)
# the analysis node's views repeat the states (a replay through it recreates them);
# /its/ready carries no message, only subscriptions
DERIVED_SUFFIXES = ("/view", topics.READY)
# between the simulation nodes of one scene: the interactions and the states say it all
INTERNAL_PREFIXES = (topics.PARTS,)


def _enum(value) -> str:
    return value.name.lower() if hasattr(value, "name") else str(value).lower()


class RecorderNode(Node):
    """store: what is kept of each state (stores.STORES)."""

    def __init__(
        self,
        writer: BagWriter,
        *,
        store: str = "full",
        context=None,
        discovery_period: float = 0.2,
    ):
        super().__init__("its_recorder", context=context)
        self.writer = writer
        self.store = store
        self.last_write = time.monotonic()  # [monotonic s] when a message was last written
        self._draining_since = None  # [monotonic s] when the first drained() was asked
        self.failed: str | None = None
        self._recorded: dict[str, object] = {}
        self._sequence: dict[str, int] = {}  # a state topic's last publication sequence number
        self.lost: dict[str, int] = {}  # state messages that never arrived, by topic
        self._scene_attached = False
        self._ready = None
        self._matched_at = None  # [monotonic s] when every wanted topic was matched
        self.served = False  # the latched topology has come: the simulation sends to us
        self.rejoin: str | None = None  # why this node should be built again in a new context
        self._parameter_client = self.create_client(GetParameters, "/its_sim/get_parameters")
        self.create_timer(discovery_period, self._discover)
        # a write flushes when due; the timer flushes what waits when no message comes to do
        # it, a tenth of the interval late at most (0.25 s was half of a 0.5 s interval)
        self.create_timer(min(0.25, writer.flush_interval / 10), self._flush)
        self._discover()

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or not types:
                continue
            if not (topic.startswith(RECORDED_PREFIXES) or topic in RECORDED_TOPICS):
                continue
            if topic.endswith(DERIVED_SUFFIXES) or topic.startswith(INTERNAL_PREFIXES):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            type_name = types[0]
            profiles = [
                qos_dict(
                    reliability=_enum(p.qos_profile.reliability),
                    durability=_enum(p.qos_profile.durability),
                    liveliness=_enum(p.qos_profile.liveliness),
                )
                for p in publishers
            ]
            latched = any(
                p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers
            )
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=1000,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL
                if latched
                else DurabilityPolicy.VOLATILE,
                liveliness=LivelinessPolicy.AUTOMATIC,
            )
            stored = type_name
            if topics.is_state(topic) and self.store == "packed":
                stored = stores.PACKED_TYPE
            try:
                channel = self.writer.channel(topic, stored, profiles)
                cls = message_class(type_name)
            except (RecordingError, ImportError, AttributeError, ValueError) as error:
                self.get_logger().warn(f"not recording {topic} ({type_name}): {error}")
                self._recorded[topic] = None
                continue
            self._recorded[topic] = self.create_subscription(
                cls,
                topic,
                self._writer_for(channel, topic),
                qos,
                raw=True,
                event_callbacks=QUIET_SUBSCRIPTION,  # its QoS is the publishers' (ros/qos.py)
            )
            self.get_logger().info(f"recording {topic} [{type_name}]")
        self._report_ready()
        self._check_served()
        if not self._scene_attached and self._parameter_client.service_is_ready():
            self._scene_attached = True
            future = self._parameter_client.call_async(GetParameters.Request(names=["scene"]))
            future.add_done_callback(self._attach_scene)

    def _report_ready(self):
        """Subscribe to /its/ready once the topology, every state topic and, when the analysis
        node runs, every histogram topic are recorded, each subscription matched with its
        publisher (a subscription that exists but is not matched yet would miss the first
        frames of a fast run)."""
        if self._ready is not None or topics.TOPOLOGY not in self._recorded:
            return
        states = [t for t, _ in self.get_topic_names_and_types() if topics.is_state(t)]
        wanted = list(states)
        if "its_analysis" in self.get_node_names():
            wanted += [topics.histogram(topics.experiment_of(t)) for t in states]
        if states and all(
            t in self._recorded and self._recorded[t].get_publisher_count() for t in wanted
        ):
            self._ready = self.create_subscription(Empty, topics.READY, lambda _: None, 1)
            self._matched_at = time.monotonic()
            self.get_logger().info(f"ready: {len(wanted) + 1} topics matched")

    def _check_served(self):
        """A simulation publishes its topology latched: a recorder matched with it receives
        that at once. One that has not after UNSERVED_GRACE is not being sent to: the
        simulation has not discovered this recorder's participant, though the recorder
        discovered the simulation's (seen with Fast DDS 2.14 for 2 of about 380 recorders started
        right after one was killed: then nothing ever arrived). Then it asks to be
        built again in a new context: a new participant, discovered afresh."""
        if self.served or self.rejoin or self._matched_at is None:
            return
        waited = time.monotonic() - self._matched_at
        if waited >= UNSERVED_GRACE:
            self.rejoin = (
                f"matched with the simulation's topics {waited:.0f} s ago but sent nothing, "
                "not even its latched topology: the simulation has not discovered this "
                "recorder; joining again with a new participant"
            )
            self.get_logger().warn(self.rejoin)

    def _attach_scene(self, future):
        values = [] if future.exception() is not None else future.result().values
        if not values:  # the sim went away between discovery and the answer
            reason = future.exception() or "no value"
            self.get_logger().warn(f"scene not attached: the simulation gave none ({reason})")
            return
        path = values[0].string_value
        from ..scene.spec import resolve_path

        try:
            resolved = resolve_path(path)
            self.writer.attach("scene.yaml", resolved.read_bytes(), media_type="application/yaml")
            self.writer.metadata("its", {"scene_path": str(resolved.resolve())})
        except (SceneError, OSError) as error:
            self.get_logger().warn(f"scene file {path!r} not attached: {error}")
        except RecordingError as error:
            self._fail(error)

    def drained(self) -> bool:
        """Asked while the node spins on after a stop request: True once no message has come
        for QUIET seconds of that spinning (a quiet spell before it, while a callback held the
        node, does not count)."""
        now = time.monotonic()
        if self._draining_since is None:
            self._draining_since = now
        return now - max(self.last_write, self._draining_since) >= QUIET

    def _writer_for(self, channel: int, topic: str):
        topology = topic == topics.TOPOLOGY
        state = topics.is_state(topic)
        convert = _converter(self.store) if state else None

        def write(data: bytes, info):
            self.served = self.served or topology
            # log time: when received (rosbag2 does the same); publish time: the publisher's
            # source timestamp from the middleware
            if self.failed:
                return
            if state and isinstance(info, dict):
                self._count_lost(topic, info.get("publication_sequence_number"))
            now = time.time_ns()
            self.last_write = time.monotonic()
            published = info.get("source_timestamp", now) if isinstance(info, dict) else now
            try:
                if convert is not None:
                    data = convert(data)
                self.writer.write(channel, data, log_time=now, publish_time=published or now)
            except RecordingError as error:
                self._fail(error)

        return write

    def _count_lost(self, topic: str, sequence: int | None) -> None:
        """Say so at once when a state topic's publication sequence numbers jump: the messages
        between were published and never arrived (the publisher's history moved on while this
        reader could not be reached), so the recording lacks them. A number lower than the last
        is a new publisher (a scene load), not a loss."""
        if sequence is None:
            return
        last = self._sequence.get(topic)
        self._sequence[topic] = sequence
        if last is None or sequence <= last + 1:
            return
        missing = sequence - last - 1
        self.lost[topic] = self.lost.get(topic, 0) + missing
        self.get_logger().warn(
            f"{missing} message(s) of {topic} never arrived (published as numbers "
            f"{last + 1}..{sequence - 1} of its publisher): the recording lacks them; "
            "`its info` names the frames"
        )

    def _flush(self):
        if self.failed:
            return
        try:
            self.writer.flush_if_due()
        except RecordingError as error:
            self._fail(error)

    def _fail(self, error):
        self.failed = str(error)
        self.get_logger().error(self.failed)


def _converter(store: str):
    """bytes of a published ExperimentState -> bytes to record under `store`; None: as they are."""
    if store == "full":
        return None
    from its_msgs.msg import ExperimentState
    from rclpy.serialization import deserialize_message, serialize_message

    change = stores.pack if store == "packed" else stores.without_forces
    return lambda data: serialize_message(change(deserialize_message(data, ExperimentState)))


QUIET = 0.3  # [s] without a message, after a stop was asked for: everything sent is written
UNSERVED_GRACE = 5.0  # [s] after its topics matched, the latched topology must have come
REJOINS = 3  # new participants a recorder tries before it gives up


def _parser():
    import argparse

    parser = argparse.ArgumentParser(
        prog="its record",
        description=(
            "Record every ITS topic (and /parameter_events) into one MCAP file in the layout "
            "rosbag2 writes; the scene file is attached. Stops on Ctrl-C; a killed recorder "
            "loses at most the last flush interval (its recover)."
        ),
    )
    parser.add_argument("file", help="output .mcap file")
    parser.add_argument(
        "--store",
        choices=list(stores.STORES),
        default="full",
        help="what is kept of each experiment state: "
        + "; ".join(f"{name}: {what}" for name, what in stores.STORES.items())
        + " (default full)",
    )
    parser.add_argument(
        "--flush-interval",
        type=float,
        default=1.0,
        help="longest time between chunk flushes [s] (default 1)",
    )
    return parser


def main(argv=None) -> int:
    writers, joins = [], [0]  # the one file, and the participants it was recorded through

    def build(args):
        if not writers:
            if not args.flush_interval > 0:
                raise UsageError(f"--flush-interval {args.flush_interval} must be > 0 s")
            path = pathlib.Path(args.file)
            if path.parent and not path.parent.exists():
                raise UsageError(f"cannot write {path}: folder {path.parent} does not exist")
            writers.append(BagWriter(path, flush_interval=args.flush_interval))
            writers[0].metadata("its", {"store": args.store})
        joins[0] += 1
        return RecorderNode(writers[0], store=args.store)

    def rebuild(node) -> bool:
        if node.rejoin and joins[0] > REJOINS:
            node.failed = f"{node.rejoin}: gave up after {joins[0]} participants"
        return bool(node.rejoin) and not node.failed

    def finish(node) -> int:
        try:
            node.writer.close()
        except RecordingError as error:
            node.failed = node.failed or str(error)
        if node.failed:
            print(f"its record: {node.failed}", file=sys.stderr)
            return 1
        print(f"its record: wrote {node.writer.message_count} messages to {node.writer.name}")
        if node.lost:
            lost = ", ".join(f"{count} of {topic}" for topic, count in sorted(node.lost.items()))
            print(f"its record: state messages that never arrived: {lost}", file=sys.stderr)
        return 0

    return runner.run(
        "its record",
        _parser(),
        build,
        argv,
        done=lambda node: node.failed,
        rebuild=rebuild,
        # asked to stop: first write what is still arriving (the simulation stops first)
        unsettled=lambda node: (
            ""
            if node.failed or node.drained()
            else "messages still arriving (the recording ends without the rest)"
        ),
        after=finish,
    )

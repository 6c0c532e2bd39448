"""The analysis node `its_analysis`: force histograms and the frame cache, over ROS.

Thin: an `AnalysisSession` (analysis/session.py) keeps the frames and decides what is shown;
this node converts. It subscribes to the topology and, twice, to every experiment's state: once
reliably, every frame into the cache; once best effort and one deep, the newest frame to show,
so that a node that falls behind (a busy machine) shows the newest frame rather than working
through old ones. It publishes,
for the frame being viewed (the newest one while live, a cached one while navigating),
`/its/experiments/<name>/view` (ExperimentState, reconstructed from the cache while
navigating) and `/its/experiments/<name>/histogram` (ForceHistogram). Serves
`/its/histogram/set` (SetHistogram) and `/its/cache/navigate` (NavigateCache).
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Empty

from its_msgs.msg import ExperimentState, ForceHistogram, MeshTopology
from its_msgs.srv import NavigateCache, SetHistogram
from its_sim_node.errors import ControlError, ITSError, UsageError
from its_sim_node.ros import runner, topics
from its_sim_node.ros.qos import LATCHED, LIVE, QUIET_PUBLISHER, QUIET_SUBSCRIPTION
from its_sim_node.ros.services import keep_replies

from ..analysis.cache import FrameCache
from ..analysis.navigation import COMMANDS
from ..analysis.session import AnalysisSession
from . import conversions as convert

PLAYBACK_PERIOD = 0.005  # [s] how often cached playback checks whether the next frame is due
# (only while it plays: an idle executor wake costs a third of a millisecond here, so a timer
# this fast running always took a sixth of a core from the simulation)
REPEAT_PERIOD = 0.5  # [s] how often a cached frame shown is published again (a viewer that
# received a live frame still in flight after the navigation shows the cached one again soon)
# the frame to show: the newest only, never a queue of old ones (and no wait for its reader)
NEWEST = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT
)


class AnalysisNode(Node):
    """capacity: frames the cache holds; max_bytes: its memory bound; source: a recording
    whose frames cache-scope histograms cover (its analysis --from)."""

    def __init__(
        self,
        *,
        context=None,
        capacity: int = 1300,
        max_bytes: int = 512 * 2**20,
        source: str | None = None,
        clock=time.monotonic,
    ):
        super().__init__("its_analysis", context=context)
        self.capacity, self.max_bytes, self.source, self.clock = capacity, max_bytes, source, clock
        self.analysis: AnalysisSession | None = None
        self.topology: MeshTopology | None = None
        self._state_subs = []  # every frame, into the cache
        self._display_subs = []  # the newest frame, to show
        self._newest: dict[str, ExperimentState] = {}  # the last of each, shown again on live
        self._view_pubs: dict[str, object] = {}
        self._histogram_pubs: dict[str, object] = {}
        self._ready = None
        self.create_subscription(MeshTopology, topics.TOPOLOGY, self.on_topology, LATCHED)
        self.create_service(SetHistogram, topics.HISTOGRAM_SET, self._srv_histogram)
        self.create_service(NavigateCache, topics.CACHE_NAVIGATE, self._srv_navigate)
        keep_replies(self)  # no reply lost to discovery (ros/services.py)
        self._playback = self.create_timer(PLAYBACK_PERIOD, self._play_tick)
        self._playback.cancel()  # started by play, stopped when playback stops (_follow_playback)
        self.create_timer(REPEAT_PERIOD, self._repeat_cached)
        self._ready_check = self.create_timer(0.05, self._report_ready)

    @property
    def cache(self) -> FrameCache | None:
        return None if self.analysis is None else self.analysis.cache

    # -- input ------------------------------------------------------------------------------

    def on_topology(self, msg: MeshTopology):
        """A scene: a new cache (unless it is the same scene again), topics for its
        experiments."""
        if self.topology is not None and (
            msg.session == self.topology.session
            and list(msg.experiments) == list(self.topology.experiments)
            and msg.vertex_count == self.topology.vertex_count
            and bytes(msg.triangles) == bytes(self.topology.triangles)
        ):
            return
        self.topology = msg
        masses = np.frombuffer(msg.vertex_masses, np.float32).astype(float)
        fraction = (
            masses / masses.sum() if masses.sum() > 0 else np.full(len(masses), 1 / len(masses))
        )
        cache = FrameCache(
            msg.vertex_count,
            list(msg.experiments),
            fraction,
            capacity=self.capacity,
            max_bytes=self.max_bytes,
        )
        recorded = None
        if self.source is not None:
            from .recording import recorded_magnitudes

            recorded = lambda kind, names: recorded_magnitudes(self.source, kind, names)
        self.analysis = AnalysisSession(cache, recorded=recorded)
        self._follow_playback()  # a new scene is live
        self._newest = {}
        for sub in [*self._state_subs, *self._display_subs]:
            self.destroy_subscription(sub)
        for pub in [*self._view_pubs.values(), *self._histogram_pubs.values()]:
            self.destroy_publisher(pub)
        names = list(msg.experiments)
        # every endpoint here is per frame: none has event handlers (ros/qos.py)
        out, into = dict(event_callbacks=QUIET_PUBLISHER), dict(event_callbacks=QUIET_SUBSCRIPTION)
        self._view_pubs = {
            e: self.create_publisher(ExperimentState, topics.view(e), LIVE, **out) for e in names
        }
        self._histogram_pubs = {
            e: self.create_publisher(ForceHistogram, topics.histogram(e), LIVE, **out)
            for e in names
        }
        # the display's subscriptions first: the executor takes ready subscriptions in the order
        # they were made, so a frame is shown before the slower caching of it
        self._display_subs = [
            self.create_subscription(
                ExperimentState, topics.state(e), self._on_newest, NEWEST, **into
            )
            for e in names
        ]
        self._state_subs = [
            self.create_subscription(ExperimentState, topics.state(e), self._on_state, LIVE, **into)
            for e in names
        ]
        self.get_logger().info(
            f"scene {msg.scene!r}: {msg.vertex_count} vertices, {len(names)} "
            f"experiments; cache {cache.capacity} frames, "
            f"{cache.bytes_per_vertex_per_frame} B per vertex and frame"
        )

    def _report_ready(self):
        """Subscribe to /its/ready once every state subscription is matched with its
        publisher (the simulation holds its first frame until then)."""
        if (
            self._ready is None
            and self._state_subs
            and all(s.get_publisher_count() for s in self._state_subs)
        ):
            self._ready = self.create_subscription(Empty, topics.READY, lambda _: None, 1)
            self._ready_check.cancel()

    def belongs(self, msg: ExperimentState) -> bool:
        """A state of the present scene (not one of a previous scene still in flight) of the
        system whose topology came last (another system's is named and dropped)."""
        analysis = self.analysis
        if analysis is None:
            return False
        if msg.session != self.topology.session:
            self.get_logger().warn(
                f"states of ITS session {msg.session!r} ignored: this node follows session "
                f"{self.topology.session!r} (two ITS systems on one ROS domain, or an old one's "
                "last frames)",
                throttle_duration_sec=5.0,
            )
            return False
        return (
            msg.experiment in analysis.cache.experiments
            and len(msg.positions) == 3 * analysis.cache.vertex_count
        )

    def _on_state(self, msg: ExperimentState):
        if self.belongs(msg):
            self.analysis.add(msg.experiment, convert.frame_input(msg))

    def _on_newest(self, msg: ExperimentState):
        if not self.belongs(msg):
            return
        self._newest[msg.experiment] = msg
        if self.analysis.navigator.live:
            self._show_live(msg)

    def _show_live(self, msg: ExperimentState):
        kind = self.analysis.policy.choice.force
        self._view_pubs[msg.experiment].publish(convert.live_view(msg, kind))  # named as msg
        vectors = convert.force_vectors(msg, kind)
        if vectors is not None:
            self._publish_histogram(msg.experiment, msg.frame, msg.header.stamp, vectors)

    # -- output -----------------------------------------------------------------------------

    def _show_cached(self):
        paused = not self.analysis.navigator.playing
        kind = self.analysis.policy.choice.force
        for index, name, frame in self.analysis.shown():
            msg = convert.view_message(
                name, index, frame, paused=paused, kind=kind, session=self.topology.session
            )
            self._view_pubs[name].publish(msg)
            vectors = getattr(frame, self.analysis.policy.choice.force)
            if vectors is not None:
                self._publish_histogram(name, frame.frame, msg.header.stamp, vectors)

    def _publish_histogram(self, name: str, frame: int, stamp, vectors: np.ndarray):
        h = self.analysis.histogram(name, vectors, now=self.clock())
        choice = self.analysis.policy.choice
        msg = convert.histogram_message(name, frame, stamp, choice, h, self.topology.session)
        self._histogram_pubs[name].publish(msg)

    # -- services ---------------------------------------------------------------------------

    def _srv_histogram(self, request, response):
        if self.analysis is None:
            response.success, response.message = False, "no scene yet: no topology received"
            return response
        try:
            chosen = convert.names(
                force=(request.force, convert.FORCE_KINDS),
                mode=(request.mode, convert.MODES),
                scope=(request.scope, convert.SCOPES),
            )
            response.message = self.analysis.configure(
                **chosen,
                all_experiments=request.all_experiments,
                segment_count=request.segment_count,
                reset_range=request.reset_range,
            )
        except ITSError as error:
            response.success, response.message = False, str(error)
            return response
        response.success = True
        if not self.analysis.navigator.live:
            self._show_cached()
        return response

    def _srv_navigate(self, request, response):
        analysis = self.analysis
        try:
            if analysis is None:
                raise ControlError("the cache is empty; no frame received yet")
            command = convert.names(command=(request.command, COMMANDS))["command"]
            response.message = analysis.navigator.command(
                command, request.percent, now=self.clock()
            )
            response.success = True
        except ITSError as error:
            response.success, response.message = False, str(error)
        if analysis is not None and response.success:
            if analysis.navigator.live:  # the newest frame at once, even while paused
                for msg in list(self._newest.values()):
                    self._show_live(msg)
            else:
                self._show_cached()
        self._follow_playback()
        response.live = analysis is None or analysis.navigator.live
        if analysis is not None and analysis.cache.count:
            cache = analysis.cache
            position = analysis.navigator.position()
            response.frame = cache.get(position, cache.experiments[0]).frame
            response.percent = cache.percent_of(position)
            response.frame_count = cache.count
        return response

    def _repeat_cached(self):
        analysis = self.analysis
        if analysis is not None and not analysis.navigator.live and not analysis.navigator.playing:
            self._show_cached()

    def _play_tick(self):
        if self.analysis is not None and self.analysis.navigator.tick(self.clock()):
            self._show_cached()
        self._follow_playback()

    def _follow_playback(self):
        """The playback timer runs while the navigator plays, and only then."""
        playing = self.analysis is not None and self.analysis.navigator.playing
        if playing and self._playback.is_canceled():
            self._playback.reset()
        elif not playing and not self._playback.is_canceled():
            self._playback.cancel()


def _parser():
    import argparse

    parser = argparse.ArgumentParser(
        prog="its analysis",
        description=(
            "Run the analysis node: force histograms and the frame cache of a running or replayed "
            "simulation."
        ),
    )
    parser.add_argument(
        "--cache-frames",
        type=int,
        default=1300,
        help="frames the cache holds (default 1300, as the thesis)",
    )
    parser.add_argument(
        "--cache-megabytes",
        type=float,
        default=512.0,
        help="upper bound of the cache's memory (default 512)",
    )
    parser.add_argument(
        "--from",
        dest="source",
        metavar="FILE.mcap",
        help="fill the cache from a recording; cache-scope histograms then cover all of its frames",
    )
    return parser


def main(argv=None) -> int:
    def build(args):
        if args.cache_frames < 1 or not args.cache_megabytes > 0:
            raise UsageError("--cache-frames must be >= 1 and --cache-megabytes > 0")
        node = AnalysisNode(
            capacity=args.cache_frames,
            max_bytes=int(args.cache_megabytes * 2**20),
            source=args.source,
        )
        if args.source:
            from .recording import fill_cache

            count = fill_cache(node, args.source)
            node.get_logger().info(f"filled the cache from {args.source}: {count} frames")
        return node

    return runner.run("its analysis", _parser(), build, argv)

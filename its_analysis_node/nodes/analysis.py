"""The analysis node `its_analysis`: force histograms and the frame cache, over ROS.

Subscribes to the topology and every experiment's state; keeps the frames in a `FrameCache`;
publishes for the frame being viewed (the newest one while live, a cached one while navigating)
`/its/experiments/<name>/view` (ExperimentState, reconstructed from the cache while
navigating) and `/its/experiments/<name>/histogram` (ForceHistogram). Serves
`/its/histogram/set` (SetHistogram) and `/its/cache/navigate` (NavigateCache).
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from rclpy.node import Node
from std_msgs.msg import Empty

from its_msgs.msg import ExperimentState, ForceHistogram, MeshTopology
from its_msgs.srv import NavigateCache, SetHistogram
from its_sim_node.ros import messages
from its_sim_node.ros import qos as ros
from its_sim_node.ros.qos import LATCHED, LIVE

from ..analysis import histogram as hist
from ..analysis.cache import Frame, FrameCache

KINDS = {
    ForceHistogram.FORCE_MEMBRANE: "membrane",
    ForceHistogram.FORCE_BENDING: "bending",
    ForceHistogram.FORCE_TOTAL: "total",
}
MODES = {
    ForceHistogram.MODE_FIXED: "fixed",
    ForceHistogram.MODE_COMPRESSED: "compressed",
    ForceHistogram.MODE_EQUALIZED: "equalized",
}
SCOPES = {ForceHistogram.SCOPE_FRAME: "frame", ForceHistogram.SCOPE_CACHE: "cache"}
LIVE_PASSES = 50  # compression passes per frame once a range exists


def frame_input(msg: ExperimentState) -> Frame:
    """What the cache keeps of a received state."""
    p = msg.parameters
    as_vectors = lambda field: (
        np.frombuffer(field, np.float32).reshape(-1, 3) if len(field) else None
    )
    return Frame(
        frame=msg.frame,
        sim_time=msg.sim_time,
        time_step=msg.time_step,
        requested_time_step=msg.requested_time_step,
        interaction_count=msg.interaction_count,
        positions=np.frombuffer(msg.positions, np.float32).reshape(-1, 3),
        membrane=as_vectors(msg.membrane_force),
        bending=as_vectors(msg.bending_force),
        total=as_vectors(msg.total_force),
        parameters=messages.parameters_dict(p),
        pins=dict(zip(msg.constrained_vertices, msg.constrained_dof_masks)),
        drag_vertex=msg.drag_vertex,
        drag_target=tuple(msg.drag_target),
        diverged=msg.diverged,
        cg_iterations=msg.cg_iterations,
    )


def view_message(name: str, index: int, f: Frame, *, paused: bool) -> ExperimentState:
    """An ExperimentState for a cached frame, as the simulation would have sent it."""
    msg = ExperimentState(
        experiment=name,
        experiment_index=index,
        frame=f.frame,
        sim_time=f.sim_time,
        time_step=f.time_step,
        requested_time_step=f.requested_time_step,
        interaction_count=f.interaction_count,
        paused=paused,
        diverged=f.diverged,
        cg_iterations=f.cg_iterations,
        cg_converged=True,
    )
    msg.header.stamp = messages.stamp(f.sim_time)
    msg.header.frame_id = "world"
    msg.positions = messages.floats(f.positions)
    if f.total is not None:
        msg.membrane_force = messages.floats(f.membrane)
        msg.bending_force = messages.floats(f.bending)
        msg.total_force = messages.floats(f.total)
    pins = sorted(f.pins)
    msg.constrained_vertices = messages.uints(pins)
    msg.constrained_dof_masks = messages.uints([f.pins[v] for v in pins], "B")
    msg.drag_vertex, msg.drag_target = f.drag_vertex, list(f.drag_target)
    msg.parameters = messages.parameters_from_dict(f.parameters)
    return msg


class HistogramSettings:
    def __init__(self):
        self.force = ForceHistogram.FORCE_TOTAL
        self.mode = ForceHistogram.MODE_COMPRESSED
        self.scope = ForceHistogram.SCOPE_FRAME
        self.all_experiments = False
        self.segment_count = 16
        self.ranges: dict[str, tuple[float, float] | None] = {}

    def reset_ranges(self):
        self.ranges = {}


class AnalysisNode(Node):
    def __init__(
        self,
        *,
        context=None,
        capacity: int = 1300,
        max_bytes: int = 512 * 2**20,
        source: str | None = None,
    ):
        super().__init__("its_analysis", context=context)
        self.settings = HistogramSettings()
        self.capacity, self.max_bytes = capacity, max_bytes
        self.cache: FrameCache | None = None
        self.topology: MeshTopology | None = None
        self.source = source  # a recording whose frames the cache scope covers
        self._state_subs = []
        self._view_pubs: dict[str, object] = {}
        self._histogram_pubs: dict[str, object] = {}
        self.viewing: int | None = None  # cache position shown; None: live
        self.playing = False
        self._cache_scope: dict = {}
        self.create_subscription(MeshTopology, "/its/topology", self._on_topology, LATCHED)
        self.create_service(SetHistogram, "/its/histogram/set", self._srv_histogram)
        self.create_service(NavigateCache, "/its/cache/navigate", self._srv_navigate)
        self._play_timer = None
        self._ready = None
        self._last_play = time.monotonic()

    # -- input ------------------------------------------------------------------------------

    def _on_topology(self, msg: MeshTopology):
        if self.topology is not None and (
            list(msg.experiments) == list(self.topology.experiments)
            and msg.vertex_count == self.topology.vertex_count
            and bytes(msg.triangles) == bytes(self.topology.triangles)
        ):
            return
        self.topology = msg
        masses = np.frombuffer(msg.vertex_masses, np.float32).astype(float)
        fraction = (
            masses / masses.sum() if masses.sum() > 0 else np.full(len(masses), 1 / len(masses))
        )
        self.cache = FrameCache(
            msg.vertex_count,
            list(msg.experiments),
            fraction,
            capacity=self.capacity,
            max_bytes=self.max_bytes,
        )
        self.settings.reset_ranges()
        self.viewing, self.playing = None, False
        for sub in self._state_subs:
            self.destroy_subscription(sub)
        for pub in [*self._view_pubs.values(), *self._histogram_pubs.values()]:
            self.destroy_publisher(pub)
        self._view_pubs = {
            e: self.create_publisher(ExperimentState, f"/its/experiments/{e}/view", LIVE)
            for e in msg.experiments
        }
        self._histogram_pubs = {
            e: self.create_publisher(ForceHistogram, f"/its/experiments/{e}/histogram", LIVE)
            for e in msg.experiments
        }
        self._state_subs = [
            self.create_subscription(
                ExperimentState, f"/its/experiments/{e}/state", self._on_state, LIVE
            )
            for e in msg.experiments
        ]
        if self._ready is None:  # inputs connected: tell a waiting simulation
            self._ready = self.create_subscription(Empty, "/its/ready", lambda _: None, 1)
        self.get_logger().info(
            f"scene {msg.scene!r}: {msg.vertex_count} vertices, {len(msg.experiments)} "
            f"experiments; cache {self.cache.capacity} frames, "
            f"{self.cache.bytes_per_vertex_per_frame} B per vertex and frame"
        )

    def _on_state(self, msg: ExperimentState):
        if self.cache is None or msg.experiment not in self.cache.experiments:
            return
        if len(msg.positions) != 3 * self.cache.vertex_count:
            return  # a state of a previous scene still in flight
        stored = self.cache.add(msg.experiment, frame_input(msg))
        if self.viewing is None:
            self._show_live(msg)
        elif stored and self.cache.count == self.cache.capacity and self.viewing is not None:
            self.viewing = max(0, self.viewing - 1)  # the ring moved under the viewed frame

    # -- output -----------------------------------------------------------------------------

    def _show_live(self, msg: ExperimentState):
        self._view_pubs[msg.experiment].publish(msg)
        vectors = _field(msg, self.settings.force)
        if vectors is None:
            return
        self._publish_histogram(msg.experiment, msg.frame, msg.header.stamp, vectors)

    def _show_cached(self):
        for index, name in enumerate(self.cache.experiments):
            frame = self.cache.get(self.viewing, name)
            msg = view_message(name, index, frame, paused=not self.playing)
            self._view_pubs[name].publish(msg)
            vectors = getattr(frame, KINDS[self.settings.force])
            if vectors is not None:
                self._publish_histogram(name, frame.frame, msg.header.stamp, vectors)

    def _publish_histogram(self, name: str, frame: int, stamp, vectors: np.ndarray):
        s = self.settings
        values = np.linalg.norm(np.asarray(vectors, float).reshape(-1, 3), axis=1)
        h = self._histogram(name, values)
        msg = ForceHistogram(
            experiment=name,
            all_experiments=s.all_experiments,
            frame=frame,
            force=s.force,
            mode=s.mode,
            scope=s.scope,
            minimum=float(h.boundaries[0]),
            maximum=float(h.boundaries[-1]),
        )
        msg.header.stamp = stamp
        msg.header.frame_id = "world"
        msg.boundaries = [float(b) for b in h.boundaries]
        msg.counts = messages.uints(h.counts)
        msg.vertex_segments = messages.uints(h.segment, "H")
        self._histogram_pubs[name].publish(msg)

    def _histogram(self, name: str, values: np.ndarray) -> hist.Histogram:
        """The vertex segments of `values` under the current settings; the counts are of the
        scope's values (this frame or the cache, one experiment or all)."""
        s = self.settings
        mode = MODES[s.mode]
        key = "*" if s.all_experiments else name
        if s.scope == ForceHistogram.SCOPE_CACHE:
            reference = self._cache_values(key)
        elif s.all_experiments:
            reference = self._frame_values_all(values)
        else:
            reference = values
        if mode == "equalized":
            return hist.equalized(reference, s.segment_count, of=values)
        if mode == "compressed" or s.ranges.get(key) is None:
            range_ = s.ranges.get(key)
            if range_ is None:
                range_ = (
                    (float(reference.min()), float(reference.max()))
                    if reference.size
                    else (0.0, 1.0)
                )
            if mode == "compressed":
                # live frames continue from the last range a bounded number of passes, so the
                # range follows the forces over a few frames; a fresh range runs to the end
                passes = LIVE_PASSES if key in s.ranges else 500
                result = hist.compress(reference, *range_, s.segment_count, max_iterations=passes)
                range_ = (result.minimum, result.maximum)
            s.ranges[key] = range_
        full = hist.fixed(reference, *s.ranges[key], s.segment_count)
        mine = hist.fixed(values, *s.ranges[key], s.segment_count)
        return hist.Histogram(full.boundaries, full.counts, mine.segment)

    def _frame_values_all(self, values):
        """This frame's values of every experiment (the newest cached frame for the others)."""
        if self.cache.count == 0:
            return values
        position = self.cache.count - 1 if self.viewing is None else self.viewing
        chunks = []
        for other in self.cache.experiments:
            frame = self.cache.get(position, other)
            vectors = getattr(frame, KINDS[self.settings.force])
            if vectors is not None:
                chunks.append(np.linalg.norm(vectors, axis=1))
        return np.concatenate(chunks) if chunks else values

    def _cache_values(self, key: str) -> np.ndarray:
        """All cached (or recorded, with --from) values of the force kind; recomputed at most
        once a second as the cache grows."""
        kind = KINDS[self.settings.force]
        count = self.cache.count
        held = self._cache_scope.get((kind, key))
        if held is not None and (held[0] == count or time.monotonic() - held[1] < 1.0):
            return held[2]
        names = None if key == "*" else [key]
        if self.source is not None:
            from .recording import recorded_magnitudes

            values = recorded_magnitudes(self.source, kind, None if names is None else tuple(names))
        else:
            values = self.cache.magnitudes(kind, names)
        self._cache_scope[(kind, key)] = (count, time.monotonic(), values)
        return values

    # -- services ---------------------------------------------------------------------------

    def _srv_histogram(self, request, response):
        problems = []
        if request.force not in KINDS:
            problems.append(
                f"force {request.force} unknown; allowed 0 membrane, 1 bending, 2 total"
            )
        if request.mode not in MODES:
            problems.append(
                f"mode {request.mode} unknown; allowed 0 fixed, 1 compressed, 2 equalized"
            )
        if request.scope not in SCOPES:
            problems.append(f"scope {request.scope} unknown; allowed 0 frame, 1 cache")
        if request.segment_count and not 2 <= request.segment_count <= 1024:
            problems.append(f"segment_count {request.segment_count}; allowed 2..1024 (0 keeps)")
        if problems:
            response.success, response.message = False, "; ".join(problems)
            return response
        s = self.settings
        s.force, s.mode, s.scope = request.force, request.mode, request.scope
        s.all_experiments = request.all_experiments
        if request.segment_count:
            s.segment_count = request.segment_count
        if request.reset_range or request.segment_count:
            s.reset_ranges()
        self._cache_scope.clear()
        if self.viewing is not None:
            self._show_cached()
        response.success = True
        response.message = (
            f"{KINDS[s.force]} force, {MODES[s.mode]}, {SCOPES[s.scope]} scope, "
            f"{'all experiments' if s.all_experiments else 'per experiment'}, "
            f"{s.segment_count} segments"
        )
        return response

    def _srv_navigate(self, request, response):
        cache = self.cache
        command = request.command
        if cache is None or cache.count == 0:
            return self._navigated(response, False, "the cache is empty; no frame received yet")
        last = cache.count - 1
        current = last if self.viewing is None else self.viewing
        if command == NavigateCache.Request.LIVE:
            self.viewing, self.playing = None, False
            return self._navigated(response, True, "following the simulation")
        if command == NavigateCache.Request.PAUSE:
            self.playing = False
            self.viewing = current
        elif command == NavigateCache.Request.PLAY:
            self.viewing, self.playing = current, True
            self._start_playback()
        elif command == NavigateCache.Request.FIRST:
            self.viewing = 0
        elif command == NavigateCache.Request.LAST:
            self.viewing = last
        elif command == NavigateCache.Request.NEXT:
            self.viewing = min(current + 1, last)
        elif command == NavigateCache.Request.PREVIOUS:
            self.viewing = max(current - 1, 0)
        elif command == NavigateCache.Request.PERCENT:
            try:
                self.viewing = cache.position_at_percent(request.percent)
            except ValueError as error:
                return self._navigated(response, False, str(error))
        else:
            return self._navigated(
                response,
                False,
                f"command {command} unknown; allowed 0..7 "
                "(FIRST, LAST, NEXT, PREVIOUS, PERCENT, PLAY, PAUSE, LIVE)",
            )
        self._show_cached()
        return self._navigated(
            response,
            True,
            f"viewing cached frame {cache.get(self.viewing, cache.experiments[0]).frame}",
        )

    def _navigated(self, response, success, message):
        response.success, response.message = success, message
        cache = self.cache
        response.live = self.viewing is None
        if cache is not None and cache.count:
            position = cache.count - 1 if self.viewing is None else self.viewing
            response.frame = cache.get(position, cache.experiments[0]).frame
            response.percent = cache.percent_of(position)
            response.frame_count = cache.count
        return response

    def _start_playback(self):
        if self._play_timer is None:
            self._play_timer = self.create_timer(0.005, self._play_tick)
        self._last_play = time.monotonic()

    def _play_tick(self):
        if not self.playing or self.viewing is None:
            return
        frame = self.cache.get(self.viewing, self.cache.experiments[0])
        if time.monotonic() - self._last_play < frame.requested_time_step:
            return
        self._last_play = time.monotonic()
        if self.viewing >= self.cache.count - 1:
            self.playing = False
            return
        self.viewing += 1
        self._show_cached()


def _field(msg: ExperimentState, force: int):
    field = {
        ForceHistogram.FORCE_MEMBRANE: msg.membrane_force,
        ForceHistogram.FORCE_BENDING: msg.bending_force,
        ForceHistogram.FORCE_TOTAL: msg.total_force,
    }[force]
    return np.frombuffer(field, np.float32).reshape(-1, 3) if len(field) else None


def main(argv=None) -> int:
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
    args, ros_args = parser.parse_known_args(argv)
    if args.cache_frames < 1 or not args.cache_megabytes > 0:
        print(
            "its analysis: --cache-frames must be >= 1 and --cache-megabytes > 0", file=sys.stderr
        )
        return 2
    rclpy.init(args=["--ros-args", *ros_args] if ros_args else None)
    node = AnalysisNode(
        capacity=args.cache_frames, max_bytes=int(args.cache_megabytes * 2**20), source=args.source
    )
    if args.source:
        from its_sim_node.errors import RecordingError

        from .recording import fill_cache

        try:
            count = fill_cache(node, args.source)
        except RecordingError as error:
            print(f"its analysis: {error}", file=sys.stderr)
            rclpy.try_shutdown()
            return 2
        node.get_logger().info(f"filled the cache from {args.source}: {count} frames")
    ros.spin(node)
    return 0

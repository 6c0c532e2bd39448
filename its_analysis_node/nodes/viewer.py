"""`its view`: the bridge from ROS to Rerun (spawned viewer, gRPC server, or an .rrd file).

Subscribes to the topology, the colliders and, per experiment, the analysis node's `view` and
`histogram` topics, so a cached frame is shown exactly as a live one; logs through `RerunView`.
"""

from __future__ import annotations

import sys

import numpy as np
import rerun as rr
from rclpy.node import Node
from std_msgs.msg import Empty

from its_msgs.msg import Collider, ColliderArray, ExperimentState, ForceHistogram, MeshTopology
from its_sim_node.errors import UsageError
from its_sim_node.ros import messages, runner, topics
from its_sim_node.ros.qos import LATCHED, LIVE, QUIET_SUBSCRIPTION

from ..view.rerun_view import RerunView, blueprint
from . import conversions as convert


class ViewerNode(Node):
    def __init__(self, view: RerunView, *, context=None, on_topology=None):
        super().__init__("its_viewer", context=context)
        self.view = view
        self._on_new_topology = on_topology
        self._subs = []
        self._topology: MeshTopology | None = None
        self._force = "total"  # the kind the histograms show, whose arrows are drawn
        self._colliders = None
        self.frames_logged = 0
        self._ready = None
        self.create_subscription(MeshTopology, topics.TOPOLOGY, self._on_topology, LATCHED)
        self.create_timer(0.05, self._check_ready)
        self.create_subscription(ColliderArray, topics.COLLIDERS, self._on_colliders, LATCHED)

    def _on_topology(self, msg: MeshTopology):
        self._topology = msg
        self.view.topology(
            experiments=list(msg.experiments),
            triangles=msg.triangles,
            rest_positions=msg.rest_positions,
            edges=msg.edges,
            color=msg.color,
            spacing=msg.experiment_offsets,
        )
        if self._on_new_topology is not None:
            self._on_new_topology(list(msg.experiments), self.view.center, self.view.extent)
        for sub in self._subs:
            self.destroy_subscription(sub)
        self._subs = []
        for name in msg.experiments:
            for cls, topic, callback in (
                (ExperimentState, topics.view(name), self._on_view),
                (ForceHistogram, topics.histogram(name), self._on_histogram),
            ):
                self._subs.append(
                    self.create_subscription(
                        cls, topic, callback, LIVE, event_callbacks=QUIET_SUBSCRIPTION
                    )  # per frame (ros/qos.py)
                )
        if self._colliders is not None:
            self._on_colliders(self._colliders)

    def _check_ready(self):
        """Report ready on /its/ready once every view and histogram topic is connected."""
        if self._ready is None and self._subs and all(s.get_publisher_count() for s in self._subs):
            self._ready = self.create_subscription(Empty, topics.READY, lambda _: None, 1)

    def _on_colliders(self, msg: ColliderArray):
        self._colliders = msg
        if self._topology is None:
            return
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.view.colliders(
            [
                (
                    c.name,
                    "sphere" if c.shape == Collider.SHAPE_SPHERE else "cube",
                    list(c.center),
                    c.size,
                    c.enabled,
                )
                for c in msg.colliders
            ],
            sim_time=t,
        )

    def _on_view(self, msg: ExperimentState):
        forces = convert.force_vectors(msg, self._force)
        positions = np.frombuffer(msg.positions, np.float32).reshape(-1, 3)
        pins = dict(zip(msg.constrained_vertices, msg.constrained_dof_masks))
        drag = None if msg.drag_vertex < 0 else (msg.drag_vertex, list(msg.drag_target))
        p = msg.parameters
        status = (
            f"frame {msg.frame}, t = {msg.sim_time:.3f} s, step {msg.time_step:.3g} s; "
            f"CG {msg.cg_iterations} iterations"
            + ("; **DIVERGED**" if msg.diverged else "")
            + ("; paused" if msg.paused else "")
        )
        self.view.frame(
            msg.experiment,
            frame=msg.frame,
            sim_time=msg.sim_time,
            positions=positions,
            forces=forces,
            pins=pins,
            drag=drag,
            time_step=msg.time_step,
            requested_time_step=msg.requested_time_step,
            parameters=messages.parameters_dict(p),
            status=status,
        )
        self.frames_logged += 1

    def _on_histogram(self, msg: ForceHistogram):
        self._force = convert.name_of(convert.FORCE_KINDS, msg.force)
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.view.histogram(
            msg.experiment,
            frame=msg.frame,
            sim_time=t,
            boundaries=list(msg.boundaries),
            counts=list(msg.counts),
            segments=np.frombuffer(msg.vertex_segments, np.uint16),
            force=self._force,
            mode=convert.name_of(convert.MODES, msg.mode),
            scope=convert.name_of(convert.SCOPES, msg.scope),
            all_experiments=msg.all_experiments,
        )


def _parser():
    import argparse

    parser = argparse.ArgumentParser(
        prog="its view",
        description=(
            "Show a running (or replayed) session in Rerun: the experiments side by side, force "
            "colours and arrows, histograms, time steps and parameters."
        ),
    )
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--spawn", action="store_true", help="start a Rerun viewer")
    mode.add_argument("--save", metavar="FILE.rrd", help="write a Rerun recording")
    mode.add_argument("--serve", action="store_true", help="serve over gRPC for a viewer")
    parser.add_argument("--wireframe", action="store_true", help="draw the edges")
    parser.add_argument("--no-arrows", action="store_true", help="no force arrows")
    parser.add_argument("--points", action="store_true", help="draw every control point")
    return parser


def main(argv=None) -> int:
    def build(args):
        rec = rr.RecordingStream("its", recording_id=None)
        try:
            if args.save:
                rec.save(args.save)
            elif args.spawn:
                rec.spawn()
            else:
                print(f"its view: serving at {rec.serve_grpc()}", flush=True)
        except (RuntimeError, OSError) as error:  # no viewer to start, an unwritable file
            raise UsageError(f"Rerun: {error}") from None
        view = RerunView(
            rec, wireframe=args.wireframe, arrows=not args.no_arrows, points=args.points
        )

        def send_blueprint(experiments, center, extent):
            rec.send_blueprint(blueprint(experiments, center=center, extent=extent))

        return ViewerNode(view, on_topology=send_blueprint)

    def finish(node) -> int:
        node.view.rec.flush()
        node.view.rec.disconnect()
        print(f"its view: logged {node.frames_logged} frames", file=sys.stderr)
        return 0

    return runner.run("its view", _parser(), build, argv, after=finish)

"""The simulation as a ROS 2 node: `its_sim`.

Thin: each service request and parameter change becomes one call of the scene's `Session`
(scene/session.py), whose answer becomes the reply; what the call changed is then published
(interactions, the frame, the topology and colliders) or re-declared (parameters). What is ROS's
own stays here: the timer that paces frames, the wait for the readers, the publishers. Topics,
services and parameters are listed in the README ("The simulation node").
"""

from __future__ import annotations

import threading
import time
import traceback

from geometry_msgs.msg import PointStamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.task import Future
from std_msgs.msg import Empty
from std_srvs.srv import Trigger

from its_msgs.msg import ColliderArray, Interaction, MeshTopology
from its_msgs.srv import Drag, LoadScene, PinVertex, RestoreFrame

from ..errors import ITSError, UsageError
from ..physics import threads
from ..physics.parameters import specs
from ..scene.options import RunOptions, add_run_arguments, sim_node_count
from ..scene.session import Session
from . import messages, runner, topics
from .parameters import ParameterBridge
from .qos import (
    ACKNOWLEDGE_TIMEOUT,
    INTERACTIONS,
    LATCHED,
)
from .health import Health
from .parts import PartLink, PartNode
from .services import keep_replies
from .state_node import NODE_NAME, StateNode

FAST_PERIOD = 1e-4  # [s] the timer's period when stepping as fast as possible


class SimNode(StateNode):
    """Steps a `Session` on a timer and answers requests.

    wait_for: when given, the first frame waits until every state topic has a subscriber and
    these nodes have reported ready on /its/ready, at most `wait_seconds`.
    """

    def __init__(
        self,
        session: Session,
        *,
        context=None,
        wait_for: tuple[str, ...] | None = None,
        wait_seconds: float = 30.0,
    ):
        super().__init__(NODE_NAME, session, context=context)
        self.session_id = messages.session_id()
        self._barrier = None if wait_for is None else _Barrier(self, wait_for, wait_seconds)
        self._parameter_bridge = ParameterBridge(self, self._on_set_parameters)

        self._topology_pub = self.create_publisher(MeshTopology, topics.TOPOLOGY, LATCHED)
        self._colliders_pub = self.create_publisher(ColliderArray, topics.COLLIDERS, LATCHED)
        self._interactions_pub = self.create_publisher(
            Interaction, topics.INTERACTIONS, INTERACTIONS
        )
        self._loading = None  # the path of a scene being built on a worker thread
        self._restored = []  # the ExperimentState messages of a restore, for the parts
        # the other simulation nodes stepping this scene's experiments
        self._parts = PartLink(self) if session.part[1] > 1 else None
        self.health = Health(self, self._parts)  # on /diagnostics
        self._drag_sub = self.create_subscription(
            PointStamped, topics.DRAG_TARGET, self._on_drag_target, 10
        )

        for name, request in (
            ("play", session.play),
            ("pause", session.pause),
            ("reset", session.reset),
        ):
            self.create_service(Trigger, topics.trigger(name), self._trigger(request))
        # its own group: with parts, a step waits for them to carry out everything sent
        self._tick_waiters: list[Future] = []
        self.create_service(
            Trigger,
            topics.trigger("step"),
            self._srv_step,
            callback_group=ReentrantCallbackGroup(),
        )
        self.create_service(PinVertex, topics.PIN, self._srv_pin)
        self.create_service(Drag, topics.DRAG, self._srv_drag)
        # its own group: while a load awaits its worker, the frames and the other requests
        # (the node's default, mutually exclusive group) go on
        self.create_service(
            LoadScene,
            topics.LOAD_SCENE,
            self._srv_load_scene,
            callback_group=ReentrantCallbackGroup(),
        )
        self.create_service(RestoreFrame, topics.RESTORE_FRAME, self._srv_restore)
        keep_replies(self)  # no reply lost to discovery (ros/services.py)

        self._timer = None
        self._restart_timer()
        # said before anything is published: whoever sees the topology knows this line is out
        # (in its launcher's pipe even if the node is killed the next moment)
        state = "paused" if session.paused else "running"
        self.get_logger().info(f"{session.describe()}; {state}")
        self._publish_scene()
        self._publish_states(latch=True)  # frame 0, the initial conditions

    @property
    def finished(self) -> bool:
        """A scripted run reached its end (and every other part has stepped its last frame)."""
        parts = self._parts
        return self.session.finished and (parts is None or parts.coordinator.caught_up)

    # -- requests: the session decides, the node publishes what changed ---------------------

    def _carry_out(self, response, request) -> object:
        """Reply to a request that `request()` carries out, then publish its consequences."""
        try:
            message = request()
        except ITSError as error:
            response.success, response.message = False, f"{error}; nothing changed"
            return response
        except Exception as error:  # a defect of ITS: the session stays up and says so
            self.get_logger().error(f"request failed:\n{traceback.format_exc()}")
            response.success = False
            response.message = (
                f"the request failed inside ITS ({type(error).__name__}: {error}); this is a "
                "defect, the simulation node's log has its traceback"
            )
            return response
        response.success, response.message = True, message
        self._publish_changes()
        return response

    def _trigger(self, request):
        return lambda _, response: self._carry_out(response, request)

    async def _srv_step(self, _, response):
        parts = self._parts
        while parts is not None and not parts.ready_for_frame():
            if parts.failed:
                response.success = False
                response.message = f"the parts are out of step ({parts.failed}); no more frames"
                return response
            tick = Future()
            self._tick_waiters.append(tick)
            await tick
        return self._carry_out(response, self.session.step)

    def _srv_pin(self, request, response):
        session = self.session
        if request.pin:
            return self._carry_out(response, lambda: session.pin(request.vertex, request.dof_mask))
        return self._carry_out(response, lambda: session.unpin(request.vertex))

    def _srv_drag(self, request, response):
        session = self.session
        if not request.grab:
            return self._carry_out(response, session.release)
        target = (request.target.x, request.target.y, request.target.z)
        return self._carry_out(
            response,
            lambda: session.drag(
                request.vertex,
                target,
                experiment=request.experiment,
                stiffness=request.stiffness,
            ),
        )

    def _on_drag_target(self, msg: PointStamped):
        target = (msg.point.x, msg.point.y, msg.point.z)
        try:
            self.session.move_drag(target, experiment=msg.header.frame_id)
        except ITSError as error:
            self.get_logger().warn(f"drag target ignored: {error}", throttle_duration_sec=2.0)
            return
        self._publish_changes()

    def _take_drag_targets(self):
        """Carry out the drag targets that arrived while the last frame was stepped, now,
        before the next: the executor would get to them only after that frame's step (a
        timer due goes first), a frame later on a machine where a step takes most of the
        period. The same requests in the same place between two frames, only sooner."""
        sub = self._drag_sub
        while True:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                return
            self._on_drag_target(taken[0])

    async def _srv_load_scene(self, request, response):
        """Build the new scene on a worker thread while the frames and every other request go
        on (a large mesh takes seconds), then run it between two frames."""
        if self._loading is not None:
            response.success = False
            response.message = (
                f"{self._loading!r} is loading; ask again when it is done; nothing changed"
            )
        else:
            self._loading = request.path
            self.get_logger().info(f"loading {request.path!r}; the running scene goes on")
            outcome = await _built(self, request.path)
            self._loading = None

            def load():
                if isinstance(outcome, BaseException):
                    raise outcome
                return self.session.apply_load(request.path, *outcome)

            self._carry_out(response, load)
        response.scene = self.session.spec.name
        response.vertex_count = self.session.vertex_count
        response.experiments = self.session.experiment_names
        return response

    def _srv_restore(self, request, response):
        vertex_count = self.session.vertex_count

        def restore():
            if not request.states:
                return self.session.restore(frame=request.frame)
            states = [messages.state_from_message(s, vertex_count) for s in request.states]
            message = self.session.restore(states=states)
            self._restored = request.states
            return message

        return self._carry_out(response, restore)

    def _on_set_parameters(self, values: dict):
        """A parameter change through ROS: the session's to check and carry out."""
        self.session.set_parameters(values)
        self._publish_changes()

    def _publish_changes(self, *, forwarded: bool = False):
        """Publish the interactions carried out, then what they changed, in that order (a
        frame counts the interactions before it); forward them to the other parts unless
        `forwarded` (a frame stepped: its command went out before)."""
        interactions, changes = self.session.take()
        built = [messages.interaction_message(i, self.session_id) for i in interactions]
        for msg in built:
            self._interactions_pub.publish(msg)
        if self._parts is not None and not forwarded and (interactions or changes):
            restored, self._restored = self._restored, []
            self._parts.send(
                interactions,
                built,
                frame=self.session.frame,
                publish="frame" in changes,
                states=restored if any(i.value == "states" for i in interactions) else (),
            )
        for change in changes:
            if change == "declarations":
                self._parameter_bridge.declare()
            elif change == "values":
                self._parameter_bridge.show_values()
            elif change == "publishers":
                self._make_state_publishers()
            elif change == "topology":
                self._publish_scene()
            elif change == "colliders":
                self._publish_colliders()
            elif change == "pacing":
                self._restart_timer()
            elif change == "frame":
                self._publish_states(latch=self.session.paused)

    # -- stepping and publishing ----------------------------------------------------------

    def _restart_timer(self):
        if self._timer is not None:
            self.destroy_timer(self._timer)
        options = self.session.options
        period = FAST_PERIOD
        if options.real_time:
            period = self.session.frame_period
        self._timer = self.create_timer(period, self._tick)

    def _tick(self):
        waiters, self._tick_waiters = self._tick_waiters, []
        for waiter in waiters:
            waiter.set_result(None)
        if self._barrier is not None:
            if not self._barrier.passed():
                return
            self._barrier = None
        if self._parts is not None and not self._parts.ready_for_frame():
            return  # lock step: a part has not carried out everything sent yet
        if self.session.running and self._readers_caught_up():
            self._take_drag_targets()
            self.advance()

    def advance(self):
        """One frame of every experiment, then publish it."""
        session = self.session
        if self._parts is not None:  # the other parts step theirs meanwhile
            self._parts.send([], [], frame=session.frame + 1, publish=True)
        result = session.advance()
        if result.diverged:
            self.get_logger().warn(
                f"frame {session.frame}: diverged: {', '.join(result.diverged)}",
                throttle_duration_sec=2.0,
            )
        if result.ended:
            self.get_logger().info(
                f"duration {session.options.duration:g} s reached at frame {session.frame}"
            )
        self._publish_changes(forwarded=True)
        if session.finished:  # the last frame reaches the recorder before the node exits
            for topic in self._lagging(Duration(seconds=ACKNOWLEDGE_TIMEOUT)):
                self.get_logger().warn(f"{self.readers(topic)} may miss the last frame")

    def _also_delivered(self) -> list:
        return [self._interactions_pub]

    def _publish_scene(self):
        self._topology_pub.publish(messages.session_topology(self.session, self.session_id))
        self._publish_colliders()

    def _publish_colliders(self):
        msg = messages.colliders_message(
            self.session.sim.colliders, self.session.time, self.session_id
        )
        self._colliders_pub.publish(msg)


async def _built(node: SimNode, path: str):
    """What loading `path` would run, built on a worker thread, or the error it raised. The
    worker only triggers a guard condition; the future awaited here is completed on the node's
    executor, where the service's task resumes: an rclpy Future completed from another thread
    can leave that task unwoken and the executor spinning (a node that answered nothing more
    for 14 minutes after a run of loads, once in 10 loaded runs of test_bad_input.py)."""
    built, outcome = Future(), []
    guard = node.create_guard_condition(lambda: built.done() or built.set_result(outcome[0]))

    def build():
        try:
            outcome.append(node.session.build(path))
        except Exception as error:  # handed to the request
            outcome.append(error)
        guard.trigger()

    threading.Thread(target=build, daemon=True).start()
    try:
        return await built
    finally:
        node.destroy_guard_condition(guard)


class _Barrier:
    """The first frame's wait: until every state topic has a subscriber (the other parts' as
    many as this one's) and the `wait_for` nodes have reported ready, at most `seconds`. Each
    node subscribes to /its/ready once its own inputs are connected: no message is ever sent,
    the subscriber count is what counts."""

    def __init__(self, node: SimNode, wait_for, seconds: float):
        self.node, self.count = node, len(set(wait_for))
        self.until = time.monotonic() + seconds
        self.ready = node.create_publisher(Empty, topics.READY, 1)

    def passed(self) -> bool:
        node = self.node
        if self.ready.get_subscription_count() >= self.count and self._subscribed():
            node.get_logger().info("every node is ready; starting")
            return True
        if time.monotonic() > self.until:
            node.get_logger().warn("no subscriber on some state topics; starting anyway")
            return True
        return False

    def _subscribed(self) -> bool:
        fewest = self.node.fewest_subscribers()
        if not fewest:
            return False
        parts = self.node._parts
        return parts is None or (
            parts.connected and all(n >= fewest for n in parts.subscribers.values())
        )


def _parser():
    import argparse

    parser = argparse.ArgumentParser(
        prog="its sim",
        description=(
            "Run the ITS simulation node on a scene: publishes /its/topology, /its/colliders, "
            "/its/experiments/<name>/state and /its/interactions; serves /its/play, /its/pause, "
            "/its/step, /its/reset, /its/pin, /its/drag, /its/load_scene, /its/restore_frame."
        ),
    )
    spec = specs(RunOptions)
    parser.add_argument("scene", help="scene file, or the name of a shipped scene")
    add_run_arguments(parser)
    parser.add_argument("--exit-at-end", action="store_true", help=spec["exit_at_end"].help)
    parser.add_argument(
        "--forces",
        choices=spec["forces"].choices,
        default="auto",
        help=spec["forces"].help + " (default auto)",
    )
    parser.add_argument(
        "--wait-for",
        nargs="*",
        default=None,
        metavar="NODE",
        help="hold the first frame until every state topic has a subscriber and these nodes "
        "report ready on /its/ready, at most 30 s",
    )
    parser.add_argument(
        "--sim-nodes",
        type=sim_node_count,
        default=1,
        metavar="N",
        help="share the experiments among N simulation nodes stepping in lock step: this one "
        "(its_sim, part 0) steps experiments 0, N, 2N, ...; start the others with --part",
    )
    parser.add_argument(
        "--part",
        type=int,
        default=0,
        metavar="J",
        help="be part J (1..N-1) of --sim-nodes N: node its_sim_J, stepping experiments J, "
        "J + N, ... as its_sim commands (same scene and run options as its_sim)",
    )
    return parser


def _undelivered(node) -> str:
    """What a stop left undone: the topics whose readers (a recorder) may lack the last."""
    topics_left = node.undelivered()
    if not topics_left:
        return ""
    readers = "; ".join(node.readers(topic) for topic in topics_left)
    return f"messages not acknowledged by {readers} (a recording may lack the last of them)"


def main(argv=None) -> int:
    threads.configure()  # this process steps: experiments side by side, BLAS on one thread

    def build(args):
        if not 0 <= args.part < args.sim_nodes:
            raise UsageError(
                f"--part {args.part} of --sim-nodes {args.sim_nodes}: "
                f"allowed 0..{args.sim_nodes - 1}"
            )
        session = Session.of(
            args.scene,
            paused=args.paused,
            real_time=not args.fast,
            real_time_factor=args.speed,
            duration=args.duration,
            exit_at_end=args.exit_at_end,
            forces=args.forces,
            threads=args.threads or 0,
            part=(args.part, args.sim_nodes),
        )
        if args.part:
            return PartNode(session)
        wait = None if args.wait_for is None else tuple(args.wait_for)
        return SimNode(session, wait_for=wait)

    return runner.run(
        "its sim",
        _parser(),
        build,
        argv,
        done=lambda node: node.finished,
        unsettled=_undelivered,
        after=lambda node: 1 if getattr(node, "failed", "") else 0,
    )

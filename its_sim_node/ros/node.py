"""The simulation as a ROS 2 node: `its_sim`.

Thin by design: requests and parameters are validated and handed to the physics core's
`Simulation`; frames are converted by `messages.py` and published. Topics, services and
parameters are listed in the README ("The simulation node").
"""

from __future__ import annotations

import collections
import dataclasses
import sys
import time

import rclpy
import yaml
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Empty
from std_srvs.srv import Trigger

from its_msgs.msg import ColliderArray, ExperimentState, Interaction, MeshTopology
from its_msgs.srv import Drag, LoadScene, PinVertex, RestoreFrame

from ..errors import ControlError, MeshError, ParameterError, SceneError
from ..physics import Material, Settings, Sphere
from ..scene import commands as control
from ..scene.spec import build_simulation, format_dof, load_scene
from . import messages
from . import qos as ros
from .qos import ACKNOWLEDGE_EVERY, ACKNOWLEDGE_TIMEOUT, INTERACTIONS, LATCHED, STATES

NODE_NAME = "its_sim"
READY_TOPIC = "/its/ready"
FORCE_MODES = control.FORCE_MODES
_BIG = sys.float_info.max

SETTINGS_HELP = {
    "gravity": "gravitational acceleration, world frame [m/s^2]",
    "time_step": "requested time step, the simulated time of one frame [s]",
    "total_mass": "mass of the whole mesh, lumped to vertices by area [kg]",
    "integrator": "implicit (backward Euler, Baraff-Witkin) or explicit (forward Euler)",
    "adaptive": "halve the step on large changes and regrow it (thesis 4.1.4)",
    "min_time_step": "floor of the adaptive step [s]",
    "max_position_change": "largest vertex position change of an accepted step [m]",
    "max_velocity_change": "largest free vertex velocity change of an accepted step [m/s]",
    "step_growth": "factor by which the step regrows after an accepted step [1]",
    "cg_tolerance": "relative residual at which CG stops [1]",
    "cg_max_iterations": "CG iteration limit per solve",
    "clamp_compression": "clamp spring Jacobians under compression (keeps A positive definite)",
    "contact_release_force": "force pulling a vertex off a surface that releases it [N]",
    "drag_stiffness": "default spring constant of the drag spring [N/m]",
}
MATERIAL_HELP = {
    "membrane_stiffness": "edge spring constant [N/m]",
    "membrane_damping": "edge spring damping [N s/m]",
    "bending_stiffness": "spring model: [N/m] scaled by |e|/h_e; discrete_shells: k_b [N m]",
    "bending_damping": "spring model: [N s/m]; discrete_shells: [N m s]",
    "bending_model": "spring (thesis) or discrete_shells (Grinspun et al. 2003)",
}


class SimNode(Node):
    """Steps a scene's experiments on a timer and answers requests.

    scene: a scene file path (or a shipped scene's name); options override the node
    parameters of the same name.
    """

    def __init__(
        self,
        scene: str,
        *,
        context=None,
        paused: bool = False,
        real_time: bool = True,
        duration: float | None = None,
        exit_at_end: bool = False,
        forces: str = "auto",
        history_frames: int = 120,
        wait_for_subscribers: float = 0.0,
        real_time_factor: float = 1.0,
        wait_for_nodes: tuple = (),
    ):
        super().__init__(NODE_NAME, context=context)
        self._wait_for_nodes = set(wait_for_nodes)
        # > 0: hold the first frame until every state topic has a subscriber (a recorder), at
        # most this long [s]
        self._wait_until = (
            (time.monotonic() + wait_for_subscribers) if wait_for_subscribers else None
        )
        self.finished = False  # set when a scripted run (exit_at_end) reaches its duration
        self._syncing = False
        self._paused = paused
        spec = load_scene(scene)
        self._spec = spec
        self._sim = build_simulation(spec)
        self._history = collections.deque(maxlen=max(0, history_frames))
        self._last_reports = [None] * len(self._sim.experiments)
        self._declare_node_parameters(
            scene,
            real_time,
            spec.duration if duration is None else duration,
            exit_at_end,
            forces,
            history_frames,
            real_time_factor,
        )
        self._declared: list[str] = []
        self._declare_scene_parameters()
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._topology_pub = self.create_publisher(MeshTopology, "/its/topology", LATCHED)
        self._colliders_pub = self.create_publisher(ColliderArray, "/its/colliders", LATCHED)
        self._interactions_pub = self.create_publisher(
            Interaction, "/its/interactions", INTERACTIONS
        )
        self._interaction_count = 0
        # a readiness barrier: no message is ever sent, the subscriber count is what counts
        self._ready_pub = self.create_publisher(Empty, READY_TOPIC, 1)
        self._state_pubs: list = []
        self._unacknowledged = 0  # frames published since the readers last acknowledged all
        self._behind_since = None  # when the simulation began waiting for them [monotonic s]
        self._make_state_publishers()
        self.create_subscription(PointStamped, "/its/drag_target", self._on_drag_target, 10)

        for name, handler in (
            ("play", self._srv_play),
            ("pause", self._srv_pause),
            ("step", self._srv_step),
            ("reset", self._srv_reset),
        ):
            self.create_service(Trigger, f"/its/{name}", handler)
        self.create_service(PinVertex, "/its/pin", self._srv_pin)
        self.create_service(Drag, "/its/drag", self._srv_drag)
        self.create_service(LoadScene, "/its/load_scene", self._srv_load_scene)
        self.create_service(RestoreFrame, "/its/restore_frame", self._srv_restore)

        self._timer = None
        self._restart_timer()
        self._publish_scene()
        self._publish_states(latch=True)  # frame 0, the initial conditions
        self.get_logger().info(
            f"scene {spec.name!r}: {self._sim.model.vertex_count} vertices, experiments "
            f"{', '.join(e.name for e in self._sim.experiments)}; "
            f"{'paused' if paused else 'running'}"
        )

    # -- parameters ------------------------------------------------------------------------

    def _declare_node_parameters(
        self, scene, real_time, duration, exit_at_end, forces, history, real_time_factor
    ):
        self.declare_parameter(
            "scene",
            str(scene),
            ParameterDescriptor(
                description="the scene file this node was started with", read_only=True
            ),
        )
        self.declare_parameter(
            "real_time_factor",
            float(real_time_factor),
            _double(
                "simulated seconds per wall-clock second when real_time (0.25: slow motion)", 0.0
            ),
        )
        self.declare_parameter(
            "real_time",
            real_time,
            ParameterDescriptor(
                description="pace frames at simulated time; false: as fast as possible"
            ),
        )
        self.declare_parameter(
            "duration",
            float(duration),
            _double("simulated time after which the run pauses (0: never) [s]", 0.0),
        )
        self.declare_parameter(
            "exit_at_end",
            exit_at_end,
            ParameterDescriptor(
                description="exit the node when the duration is reached", read_only=True
            ),
        )
        self.declare_parameter(
            "forces",
            forces,
            ParameterDescriptor(
                description="force vectors in the state: auto (while the state topic has "
                "subscribers), always, never",
                additional_constraints="auto|always|never",
            ),
        )
        self.declare_parameter(
            "history_frames",
            history,
            ParameterDescriptor(
                description="frames kept for restore_frame by frame number",
                read_only=True,
                integer_range=[IntegerRange(from_value=0, to_value=100000, step=1)],
            ),
        )

    def _declare_scene_parameters(self):
        for name in self._declared:
            self.undeclare_parameter(name)
        self._declared = []

        def declare(name, value, descriptor):
            self.declare_parameter(name, value, descriptor)
            self._declared.append(name)

        settings = self._sim.settings
        for field in dataclasses.fields(Settings):
            declare(
                field.name,
                _ros_value(getattr(settings, field.name)),
                _describe(field.name, getattr(settings, field.name), SETTINGS_HELP),
            )
        for experiment in self._sim.experiments:
            for field in dataclasses.fields(Material):
                name = f"experiments.{experiment.name}.{field.name}"
                value = getattr(experiment.material, field.name)
                declare(name, _ros_value(value), _describe(field.name, value, MATERIAL_HELP))
        for collider in self._sim.colliders:
            base = f"colliders.{collider.name}"
            declare(
                f"{base}.enabled",
                collider.enabled,
                ParameterDescriptor(description="collider takes part in collisions"),
            )
            declare(
                f"{base}.center",
                list(collider.center),
                ParameterDescriptor(description="collider centre [m]"),
            )
            size = "radius" if isinstance(collider, Sphere) else "half_size"
            declare(
                f"{base}.{size}",
                getattr(collider, size),
                _double(
                    "sphere radius [m]" if size == "radius" else "half the cube's edge length [m]",
                    0.0,
                ),
            )

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        if self._syncing:
            return SetParametersResult(successful=True)
        try:
            plan = control.plan_parameters(self._sim, {p.name: _plain(p.value) for p in parameters})
        except (ParameterError, ControlError, ValueError, TypeError) as error:
            self.get_logger().warn(f"rejected parameter change: {error}")
            return SetParametersResult(successful=False, reason=str(error))
        colliders_changed = control.apply_parameters(self._sim, plan)
        for p in parameters:
            self._interaction(
                Interaction.KIND_SET_PARAMETER,
                name=p.name,
                value=yaml.safe_dump(_plain(p.value), default_flow_style=True).strip(),
            )
        if colliders_changed:
            self._colliders_pub.publish(
                messages.colliders_message(self._sim.colliders, self._time())
            )
        if {"real_time", "real_time_factor"} & set(plan.node) or any(
            p.name == "time_step" for p in parameters
        ):
            self._restart_timer(real_time=plan.node.get("real_time"))
        return SetParametersResult(successful=True)

    def _sync_parameters(self):
        """Declare the parameters of a newly loaded scene."""
        self._syncing = True
        try:
            self._declare_scene_parameters()
        finally:
            self._syncing = False

    # -- stepping and publishing ----------------------------------------------------------

    def _restart_timer(self, real_time: bool | None = None):
        if self._timer is not None:
            self.destroy_timer(self._timer)
        if real_time is None:
            real_time = self.get_parameter("real_time").value
        factor = self.get_parameter("real_time_factor").value or 1.0
        period = self._sim.settings.time_step / factor if real_time else 1e-4
        self._timer = self.create_timer(period, self._tick)

    def _tick(self):
        if self._wait_until is not None:
            # each node subscribes to /its/ready once its own inputs are connected
            ready = self._ready_pub.get_subscription_count() >= len(self._wait_for_nodes)
            if ready and all(p.get_subscription_count() for p in self._state_pubs):
                self.get_logger().info("every node is ready; starting")
                self._wait_until = None
            elif time.monotonic() > self._wait_until:
                self.get_logger().warn("no subscriber on some state topics; starting anyway")
                self._wait_until = None
            return
        if not self._paused and not self.finished and self._readers_caught_up():
            self.advance()

    def advance(self):
        """One frame of every experiment, then publish it."""
        sim = self._sim
        self._last_reports = sim.step()
        if self._history.maxlen:
            self._history.append((self._frame(), sim.save()))
        diverged = [e.name for e, r in zip(sim.experiments, self._last_reports) if r.diverged]
        if diverged:
            self.get_logger().warn(
                f"frame {self._frame()}: diverged: {', '.join(diverged)}", throttle_duration_sec=2.0
            )
        duration = self.get_parameter("duration").value
        if duration > 0 and self._time() >= duration - 1e-9 and not self._paused:
            self._paused = True
            self.get_logger().info(f"duration {duration:g} s reached at frame {self._frame()}")
            if self.get_parameter("exit_at_end").value:
                self.finished = True
        self._publish_states(latch=self._paused)
        if self.finished:  # the last frame reaches the recorder before the node exits
            for topic in self._lagging(Duration(seconds=ACKNOWLEDGE_TIMEOUT)):
                self.get_logger().warn(f"a reader of {topic} may miss the last frame")

    def _frame(self) -> int:
        return self._sim.experiments[0].state.frame

    def _time(self) -> float:
        return self._sim.experiments[0].state.time

    def _publish_states(self, *, latch: bool = False):
        """Publish the frame to the experiments' state topics that have subscribers; with
        latch, to all (a paused frame stays available to late subscribers)."""
        sim = self._sim
        mode = self.get_parameter("forces").value
        pins = sim.pins
        for index, (experiment, publisher) in enumerate(zip(sim.experiments, self._state_pubs)):
            listeners = publisher.get_subscription_count()
            if listeners == 0 and not latch:
                continue  # nobody to send it to: not even built
            wanted = mode == "always" or (mode == "auto" and listeners > 0)
            forces = sim.forces(index) if wanted else None
            control = sim.control(index)
            drag = None if control.drag_vertex < 0 else (control.drag_vertex, control.drag_target)
            publisher.publish(
                messages.state_message(
                    name=experiment.name,
                    index=index,
                    state=experiment.state,
                    report=self._last_reports[index],
                    forces=forces,
                    paused=self._paused,
                    material=experiment.material,
                    settings=sim.settings,
                    pins=pins,
                    drag=drag,
                    interaction_count=self._interaction_count,
                )
            )
        self._unacknowledged += 1

    def _readers_caught_up(self) -> bool:
        """Whether the next frame may be stepped. As fast as possible (real_time off), the
        simulation can outrun its readers, and the state topics keep only STATES.depth frames
        for them: so every ACKNOWLEDGE_EVERY frames it waits until the reliable readers (the
        recorder, the analysis node) have acknowledged every frame sent, polling a few
        milliseconds per timer tick so that services stay answered, and after
        ACKNOWLEDGE_TIMEOUT goes on and says which topic lags. In real time the frames come far
        slower than any reader takes them, and a wait would only make the run stutter."""
        if self._unacknowledged < ACKNOWLEDGE_EVERY or self.get_parameter("real_time").value:
            return True
        now = time.monotonic()
        if self._behind_since is None:
            self._behind_since = now
        lagging = self._lagging(Duration(nanoseconds=5_000_000))
        if lagging and now - self._behind_since < ACKNOWLEDGE_TIMEOUT:
            return False
        for topic in lagging:
            self.get_logger().warn(
                f"a reader of {topic} has not acknowledged the last {self._unacknowledged} "
                f"frames within {ACKNOWLEDGE_TIMEOUT:g} s; it may miss frames",
                throttle_duration_sec=10.0,
            )
        self._unacknowledged, self._behind_since = 0, None
        return True

    def _lagging(self, timeout: Duration) -> list[str]:
        """The state topics whose reliable readers have not acknowledged every frame sent
        within timeout (each waited for in turn)."""
        return [
            p.topic_name
            for p in self._state_pubs
            if p.get_subscription_count() and not p.wait_for_all_acked(timeout)
        ]

    def _make_state_publishers(self):
        for publisher in self._state_pubs:
            self.destroy_publisher(publisher)
        self._state_pubs = [
            self.create_publisher(ExperimentState, f"/its/experiments/{e.name}/state", STATES)
            for e in self._sim.experiments
        ]

    def _publish_scene(self):
        sim = self._sim
        self._topology_pub.publish(
            messages.topology_message(
                scene=self._spec.name,
                model=sim.model,
                total_mass=sim.settings.total_mass,
                experiments=[e.name for e in sim.experiments],
                spacing=self._spec.spacing,
                bounds=sim.bounds,
                when=self._time(),
            )
        )
        self._colliders_pub.publish(messages.colliders_message(sim.colliders, self._time()))

    def _interaction(self, kind: str, **fields):
        self._interactions_pub.publish(
            messages.interaction_message(
                kind,
                sequence=self._interaction_count,
                frame=self._frame(),
                when=self._time(),
                **fields,
            )
        )
        self._interaction_count += 1

    # -- services ----------------------------------------------------------------------------

    def _srv_play(self, request, response):
        self._paused, self.finished = False, False
        self._interaction(Interaction.KIND_PLAY)
        return _reply(response, True, f"playing from frame {self._frame()}")

    def _srv_pause(self, request, response):
        self._paused = True
        self._interaction(Interaction.KIND_PAUSE)
        self._publish_states(latch=True)
        return _reply(response, True, f"paused at frame {self._frame()}")

    def _srv_step(self, request, response):
        was_running = not self._paused
        self._paused = True
        self._interaction(Interaction.KIND_STEP)
        self.advance()
        note = " (paused first)" if was_running else ""
        return _reply(response, True, f"stepped to frame {self._frame()}{note}")

    def _srv_reset(self, request, response):
        self._sim.reset()
        self._history.clear()
        self._last_reports = [None] * len(self._sim.experiments)
        self._sync_parameter_values()
        self._interaction(Interaction.KIND_RESET)
        self._publish_scene()
        self._publish_states(latch=True)
        return _reply(response, True, "reset to the initial conditions")

    def _sync_parameter_values(self):
        """Make the declared parameters show the simulation's values again (after reset)."""
        self._syncing = True
        try:
            values = [
                Parameter(f.name, value=_ros_value(getattr(self._sim.settings, f.name)))
                for f in dataclasses.fields(Settings)
            ]
            for e in self._sim.experiments:
                values += [
                    Parameter(
                        f"experiments.{e.name}.{f.name}",
                        value=_ros_value(getattr(e.material, f.name)),
                    )
                    for f in dataclasses.fields(Material)
                ]
            for c in self._sim.colliders:
                size = "radius" if isinstance(c, Sphere) else "half_size"
                values += [
                    Parameter(f"colliders.{c.name}.enabled", value=c.enabled),
                    Parameter(f"colliders.{c.name}.center", value=list(c.center)),
                    Parameter(f"colliders.{c.name}.{size}", value=getattr(c, size)),
                ]
            self.set_parameters(values)
        finally:
            self._syncing = False

    def _srv_pin(self, request, response):
        try:
            if request.pin:
                self._sim.pin(request.vertex, request.dof_mask)
                self._interaction(
                    Interaction.KIND_PIN, vertex=request.vertex, dof_mask=request.dof_mask
                )
                return _reply(
                    response,
                    True,
                    f"vertex {request.vertex} pinned ({format_dof(request.dof_mask)} removed)",
                )
            self._sim.unpin(request.vertex)
            self._interaction(Interaction.KIND_UNPIN, vertex=request.vertex)
            return _reply(response, True, f"vertex {request.vertex} unpinned")
        except ControlError as error:
            return _reply(response, False, str(error))

    def _srv_drag(self, request, response):
        sim = self._sim
        try:
            if not request.grab:
                if sim.drag is None:
                    return _reply(response, False, "nothing is being dragged")
                vertex = sim.drag[0]
                sim.release()
                self._interaction(Interaction.KIND_DRAG_END, vertex=vertex)
                return _reply(response, True, f"released vertex {vertex}")
            target = (request.target.x, request.target.y, request.target.z)
            experiment = request.experiment or sim.experiments[0].name  # empty: the first
            kind = control.grab_or_move(
                sim, request.vertex, target, experiment, request.stiffness or None
            )
            # the resolved experiment, so that a re-simulation applies exactly this
            self._interaction(
                kind,
                vertex=request.vertex,
                point=target,
                experiment=experiment,
                stiffness=sim.drag[1],
            )
            return _reply(
                response,
                True,
                f"dragging vertex {request.vertex} toward "
                f"({target[0]:g}, {target[1]:g}, {target[2]:g}) m with "
                f"{sim.drag[1]:g} N/m",
            )
        except (ControlError, TypeError) as error:
            return _reply(response, False, str(error))

    def _on_drag_target(self, msg: PointStamped):
        target = (msg.point.x, msg.point.y, msg.point.z)
        try:
            self._sim.move_drag(target, experiment=msg.header.frame_id or None)
        except ControlError as error:
            self.get_logger().warn(f"drag target ignored: {error}", throttle_duration_sec=2.0)
            return
        self._interaction(
            Interaction.KIND_DRAG_MOVE,
            vertex=self._sim.drag[0],
            point=target,
            experiment=self._sim.experiments[self._sim.drag_experiment].name
            if not msg.header.frame_id
            else msg.header.frame_id,
        )

    def _srv_load_scene(self, request, response):
        try:
            spec, sim = control.load(self._spec, request.path)
        except (SceneError, MeshError, ParameterError, ControlError) as error:
            response.scene = self._spec.name
            response.vertex_count = self._sim.model.vertex_count
            response.experiments = [e.name for e in self._sim.experiments]
            return _reply(response, False, f"{error}; the running scene is untouched")
        self._spec, self._sim = spec, sim
        self._history.clear()
        self._last_reports = [None] * len(sim.experiments)
        self._sync_parameters()
        self._make_state_publishers()
        self._restart_timer()
        self._interaction(Interaction.KIND_LOAD_SCENE, name=request.path)
        self._publish_scene()
        self._publish_states(latch=True)
        response.scene, response.vertex_count = spec.name, sim.model.vertex_count
        response.experiments = [e.name for e in sim.experiments]
        return _reply(
            response,
            True,
            f"loaded {spec.name!r} ({sim.model.vertex_count} "
            f"vertices, {len(sim.experiments)} experiments)",
        )

    def _srv_restore(self, request, response):
        sim = self._sim
        try:
            if request.states:
                if len(request.states) != len(sim.experiments):
                    raise ValueError(
                        f"{len(request.states)} states given; the scene has "
                        f"{len(sim.experiments)} experiments"
                    )
                states = [
                    messages.state_from_message(s, sim.model.vertex_count) for s in request.states
                ]
                snapshot = dataclasses.replace(sim.save(), states=tuple(states))
            else:
                frames = {frame: snap for frame, snap in self._history}
                if request.frame not in frames:
                    held = (
                        f"{self._history[0][0]}..{self._history[-1][0]}"
                        if self._history
                        else "none"
                    )
                    raise ValueError(
                        f"frame {request.frame} is not in the history (held: "
                        f"{held}); send the states to restore an older one"
                    )
                snapshot = frames[request.frame]
            sim.restore(snapshot, parameters=False)
        except (ValueError, ControlError) as error:
            return _reply(response, False, f"{error}; the simulation is untouched")
        self._last_reports = [None] * len(sim.experiments)
        self._interaction(Interaction.KIND_RESTORE, value="states" if request.states else "history")
        self._publish_states(latch=True)
        return _reply(
            response,
            True,
            f"restored frame {self._frame()}; continuing with the current parameters",
        )


def _reply(response, success: bool, message: str):
    response.success, response.message = success, message
    return response


def _double(description: str, minimum: float) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description,
        floating_point_range=[FloatingPointRange(from_value=minimum, to_value=_BIG, step=0.0)],
    )


def _describe(name: str, value, help_table) -> ParameterDescriptor:
    description = help_table.get(name, name)
    if isinstance(value, bool) or isinstance(value, (str, tuple)):
        constraints = {
            "integrator": "implicit|explicit",
            "bending_model": "spring|discrete_shells",
        }.get(name, "")
        return ParameterDescriptor(description=description, additional_constraints=constraints)
    if isinstance(value, int):
        return ParameterDescriptor(
            description=description,
            integer_range=[IntegerRange(from_value=1, to_value=1_000_000, step=1)],
        )
    minimum = 1.0 if name == "step_growth" else 0.0
    return _double(description, minimum)


def _ros_value(value):
    return list(value) if isinstance(value, tuple) else value


def _plain(value):
    """A parameter value as plain Python (arrays as lists)."""
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        return list(value)
    return value


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="its sim",
        description=(
            "Run the ITS simulation node on a scene: publishes /its/topology, /its/colliders, "
            "/its/experiments/<name>/state and /its/interactions; serves /its/play, /its/pause, "
            "/its/step, /its/reset, /its/pin, /its/drag, /its/load_scene, /its/restore_frame."
        ),
    )
    parser.add_argument("scene", help="scene file, or the name of a shipped scene")
    parser.add_argument("--paused", action="store_true", help="start paused")
    parser.add_argument(
        "--fast", action="store_true", help="step as fast as possible instead of at simulated time"
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="simulated seconds per wall-clock second (default 1, real time)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="pause after this much simulated time [s] (default: the scene's)",
    )
    parser.add_argument(
        "--exit-at-end", action="store_true", help="exit when the duration is reached"
    )
    parser.add_argument(
        "--forces",
        choices=FORCE_MODES,
        default="auto",
        help="force vectors in the state messages (default auto)",
    )
    parser.add_argument(
        "--wait-for",
        nargs="+",
        default=(),
        metavar="NODE",
        help="with --wait-for-subscribers: also wait until these nodes report ready on /its/ready",
    )
    parser.add_argument(
        "--wait-for-subscribers",
        action="store_true",
        help="hold the first frame until every state topic has a subscriber "
        "(a recorder), at most 30 s",
    )
    args, ros_args = parser.parse_known_args(argv)
    rclpy.init(args=["--ros-args", *ros_args] if ros_args else None)
    try:
        node = SimNode(
            args.scene,
            paused=args.paused,
            real_time=not args.fast,
            duration=args.duration,
            exit_at_end=args.exit_at_end,
            forces=args.forces,
            wait_for_subscribers=30.0 if args.wait_for_subscribers else 0.0,
            real_time_factor=args.speed,
            wait_for_nodes=tuple(args.wait_for),
        )
    except (SceneError, MeshError, ParameterError) as error:
        print(f"its sim: {error}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    ros.spin(node, done=lambda: node.finished)
    return 0

"""A small ROS client for the `its` command line and the launched tests: services, parameters
and topics of a running simulation, each call with a timeout and a clear error."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import rclpy
import yaml
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.node import Node
from std_srvs.srv import Trigger

from its_msgs.srv import Drag, LoadScene, NavigateCache, PinVertex, RestoreFrame, SetHistogram

from ..errors import ITSError
from ..scene.text import yaml_problem
from . import middleware, topics
from .qos import LIVE  # volatile: frames published from now on
from .qos import STATES as LATCHED  # transient_local: the topology and the latest states

if TYPE_CHECKING:
    from its_msgs.msg import ExperimentState, MeshTopology

NODE = "its_sim"
# A service server answers a new client only once it has discovered the client's reply reader;
# Fast DDS waits 100 ms for that (ros2/rmw_fastrtps#842) and our servers then send the reply
# again (ros/services.py). So that they rarely need to, a client's first request waits until
# its endpoints are this old [s]; later requests go at once (Client makes the clients of every
# service together, so its first request to another service does not wait again).
SETTLE = 0.3
# [s] while paused, no frame follows the latched ones: they are the newest after this quiet
QUIET = 0.25
AGREE = 0.5  # [s] for the experiments' newest frames to be one frame


SERVICES = {  # name: type; the simulation's and the analysis node's
    **{topics.trigger(name): Trigger for name in topics.TRIGGERS},
    topics.PIN: PinVertex,
    topics.DRAG: Drag,
    topics.LOAD_SCENE: LoadScene,
    topics.RESTORE_FRAME: RestoreFrame,
    topics.HISTOGRAM_SET: SetHistogram,
    topics.CACHE_NAVIGATE: NavigateCache,
}
PARAMETER_SERVICES = {  # the simulation's rclpy parameter services
    f"/{NODE}/{name}": kind
    for kind, name in (
        (DescribeParameters, "describe_parameters"),
        (ListParameters, "list_parameters"),
        (SetParameters, "set_parameters"),
        (GetParameters, "get_parameters"),
    )
}


class ClientError(ITSError):
    """No answer, or an answer that says the request failed."""


class Client:
    """A private-context ROS node for talking to `its_sim`. Use as a context manager."""

    def __init__(self, name: str = "its_cli", *, timeout: float = 5.0):
        self.timeout = timeout
        self.context = rclpy.Context()
        middleware.use_profiles()  # before the process's first participant (if this is it)
        rclpy.init(context=self.context)
        self.node = Node(name, context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._service_clients: dict[str, tuple[object, float]] = {}  # name -> (client, made at)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Shut down and delete the participant now (its peers are told it has gone), not
        at the interpreter's exit."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.context.destroy()

    def spin_until(self, done, timeout: float | None = None) -> bool:
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while not done():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def _service_client(self, service_type, name: str):
        """The client of `name`. The first one made also makes those of every other service
        of the system's nodes (a few milliseconds): they settle together, so a session of calls
        to several services waits SETTLE once, not once for each."""
        if not self._service_clients:
            made = time.monotonic()
            for other, kind in {**SERVICES, **PARAMETER_SERVICES}.items():
                self._service_clients[other] = (self.node.create_client(kind, other), made)
        if name not in self._service_clients:
            self._service_clients[name] = (
                self.node.create_client(service_type, name),
                time.monotonic(),
            )
        return self._service_clients[name]

    def call(self, service_type, name: str, request=None, *, check: bool = True):
        """Call a service and return its response; raises ClientError on no answer or, with
        check, on success == False."""
        client, made = self._service_client(service_type, name)
        if not self.spin_until(client.service_is_ready):
            raise ClientError(
                f"no node answers {name} within {self.timeout:g} s; start the "
                "simulation with `its launch SCENE` (same ROS_DOMAIN_ID)"
            )
        self.spin_until(lambda: time.monotonic() - made >= SETTLE, timeout=SETTLE)
        future = client.call_async(request or service_type.Request())
        if not self.spin_until(future.done, timeout=max(self.timeout, 30.0)):
            client.remove_pending_request(future)
            raise ClientError(f"{name} did not reply")
        response = future.result()
        if check and hasattr(response, "success") and not response.success:
            raise ClientError(response.message)
        return response

    # -- parameters ----------------------------------------------------------------------

    def list_parameters(self) -> list[str]:
        response = self.call(ListParameters, f"/{NODE}/list_parameters")
        return sorted(response.result.names)

    def get_parameters(self, names: list[str]) -> dict:
        response = self.call(
            GetParameters, f"/{NODE}/get_parameters", GetParameters.Request(names=names)
        )
        return {n: from_parameter_value(v) for n, v in zip(names, response.values)}

    def describe(self, names: list[str]) -> dict:
        response = self.call(
            DescribeParameters,
            f"/{NODE}/describe_parameters",
            DescribeParameters.Request(names=names),
        )
        return {d.name: d for d in response.descriptors}

    def set_parameter(self, name: str, text_or_value) -> None:
        """Set one parameter; a string is read as YAML and coerced to the declared type."""
        descriptors = self.describe([name])
        known = self.list_parameters()
        if name not in known:
            raise ClientError(f"unknown parameter {name!r}; `its get` lists them")
        value = text_or_value
        if isinstance(text_or_value, str):
            try:
                value = yaml.safe_load(text_or_value)
            except yaml.YAMLError as error:
                raise ClientError(
                    f"{name} = {text_or_value!r} cannot be read as a value: {yaml_problem(error)} "
                    "(give a number, true/false, a word or a list such as [0, 0, -9.81])"
                ) from None
        message = ParameterMsg(
            name=name, value=to_parameter_value(value, descriptors[name].type, name)
        )
        response = self.call(
            SetParameters, f"/{NODE}/set_parameters", SetParameters.Request(parameters=[message])
        )
        result = response.results[0]
        if not result.successful:
            raise ClientError(f"{name} not set: {result.reason}")

    # -- topics ----------------------------------------------------------------------------

    def topology(self) -> MeshTopology:
        from its_msgs.msg import MeshTopology  # the messages only where a command reads them

        received = []
        sub = self.node.create_subscription(MeshTopology, topics.TOPOLOGY, received.append, LATCHED)
        try:
            if not self.spin_until(lambda: received):
                raise ClientError(
                    f"no /its/topology within {self.timeout:g} s; is the "
                    "simulation running (same ROS_DOMAIN_ID)?"
                )
        finally:
            self.node.destroy_subscription(sub)
        return received[-1]

    def health(self, node: str = "its_sim", timeout: float = 2.0) -> list:
        """The newest statuses `node` published on /diagnostics (ros/health.py): the session,
        each simulation part, the readers; empty when none came within `timeout` (a simulation
        of an earlier ITS publishes none)."""
        from diagnostic_msgs.msg import DiagnosticArray

        received = []

        def keep(message):
            mine = [s for s in message.status if s.name.startswith(f"{node}: ")]
            if mine:
                received.append(mine)

        sub = self.node.create_subscription(DiagnosticArray, "/diagnostics", keep, LATCHED)
        try:
            self.spin_until(lambda: received, timeout)
        finally:
            self.node.destroy_subscription(sub)
        return received[-1] if received else []

    def latest_states(
        self, experiments: list[str], *, after_frame: int = -1, timeout: float | None = None
    ) -> dict[str, ExperimentState]:
        """The newest state of each experiment with frame > after_frame, all of one frame.

        The last frames published reach a new transient_local subscription first, in
        publication order (after a reset they can carry higher frame numbers than the present),
        so "newest" means last received. While the simulation runs, a frame published after
        subscribing (seen on a volatile subscription) is newer than all of them; while it is
        paused none comes, and the latched ones are the newest once QUIET has passed without
        one arriving."""
        from its_msgs.msg import ExperimentState

        latest: dict[str, ExperimentState] = {}
        live: set[str] = set()  # experiments whose frame in `latest` was published after now
        arrived = [time.monotonic()]
        ready: dict[str, float] = {}  # when every experiment had its newest frame

        def keep(msg, fresh: bool):
            arrived[0] = time.monotonic()
            if msg.frame <= after_frame or (msg.experiment in live and not fresh):
                return
            latest[msg.experiment] = msg
            if fresh:
                live.add(msg.experiment)

        def settled() -> bool:
            # experiments on separate simulation nodes may not show one frame: then the newest
            # of each, once they have had AGREE to
            if len(latest) < len(experiments):
                return False
            now = time.monotonic()
            if len(live) < len(experiments) and now - arrived[0] <= QUIET:
                return False
            ready.setdefault("at", now)
            return len({m.frame for m in latest.values()}) == 1 or now - ready["at"] > AGREE

        subs = [
            self.node.create_subscription(
                ExperimentState, topics.state(e), lambda m, f=fresh: keep(m, f), qos
            )
            for e in experiments
            for fresh, qos in ((False, LATCHED), (True, LIVE))
        ]
        try:
            if not self.spin_until(settled, timeout):
                missing = sorted(set(experiments) - set(latest))
                raise ClientError(
                    f"no state from {', '.join(missing)} within "
                    f"{self.timeout if timeout is None else timeout:g} s"
                )
        finally:
            for sub in subs:
                self.node.destroy_subscription(sub)
        return latest


def from_parameter_value(v: ParameterValue):
    return {
        ParameterType.PARAMETER_BOOL: lambda: v.bool_value,
        ParameterType.PARAMETER_INTEGER: lambda: v.integer_value,
        ParameterType.PARAMETER_DOUBLE: lambda: v.double_value,
        ParameterType.PARAMETER_STRING: lambda: v.string_value,
        ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(v.double_array_value),
        ParameterType.PARAMETER_INTEGER_ARRAY: lambda: list(v.integer_array_value),
        ParameterType.PARAMETER_STRING_ARRAY: lambda: list(v.string_array_value),
        ParameterType.PARAMETER_BOOL_ARRAY: lambda: list(v.bool_array_value),
    }.get(v.type, lambda: None)()


def to_parameter_value(value, kind: int, name: str) -> ParameterValue:
    """A ParameterValue of the declared type, or ClientError naming what was expected."""
    try:
        if kind == ParameterType.PARAMETER_BOOL:
            if not isinstance(value, bool):
                raise TypeError
            return ParameterValue(type=kind, bool_value=value)
        if kind == ParameterType.PARAMETER_INTEGER:
            if isinstance(value, bool) or int(value) != value:
                raise TypeError
            if not -(2**63) <= int(value) < 2**63:
                raise ClientError(f"{name} = {value!r}; must be an integer within 64 bits")
            return ParameterValue(type=kind, integer_value=int(value))
        if kind == ParameterType.PARAMETER_DOUBLE:
            if isinstance(value, bool):
                raise TypeError
            return ParameterValue(type=kind, double_value=float(value))
        if kind == ParameterType.PARAMETER_STRING:
            return ParameterValue(type=kind, string_value=str(value))
        if kind == ParameterType.PARAMETER_DOUBLE_ARRAY:
            if not isinstance(value, (list, tuple)) or any(isinstance(x, bool) for x in value):
                raise TypeError  # not the characters of a string
            return ParameterValue(type=kind, double_array_value=[float(x) for x in value])
    except (TypeError, ValueError, OverflowError):  # int(inf) overflows
        pass
    expected = {
        ParameterType.PARAMETER_BOOL: "true or false",
        ParameterType.PARAMETER_INTEGER: "an integer",
        ParameterType.PARAMETER_DOUBLE: "a number",
        ParameterType.PARAMETER_DOUBLE_ARRAY: "a list of numbers, e.g. [0, 0, -9.81]",
        ParameterType.PARAMETER_STRING: "a string",
    }.get(kind, f"type {kind}")
    raise ClientError(f"{name} = {value!r}; must be {expected}")

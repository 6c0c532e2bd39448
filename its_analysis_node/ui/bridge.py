"""`its ui`: the interaction bridge, the running system as a Foxglove WebSocket server, and the
interaction page served beside it.

What a viewer needs is handed on as it is (CDR bytes with the ros2msg schema the recorder
writes), so the page and a Foxglove app see the same messages: the topology, the colliders,
the interactions, and each experiment's view and histogram (the analysis node's, so that cache
navigation shows in the page as in Rerun; the simulation's own states, three times the bytes,
are not). Per-frame topics are read best effort, one deep: a slow browser never holds the
simulation back. The page pulls its frames (`/its/ui/frames`, frames.py): one request in flight,
answered with the newest view and histogram of each experiment, so however slowly it draws it is
shown the newest frames rather than a queue of old ones; a subscriber (a Foxglove app) gets the
topics with a queue of a few messages, the oldest dropped. The ITS services are offered with
JSON requests and replies and carried to the ROS services; `/its/ui/parameters` and
`/its/ui/set_parameter` give the simulation's parameters with their descriptors, so the page's
panel refuses what the node refuses and shows the node's reason. Drag targets a client publishes
(`/its/drag_target`, a JSON geometry_msgs/PointStamped) are checked and forwarded at most once
per simulated frame. The page itself (index.html, the bundled script) is served over HTTP; both
listen on loopback unless `--host` says otherwise.
"""

from __future__ import annotations

import functools
import http.server
import json
import pathlib
import threading
import time

import foxglove
from foxglove.websocket import Capability, ServerListener
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from its_sim_node.errors import ControlError, ITSError, UsageError
from its_sim_node.ros import runner, topics
from its_sim_node.ros.client import SERVICES, from_parameter_value, to_parameter_value
from its_sim_node.ros.definitions import message_class, message_definition
from its_sim_node.ros.qos import QUIET_SUBSCRIPTION
from its_sim_node.scene.spec import SCENES_DIR

from . import frames, gate, relay
from .options import add_ui_arguments

WEB = pathlib.Path(__file__).resolve().parent / "web"
PAGE_FILES = {"/": "index.html", "/index.html": "index.html", "/style.css": "style.css"}
CALL_TIMEOUT = 10.0  # [s] the longest a service call through the bridge waits for its node
BACKLOG = 16  # [messages] per subscriber; the oldest is dropped when a subscriber falls behind
PULL_WAIT = 1.0  # [s] the longest a page's request for frames waits for a new one
# per-frame topics: the newest only, never back-pressure on the simulation
FRAMES = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT
)
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
SIM = "/its_sim"
_KINDS = {
    ParameterType.PARAMETER_BOOL: "bool",
    ParameterType.PARAMETER_INTEGER: "int",
    ParameterType.PARAMETER_DOUBLE: "float",
    ParameterType.PARAMETER_STRING: "string",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "vector",
}


class UiBridge(Node):
    """host, port: where the Foxglove WebSocket server listens (port 0: any free one)."""

    def __init__(self, *, host: str = "127.0.0.1", port: int = 8765, context=None):
        super().__init__("its_ui", context=context)
        self._channels: dict[str, foxglove.Channel] = {}
        self._handed_on = {}
        self._ros_services = {
            name: self.create_client(kind, name) for name, kind in SERVICES.items()
        }
        self._parameter_clients = {
            kind: self.create_client(kind, f"{SIM}/{suffix}")
            for kind, suffix in (
                (ListParameters, "list_parameters"),
                (DescribeParameters, "describe_parameters"),
                (GetParameters, "get_parameters"),
                (SetParameters, "set_parameters"),
            )
        }
        self._target_pub = self.create_publisher(PointStamped, topics.DRAG_TARGET, 10)
        self.relay = relay.TargetRelay(self._forward_target)
        self._client_channels: dict[tuple[int, int], str] = {}  # (client, channel) -> topic
        # each topic's last message: for late subscribers, and the per-frame ones for pages
        self.frames = frames.FrameStore()
        self._last_warning = 0.0
        self._fox_context = foxglove.Context()
        services = [self._service(name, self._proxy(name, kind)) for name, kind in SERVICES.items()]
        services += [
            self._service("/its/ui/parameters", self._ui_parameters),
            self._service("/its/ui/set_parameter", self._ui_set_parameter),
            self._service("/its/ui/scenes", self._ui_scenes),
            self._service("/its/ui/frames", self._ui_frames, binary=True),
        ]
        self.server = foxglove.start_server(
            name="ITS",
            host=host,
            port=port,
            capabilities=[Capability.ClientPublish, Capability.Services],
            supported_encodings=["json"],
            server_listener=_Listener(self),
            services=services,
            context=self._fox_context,
            message_backlog_size=BACKLOG,
        )
        self.create_timer(0.2, self._discover)
        self._discover()

    # -- topics out: every ITS topic handed on unchanged ----------------------------------------

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self._handed_on or not types or not topic.startswith(topics.PREFIX):
                continue
            if not self._handed_on_topic(topic):
                continue
            type_name = types[0]
            try:
                schema = foxglove.Schema(
                    name=type_name, encoding="ros2msg", data=message_definition(type_name).encode()
                )
                cls = message_class(type_name)
            except (ITSError, ImportError, AttributeError, ValueError) as error:
                self.get_logger().warn(f"not handing on {topic} ({type_name}): {error}")
                self._handed_on[topic] = None
                continue
            channel = foxglove.Channel(
                topic, message_encoding="cdr", schema=schema, context=self._fox_context
            )
            self._channels[topic] = channel
            latched = topic in (topics.TOPOLOGY, topics.COLLIDERS, topics.INTERACTIONS)
            qos = LATCHED if latched else FRAMES
            if topic == topics.INTERACTIONS:
                qos = QoSProfile(
                    history=HistoryPolicy.KEEP_LAST,
                    depth=1000,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL,
                )
            self._handed_on[topic] = self.create_subscription(
                cls,
                topic,
                self._hand_on(topic, channel),
                qos,
                raw=True,
                event_callbacks=QUIET_SUBSCRIPTION,  # its QoS is the publishers' (ros/qos.py)
            )

    @staticmethod
    def _handed_on_topic(topic: str) -> bool:
        if topic in (topics.TOPOLOGY, topics.COLLIDERS, topics.INTERACTIONS):
            return True
        return topic.startswith(topics.EXPERIMENTS) and topic.endswith(("/view", "/histogram"))

    def _hand_on(self, topic: str, channel):
        # a view is a frame the simulation has taken: the next drag target may go
        experiment = topics.experiment_of(topic) if topic.endswith("/view") else None
        kept = topic != topics.INTERACTIONS

        def write(data: bytes):
            if experiment is not None:
                self.relay.frame(experiment)
            if kept:
                self.frames.put(topic, data)
            channel.log(data, log_time=time.time_ns())

        return write

    def on_subscribe(self, client, channel) -> None:
        """A client that subscribes gets the topic's last message at once: the scene, and the
        frame shown even while the simulation is paused."""
        data = self.frames.newest(channel.topic)
        if data is not None:
            self._channels[channel.topic].log(data, log_time=time.time_ns())

    # -- client messages in: drag targets -------------------------------------------------------

    def on_client_advertise(self, client, channel) -> None:
        self._client_channels[(client.id, channel.id)] = channel.topic

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        self._client_channels.pop((client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        topic = self._client_channels.get((client.id, client_channel_id))
        try:
            if topic != topics.DRAG_TARGET:
                raise ControlError(f"clients may publish only {topics.DRAG_TARGET}, not {topic}")
            self.relay.offer(relay.target_from_json(relay.parse_json(data, "drag target")))
        except ControlError as error:
            self._warn(f"client {client.id}: {error}")

    def _forward_target(self, target: relay.Target):
        msg = PointStamped()
        msg.header.frame_id = target.experiment
        msg.point.x, msg.point.y, msg.point.z = target.point
        self._target_pub.publish(msg)

    def _warn(self, text: str):
        now = time.monotonic()
        if now - self._last_warning > 2.0:  # a flooding client does not flood the log
            self._last_warning = now
            self.get_logger().warn(text)
            self.server.publish_status(text, foxglove.StatusLevel.Warning)

    # -- services: JSON in, the ROS service, JSON out ------------------------------------------

    def _service(self, name: str, handler, *, binary: bool = False):
        """A JSON request handed to `handler`; its JSON reply, or with `binary` its bytes (a
        refusal then fails the call with the reason)."""

        def handle(request) -> bytes:
            if request.encoding != "json":
                raise ControlError(f"{name}: requests are JSON, not {request.encoding}")
            if binary:
                return handler(relay.parse_json(request.payload, name))
            try:
                reply = handler(relay.parse_json(request.payload, name))
            except ITSError as error:  # refused: answered as the ROS services answer
                reply = {"success": False, "message": str(error)}
            return json.dumps(reply).encode()

        schema = foxglove.ServiceSchema(name=name)
        return foxglove.Service(name, schema=schema, handler=handle)

    def _proxy(self, name: str, kind):
        def call(data: dict) -> dict:
            request = relay.from_json(kind.Request, data)
            return relay.to_json(self._call(self._ros_services[name], request, name))

        return call

    def _call(self, client, request, name: str):
        """Call a ROS service from a server thread and wait for the reply (the executor, in
        the main thread, completes it)."""
        if not client.service_is_ready():
            raise ControlError(f"no node answers {name}; is the simulation running?")
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        if not done.wait(CALL_TIMEOUT):
            client.remove_pending_request(future)
            raise ControlError(f"{name} did not answer within {CALL_TIMEOUT:g} s")
        return future.result()

    def _ui_parameters(self, _: dict) -> dict:
        names = sorted(self._sim_call(ListParameters, ListParameters.Request()).result.names)
        described = self._sim_call(DescribeParameters, DescribeParameters.Request(names=names))
        values = self._sim_call(GetParameters, GetParameters.Request(names=names)).values
        return {
            "parameters": [
                relay.describe_parameter(
                    n, from_parameter_value(v), d, _KINDS.get(d.type, "string")
                )
                for n, d, v in zip(names, described.descriptors, values)
            ]
        }

    def _ui_set_parameter(self, data: dict) -> dict:
        name, value = data.get("name"), data.get("value")
        if not isinstance(name, str):
            raise ControlError("set_parameter: needs {name: NAME, value: VALUE}")
        (descriptor,) = self._sim_call(
            DescribeParameters, DescribeParameters.Request(names=[name])
        ).descriptors
        if descriptor.type == ParameterType.PARAMETER_NOT_SET:
            raise ControlError(f"unknown parameter {name!r}")
        from rcl_interfaces.msg import Parameter

        try:
            ros_value = to_parameter_value(value, descriptor.type, name)
        except ITSError as error:
            return {"success": False, "message": str(error), "value": self._value(name)}
        reply = self._sim_call(
            SetParameters, SetParameters.Request(parameters=[Parameter(name=name, value=ros_value)])
        )
        result = reply.results[0]
        message = f"{name} = {value}" if result.successful else f"{name} not set: {result.reason}"
        return {"success": result.successful, "message": message, "value": self._value(name)}

    def _value(self, name: str):
        (value,) = self._sim_call(GetParameters, GetParameters.Request(names=[name])).values
        return relay._plain(from_parameter_value(value))

    def _sim_call(self, kind, request):
        return self._call(self._parameter_clients[kind], request, f"{SIM} {kind.__name__}")

    def _ui_scenes(self, _: dict) -> dict:
        return {
            "scenes": [
                {"name": path.stem, "path": str(path)} for path in sorted(SCENES_DIR.glob("*.yaml"))
            ]
        }

    def _ui_frames(self, data: dict) -> bytes:
        """The per-frame messages put since the page's `after` (its last reply's sequence, 0 at
        first), waiting up to PULL_WAIT for one."""
        after = data.get("after", 0)
        if set(data) - {"after"} or not isinstance(after, int) or isinstance(after, bool):
            raise ControlError(f"/its/ui/frames: needs {{after: SEQUENCE}}, an integer; got {data}")
        return frames.pack(*self.frames.newer(max(after, 0), PULL_WAIT, under=topics.EXPERIMENTS))

    def stop(self):
        self.server.stop()


class _Listener(ServerListener):
    """The server's callbacks, handed to the bridge (the SDK calls them from its threads)."""

    def __init__(self, bridge: UiBridge):
        self.bridge = bridge

    def on_subscribe(self, client, channel) -> None:
        self.bridge.on_subscribe(client, channel)

    def on_client_advertise(self, client, channel) -> None:
        self.bridge.on_client_advertise(client, channel)

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        self.bridge.on_client_unadvertise(client, client_channel_id)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        self.bridge.on_message_data(client, client_channel_id, data)


class _PageHandler(http.server.SimpleHTTPRequestHandler):
    """Serves the page and its bundle, nothing else (not the node_modules beside them); with a
    token (gate.py), only to a request that carries it, which then gets it as a cookie too."""

    token: str | None = None
    granted = False  # this request carried the token: its reply hands it on as a cookie

    def do_GET(self):
        if self.token and not gate.carries(self.token, self.path, self.headers.get("Cookie")):
            self.send_error(403, "the ITS page needs its token: open the URL `its ui` printed")
            return
        self.granted = bool(self.token)
        path = self.path.split("?", 1)[0]
        if path in PAGE_FILES:
            self.path = "/" + PAGE_FILES[path]
        elif not path.startswith("/dist/") or ".." in path:
            self.send_error(404, "the ITS page has index.html, style.css and dist/ only")
            return
        super().do_GET()

    def end_headers(self):
        if self.granted:
            self.send_header("Set-Cookie", f"{gate.COOKIE}={self.token}; HttpOnly; SameSite=Strict")
        super().end_headers()

    def log_message(self, format, *args):
        pass  # a page load is not worth a line of the launcher's output


def serve_page(host: str, port: int, token: str | None = None) -> http.server.ThreadingHTTPServer:
    """The page's HTTP server, serving in a daemon thread (to requests with `token` only, when
    one is given)."""
    if not (WEB / "dist" / "its.js").exists():
        raise UsageError(
            f"the interaction page is not built ({WEB / 'dist' / 'its.js'} is missing); "
            "`make setup` fetches its JavaScript dependencies and bundles it"
        )
    try:
        server = http.server.ThreadingHTTPServer(
            (host, port),
            functools.partial(type("Page", (_PageHandler,), {"token": token}), directory=str(WEB)),
        )
    except OSError as error:
        raise UsageError(f"cannot serve the page on {host}:{port}: {error.strerror}") from None
    threading.Thread(target=server.serve_forever, daemon=True, name="its-ui-page").start()
    return server


def _refused(node):
    def say(address: str) -> None:
        node.get_logger().warn(
            f"refused a WebSocket connection from {address}: it carries no token or a wrong "
            "one (the page's URL has it)"
        )

    return say


def _parser():
    import argparse

    parser = argparse.ArgumentParser(
        prog="its ui",
        description=(
            "The interaction bridge: the running system over the Foxglove WebSocket protocol "
            "and the interaction page (pull and pin the shell with the mouse) served over HTTP. "
            "Prints the page's URL."
        ),
    )
    add_ui_arguments(parser)
    return parser


def main(argv=None) -> int:
    def build(args):
        token = gate.make_token(args.token) if gate.needs_token(args.host) else None
        page = serve_page(args.host, args.port, token)
        try:  # behind the gate, the WebSocket server itself listens on loopback
            inner = ("127.0.0.1", 0) if token else (args.host, args.ws_port)
            node = UiBridge(host=inner[0], port=inner[1])
            ws_port = node.server.port
            node.gate = None
            if token:
                node.gate = gate.Gate(args.host, args.ws_port, ws_port, token, _refused(node))
                ws_port = node.gate.port
        except (RuntimeError, OSError) as error:  # RuntimeError: the SDK's "port taken"
            page.shutdown()
            raise UsageError(f"cannot listen on {args.host}:{args.ws_port}: {error}") from None
        node.page = page
        host = "localhost" if args.host in ("127.0.0.1", "0.0.0.0") else args.host
        url = f"http://{host}:{page.server_address[1]}/?ws=ws://{host}:{ws_port}"
        url += f"&token={token}" if token else ""
        node.get_logger().info(f"interaction page: {url}")
        print(f"its ui: open {url}", flush=True)
        return node

    def finish(node) -> int:
        node.stop()
        node.page.shutdown()
        if node.gate is not None:
            node.gate.shutdown()
        return 0

    return runner.run("its ui", _parser(), build, argv, after=finish)

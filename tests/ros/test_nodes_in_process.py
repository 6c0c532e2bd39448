"""The nodes in this process, each in a private rclpy Context, talked to over ROS by a client
in another: what a node declares and answers, without starting processes."""

import threading
import time

import pytest
import rclpy
from rclpy.qos import qos_profile_sensor_data
from rcl_interfaces.msg import ParameterType
from std_srvs.srv import Trigger

from its_msgs.msg import ExperimentState, Interaction, PartReport
from its_msgs.srv import NavigateCache, PinVertex, SetHistogram
from its_sim_node.ros.client import Client, ClientError
from its_sim_node.ros import topics
from its_sim_node.ros.node import SimNode
from its_sim_node.ros.parts import PartNode
from its_sim_node.ros.qos import INTERACTIONS, PARTS
from its_sim_node.scene.session import Session

SCENE = """\
name: in_process
mesh: {generator: sheet, width: 1.0, height: 1.0, columns: 4}
globals: {time_step: 0.01, total_mass: 0.5}
experiments:
  - {name: a, membrane_stiffness: 2000.0, bending_stiffness: 0.05}
  - {name: b, membrane_stiffness: 4000.0, bending_stiffness: 0.05}
"""


class InProcess:
    """A node spinning in its own thread and context."""

    def __init__(self, make):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = make(self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=5)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def sim(tmp_path):
    scene = tmp_path / "in_process.yaml"
    scene.write_text(SCENE)
    running = InProcess(lambda c: SimNode(Session.of(str(scene), paused=True), context=c))
    client = Client("its_in_process_probe", timeout=10.0)
    try:
        yield client
    finally:
        client.close()
        running.close()


def test_every_parameter_is_declared_with_its_unit_and_range(sim):
    names = sim.list_parameters()
    assert {"time_step", "real_time", "experiments.a.membrane_stiffness", "scene"} <= set(names)
    d = sim.describe(["time_step", "experiments.b.bending_model", "cg_max_iterations", "scene"])
    step = d["time_step"]
    assert "[s]" in step.description and "allowed: > 0 and <= 1" in step.description
    assert step.floating_point_range[0].to_value == 1.0 and step.additional_constraints == "> 0"
    assert d["experiments.b.bending_model"].additional_constraints == (
        "one of: spring, discrete_shells, shape_operator"
    )
    assert d["cg_max_iterations"].type == ParameterType.PARAMETER_INTEGER
    assert d["cg_max_iterations"].integer_range[0].to_value == 100_000
    assert d["scene"].read_only


def test_a_refused_request_says_so_and_a_carried_out_one_is_published(sim):
    heard = []
    sim.node.create_subscription(Interaction, "/its/interactions", heard.append, INTERACTIONS)
    bad = sim.call(
        PinVertex, "/its/pin", PinVertex.Request(vertex=99, dof_mask=7, pin=True), check=False
    )
    assert not bad.success
    assert bad.message == "vertex 99 does not exist; allowed 0..15; nothing changed"
    good = sim.call(PinVertex, "/its/pin", PinVertex.Request(vertex=3, dof_mask=4, pin=True))
    assert good.message == "vertex 3 pinned (z removed)"
    assert sim.spin_until(lambda: [i for i in heard if i.kind == "pin"])
    (pin,) = [i for i in heard if i.kind == "pin"]
    assert (pin.vertex, pin.dof_mask, pin.frame) == (3, 4, 0)


def test_reset_shows_the_initial_parameter_values_again(sim):
    sim.set_parameter("experiments.a.membrane_stiffness", "3000")
    assert sim.get_parameters(["experiments.a.membrane_stiffness"]) == {
        "experiments.a.membrane_stiffness": 3000.0
    }
    sim.call(Trigger, "/its/reset")
    assert sim.spin_until(
        lambda: (
            sim.get_parameters(["experiments.a.membrane_stiffness"])[
                "experiments.a.membrane_stiffness"
            ]
            == 2000.0
        )
    )


def test_an_out_of_range_value_is_refused_by_its_descriptor(sim):
    with pytest.raises(ClientError, match="out of range"):
        sim.set_parameter("time_step", "5")
    with pytest.raises(ClientError, match="allowed: spring, discrete_shells"):
        sim.set_parameter("experiments.a.bending_model", "curvy")


def test_the_analysis_node_answers_before_any_frame():
    from its_analysis_node.nodes.analysis import AnalysisNode

    running = InProcess(lambda c: AnalysisNode(context=c))
    client = Client("its_in_process_probe_analysis", timeout=10.0)
    try:
        reply = client.call(
            NavigateCache,
            "/its/cache/navigate",
            NavigateCache.Request(command=NavigateCache.Request.FIRST),
            check=False,
        )
        assert not reply.success and reply.message == "the cache is empty; no frame received yet"
        reply = client.call(
            SetHistogram, "/its/histogram/set", SetHistogram.Request(force=7), check=False
        )
        assert not reply.success and "no scene yet" in reply.message
    finally:
        client.close()
        running.close()


def _one_experiment(session: str):
    """A 4 x 4 sheet's model and the topology of a scene with one experiment, "a"."""
    from its_sim_node.physics import generators
    from its_sim_node.physics.model import Model
    from its_sim_node.ros import messages

    model = Model.build(generators.sheet(1.0, 1.0, columns=4))
    topology = messages.topology_message(
        scene="s",
        model=model,
        total_mass=1.0,
        experiments=["a"],
        spacing=(1, 0, 0),
        bounds=None,
        session=session,
    )
    return model, topology


def test_the_analysis_node_follows_one_session_and_names_the_other():
    """Two ITS systems on one domain: the analysis node keeps the frames of the system whose
    topology came last and drops (and names) the other's."""
    from its_analysis_node.nodes.analysis import AnalysisNode
    from its_msgs.msg import ExperimentState

    model, topology = _one_experiment("lab-1-20261216T000000")
    running = InProcess(lambda c: AnalysisNode(context=c))
    try:
        node = running.node
        node.on_topology(topology)
        state = ExperimentState(experiment="a", session=topology.session)
        state.positions = [0.0] * (3 * model.vertex_count)
        assert node.belongs(state)
        state.session = "lab-2-20261216T000001"
        assert not node.belongs(state)
        topology.session = state.session  # the other system's topology, after: followed now
        node.on_topology(topology)
        assert node.belongs(state)
    finally:
        running.close()


def test_cached_playback_runs_its_timer_only_while_it_plays():
    """Play steps through the cached frames to the newest and stops there; its 5 ms timer runs
    only in between (always on, it took a sixth of a core from the simulation)."""
    import time

    from its_analysis_node.nodes.analysis import AnalysisNode
    from its_msgs.msg import ExperimentState

    model, topology = _one_experiment("lab-1-20261219T000000")
    context = rclpy.Context()
    rclpy.init(context=context)
    node = AnalysisNode(context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def navigate(command):
        return node._srv_navigate(NavigateCache.Request(command=command), NavigateCache.Response())

    try:
        node.on_topology(topology)
        for frame in range(4):
            state = ExperimentState(
                experiment="a", session=topology.session, frame=frame, requested_time_step=0.01
            )
            state.positions = [float(frame)] * (3 * model.vertex_count)
            node._on_state(state)
        assert node._playback.is_canceled()
        assert navigate(NavigateCache.Request.FIRST).frame == 0 and node._playback.is_canceled()
        assert navigate(NavigateCache.Request.PLAY).success and not node._playback.is_canceled()
        deadline = time.monotonic() + 10.0
        while node.analysis.navigator.playing and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert not node.analysis.navigator.playing, "playback did not reach the newest frame"
        assert node.analysis.navigator.position() == 3 and node._playback.is_canceled()
        navigate(NavigateCache.Request.FIRST)
        navigate(NavigateCache.Request.PLAY)
        assert navigate(NavigateCache.Request.PAUSE).success and node._playback.is_canceled()
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_the_per_frame_endpoints_add_no_event_handlers_to_every_wait():
    """rclpy gives each endpoint two event handlers by default, which every executor wait
    includes; the analysis node's state subscriptions and view and histogram publishers have
    none (ros/qos.py, QUIET_*), its services and latched topology keep theirs."""
    from its_analysis_node.nodes.analysis import AnalysisNode

    _, topology = _one_experiment("lab-1-20261220T000000")
    running = InProcess(lambda c: AnalysisNode(context=c))
    try:
        node = running.node
        node.on_topology(topology)
        per_frame = [
            *node._state_subs,
            *node._display_subs,
            *node._view_pubs.values(),
            *node._histogram_pubs.values(),
        ]
        assert len(per_frame) == 4
        assert all(not endpoint.event_handlers for endpoint in per_frame)
        topology_sub = next(s for s in node.subscriptions if s.topic_name == "/its/topology")
        assert topology_sub.event_handlers
    finally:
        running.close()


def test_a_part_that_has_stepped_reports_a_reader_that_joins_later(tmp_path):
    """Part 0's first frame waits for as many readers on every part as on its own: a part
    that has already stepped (frames stepped while paused) says so when a reader joins after
    its last report, not only when it answers the next command."""
    scene = tmp_path / "in_process.yaml"
    scene.write_text(SCENE)
    part = InProcess(
        lambda c: PartNode(Session.of(str(scene), paused=True, part=(1, 2)), context=c)
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    probe = rclpy.create_node("its_part_probe", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    reports = []
    probe.create_subscription(PartReport, topics.PART_REPORT, reports.append, PARTS)

    def spin_until(condition, what, timeout=10.0):
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            executor.spin_once(timeout_sec=0.05)

    try:
        spin_until(lambda: reports, "the part's first report")
        assert reports[-1].subscribers == 0
        part.node._stepped = True  # as after its first frame (a command from part 0)
        probe.create_subscription(
            ExperimentState, topics.state("b"), lambda _: None, qos_profile_sensor_data
        )
        spin_until(lambda: reports[-1].subscribers == 1, "a report that counts the new reader")
    finally:
        executor.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown(context=context)
        part.close()


def test_a_stop_that_gives_up_names_the_nodes_reading_the_topic(tmp_path):
    """What the node says when a reader has not acknowledged (rclpy does not tell which one of
    a topic's reliable readers it is): the reliable readers by name, best-effort ones left out."""
    scene = tmp_path / "in_process.yaml"
    scene.write_text(SCENE)
    running = InProcess(lambda c: SimNode(Session.of(str(scene), paused=True), context=c))
    topic = topics.state("a")
    try:
        with Client("its_test_reliable_reader", timeout=10.0) as reliable:
            with Client("its_test_sensor_reader", timeout=10.0) as best_effort:
                reliable.node.create_subscription(ExperimentState, topic, lambda m: None, 10)
                best_effort.node.create_subscription(
                    ExperimentState, topic, lambda m: None, qos_profile_sensor_data
                )
                node = running.node

                def both_in_the_graph():  # discovery of the nodes' names lags their matching
                    info = node.get_subscriptions_info_by_topic(topic)
                    return {i.node_name for i in info} >= {
                        "its_test_reliable_reader",
                        "its_test_sensor_reader",
                    }

                assert reliable.spin_until(both_in_the_graph), node.get_subscriptions_info_by_topic(
                    topic
                )
                said = node.readers(topic)
                assert said == f"/its_test_reliable_reader (of {topic})", said
    finally:
        running.close()

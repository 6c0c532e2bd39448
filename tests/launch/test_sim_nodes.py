"""`its launch --sim-nodes 2`: four experiments stepped by two simulation nodes in lock step,
with the analysis node and the recorder, seen by every reader as one system: a pin, a drag and
a parameter change reach every experiment in the same frame, and the recording re-simulates
bit for bit in one process."""

import array
import collections
import os
import signal
import socket
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from geometry_msgs.msg import Point
from std_srvs.srv import Trigger

from rclpy.serialization import serialize_message

from its_msgs.msg import ExperimentState, MeshTopology
from its_msgs.srv import Drag, PinVertex, RestoreFrame
from its_sim_node.recording import bag
from its_sim_node.recording.info import info
from its_sim_node.recording.resim import resim
from its_sim_node.ros import topics
from waiting import SYSTEM_DEADLINE
from its_sim_node.ros.client import Client
from its_sim_node.ros.qos import STATES

ITS = os.path.join(os.path.dirname(sys.executable), "its")
pytestmark = pytest.mark.usefixtures("stop_leftovers")
NAMES = ["e0", "e1", "e2", "e3"]  # its_sim steps e0 and e2, its_sim_1 e1 and e3
SCENE = textwrap.dedent("""\
    name: four
    mesh: {generator: sheet, width: 1.0, height: 1.0, columns: 6, translate: [0, 0, 1.0]}
    globals: {time_step: 0.01, total_mass: 0.5}
    experiments:
      - {name: e0, membrane_stiffness: 1000.0, bending_stiffness: 0.02}
      - {name: e1, membrane_stiffness: 2000.0, bending_stiffness: 0.05}
      - {name: e2, membrane_stiffness: 3000.0, bending_model: spring, bending_stiffness: 20}
      - {name: e3, membrane_stiffness: 4000.0, bending_stiffness: 0.1}
    pins: [{vertex: 0}]
    """)


class Frames:
    """Every state received, by experiment and frame (the last one received of each)."""

    def __init__(self, client: Client):
        self.client = client
        self.states: dict[str, dict[int, ExperimentState]] = collections.defaultdict(dict)
        self.last: dict[str, ExperimentState] = {}
        for name in NAMES:
            client.node.create_subscription(ExperimentState, topics.state(name), self._keep, STATES)

    def _keep(self, msg):
        self.states[msg.experiment][msg.frame] = msg
        self.last[msg.experiment] = msg

    def wait(self, condition, what: str, timeout: float = 20.0):
        if not self.client.spin_until(condition, timeout):
            seen = {n: (m.frame, m.interaction_count) for n, m in self.last.items()}
            raise AssertionError(
                f"timed out waiting for {what}; last (frame, interactions) seen: {seen}"
            )

    def at(self, frame: int, count: int = 0) -> dict[str, ExperimentState]:
        """Every experiment's frame `frame` once each has published it counting `count`
        interactions or more."""

        def there():
            return all(
                frame in self.states[n] and self.states[n][frame].interaction_count >= count
                for n in NAMES
            )

        self.wait(there, f"frame {frame} with {count} interactions in every experiment")
        return {n: self.states[n][frame] for n in NAMES}


def _vertex(msg, vertex):
    return np.frombuffer(msg.positions, np.float32).reshape(-1, 3)[vertex].astype(float)


def test_four_experiments_on_two_sim_nodes_act_as_one_system(tmp_path):
    scene = tmp_path / "four.yaml"
    scene.write_text(SCENE)
    out = tmp_path / "shared.mcap"
    launcher = subprocess.Popen(
        [ITS, "launch", str(scene), "--headless", "--paused", "--sim-nodes", "2"]
        + ["--record", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        with Client("its_test_sim_nodes", timeout=SYSTEM_DEADLINE) as client:
            frames = Frames(client)
            start = frames.at(0)
            assert {m.experiment_index for m in start.values()} == {0, 1, 2, 3}
            # the graph's names travel apart from the data: wait for them, do not take a snapshot
            frames.wait(
                lambda: {"its_sim", "its_sim_1"} <= set(client.node.get_node_names()),
                "both simulation nodes in the ROS graph",
            )

            # a pin while paused shows at once in every experiment, on both nodes
            client.call(PinVertex, "/its/pin", PinVertex.Request(vertex=5, dof_mask=4, pin=True))
            pinned = frames.at(0, count=1)
            for msg in pinned.values():
                assert list(msg.constrained_vertices) == [0, 5]
                assert list(msg.constrained_dof_masks) == [7, 4]

            # grab in e1, which the other node steps: every experiment pulls at the same offset
            target = np.array([0.9, 0.2, 1.6])
            client.call(
                Drag,
                "/its/drag",
                Drag.Request(
                    grab=True, vertex=30, experiment="e1", target=Point(x=0.9, y=0.2, z=1.6)
                ),
            )
            for _ in range(5):
                client.call(Trigger, "/its/step")
            stepped = frames.at(5, count=7)
            offset = target - _vertex(pinned["e1"], 30)
            for name, msg in stepped.items():
                own = np.array(msg.drag_target)
                assert msg.drag_vertex == 30
                np.testing.assert_allclose(own - _vertex(pinned[name], 30), offset, atol=1e-6)
                before = np.linalg.norm(_vertex(pinned[name], 30) - own)
                assert np.linalg.norm(_vertex(msg, 30) - own) < before, name
                assert np.frombuffer(msg.velocities, np.float32).reshape(-1, 3)[5, 2] == 0.0
            np.testing.assert_allclose(stepped["e1"].drag_target, target, rtol=0, atol=1e-12)

            # a shared parameter reaches both nodes' experiments in the same frame
            client.set_parameter("gravity", "[0.5, 0, -9.81]")
            client.call(Trigger, "/its/step")
            changed = frames.at(6, count=9)
            assert {tuple(m.parameters.gravity) for m in changed.values()} == {(0.5, 0.0, -9.81)}

            client.call(Drag, "/its/drag", Drag.Request(grab=False))
            client.call(Trigger, "/its/play")
            frames.wait(lambda: all(frames.last[n].frame >= 40 for n in NAMES), "40 frames")
            client.call(Trigger, "/its/pause")
            # in lock step: when paused, every experiment shows the same frame
            frames.wait(
                lambda: (
                    len({frames.last[n].frame for n in NAMES}) == 1
                    and all(frames.last[n].paused for n in NAMES)
                ),
                "every experiment paused at one frame",
            )
            last = frames.last["e0"].frame
            # a restore from states given by the user reaches the other node's experiments too
            client.call(
                RestoreFrame,
                "/its/restore_frame",
                RestoreFrame.Request(states=list(stepped.values())),
            )
            frames.wait(
                lambda: all(
                    frames.last[n].frame == 5 and frames.last[n].positions == stepped[n].positions
                    for n in NAMES
                ),
                "every experiment back at the given frame 5",
            )
    except AssertionError as error:  # what the launched system said, beside what the test saw
        launcher.send_signal(signal.SIGINT)
        said = launcher.communicate(timeout=30)[0]
        raise AssertionError(f"{error}\n--- the launcher's output ---\n{said[-6000:]}") from None
    launcher.send_signal(signal.SIGINT)
    output, _ = launcher.communicate(timeout=30)
    assert launcher.returncode == 0, output
    recorded = collections.defaultdict(set)
    for record in bag.read_records(out, checked=True):
        if topics.is_state(record.topic):
            state = record.decode(ExperimentState)
            recorded[state.experiment].add(state.frame)
    assert {n: recorded[n] for n in NAMES} == {n: set(range(last + 1)) for n in NAMES}
    report = resim(out)
    assert report.skipped == "" and report.frames >= 4 * (last + 1)
    assert report.deviation == 0.0 and report.ignored == ()

    # every message names the system's session, the other node's states too; a recording
    # that also holds another system's states (two on one domain) re-simulates its first
    topology = next(
        r.decode(MeshTopology) for r in bag.read_records(out) if r.topic == topics.TOPOLOGY
    )
    assert topology.session.startswith(socket.gethostname()[:8])
    mixed = tmp_path / "mixed.mcap"
    with bag.BagWriter(mixed) as writer:
        for name, data in bag.attachments(out).items():
            writer.attach(name, data)
        for record in bag.read_records(out):
            channel = writer.channel(record.topic, record.type_name, [bag.qos_dict()])
            copies = [record.data]
            if topics.is_state(record.topic):
                state = record.decode(ExperimentState)
                assert state.session == topology.session, state.experiment
                state.session = "another-system"
                state.positions = array.array("f", [p + 1.0 for p in state.positions])
                copies.append(serialize_message(state))
            for data in copies:
                writer.write(
                    channel, data, log_time=record.log_time, publish_time=record.publish_time
                )
    report = resim(mixed)
    assert report.deviation == 0.0 and report.ignored == ("another-system",)
    assert "2 ITS systems shared the ROS domain" in info(mixed)

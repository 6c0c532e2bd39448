"""Launched tests in the spirit of launch_testing: real node processes on this run's private
ROS_DOMAIN_ID (tests/conftest.py), driven by a probe node, shut down and their exit codes
checked."""

import os
import pathlib
import signal
import subprocess
import sys
import textwrap

import psutil
import pytest

from waiting import SYSTEM_DEADLINE
from its_sim_node.ros.client import Client

SCENE = textwrap.dedent("""\
    name: probe_scene
    mesh: {generator: sheet, width: 1.0, height: 1.0, columns: 6, translate: [0, 0, 1.0]}
    globals: {time_step: 0.01, total_mass: 0.5}
    experiments:
      - {name: springs, membrane_stiffness: 2000.0, bending_stiffness: 20.0, bending_model: spring}
      - {name: shells, membrane_stiffness: 2000.0, bending_stiffness: 0.05}
    colliders:
      - {name: ball, shape: sphere, center: [0.5, 0.5, 0.3], radius: 0.3, enabled: false}
    bounds: {lower: [-3, -3, 0], upper: [3, 3, 4]}
    """)


class NodeProcess:
    """A node process whose output goes to a log file; stop() checks how it ended."""

    def __init__(self, argv, log: pathlib.Path):
        self.log_path = log
        self._log = open(log, "w")
        env = {**os.environ, "PYTHONUNBUFFERED": "1", "RCUTILS_LOGGING_BUFFERED_STREAM": "0"}
        self.process = subprocess.Popen(
            argv, stdout=self._log, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )

    def alive(self) -> bool:
        return self.process.poll() is None

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def stop(self, timeout: float = 10.0) -> int:
        if self.alive():
            os.killpg(self.process.pid, signal.SIGINT)
        try:
            code = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            code = self.process.wait()
            raise AssertionError(f"process did not stop on SIGINT within {timeout} s") from None
        finally:
            self._log.close()
        return code


@pytest.fixture
def stop_leftovers():
    """Stop every process a test started and left running (a failed assertion midway)."""
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    yield
    for p in psutil.Process().children(recursive=True):
        if p.pid not in before:
            try:
                p.kill()
            except psutil.NoSuchProcess:
                pass


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "probe_scene.yaml"
    path.write_text(SCENE)
    return path


@pytest.fixture(scope="module")
def sim(scene_file, tmp_path_factory):
    """A running simulation node (real time) and a probe client, shared by a module's tests;
    each test starts from a reset, running state."""
    log = tmp_path_factory.mktemp("logs") / "sim.log"
    node = NodeProcess([sys.executable, "-m", "its_sim_node", str(scene_file)], log)
    client = Client("its_test_probe", timeout=SYSTEM_DEADLINE)
    try:
        topology = client.topology()
        assert list(topology.experiments) == ["springs", "shells"]
        yield node, client
    finally:
        client.close()
        code = node.stop()
        assert code == 0, f"sim exited with {code}:\n{node.output()}"


@pytest.fixture
def probe(sim):
    node, client = sim
    from std_srvs.srv import Trigger

    from its_msgs.srv import Drag

    client.call(Drag, "/its/drag", Drag.Request(grab=False), check=False)
    client.call(Trigger, "/its/reset")
    client.call(Trigger, "/its/play")
    yield client
    assert node.alive(), f"sim died:\n{node.output()}"

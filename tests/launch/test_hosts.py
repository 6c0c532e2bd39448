"""Separate hosts: the simulation, the analysis node and the recorder each in its own network
namespace (a host with its own interface and address, joined to the others by a virtual bridge),
a fourth one pinning and dragging from the command line. Once with multicast discovery, once with
a bridge that carries no multicast (checked with a datagram of our own) and the hosts named by
ROS_STATIC_PEERS. Each host runs the same `its launch` command with its own --only. Data goes
over UDP as between machines (FASTDDS_BUILTIN_TRANSPORTS=UDPv4: without it Fast DDS would use
shared memory, which the namespaces share)."""

import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest

from its_msgs.msg import ExperimentState
from its_sim_node.recording import bag
from its_sim_node.recording.resim import resim
from its_sim_node.ros import topics

from waiting import Sampled, quiet_for, until

from .conftest import NodeProcess
from .test_stop_and_crash import _waited_for_a_core

ITS = os.path.join(os.path.dirname(sys.executable), "its")
HOSTS = ("sim", "analysis", "recorder", "user", "sim1")
DURATION = 1.0  # [s] simulated after play
STEP = 0.01  # [s] the probe scene's time step
DRAGGED, PINNED = 30, 0
pytestmark = pytest.mark.usefixtures("stop_leftovers")


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


def _unavailable() -> str | None:
    """Why this machine cannot make network namespaces, or None."""
    if shutil.which("ip") is None or shutil.which("bridge") is None:
        return "no `ip` and `bridge` commands (iproute2) to make network namespaces"
    if os.geteuid() != 0:
        return "making network namespaces needs root"
    probe = f"its-probe-{os.getpid()}"
    made = _ip("netns", "add", probe, check=False)
    if made.returncode != 0:
        return f"this machine cannot make network namespaces: {made.stderr.strip()}"
    _ip("netns", "delete", probe, check=False)
    return None


class Hosts:
    """Namespaces on one bridge, 10.213.<tag>.1-<n>/24: the hosts named, in order (HOSTS); salt
    sets another module's apart (its own names and bridge in the same process)."""

    def __init__(self, hosts: tuple[str, ...] = HOSTS, salt: int = 0):
        tag = (os.getpid() + salt) % 10000
        self.hosts = hosts
        self.bridge = f"itsbr{tag}"
        self.names = {h: f"its-{tag}-{h}" for h in hosts}
        self.addresses = {h: f"10.213.{tag % 250}.{k + 1}" for k, h in enumerate(hosts)}
        self._made: list[str] = []
        self.veths: list[str] = []
        _ip("link", "add", self.bridge, "type", "bridge")
        _ip("link", "set", self.bridge, "type", "bridge", "mcast_snooping", "0")
        _ip("link", "set", self.bridge, "up")
        for k, host in enumerate(hosts):
            ns, veth = self.names[host], f"itsv{tag}{k}"
            _ip("netns", "add", ns)
            self._made.append(ns)
            _ip("link", "add", veth, "type", "veth", "peer", "name", "eth0", "netns", ns)
            self.veths.append(veth)
            _ip("link", "set", veth, "master", self.bridge, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "addr", "add", f"{self.addresses[host]}/24", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")

    def multicast(self, on: bool) -> None:
        """Let the bridge carry multicast, or no multicast datagram to any host (flags on the
        hosts' interfaces and routes would not stop it: DDS names the interface it sends on)."""
        for veth in self.veths:
            flood = "on" if on else "off"
            subprocess.run(["bridge", "link", "set", "dev", veth, "mcast_flood", flood], check=True)

    def command(self, host: str, argv: list[str]) -> list[str]:
        return ["ip", "netns", "exec", self.names[host], *argv]

    def close(self) -> None:
        for ns in self._made:  # deleting a namespace deletes its end of the veth, and so both
            _ip("netns", "delete", ns, check=False)
        _ip("link", "delete", self.bridge, check=False)


@pytest.fixture(scope="module")
def hosts():
    reason = _unavailable()
    if reason:
        pytest.skip(reason)
    made = Hosts()
    try:
        yield made
    finally:
        made.close()


def _environment(hosts: Hosts, static: bool) -> dict[str, str]:
    env = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    if static:  # the system's hosts name each other; the user's host names them, not they it
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env["ROS_STATIC_PEERS"] = ";".join(a for h, a in hosts.addresses.items() if h != "user")
    else:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    return env


RECEIVE = """
import socket, struct, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("", 7399))
try:
    s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                 struct.pack("4s4s", socket.inet_aton("239.255.0.1"),
                             socket.inet_aton(sys.argv[1])))
except OSError:
    print("no group"); sys.exit()
print("listening", flush=True)
s.settimeout(1.5)  # the sender starts once this listens, and sends every 0.1 s for 2 s
try:
    print(s.recv(64).decode())
except socket.timeout:
    print("nothing")
"""
SEND = """
import socket, sys, time
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
try:
    s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(sys.argv[1]))
    for _ in range(20):
        s.sendto(b"hello", ("239.255.0.1", 7399)); time.sleep(0.1)
except OSError:
    pass
"""


def _multicast_passes(hosts: Hosts) -> bool:
    """Whether a multicast datagram from the simulation's host reaches the analysis host's."""
    receiver = subprocess.Popen(
        hosts.command("analysis", [sys.executable, "-c", RECEIVE, hosts.addresses["analysis"]]),
        stdout=subprocess.PIPE,
        text=True,
    )
    first = receiver.stdout.readline().strip()
    if first == "no group":
        receiver.wait(timeout=10)
        return False
    subprocess.run(
        hosts.command("sim", [sys.executable, "-c", SEND, hosts.addresses["sim"]]), timeout=30
    )
    return receiver.communicate(timeout=10)[0].strip() == "hello"


def _run_user(hosts: Hosts, env: dict, *argv: str) -> str:
    done = subprocess.run(
        hosts.command("user", [ITS, "--timeout", "30", *argv]),
        capture_output=True,
        text=True,
        env={**os.environ, **env},
        timeout=60,
    )
    assert done.returncode == 0, f"its {' '.join(argv)}: {done.stdout}{done.stderr}"
    return done.stdout


def _run_session(hosts: Hosts, env: dict, tmp_path, command: list[str], processes: dict, drive):
    """Start `command --only PROCESS` on each host of `processes` ({host: process}) with `env`,
    drive(nodes) them ({host: NodeProcess}), wait for the simulation to end its scripted run,
    stop the rest: every one must exit 0. Returns the nodes, stopped."""
    os.environ.update(env)  # the namespaced processes inherit it (restored below)
    nodes = {}
    try:
        for host, only in processes.items():
            nodes[host] = NodeProcess(
                hosts.command(host, [*command, "--only", only]), tmp_path / f"{host}.log"
            )
        drive(nodes)
        until(
            lambda: not nodes["sim"].alive(),
            lambda: f"the sim to end:\n{nodes['sim'].output()}",
            timeout=90,
        )
        assert nodes["sim"].process.returncode == 0, nodes["sim"].output()
    finally:
        for key in env:
            os.environ.pop(key, None)
        codes = {host: node.stop(timeout=20) for host, node in nodes.items()}
    assert set(codes.values()) == {0}, {h: n.output()[-2000:] for h, n in nodes.items()}
    return nodes


def test_the_nodes_work_as_one_system_from_separate_hosts(hosts, scene_file, tmp_path):
    """Multicast discovery: the simulation, the analysis node and the recorder on their own
    hosts, pinned and dragged from a fourth (static peers, with the control that a host no one
    names is alone: test_four_experiments_on_two_sim_nodes_on_two_hosts)."""
    hosts.multicast(True)
    assert _multicast_passes(hosts)
    env = _environment(hosts, static=False)
    out = tmp_path / "session.mcap"
    launch = [ITS, "launch", str(scene_file), "--headless", "--record", str(out)]
    run = ["--paused", "--fast", "--duration", str(DURATION)]
    processes = {"analysis": "analysis", "recorder": "recorder", "sim": "sim"}

    def drive(_):
        # from the fourth host, while the run waits paused: pin, grab in the second experiment,
        # move the target, play
        _run_user(hosts, env, "pin", str(PINNED))
        _run_user(hosts, env, "drag", str(DRAGGED), "0.2", "1.0", "1.6", "--experiment", "shells")
        _run_user(hosts, env, "drag", str(DRAGGED), "0.3", "1.1", "1.8", "--experiment", "shells")
        _run_user(hosts, env, "play")

    _run_session(hosts, env, tmp_path, [*launch, *run], processes, drive)

    # the recording holds every frame of both experiments, the pin held and the drag pulled
    # in each of them, and it re-simulates bit for bit
    states = {}
    for record in bag.read_records(out, checked=True):
        if record.topic.startswith("/its/experiments/") and record.topic.endswith("/state"):
            message = record.decode(ExperimentState)
            states.setdefault(message.experiment, []).append(message)
    assert sorted(states) == ["shells", "springs"]
    for name, frames in states.items():
        # a paused frame is published again after each change (the pin, the drags)
        numbers = sorted({m.frame for m in frames})
        assert numbers == list(range(numbers[-1] + 1)), f"{name}: a frame is missing"
        assert numbers[-1] >= round(DURATION / STEP)
        first, last = frames[0], frames[-1]
        assert PINNED in list(last.constrained_vertices)
        x0 = np.reshape(first.positions, (-1, 3))[PINNED]
        np.testing.assert_array_equal(np.reshape(last.positions, (-1, 3))[PINNED], x0)
        assert last.drag_vertex == DRAGGED
        pulled = np.reshape(last.positions, (-1, 3))[DRAGGED]
        start = np.reshape(first.positions, (-1, 3))[DRAGGED]
        target = np.asarray(last.drag_target)
        assert np.linalg.norm(pulled - target) < 0.8 * np.linalg.norm(start - target), name
    shells_target = np.asarray(states["shells"][-1].drag_target)
    np.testing.assert_allclose(shells_target, [0.3, 1.1, 1.8])
    report = resim(out)
    assert report.skipped == "" and report.deviation == 0.0


def _stepped(path, experiment: str) -> int:
    """The newest frame of an experiment the recording holds so far (-1: none yet)."""
    if not path.exists():
        return -1
    frames = [
        record.decode(ExperimentState).frame
        for record in bag.read_records(path, truncated_ok=True)
        if record.topic == topics.state(experiment)
    ]
    return max(frames, default=-1)


def _four_on_two_nodes(hosts: Hosts, out) -> tuple[dict, object, list[str]]:
    """Static peers, no multicast, test_sim_nodes' four experiments on two simulation nodes:
    (the environment, the recording's path, the `its launch` command recording to it)."""
    from .test_sim_nodes import SCENE

    hosts.multicast(False)
    scene = out.with_name("four.yaml")
    scene.write_text(SCENE)
    launch = [ITS, "launch", str(scene), "--headless", "--record", str(out), "--sim-nodes", "2"]
    return _environment(hosts, static=True), out, launch


def test_four_experiments_on_two_sim_nodes_on_two_hosts(hosts, tmp_path):
    """--sim-nodes 2 with each simulation node on its own host (static peers, no multicast,
    the user's host pinning and dragging: a host no one names is alone): frames in lock step,
    a drag given in the second node's experiment pulls every experiment at the same offset,
    the recording is complete and re-simulates bit for bit."""
    from .test_sim_nodes import NAMES

    env, out, launch = _four_on_two_nodes(hosts, tmp_path / "shared.mcap")
    assert not _multicast_passes(hosts)
    run = ["--paused", "--fast", "--duration", str(DURATION)]

    def drive(_):
        # the control: multicast is off, so a host no one names, naming no one, is alone
        blind = {**env, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": ""}
        done = subprocess.run(
            hosts.command("user", [ITS, "--timeout", "3", "status"]),
            capture_output=True,
            text=True,
            env={**os.environ, **blind},
            timeout=60,
        )
        assert done.returncode != 0, done.stdout
        _run_user(hosts, env, "pin", "5", "--dof", "z")
        _run_user(hosts, env, "drag", str(DRAGGED), "0.9", "0.2", "1.6", "--experiment", "e1")
        _run_user(hosts, env, "play")

    processes = {host: host for host in ("analysis", "recorder", "sim1", "sim")}
    _run_session(hosts, env, tmp_path, [*launch, *run], processes, drive)

    frames: dict[str, dict[int, ExperimentState]] = {name: {} for name in NAMES}
    for record in bag.read_records(out, checked=True):
        if record.topic.startswith("/its/experiments/") and record.topic.endswith("/state"):
            message = record.decode(ExperimentState)
            frames[message.experiment][message.frame] = message  # the last of a repeat
    last = round(DURATION / STEP)
    for name in NAMES:
        assert sorted(frames[name]) == list(range(last + 1)), f"{name}: a frame is missing"
    # lock step: every frame of every experiment carries the same time (each its own sum of
    # its adaptive steps, equal to rounding) and the same interactions
    for frame in range(last + 1):
        seen = [frames[n][frame] for n in NAMES]
        assert len({m.interaction_count for m in seen}) == 1, frame
        np.testing.assert_allclose([m.sim_time for m in seen], frame * STEP, atol=1e-12)
    # the linked drag: each experiment pulled at the offset given in e1, from its own vertex
    start = {n: np.reshape(frames[n][0].positions, (-1, 3))[DRAGGED] for n in NAMES}
    offset = np.array([0.9, 0.2, 1.6]) - start["e1"]
    for name in NAMES:
        end = frames[name][last]
        target = np.asarray(end.drag_target)
        np.testing.assert_allclose(target - start[name], offset, atol=1e-6)
        pulled = np.reshape(end.positions, (-1, 3))[DRAGGED]
        assert np.linalg.norm(pulled - target) < 0.8 * np.linalg.norm(start[name] - target)
        assert list(end.constrained_vertices) == [0, 5]
    report = resim(out)
    assert report.skipped == "" and report.deviation == 0.0


PARTITION = 2.0  # [s] the recorder's host is cut off, 1 s into the run
RUN = 3.0  # [s] simulated, in real time: frames 0..300


def test_a_recorder_cut_off_for_two_seconds_keeps_every_frame_or_names_each_it_lacks(
    hosts, scene_file, tmp_path
):
    """The recorder's host loses its link for PARTITION seconds while the simulation runs in
    real time on its own host. Afterwards the recording holds every frame the simulation
    published (the state topics keep 2 s of history, resent once the link is back), or the
    recorder said when they never arrived and `its info` names exactly the frames missing."""
    from its_sim_node.recording import info

    hosts.multicast(False)
    env = _environment(hosts, static=True)
    out = tmp_path / "partitioned.mcap"
    launch = [ITS, "launch", str(scene_file), "--headless", "--record", str(out)]
    veth = hosts.veths[HOSTS.index("recorder")]

    def cut_off(nodes):
        until(
            lambda: "every node is ready; starting" in nodes["sim"].output(),
            lambda: f"the run to start:\n{nodes['sim'].output()}",
            timeout=60,
        )
        gone = lambda: not nodes["sim"].alive()  # noqa: E731
        quiet_for(1.0, gone, "the simulation ended before the partition")  # into the run
        _ip("link", "set", veth, "down")
        try:  # the partition's length, in which the simulation runs on
            quiet_for(PARTITION, gone, "the simulation ended while the recorder was cut off")
        finally:
            _ip("link", "set", veth, "up")

    processes = {"analysis": "analysis", "recorder": "recorder", "sim": "sim"}
    command = [*launch, "--duration", str(RUN)]
    nodes = _run_session(hosts, env, tmp_path, command, processes, cut_off)
    recorded: dict[str, list[int]] = {}
    for record in bag.read_records(out, checked=True):
        if record.topic.startswith("/its/experiments/") and record.topic.endswith("/state"):
            message = record.decode(ExperimentState)
            recorded.setdefault(message.experiment, []).append(message.frame)
    published = set(range(round(RUN / STEP) + 1))  # real time, every frame stepped and sent
    said = info.info(out)
    log = nodes["recorder"].output()
    for name, frames in recorded.items():
        missing = sorted(published - set(frames))
        print(f"{name}: {len(missing)} of {len(published)} frames missing after the partition")
        if not missing:
            assert f"{name}: frames 0..{max(published)} (whole)" in said
            continue
        # the recorder counted exactly these as never arrived, and its info names them
        assert f"{len(missing)} of {topics.state(name)}" in log, log[-3000:]
        assert f"{name}: frames 0..{max(published)}{info._completeness(frames)}" in said
        assert f"{len(missing)} published frames missing" in said, said


LOSS = 10  # [%] of UDP datagrams dropped each way at the recorder's and the analysis node's hosts


def _lossy(hosts: Hosts, host: str, on: bool, protocols: str = "udp") -> int:
    """Drop LOSS % of the packets of `protocols` ("udp", or "{ tcp, udp }") the host receives
    and of those it sends (nftables in its namespace), or stop doing so; returns how many it
    dropped since it started."""
    nft = hosts.command(host, ["nft"])
    if not on:
        listed = subprocess.run([*nft, "list", "table", "inet", "its_lossy"], capture_output=True)
        dropped = sum(map(int, re.findall(rb"counter packets (\d+)", listed.stdout)))
        subprocess.run([*nft, "delete", "table", "inet", "its_lossy"], capture_output=True)
        return dropped
    rules = [
        "add table inet its_lossy",
        "add chain inet its_lossy in { type filter hook input priority 0 ; }",
        "add chain inet its_lossy out { type filter hook output priority 0 ; }",
        *(
            f"add rule inet its_lossy {way} meta l4proto {protocols} numgen random mod 100 "
            f"< {LOSS} counter drop"
            for way in ("in", "out")
        ),
    ]
    for rule in rules:
        subprocess.run([*nft, *rule.split()], check=True, capture_output=True, text=True)
    return 0


def _delivery(path) -> tuple[dict[str, list[int]], np.ndarray, float, float, tuple]:
    """Each experiment's recorded frames; every stepped state's delay from publication to the
    recorder [ms]; the wall time from the first stepped frame's publication (frame 1) to the
    last's [s], and from frame 0's (published at start-up) to frame 1's: the start [s]; the
    first stepped and the last frame's publication times [ns]."""
    frames, delays, published = {}, [], {}
    for record in bag.read_records(path, checked=True):
        if record.topic.startswith("/its/experiments/") and record.topic.endswith("/state"):
            state = record.decode(ExperimentState)
            frames.setdefault(state.experiment, []).append(state.frame)
            if state.frame:  # frame 0 waits for the readers to be found: that is the start
                delays.append((record.log_time - record.publish_time) / 1e9 * 1e3)
            published.setdefault(state.frame, record.publish_time / 1e9)
    last = max(published)
    span = published[last] - published[1]
    ends = (int(published[1] * 1e9), int(published[last] * 1e9))
    return frames, np.asarray(delays), span, published[1] - published[0], ends


@pytest.mark.skipif(shutil.which("nft") is None, reason="no nft (nftables) to drop datagrams")
def test_a_tenth_of_the_datagrams_lost_each_way_loses_no_frame_and_keeps_real_time(
    hosts, scene_file, tmp_path
):
    """A real-time run with the simulation, the analysis node and the recorder on their own
    hosts, LOSS % of the UDP datagrams dropped each way at the recorder's and the analysis
    node's hosts: reliable delivery resends what is lost, so the recording holds every frame,
    the run keeps real time, and the delay is reported. (A second run on the clean network, there
    only to compare the delays with, cost 12 s of the suite.)"""
    hosts.multicast(False)
    env = _environment(hosts, static=True)
    processes = {"analysis": "analysis", "recorder": "recorder", "sim": "sim"}
    published = set(range(round(RUN / STEP) + 1))
    out = tmp_path / "lossy.mcap"
    command = [ITS, "launch", str(scene_file), "--headless", "--record", str(out)]
    for host in ("recorder", "analysis"):
        _lossy(hosts, host, True)
    waits = []  # how long the simulation's process waited for a core, sampled

    def watch(nodes):
        launcher = psutil.Process(nodes["sim"].process.pid)
        sim = until(launcher.children, "the simulation's process", timeout=30)[0]
        waits.append(Sampled(lambda: _waited_for_a_core(sim.pid)))

    try:
        _run_session(hosts, env, tmp_path, [*command, "--duration", str(RUN)], processes, watch)
    finally:
        dropped = sum(_lossy(hosts, host, False) for host in ("recorder", "analysis"))
        for sampled in waits:
            sampled.stop()
    assert dropped > 0  # the fault was there
    frames, delays, span, start, ends = _delivery(out)
    starved = waits[0].between(*ends) / 1e9  # [s] ready to step but without a core
    for name, numbers in frames.items():
        assert set(numbers) == published, f"{name}: {len(published - set(numbers))} lost"
    print(
        f"with {LOSS} % loss: every one of {len(published)} frames recorded; delay median "
        f"{np.median(delays):.1f} ms, 99th percentile {np.percentile(delays, 99):.1f} ms, "
        f"largest {delays.max():.0f} ms; frames 1 to {max(published)} published over "
        f"{span:.2f} s of wall time ({RUN - STEP:g} s simulated; it waited {starved:.2f} s for a "
        f"core); the start took {start:.2f} s; {dropped} datagrams dropped"
    )
    # real time: the simulation published at the pace it simulated, lossy readers or not
    # (reliable delivery resends from the topic's history without holding the writer back),
    # but for the time another test on the machine kept it from a core (that is not the loss)
    late = span - (RUN - STEP)
    assert -0.1 * RUN < late < 0.1 * RUN + starved, (span, starved)


NAMED_WITHIN = 5.0  # [s] a vanished host's node is named by the simulation within this
HELD = 2.0  # [s] simulated, real time, of the run a part and a reader vanish from


def _vanish(hosts: Hosts, host: str) -> float:
    """The host gone at once: its link down (nothing it says leaves), every process in it killed
    (SIGKILL); the monotonic time it went."""
    _ip("link", "set", hosts.veths[hosts.hosts.index(host)], "down")
    gone = time.monotonic()
    kill_all(hosts, host)
    return gone


def kill_all(hosts: Hosts, host: str) -> None:
    """SIGKILL every process in the host's namespace."""
    for pid in _ip("netns", "pids", hosts.names[host]).stdout.split():
        try:
            os.kill(int(pid), signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_a_vanished_part_holds_the_session_until_it_is_started_again(hosts, tmp_path):
    """--sim-nodes 2, each simulation node on its own host, the analysis node and the recorder
    on theirs, a real-time run. sim1's host and the analysis node's vanish: its_sim names both
    within NAMED_WITHIN, the session holds (no experiment steps, `its status` says so), and the
    same command started again on sim1's host is caught up from the last frame; the session
    goes on to its end without the analysis node, which `its status` names.
    The recording holds every frame of every experiment, and re-simulates bit for bit (the
    catch-up restored the whole session to the last frame every experiment published)."""
    from .test_sim_nodes import NAMES

    env, out, command = _four_on_two_nodes(hosts, tmp_path / "held.mcap")
    command += ["--duration", str(HELD)]
    processes = {host: host for host in ("analysis", "recorder", "sim1", "sim")}
    measured = {}

    def vanish_and_return(nodes):
        sim = nodes["sim"]
        until(lambda: "every node is ready; starting" in sim.output(), sim.output, timeout=60)
        # into the run: sim1 has stepped frames (the recorder flushes them within a second)
        until(lambda: _stepped(out, "e1") >= 5, "sim1's frames in the recording", timeout=60)
        gone = {host: _vanish(hosts, host) for host in ("sim1", "analysis")}
        for host, line in (("sim1", "its_sim_1 is gone"), ("analysis", "its_analysis no longer")):
            until(lambda line=line: line in sim.output(), sim.output, timeout=3 * NAMED_WITHIN)
            measured[host] = time.monotonic() - gone[host]
        said = _run_user(hosts, env, "status")
        held = re.search(r"ERROR +its_sim: session: held at frame (\d+): its_sim_1 gone", said)
        assert held, said
        assert re.search(r"e1 +- .* no state: its_sim_1 is gone", said), said
        assert "ERROR    its_sim: part its_sim_1: gone since frame" in said, said
        assert re.search(r"WARNING +its_sim: readers: its_analysis gone since frame \d+", said)
        measured["held at"] = int(held.group(1))
        for host in ("sim1", "analysis"):
            nodes.pop(host).process.wait(timeout=10)
            _ip("link", "set", hosts.veths[HOSTS.index(host)], "up")  # back, empty
        nodes["sim1"] = NodeProcess(
            hosts.command("sim1", [*command, "--only", "sim1"]), tmp_path / "sim1-again.log"
        )
        until(lambda: "its_sim_1 is back" in sim.output(), sim.output, timeout=60)
        measured["held for"] = time.monotonic() - gone["sim1"]

    _run_session(hosts, env, tmp_path, command, processes, vanish_and_return)
    print(
        f"sim1's and the analysis node's hosts gone: named after {measured['sim1']:.2f} and "
        f"{measured['analysis']:.2f} s; the session held at frame {measured['held at']} for "
        f"{measured['held for']:.1f} s until sim1, started again, was caught up, then went on"
    )
    assert measured["sim1"] <= NAMED_WITHIN and measured["analysis"] <= NAMED_WITHIN
    frames: dict[str, dict[int, int]] = {name: {} for name in NAMES}  # frame -> publish time
    for record in bag.read_records(out, checked=True):
        if topics.is_state(record.topic):
            message = record.decode(ExperimentState)
            frames[message.experiment].setdefault(message.frame, record.publish_time)
    last = round(HELD / STEP)
    for name in NAMES:
        assert sorted(frames[name]) == list(range(last + 1)), f"{name}: a frame is missing"
    # held: part 0's experiments stepped no frame while sim1 was away
    at = measured["held at"]
    pause = (frames["e0"][at + 1] - frames["e0"][at]) / 1e9
    assert pause > measured["held for"] - 1.0, (pause, measured)
    # the catch-up is a restore of the whole session, recorded: it re-simulates bit for bit
    report = resim(out)
    assert report.skipped == "" and report.deviation == 0.0


CUT_OFF = 6.0  # [s] the page's host is cut off (more than the page's STALL_MS, 4 s)
ROUND_TRIPS = 30  # service calls timed from the page, each way of the network
ROUND_TRIP = """async () => {
    const start = performance.now();
    const reply = await its.call("/its/ui/scenes", {});
    return reply.failure ? -1 : performance.now() - start;
}"""


def _page_figures(page, seconds: float = 2.0) -> tuple[np.ndarray, float]:
    """ROUND_TRIPS round trips of a service call the bridge answers itself [ms] (-1: failed),
    and the frames the page received per second over `seconds` (it pulls the newest: fewer
    than the simulation's 100 when a round trip is longer than a frame)."""
    trips = np.array([page.evaluate(ROUND_TRIP) for _ in range(ROUND_TRIPS)])
    before = page.evaluate("its.received")
    quiet_for(seconds, lambda: False, "")
    views = page.evaluate("its.received") - before  # one per experiment and frame
    return trips, views / page.evaluate("its.experiments().length") / seconds


@pytest.mark.skipif(shutil.which("nft") is None, reason="no nft (nftables) to drop packets")
def test_the_page_on_its_own_host_works_under_loss_and_reconnects_after_a_cut(
    hosts, scene_file, tmp_path
):
    """The interaction page in a browser on the user's host, the simulation, the analysis node
    and the bridge on theirs, a real-time run: with LOSS % of the user host's packets dropped
    each way (the page's WebSocket is TCP), every call from the page is answered and the frames
    keep coming, and the round trip is reported; with the host cut off for CUT_OFF seconds the
    page gives its silent connection up and connects again by itself once the link is back."""
    from playwright.sync_api import sync_playwright

    from its_analysis_node.ui.options import CHROMIUM, HEADLESS_CHROMIUM_ARGS

    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} is missing: `make test` installs Debian's chromium package")
    hosts.multicast(False)
    env = _environment(hosts, static=True)
    os.environ.update(env)
    address = hosts.addresses["sim"]
    command = [ITS, "launch", str(scene_file), "--headless", "--ui", "--ui-host", address]
    command += ["--ui-port", "0", "--ui-ws-port", "0", "--only", "sim", "analysis", "ui"]
    system = NodeProcess(hosts.command("sim", command), tmp_path / "system.log")
    browser_in_host = tmp_path / "chromium"  # the browser as the user's host runs it
    browser_in_host.write_text(
        f'#!/bin/sh\nexec {shlex.join(hosts.command("user", [CHROMIUM]))} "$@"\n'
    )
    browser_in_host.chmod(0o755)
    veth = hosts.veths[HOSTS.index("user")]
    figures = {}
    try:
        url = until(
            lambda: re.search(r"its ui: open (\S+)", system.output()),
            lambda: f"the page's address:\n{system.output()}",
            timeout=60,
        ).group(1)
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=str(browser_in_host), args=list(HEADLESS_CHROMIUM_ARGS)
            )
            page = browser.new_page(viewport={"width": 800, "height": 500})
            page.goto(url)
            page.wait_for_function("window.its && window.its.ready", timeout=60_000)
            figures["clean"] = _page_figures(page, seconds=1.0)  # the baseline, printed
            _lossy(hosts, "user", True, "{ tcp, udp }")
            try:
                figures["lossy"] = _page_figures(page)
            finally:
                dropped = _lossy(hosts, "user", False)
            _ip("link", "set", veth, "down")
            try:
                until(
                    lambda: page.evaluate("its.disconnects") > 0, "the page to give up", timeout=15
                )
                quiet_for(CUT_OFF - 4.0, lambda: False, "")  # the rest of the cut
            finally:
                _ip("link", "set", veth, "up")
            back = time.monotonic()
            seen = page.evaluate("its.received")
            until(
                lambda: (
                    page.evaluate("its.connections()") > 1 and page.evaluate("its.received") > seen
                ),
                lambda: f"the page to connect again: {page.evaluate('its.message()')}",
                timeout=20,
            )
            figures["back after"] = time.monotonic() - back
            browser.close()
    finally:
        for key in env:
            os.environ.pop(key, None)
        code = system.stop(timeout=20)
    assert code == 0, system.output()[-3000:]
    assert dropped > 0
    for way in ("clean", "lossy"):
        trips, rate = figures[way]
        assert (trips > 0).all(), f"{way}: a call failed: {trips}"
        print(
            f"the page, {way}: round trip median {np.median(trips):.1f} ms, 90th percentile "
            f"{np.percentile(trips, 90):.1f} ms, largest {trips.max():.0f} ms; {rate:.0f} frames/s"
        )
    # TCP resends a lost packet after its retransmission timeout (200 ms at least, Linux): a
    # pull that loses one waits that long, so the page shows fewer frames, but it goes on
    assert figures["lossy"][1] >= 3.0, figures
    print(f"{dropped} packets dropped at the page's host")
    print(f"cut off for {CUT_OFF:g} s: frames again {figures['back after']:.2f} s after the link")
    assert figures["back after"] < 10.0

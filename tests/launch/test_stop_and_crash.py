"""Stopping a recorded session loses no frame; killing the recorder loses at most one flush
interval of what it had received, whenever it happens."""

import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy

from its_msgs.msg import ExperimentState
from its_sim_node.recording import bag
from its_sim_node.ros import topics
from waiting import SYSTEM_DEADLINE, Sampled
from its_sim_node.ros.client import Client

ITS = os.path.join(os.path.dirname(sys.executable), "its")
EXPERIMENTS = ["springs", "shells"]
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
pytestmark = pytest.mark.usefixtures("stop_leftovers")


def _watch(client, arrivals: dict | None = None) -> dict[str, list[int]]:
    """The frames of each experiment as this client receives them; with arrivals, also when
    (time.time_ns(), one per frame, in arrivals[experiment])."""
    frames = {e: [] for e in EXPERIMENTS}

    def keep(message, e):
        frames[e].append(message.frame)
        if arrivals is not None:
            arrivals.setdefault(e, []).append(time.time_ns())

    for e in EXPERIMENTS:
        client.node.create_subscription(
            ExperimentState, topics.state(e), lambda m, e=e: keep(m, e), RELIABLE
        )
    return frames


def _line_event(process, text: str, lines: list[str]) -> threading.Event:
    """An event set once the process prints a line containing `text`; every line it prints
    is kept in `lines`."""
    event = threading.Event()

    def read():
        for line in process.stdout:
            lines.append(line)
            if text in line:
                event.set()

    threading.Thread(target=read, daemon=True).start()
    return event


def _recorded(path) -> dict[str, list[int]]:
    frames = {e: [] for e in EXPERIMENTS}
    for record in bag.read_records(path, truncated_ok=True):
        if topics.is_state(record.topic):
            frames[topics.experiment_of(record.topic)].append(record.decode(ExperimentState).frame)
    return frames


# Stopped early in a real-time run (the recorder just started, every reader finding the others)
# and late in a fast one (the recorder with the longest backlog); the other two of the four
# combinations cost 16 s of the suite and met nothing these two do not.
@pytest.mark.parametrize(("speed", "frames_before_stop"), [("real time", 20), ("fast", 300)])
def test_ctrl_c_keeps_every_frame_the_simulation_published(
    scene_file, tmp_path, frames_before_stop, speed
):
    out = tmp_path / "stopped.mcap"
    launcher = subprocess.Popen(
        [ITS, "launch", str(scene_file), "--headless", "--record", str(out)]
        + (["--fast"] if speed == "fast" else []),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    with Client("its_test_stop", timeout=SYSTEM_DEADLINE) as client:
        seen = _watch(client)
        assert client.spin_until(
            lambda: len(seen["springs"]) >= frames_before_stop or launcher.poll() is not None,
            timeout=60,
        ), "no frames"
        launcher.send_signal(signal.SIGINT)  # Ctrl-C
        # keep receiving until the simulation is gone: the probe then holds all it published
        client.spin_until(lambda: launcher.poll() is not None, timeout=30)
    output, _ = launcher.communicate(timeout=30)
    assert launcher.returncode == 0, output
    bag.check(out)  # whole, every CRC right
    recorded = _recorded(out)
    for e in EXPERIMENTS:
        got = sorted(recorded[e])
        assert got == list(range(got[0], got[-1] + 1)), f"{e}: frames missing inside"
        missing = set(seen[e]) - set(got)
        assert not missing, f"{e}: {len(missing)} published frames not recorded: {output}"


def test_a_recorder_killed_at_any_moment_loses_at_most_one_flush_interval(scene_file, tmp_path):
    interval = 0.5  # [s] the recorder's flush interval; the scene runs 100 frames/s
    sim = subprocess.Popen(
        [ITS, "sim", str(scene_file)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        env=_udp_only(),
    )
    moments = MOMENTS
    try:
        with Client("its_test_kill", timeout=SYSTEM_DEADLINE) as client:
            arrivals = {}
            seen = _watch(client, arrivals)
            assert client.spin_until(lambda: seen["springs"], timeout=30)
            for first in range(0, len(moments), GROUP):
                group = list(enumerate(moments))[first : first + GROUP]
                _kill_while_recording(client, seen, arrivals, tmp_path, group, interval)
                # Fast DDS 2.14 often serves no new participant that takes the ports of a
                # killed one the simulation still counts (until its lease runs out, 4 s: 8 of 16
                # recorders started so got nothing here, none started after it); a recorder
                # says so and joins again, but this test measures the flush, not the join
                client.spin_until(
                    lambda: "its_recorder" not in client.node.get_node_names(), timeout=30
                )
    finally:
        os.killpg(sim.pid, signal.SIGINT)
        sim.communicate(timeout=30)
    assert sim.returncode == 0


GROUP = 2  # five at a time lost 1.2 s once on a loaded machine: starved, not the flush
# The simulation and the recorders talk over UDP only. Over Fast DDS's shared memory (its
# default between processes of one machine) a reader killed with SIGKILL can stall the
# writer's delivery to its other readers (eProsima/Fast-DDS#5469, Fast DDS 2.14), and this
# check saw that: a live recorder got nothing for 2.2 s after another's kill (1 loaded run in
# 10), a new one nothing for 30 s (a fresh clone's make test). A killed recorder must not stall
# the other readers: that is the product's to mend; this test measures the recorder's flush.


def _recovered_by_the_command_line(killed, recovered) -> None:
    """What a user sees of a killed recorder's file: `its info` refuses it as truncated and
    names `its recover`, which writes what bag.recover wrote, the topology once."""
    check = subprocess.run([ITS, "info", str(killed)], capture_output=True, text=True)
    assert check.returncode == 2, check.stdout + check.stderr
    assert "truncated" in check.stderr and "its recover" in check.stderr, check.stderr
    fixed = recovered.with_name("recovered-by-its.mcap")
    done = subprocess.run([ITS, "recover", str(killed), str(fixed)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert _recorded(fixed) == _recorded(recovered)
    assert bag.summarize(fixed)["topics"]["/its/topology"]["count"] == 1


def _waited_for_a_core(pid: int) -> int | None:
    """How long [ns] the process's main thread (where its callbacks run) has been ready to run
    but waiting for a core, by the kernel's count (/proc/PID/schedstat); None once it is gone."""
    try:
        with open(f"/proc/{pid}/schedstat") as counts:
            return int(counts.read().split()[1])
    except (OSError, IndexError, ValueError):
        return None


def _udp_only() -> dict[str, str]:
    return {**os.environ, "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}  # this module's domain too


# [s] after a frame sent live is on disk, GROUP recorders at a time side by side: places of a
# 0.2 s grid in the 0.5 s flush interval (0.1, 0.2, 0.0 past a flush) and one after several
# flushes (0.3 past the fifth). The ten moments of 0.2-3.0 s this took first repeated these
# places, for 15 s more; six (0.4 and 0.3 past a first flush too) cost 8 s more than these four.
MOMENTS = [0.6, 0.2, 2.8, 1.0]


def _kill_while_recording(client, seen, arrivals, tmp_path, group, interval):
    """Start a recorder for each (k, moment) of the group, and once each holds a frame sent
    live on disk, kill each SIGKILL at its moment after that; check what each kept."""
    recorders, said, ready, waited = {}, {}, {}, {}
    for k, _ in group:
        recorders[k] = subprocess.Popen(
            [ITS, "record", str(tmp_path / f"killed{k}.mcap"), "--flush-interval", str(interval)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
            env=_udp_only(),
        )
        said[k] = []
        ready[k] = _line_event(recorders[k], "ready: ", said[k])  # its subscriptions matched
        waited[k] = Sampled(lambda pid=recorders[k].pid: _waited_for_a_core(pid))
    for k, _ in group:
        out = tmp_path / f"killed{k}.mcap"
        assert client.spin_until(ready[k].is_set, timeout=30), f"recorder {k}: {said[k]}"
        # and the frames reach it: one is on disk (the simulation's side of the subscription
        # can be discovered a moment later than the recorder's)
        published = len(seen["springs"])
        assert client.spin_until(lambda out=out: _recorded(out)["springs"], timeout=30), (
            f"recorder {k}: no frame on disk in 30 s while the simulation published "
            f"{len(seen['springs']) - published}; it said: {''.join(said[k])}"
        )
        # the first frames it gets are the latched backlog, all at once: wait until a flush
        # after them holds a frame sent live, then the flush interval is wall time
        live = seen["springs"][-1]
        assert client.spin_until(
            lambda out=out, live=live: max(_recorded(out)["springs"]) >= live, timeout=30
        )
    start = time.monotonic()
    killed_at = {}
    for k, moment in sorted(group, key=lambda g: g[1]):
        client.spin_until(lambda: False, timeout=start + moment - time.monotonic())  # measured
        killed_at[k] = time.time_ns()  # the recorder's log times are this clock's
        recorders[k].send_signal(signal.SIGKILL)
    for k, moment in group:
        recorders[k].wait(timeout=10)
        waited[k].stop()
        killed, recovered = tmp_path / f"killed{k}.mcap", tmp_path / f"recovered{k}.mcap"
        kept = bag.recover(killed, recovered)
        if k == 0:
            _recovered_by_the_command_line(killed, recovered)
        frames = sorted(_recorded(recovered)["springs"])
        # no gap in what it kept: every frame published in its span is there (the simulation
        # publishes only to subscribers, so before this probe was there only the latched frame 0
        # went out, which a late recorder receives with the others the topic keeps)
        inside = [f for f in seen["springs"] if frames[0] <= f <= frames[-1]]
        assert not set(inside) - set(frames), f"recorder {k}: a gap"
        # what it had received up to one flush interval before the kill is on disk: every
        # frame this probe received by then (the recorder, on the same machine, received it
        # too), with a tenth of a second for the scheduler and the flush itself; on a loaded
        # machine also the time the recorder spent ready to run but waiting for a core since
        # its last kept message (it cannot flush while it does not run), as its kernel
        # counted it. (Measured from its last kept message instead, the check also charged
        # the recorder with the gap before that message, when the simulation itself waited
        # for a core and sent nothing: 0.615 s against 0.608 s allowed, once in 10 loaded.)
        starved = waited[k].between(kept["last"], killed_at[k]) / 1e9  # [s]
        due = killed_at[k] - int((interval + 0.1 + starved) * 1e9)
        owed = {
            f for f, t in zip(seen["springs"], arrivals["springs"]) if f >= frames[0] and t <= due
        }
        lost = (killed_at[k] - kept["last"]) / 1e9  # [s] since its last kept message
        assert not owed - set(frames), (k, moment, sorted(owed - set(frames)), lost, starved)

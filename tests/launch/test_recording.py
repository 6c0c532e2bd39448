"""Recording a live session, re-simulating it exactly, replaying (a recorder killed:
test_stop_and_crash.py)."""

import os
import signal
import statistics
import subprocess
import sys

import numpy as np
import pytest
from geometry_msgs.msg import Point, PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_srvs.srv import Trigger

import its_msgs.msg
from its_analysis_node import Recording
from its_msgs.srv import Drag, PinVertex, RestoreFrame
from its_sim_node.recording import bag
from its_sim_node.recording.resim import resim
from its_sim_node.ros import topics
from its_sim_node.ros.client import Client
from waiting import SYSTEM_DEADLINE, until

ITS = os.path.join(os.path.dirname(sys.executable), "its")
pytestmark = pytest.mark.usefixtures("stop_leftovers")


def _launch_recorded(scene_file, out, *extra):
    return subprocess.Popen(
        [ITS, "launch", str(scene_file), "--headless", "--record", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _wait_recording(client, launcher, recorders: int = 1):
    """Until the recorder (`recorders` of them) subscribes to the states and the interactions
    (both latched deep enough that a recorder a moment late still gets all: ros/qos.py)."""
    client.topology()

    def subscribed():
        assert launcher.poll() is None, launcher.communicate()[0]
        return all(
            sum(
                i.node_name == "its_recorder"
                for i in client.node.get_subscriptions_info_by_topic(t)
            )
            >= recorders
            for t in (topics.INTERACTIONS, topics.state("springs"), topics.state("shells"))
        )

    until(subscribed, "the recorder's subscriptions", client=client)


def _run_frames(client, count: int):
    """Until the simulation has stepped `count` more frames (it runs)."""
    frame = client.latest_states(["springs"])["springs"].frame
    client.latest_states(["springs"], after_frame=frame + count - 1)


def test_recorded_session_resimulates_bit_for_bit(scene_file, tmp_path):
    """resim's copy of the recording holds every recorded force, bit for bit; a second
    recorder keeps the session packed (test_stores.py has the packing's bounds)."""
    out = tmp_path / "session.mcap"
    packed_out = tmp_path / "packed.mcap"
    packer = subprocess.Popen(
        [ITS, "record", str(packed_out), "--store", "packed"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    launcher = _launch_recorded(scene_file, out)
    with Client("its_test_recording", timeout=SYSTEM_DEADLINE) as c:
        _wait_recording(c, launcher, recorders=2)
        c.call(PinVertex, "/its/pin", PinVertex.Request(vertex=0, dof_mask=7, pin=True))
        c.call(PinVertex, "/its/pin", PinVertex.Request(vertex=5, dof_mask=4, pin=True))
        c.call(
            Drag,
            "/its/drag",
            Drag.Request(
                grab=True,
                vertex=30,
                experiment="shells",
                target=Point(x=0.0, y=1.0, z=1.5),
                stiffness=80.0,
            ),
        )
        pub = c.node.create_publisher(PointStamped, "/its/drag_target", 10)
        assert c.spin_until(lambda: pub.get_subscription_count() > 0)
        pub.publish(PointStamped(point=Point(x=0.2, y=1.0, z=1.8)))
        c.set_parameter("experiments.springs.membrane_stiffness", "3500")
        c.set_parameter("gravity", "[0.5, 0, -9.81]")
        _run_frames(c, 20)
        c.call(Trigger, "/its/pause")
        for _ in range(3):
            c.call(Trigger, "/its/step")
        c.call(Drag, "/its/drag", Drag.Request(grab=False))
        c.call(PinVertex, "/its/pin", PinVertex.Request(vertex=5, pin=False))
        frame = c.latest_states(["springs"])["springs"].frame
        back = max(frame - 10, 1)  # a slow start may have run fewer than ten frames
        c.call(RestoreFrame, "/its/restore_frame", RestoreFrame.Request(frame=back))
        c.call(Trigger, "/its/play")
        _run_frames(c, 20)
        c.call(Trigger, "/its/reset")
        c.set_parameter("experiments.shells.bending_model", "spring")
        _run_frames(c, 20)
    launcher.send_signal(signal.SIGINT)
    output, _ = launcher.communicate(timeout=20)
    assert launcher.returncode == 0, output
    again = tmp_path / "again.mcap"  # written with the re-simulation's forces
    report = resim(out, to=again)
    assert report.skipped == "" and report.frames > 100
    assert report.deviation == 0.0
    info = subprocess.run([ITS, "info", str(out)], capture_output=True, text=True, check=True)
    assert "experiments.springs.membrane_stiffness = 3500" in info.stdout
    assert "restore" in info.stdout and "reset" in info.stdout
    packer.send_signal(signal.SIGINT)
    output, _ = packer.communicate(timeout=20)
    assert packer.returncode == 0, output
    full, restored, packed = Recording(out), Recording(again), Recording(packed_out)
    assert packed.store == "packed"
    for experiment in ("springs", "shells"):
        frames, x = full.positions(experiment)
        _, x_packed = packed.positions(experiment, frames=frames)
        assert np.abs(x_packed - x).max() < 2e-5  # 1/131070 of a box under 2 m
        for kind in ("membrane", "bending", "total"):
            frames, recorded = full.forces(experiment, kind)
            published = ~np.isnan(recorded).any(axis=(1, 2))  # once a reader asked for them
            frames_again, recomputed = restored.forces(experiment, kind, frames=frames)
            # at least the frame numbers driven above (20 and 3 steps, 10 beyond them after the
            # restore; the reset's repeat the first), the analysis node reading from frame 0
            assert published.sum() >= 33 and list(frames_again) == list(frames)
            assert np.array_equal(recomputed[published], recorded[published]), (experiment, kind)


def deserialize_frame(record):
    from rclpy.serialization import deserialize_message

    return deserialize_message(record.data, its_msgs.msg.ExperimentState).frame


def test_replay_keeps_the_recorded_timing(tmp_path):
    path = tmp_path / "timed.mcap"
    period_ns = 20_000_000
    with bag.BagWriter(path) as writer:
        topology = writer.channel(
            "/its/topology",
            "its_msgs/msg/MeshTopology",
            [bag.qos_dict(durability="transient_local")],
        )
        writer.write(
            topology,
            serialize_message(its_msgs.msg.MeshTopology(scene="timed")),
            log_time=10**18,
            publish_time=10**18,
        )
        channel = writer.channel(
            "/its/experiments/a/state", "its_msgs/msg/ExperimentState", [bag.qos_dict()]
        )
        for i in range(150):  # 3 s at 50 Hz
            message = its_msgs.msg.ExperimentState(experiment="a", frame=i)
            writer.write(
                channel,
                serialize_message(message),
                log_time=10**18 + (i + 1) * period_ns,
                publish_time=10**18,
            )
    with Client("its_test_replay", timeout=SYSTEM_DEADLINE) as c:
        sent = []
        c.node.create_subscription(
            its_msgs.msg.ExperimentState,
            "/its/experiments/a/state",
            # when the replay published it (the middleware's source timestamp): the replay's
            # timing, without the moments this process waits for the machine
            lambda m, info: sent.append((m.frame, info["source_timestamp"] / 1e9)),
            QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE),
        )
        replay = subprocess.Popen(
            [ITS, "replay", str(path), "--delay", "30", "--wait-for-subscribers"],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        assert c.spin_until(lambda: sent or replay.poll() is not None, timeout=20)
        assert c.topology().scene == "timed"  # latched: a late subscriber gets it too
        assert c.spin_until(lambda: len(sent) >= 150 or replay.poll() is not None, timeout=20)
        c.spin_until(lambda: len(sent) >= 150, timeout=2)
        output, _ = replay.communicate(timeout=10)
    assert replay.returncode == 0, output
    assert [f for f, _ in sent] == list(range(150))
    # each publication against the recorded schedule, placed where it fits them best (not at
    # the first, which may be the late one): a drift grows the errors at both ends
    start = statistics.median(t - f * period_ns / 1e9 for f, t in sent)
    errors = [abs(t - start - f * period_ns / 1e9) for f, t in sent]
    assert statistics.median(errors) < 0.003 and max(errors) < 0.02, (
        statistics.median(errors),
        max(errors),
    )
    assert "replay:" in output  # progress


def test_replay_and_info_refuse_bad_files(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_text("hello")
    for command in (["replay", str(bad)], ["info", str(bad)], ["resim", str(bad)]):
        result = subprocess.run([ITS, *command], capture_output=True, text=True)
        assert result.returncode == 2 and "is not an MCAP file" in result.stderr, result.stderr


def _synthetic_recording(path, *, frames: int, experiments=("a", "b"), period_ns=10_000_000):
    """A recording of a 4-vertex mesh: topology, then `frames` states of each experiment with
    forces whose magnitude is frame + 1 N at every vertex."""
    import array

    topology = its_msgs.msg.MeshTopology(
        scene="synthetic", vertex_count=4, experiments=list(experiments)
    )
    topology.triangles = array.array("I", [0, 1, 2, 0, 2, 3])
    topology.rest_positions = array.array("f", [0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0])
    topology.vertex_masses = array.array("f", [0.25] * 4)
    with bag.BagWriter(path) as writer:
        t = writer.channel(
            "/its/topology",
            "its_msgs/msg/MeshTopology",
            [bag.qos_dict(durability="transient_local")],
        )
        writer.write(t, serialize_message(topology), log_time=10**18, publish_time=10**18)
        channels = {
            e: writer.channel(
                f"/its/experiments/{e}/state", "its_msgs/msg/ExperimentState", [bag.qos_dict()]
            )
            for e in experiments
        }
        for f in range(frames):
            for e in experiments:
                s = its_msgs.msg.ExperimentState(
                    experiment=e,
                    frame=f,
                    sim_time=f * 0.01,
                    time_step=0.01,
                    requested_time_step=0.01,
                )
                s.positions = array.array("f", topology.rest_positions)
                s.velocities = array.array("f", [0.0] * 12)
                s.membrane_force = array.array("f", [f + 1.0, 0, 0] * 4)
                s.bending_force = array.array("f", [0.0] * 12)
                s.total_force = array.array("f", [f + 1.0, 0, -2.4525] * 4)
                s.parameters.total_mass, s.parameters.gravity = 1.0, [0.0, 0.0, -9.81]
                writer.write(
                    channels[e],
                    serialize_message(s),
                    log_time=10**18 + (f + 1) * period_ns,
                    publish_time=10**18,
                )


def test_analysis_from_a_recording_covers_more_than_the_ring(tmp_path):
    from its_msgs.msg import ForceHistogram
    from its_msgs.srv import NavigateCache, SetHistogram

    path = tmp_path / "long.mcap"
    _synthetic_recording(path, frames=30)
    node = subprocess.Popen(
        [ITS, "analysis", "--from", str(path), "--cache-frames", "10"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        with Client("its_test_from", timeout=SYSTEM_DEADLINE) as c:
            first = c.call(
                NavigateCache,
                "/its/cache/navigate",
                NavigateCache.Request(command=NavigateCache.Request.FIRST),
            )
            assert (first.frame, first.frame_count) == (20, 10)  # the newest ten stay
            got = []
            histograms = c.node.create_subscription(
                ForceHistogram, "/its/experiments/a/histogram", got.append, QoSProfile(depth=10)
            )
            assert c.spin_until(lambda: histograms.get_publisher_count() > 0)
            c.call(
                SetHistogram,
                "/its/histogram/set",
                SetHistogram.Request(
                    force=ForceHistogram.FORCE_MEMBRANE,
                    mode=ForceHistogram.MODE_FIXED,
                    scope=ForceHistogram.SCOPE_CACHE,
                    segment_count=30,
                    reset_range=True,
                ),
            )
            assert c.spin_until(lambda: got)
            h = got[-1]
            assert sum(h.counts) == 30 * 4  # every recorded frame, not only the ring's ten
            assert h.minimum == 1.0 and h.maximum == 30.0
    finally:
        node.send_signal(signal.SIGINT)
        output, _ = node.communicate(timeout=10)
    assert node.returncode == 0, output
    assert "filled the cache from" in output


def test_replay_pauses_and_seeks(tmp_path):
    from its_msgs.srv import Seek

    path = tmp_path / "seek.mcap"
    _synthetic_recording(path, frames=1000, experiments=("a",))  # 10 s: time to pause it
    replay = subprocess.Popen(
        [ITS, "replay", str(path), "--delay", "0.5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        with Client("its_test_seek", timeout=SYSTEM_DEADLINE) as c:
            frames = []
            c.node.create_subscription(
                its_msgs.msg.ExperimentState,
                "/its/experiments/a/state",
                lambda m: frames.append(m.frame),
                QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE),
            )
            assert c.spin_until(lambda: len(frames) > 5)
            c.call(Trigger, "/its/replay/pause")
            c.spin_until(lambda: False, timeout=0.2)
            held = len(frames)
            c.spin_until(lambda: False, timeout=0.4)
            assert len(frames) == held  # paused: nothing more
            reply = c.call(Seek, "/its/replay/seek", Seek.Request(time=2.0))
            assert reply.success
            c.call(Trigger, "/its/replay/play")
            assert c.spin_until(lambda: len(frames) > held)
            assert 195 <= frames[held] <= 205  # 2 s in, at 10 ms per frame
            bad = c.call(Seek, "/its/replay/seek", Seek.Request(time=99.0), check=False)
            assert not bad.success and "outside the recording" in bad.message
    finally:
        replay.send_signal(signal.SIGINT)
        replay.communicate(timeout=10)


def _fast_run(tmp_path, columns: int, time_step: float, duration: float) -> tuple[list, str]:
    """`its launch --fast --record` of a columns x columns sheet pinned at two corners: the
    frame numbers recorded, the launcher's output."""
    scene = tmp_path / "sheet.yaml"
    scene.write_text(
        f"""name: fast_sheet
mesh: {{generator: sheet, width: 1.0, height: 1.0, columns: {columns}}}
globals: {{time_step: {time_step}, adaptive: false}}
experiments:
  - {{name: sheet, membrane_stiffness: 6700.0, bending_stiffness: 1.4e-4}}
pins:
  - {{vertex: 0}}
  - {{vertex: {columns - 1}}}
"""
    )
    out = tmp_path / "fast.mcap"
    launcher = _launch_recorded(scene, out, "--fast", "--duration", str(duration))
    output, _ = launcher.communicate(timeout=120)
    assert launcher.returncode == 0, output
    frames = [
        deserialize_frame(r)
        for r in bag.read_records(out)
        if r.topic == "/its/experiments/sheet/state"
    ]
    return frames, output


def test_a_run_faster_than_its_recorder_still_records_every_frame(tmp_path):
    """--fast steps this sheet (the benchmark's, 41 x 41) at about 300 frames/s, faster than a
    recorder sharing two cores with it can always take its 94 kB frames: the simulation waits
    for the readers' acknowledgements instead of overwriting frames they have not got, and for
    the last frame before it exits. 600 frames: 24 waits for acknowledgements (one every
    ACKNOWLEDGE_EVERY = 25 frames), 12 times the publisher's history of 50."""
    frames, output = _fast_run(tmp_path, 41, 0.001, 0.6)
    missing = sorted(set(range(601)) - set(frames))
    assert not missing and len(frames) == 601, f"missing frames {missing[:20]}...\n{output}"


def test_a_fast_run_of_small_frames_is_acknowledged_without_waiting_for_the_timeout(tmp_path):
    """A 5 x 5 sheet's frames are 1.5 kB. Fast DDS asks for acknowledgements in a heartbeat,
    by default every 3 s or after about 200 kB sent: the simulation's first wait for them, at
    frame 25, ran into its 2 s timeout and warned (every run of this test without ITS's
    profile). The profile (ros/middleware.py) makes the heartbeat 10 ms; the run takes its 181
    frames without a warning, and records every one."""
    frames, output = _fast_run(tmp_path, 5, 0.0166667, 3.0)
    assert "has not acknowledged" not in output, output
    assert sorted(frames) == list(range(181)), output

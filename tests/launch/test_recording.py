"""Recording a live session, re-simulating it exactly, crashing the recorder, replaying."""

import os
import signal
import statistics
import subprocess
import sys
import time

import psutil
from geometry_msgs.msg import Point, PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_srvs.srv import Trigger

import its_msgs.msg
from its_msgs.srv import Drag, PinVertex, RestoreFrame
from its_sim_node import bag
from its_sim_node.client import Client
from its_sim_node.playback import resim

ITS = os.path.join(os.path.dirname(sys.executable), "its")


def _launch_recorded(scene_file, out, *extra):
    return subprocess.Popen(
        [ITS, "launch", str(scene_file), "--headless", "--record", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _wait_recording(client, launcher):
    client.topology()
    deadline = time.monotonic() + 15
    while not any("its_recorder" in n for n in client.node.get_node_names()):
        assert time.monotonic() < deadline and launcher.poll() is None
        time.sleep(0.05)


def test_recorded_session_resimulates_bit_for_bit(scene_file, tmp_path):
    out = tmp_path / "session.mcap"
    launcher = _launch_recorded(scene_file, out)
    with Client("its_test_recording", timeout=15.0) as c:
        _wait_recording(c, launcher)
        time.sleep(0.3)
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
        time.sleep(0.2)
        pub.publish(PointStamped(point=Point(x=0.2, y=1.0, z=1.8)))
        c.set_parameter("experiments.springs.membrane_stiffness", "3500")
        c.set_parameter("gravity", "[0.5, 0, -9.81]")
        time.sleep(0.3)
        c.call(Trigger, "/its/pause")
        for _ in range(3):
            c.call(Trigger, "/its/step")
        c.call(Drag, "/its/drag", Drag.Request(grab=False))
        c.call(PinVertex, "/its/pin", PinVertex.Request(vertex=5, pin=False))
        frame = c.latest_states(["springs"])["springs"].frame
        c.call(RestoreFrame, "/its/restore_frame", RestoreFrame.Request(frame=frame - 10))
        c.call(Trigger, "/its/play")
        time.sleep(0.3)
        c.call(Trigger, "/its/reset")
        c.set_parameter("experiments.shells.bending_model", "spring")
        time.sleep(0.3)
    launcher.send_signal(signal.SIGINT)
    output, _ = launcher.communicate(timeout=20)
    assert launcher.returncode == 0, output
    report = resim(out)
    assert report.skipped == "" and report.frames > 100
    assert report.deviation == 0.0
    info = subprocess.run([ITS, "info", str(out)], capture_output=True, text=True, check=True)
    assert "experiments.springs.membrane_stiffness = 3500" in info.stdout
    assert "restore" in info.stdout and "reset" in info.stdout


def test_recorder_killed_hard_loses_at_most_a_second(scene_file, tmp_path):
    out = tmp_path / "crash.mcap"
    launcher = _launch_recorded(scene_file, out)
    with Client("its_test_crash", timeout=15.0) as c:
        _wait_recording(c, launcher)
        time.sleep(2.5)
        recorder = next(
            p for p in psutil.Process(launcher.pid).children() if "record" in " ".join(p.cmdline())
        )
        frame_at_kill = c.latest_states(["springs"])["springs"].frame
        recorder.send_signal(signal.SIGKILL)
    output, _ = launcher.communicate(timeout=20)
    assert launcher.returncode == 1 and "recorder died (signal 9)" in output
    check = subprocess.run([ITS, "info", str(out)], capture_output=True, text=True)
    assert check.returncode == 2 and "truncated" in check.stderr and "its recover" in check.stderr
    fixed = tmp_path / "fixed.mcap"
    done = subprocess.run([ITS, "recover", str(out), str(fixed)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    frames = [
        deserialize_frame(r)
        for r in bag.read_records(fixed)
        if r.topic == "/its/experiments/springs/state"
    ]
    assert max(frames) >= frame_at_kill - 100 - 5  # 0.01 s frames: at most ~1 s lost
    assert bag.summarize(fixed)["topics"]["/its/topology"]["count"] == 1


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
    with Client("its_test_replay", timeout=15.0) as c:
        arrivals = []
        c.node.create_subscription(
            its_msgs.msg.ExperimentState,
            "/its/experiments/a/state",
            lambda m: arrivals.append((m.frame, time.monotonic())),
            QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE),
        )
        replay = subprocess.Popen(
            [ITS, "replay", str(path)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        assert c.spin_until(lambda: arrivals or replay.poll() is not None, timeout=20)
        assert c.topology().scene == "timed"  # latched: a late subscriber gets it too
        assert c.spin_until(lambda: len(arrivals) >= 150 or replay.poll() is not None, timeout=20)
        c.spin_until(lambda: len(arrivals) >= 150, timeout=2)
        output, _ = replay.communicate(timeout=10)
    assert replay.returncode == 0, output
    assert [f for f, _ in arrivals] == list(range(150))
    t0 = arrivals[0][1]
    errors = [abs((t - t0) - f * period_ns / 1e9) for f, t in arrivals]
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

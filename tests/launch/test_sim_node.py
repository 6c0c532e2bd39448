"""The simulation node as a process, driven over ROS topics, services and parameters."""

import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from geometry_msgs.msg import Point
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from its_msgs.msg import ExperimentState
from its_msgs.srv import Drag, LoadScene, PinVertex, RestoreFrame
from its_sim_node.ros.client import ClientError
from its_sim_node.ros.messages import vertices
from waiting import quiet_for, until

EXPERIMENTS = ["springs", "shells"]
NEW_FRAMES = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def collect(client, *, frames: int, timeout: float = 15.0) -> dict[str, list]:
    """The next `frames` states of every experiment (new ones only)."""
    got = {e: [] for e in EXPERIMENTS}
    subs = [
        client.node.create_subscription(
            ExperimentState, f"/its/experiments/{e}/state", got[e].append, NEW_FRAMES
        )
        for e in EXPERIMENTS
    ]
    try:
        assert client.spin_until(lambda: all(len(v) >= frames for v in got.values()), timeout), (
            f"fewer than {frames} frames: { {e: len(v) for e, v in got.items()} }"
        )
    finally:
        for sub in subs:
            client.node.destroy_subscription(sub)
    return got


def test_states_flow_for_every_experiment_with_forces(probe):
    got = collect(probe, frames=5)
    for name in EXPERIMENTS:
        states = got[name]
        frames = [s.frame for s in states]
        assert frames == sorted(frames) and len(set(frames)) == len(frames)
        s = states[-1]
        assert s.experiment == name and len(s.positions) == 3 * 36
        assert len(s.total_force) == len(s.membrane_force) == len(s.bending_force) == 3 * 36
        assert s.requested_time_step == pytest.approx(0.01) and not s.paused
        assert np.isfinite(vertices(s.positions)).all()


def test_pinned_vertex_stays_fixed_in_every_experiment(probe):
    probe.call(PinVertex, "/its/pin", PinVertex.Request(vertex=5, dof_mask=7, pin=True))
    got = collect(probe, frames=20)
    for name in EXPERIMENTS:
        positions = np.array([vertices(s.positions)[5] for s in got[name]])
        assert np.ptp(positions, axis=0).max() == 0.0
        others = np.array([vertices(s.positions)[30] for s in got[name]])
        assert np.ptp(others[:, 2]) > 1e-3  # the rest falls
        assert list(got[name][-1].constrained_vertices) == [5]


def test_drag_moves_the_vertex_toward_the_target_in_every_experiment(probe):
    probe.call(Trigger, "/its/pause")
    start = probe.latest_states(EXPERIMENTS)
    x0 = {e: vertices(start[e].positions)[14] for e in EXPERIMENTS}
    target = x0["springs"] + [0.0, 0.0, 1.0]
    probe.call(
        Drag,
        "/its/drag",
        Drag.Request(
            grab=True,
            vertex=14,
            experiment="springs",
            target=Point(x=target[0], y=target[1], z=target[2]),
            stiffness=200.0,
        ),
    )
    probe.call(Trigger, "/its/play")
    got = collect(probe, frames=40)
    for name in EXPERIMENTS:
        x = vertices(got[name][-1].positions)[14]
        assert x[2] - x0[name][2] > 0.2, name  # pulled up against gravity, in both
        assert got[name][-1].drag_vertex == 14


def _step_frames(client, count: int) -> list:
    """Single-step `count` frames while paused; the shells states, one per frame."""
    got = []
    sub = client.node.create_subscription(
        ExperimentState, "/its/experiments/shells/state", got.append, NEW_FRAMES
    )
    assert client.spin_until(lambda: sub.get_publisher_count() > 0)
    for _ in range(count):
        client.call(Trigger, "/its/step")
    assert client.spin_until(lambda: len(got) >= count)
    client.node.destroy_subscription(sub)
    return got


def test_parameter_change_takes_effect_without_a_jump(probe):
    collect(probe, frames=20)  # falling
    probe.call(Trigger, "/its/pause")
    before = _step_frames(probe, 2)
    probe.set_parameter("experiments.shells.membrane_stiffness", "8000")
    probe.set_parameter("gravity", "[0, 0, -5]")
    after = _step_frames(probe, 1)
    assert after[0].frame == before[1].frame + 1
    assert after[0].parameters.membrane_stiffness == 8000.0
    assert list(after[0].parameters.gravity) == [0.0, 0.0, -5.0]
    x0, x1, x2 = (vertices(s.positions) for s in (before[0], before[1], after[0]))
    usual, changed = np.abs(x1 - x0).max(), np.abs(x2 - x1).max()
    assert usual > 1e-3 and abs(changed - usual) < 0.5 * usual  # continuous motion, no leap
    assert probe.get_parameters(["gravity"])["gravity"] == [0.0, 0.0, -5.0]
    probe.set_parameter("gravity", "[0, 0, -9.81]")
    probe.set_parameter("experiments.shells.membrane_stiffness", "2000")


def _new_frames(client) -> tuple[list, list]:
    """Every state published from now on (a subscription matched to the simulation's
    publishers), and the subscriptions to destroy."""
    got = []
    subs = [
        client.node.create_subscription(
            ExperimentState, f"/its/experiments/{e}/state", got.append, NEW_FRAMES
        )
        for e in EXPERIMENTS
    ]
    until(
        lambda: all(s.get_publisher_count() for s in subs), "the states' publishers", client=client
    )
    return got, subs


def test_pause_stops_frames_and_step_advances_exactly_one(probe):
    probe.call(Trigger, "/its/pause")
    paused = probe.latest_states(EXPERIMENTS)
    frame = paused["springs"].frame
    got, subs = _new_frames(probe)
    quiet_for(0.3, lambda: got, "a frame while paused", client=probe)
    reply = probe.call(Trigger, "/its/step")
    assert str(frame + 1) in reply.message
    until(lambda: len(got) == 2, "the stepped frame of both experiments", client=probe)
    assert {s.frame for s in got} == {frame + 1} and all(s.paused for s in got)
    quiet_for(0.3, lambda: len(got) > 2, "a frame after the single step", client=probe)
    for sub in subs:
        probe.node.destroy_subscription(sub)


@pytest.mark.parametrize(
    "name, value, reason",
    [
        ("experiments.springs.membrane_stiffness", "-5", "out of range"),
        ("experiments.springs.bending_model", "curvy", "allowed: spring, discrete_shells"),
        ("time_step", "0", "time_step = 0 s; must be > 0 and <= 1"),
        ("integrator", "leapfrog", "allowed: implicit, explicit"),
        ("gravity", "[0, 0]", "must be three numbers"),
        ("min_time_step", "1.0", "must not exceed time_step"),
    ],
)
def test_invalid_parameter_is_rejected_with_its_reason(probe, name, value, reason):
    before = probe.get_parameters([name])[name]
    with pytest.raises(ClientError, match=reason):
        probe.set_parameter(name, value)
    assert probe.get_parameters([name])[name] == before


def test_bad_requests_are_answered_and_the_node_lives_on(probe, tmp_path):
    bad_scene = tmp_path / "broken.yaml"
    bad_scene.write_text("mesh: {generator: sheet}\nexperiments: []\n")
    answers = [
        probe.call(
            PinVertex, "/its/pin", PinVertex.Request(vertex=999, dof_mask=7, pin=True), check=False
        ),
        probe.call(
            PinVertex, "/its/pin", PinVertex.Request(vertex=1, dof_mask=0, pin=True), check=False
        ),
        probe.call(
            Drag,
            "/its/drag",
            Drag.Request(grab=True, vertex=3, target=Point(x=math.nan, y=0.0, z=0.0)),
            check=False,
        ),
        probe.call(
            Drag, "/its/drag", Drag.Request(grab=True, vertex=3, experiment="ghost"), check=False
        ),
        probe.call(
            LoadScene, "/its/load_scene", LoadScene.Request(path=str(bad_scene)), check=False
        ),
        probe.call(
            LoadScene, "/its/load_scene", LoadScene.Request(path="no_such_scene"), check=False
        ),
        probe.call(
            RestoreFrame, "/its/restore_frame", RestoreFrame.Request(frame=10**9), check=False
        ),
    ]
    expected = [
        "vertex 999 does not exist",
        "dof mask 0 invalid",
        "must be finite",
        "unknown experiment 'ghost'",
        "needs at least one entry in experiments",
        "no such scene file",
        "not in the history",
    ]
    for answer, text in zip(answers, expected):
        assert not answer.success and text in answer.message, answer.message
    got = collect(probe, frames=3)  # still stepping
    assert all(len(v) >= 3 for v in got.values())


def test_restore_a_past_frame_and_continue(probe):
    seen = {e: [] for e in EXPERIMENTS}
    subs = [
        probe.node.create_subscription(
            ExperimentState, f"/its/experiments/{e}/state", seen[e].append, NEW_FRAMES
        )
        for e in EXPERIMENTS
    ]
    # frames received while it runs: the simulation's side of each subscription is matched too
    # (the restored frame is published once, while paused)
    assert probe.spin_until(lambda: all(len(v) >= 10 for v in seen.values()))
    probe.call(Trigger, "/its/pause")
    # the experiments' subscriptions may have connected a frame apart: take one frame of both
    frame = max(seen[e][0].frame for e in EXPERIMENTS) + 2
    past = {e: next(m for m in seen[e] if m.frame == frame) for e in EXPERIMENTS}
    assert probe.call(RestoreFrame, "/its/restore_frame", RestoreFrame.Request(frame=frame)).success

    def restored(e):  # where the restored frame is: its second arrival
        return ([i for i, m in enumerate(seen[e]) if m.frame == frame][1:] or [None])[0]

    assert probe.spin_until(lambda: all(restored(e) is not None for e in EXPERIMENTS))
    at = {e: restored(e) for e in EXPERIMENTS}
    for e in EXPERIMENTS:
        before = [m.frame for m in seen[e][: at[e]]]  # sent before it, in order (the paused
        # frame comes again, paused)
        assert before == sorted(before) and frame in before
        assert bytes(seen[e][at[e]].positions) == bytes(past[e].positions)
        assert bytes(seen[e][at[e]].velocities) == bytes(past[e].velocities)
    probe.call(Trigger, "/its/step")
    assert probe.spin_until(lambda: all(len(seen[e]) >= at[e] + 2 for e in EXPERIMENTS))
    assert {m.frame for e in EXPERIMENTS for m in seen[e][at[e] + 1 :]} == {frame + 1}
    for sub in subs:
        probe.node.destroy_subscription(sub)


def test_load_scene_replaces_topology_and_experiments(probe, scene_file, tmp_path):
    other = tmp_path / "other.yaml"
    other.write_text(
        scene_file.read_text()
        .replace("columns: 6", "columns: 4")
        .replace("name: probe_scene", "name: other_scene")
    )
    reply = probe.call(LoadScene, "/its/load_scene", LoadScene.Request(path=str(other)))
    assert reply.vertex_count == 16 and list(reply.experiments) == EXPERIMENTS
    assert probe.topology().vertex_count == 16
    probe.call(LoadScene, "/its/load_scene", LoadScene.Request(path=str(scene_file)))
    assert probe.topology().vertex_count == 36


def test_cli_reports_a_missing_simulation_in_one_line():
    lonely = os.environ["ITS_TEST_SPARE_DOMAIN"]  # a domain with no simulation (conftest.py)
    its = os.path.join(os.path.dirname(sys.executable), "its")
    result = subprocess.run(
        [its, "--timeout", "0.5", "pause"],
        capture_output=True,
        text=True,
        env={**os.environ, "ROS_DOMAIN_ID": lonely},
    )
    assert result.returncode == 1
    assert result.stderr.count("\n") == 1 and "no node answers /its/pause" in result.stderr


def test_a_large_scene_loads_while_the_node_goes_on_answering(probe, scene_file, tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text(
        "name: big\nmesh: {generator: sheet, columns: 300}\n"
        "experiments:\n  - {name: springs}\n  - {name: shells}\n"
    )
    loader = probe.node.create_client(LoadScene, "/its/load_scene")
    assert probe.spin_until(loader.service_is_ready)
    probe.get_parameters(["time_step"])  # its client discovered before the load starts
    before = collect(probe, frames=1)["springs"][-1].frame
    loading = loader.call_async(LoadScene.Request(path=str(big)))
    # while 90,000 vertices are built (4 s alone here): frames go on, requests are answered
    second = loader.call_async(LoadScene.Request(path=str(big)))
    assert probe.spin_until(second.done)
    assert not loading.done(), f"finished before it was asked anything: {loading.result()}"
    assert not second.result().success and "is loading" in second.result().message
    answered = time.monotonic()
    assert probe.get_parameters(["time_step"])["time_step"] == pytest.approx(0.01)
    assert time.monotonic() - answered < 1.0
    during = collect(probe, frames=3)["springs"]
    assert during[-1].frame > before and not loading.done()
    assert probe.spin_until(loading.done, timeout=60)
    reply = loading.result()
    assert reply.success and reply.vertex_count == 90_000, reply.message
    probe.call(Trigger, "/its/pause")
    probe.call(LoadScene, "/its/load_scene", LoadScene.Request(path=str(scene_file)))
    probe.node.destroy_client(loader)
    assert probe.topology().vertex_count == 36

"""The requests a user makes of a running scene, without ROS: what each changes, what it
records, what it refuses, and that replaying the record reproduces the run bit for bit."""

import dataclasses

import numpy as np
import pytest
import yaml

from its_sim_node.errors import ControlError, ParameterError, SceneError
from its_sim_node.scene.options import RunOptions
from its_sim_node.scene.session import KINDS, Session, replay
from its_sim_node.scene.spec import parse_scene

SCENE = {
    "name": "probe",
    "mesh": {"generator": "sheet", "width": 1.0, "height": 1.0, "columns": 5},
    "globals": {"time_step": 0.01, "total_mass": 0.5},
    "experiments": [
        {"name": "springs", "membrane_stiffness": 2000.0, "bending_model": "spring"},
        {"name": "shells", "membrane_stiffness": 2000.0, "bending_stiffness": 0.05},
    ],
    "colliders": [{"name": "ball", "shape": "sphere", "center": [0.5, 0.5, -1], "radius": 0.3}],
    "pins": [{"vertex": 0}],
}


def _session(**options) -> Session:
    return Session(parse_scene(SCENE, source="probe.yaml"), RunOptions(**options))


def _positions(session):
    return [e.state.positions.copy() for e in session.sim.experiments]


def test_interaction_kinds_are_the_message_constants():
    from its_msgs.msg import Interaction

    constants = [getattr(Interaction, n) for n in dir(Interaction) if n.startswith("KIND_")]
    assert sorted(constants) == sorted(KINDS)


def test_each_request_is_recorded_once_with_its_sequence_and_frame():
    s = _session()
    s.advance()
    s.advance()
    s.pin(7, 4)
    s.drag(24, (1.0, 1.0, 0.5), experiment="shells")
    s.advance()
    s.release()
    done, changes = s.take()
    assert [(i.kind, i.sequence, i.frame) for i in done] == [
        ("pin", 0, 2),
        ("drag_start", 1, 2),
        ("drag_end", 2, 3),
    ]
    assert done[1].experiment == "shells" and done[1].stiffness == 50.0  # the default, resolved
    assert changes == ["frame"]
    assert s.take() == ([], [])


@pytest.mark.parametrize(
    "request_, error, message",
    [
        (lambda s: s.pin(25, 7), ControlError, r"vertex 25 does not exist; allowed 0..24"),
        (lambda s: s.pin(3, 9), ControlError, r"dof mask 9 invalid"),
        (lambda s: s.unpin(3), ControlError, r"vertex 3 is not pinned; pinned: \[0\]"),
        (lambda s: s.drag(3, (0, 0, float("nan"))), ControlError, r"must be finite"),
        (lambda s: s.drag(3, (0, 0, 1), experiment="nope"), ControlError, r"unknown experiment"),
        (lambda s: s.release(), ControlError, r"nothing is being dragged"),
        (lambda s: s.move_drag((0, 0, 1)), ControlError, r"grab one first"),
        (lambda s: s.restore(frame=99), ControlError, r"frame 99 is not in the history"),
        (lambda s: s.load("no_such_scene"), SceneError, r"no such scene file"),
        (lambda s: s.set_parameters({"warp": 1}), ParameterError, r"unknown parameter 'warp'"),
        (lambda s: s.set_parameters({"scene": "x"}), ParameterError, r"scene is read-only"),
    ],
)
def test_a_refused_request_names_the_problem_and_changes_nothing(request_, error, message):
    s = _session()
    s.advance()
    s.take()
    before = s.sim.save()
    with pytest.raises(error, match=message):
        request_(s)
    assert s.take() == ([], [])
    after = s.sim.save()
    assert after.pins == before.pins and after.settings == before.settings
    for a, b in zip(after.states, before.states):
        np.testing.assert_array_equal(a.positions, b.positions)


def test_a_parameter_change_is_validated_whole():
    s = _session()
    with pytest.raises(ParameterError, match="min_time_step = 0.5 s; must not exceed"):
        s.set_parameters({"time_step": 0.02, "min_time_step": 0.5})
    assert s.sim.settings.time_step == 0.01
    s.set_parameters({"time_step": 0.02, "experiments.shells.bending_stiffness": 2.0})
    assert s.sim.settings.time_step == 0.02
    assert s.sim.experiments[1].material.bending_stiffness == 2.0
    done, changes = s.take()
    assert [(i.name, i.value) for i in done] == [
        ("time_step", "0.02"),
        ("experiments.shells.bending_stiffness", "2.0"),
    ]
    assert changes == ["pacing"]


def test_moving_a_collider_and_changing_the_pacing_are_reported():
    s = _session()
    s.set_parameters({"colliders.ball.center": [0.0, 0.0, -2.0], "real_time_factor": 0.5})
    assert s.sim.colliders[0].center == (0.0, 0.0, -2.0)
    assert s.options.real_time_factor == 0.5
    assert s.take()[1] == ["colliders", "pacing"]


def test_the_threads_option_reaches_the_step_while_running_and_changes_no_number():
    """threads (0: one per core) is what the next frame steps on, set at start or while
    running; the two experiments end on the same numbers whatever it is."""
    runs = []
    for threads in (0, 1, 2):
        s = _session(threads=threads)
        s.advance()
        taken = [s.sim.threads]
        s.set_parameters({"threads": 2 - threads})
        s.advance()
        taken.append(s.sim.threads)
        s.advance()
        assert taken == [threads or None, (2 - threads) or None]
        runs.append(_positions(s))
    for other in runs[1:]:
        assert all(np.array_equal(a, b) for a, b in zip(runs[0], other))
    with pytest.raises(ParameterError, match="threads"):
        _session().set_parameters({"threads": -1})


def test_the_duration_pauses_the_run_and_exit_at_end_finishes_it():
    s = _session(duration=0.03, exit_at_end=True)
    results = [s.advance() for _ in range(3)]
    assert [r.ended for r in results] == [False, False, True]
    assert s.paused and s.finished and not s.running
    s.play()
    assert s.running


def test_step_pauses_and_advances_exactly_one_frame():
    s = _session()
    assert s.step() == "stepped to frame 1 (paused first)"
    assert s.paused and s.frame == 1
    assert s.step() == "stepped to frame 2"


def test_restore_from_the_history_continues_bit_for_bit():
    s = _session()
    for _ in range(5):
        s.advance()
    s.pin(12, 7)
    s.advance()
    later = _positions(s)
    for _ in range(3):
        s.advance()
    s.restore(frame=6)
    assert s.frame == 6
    for a, b in zip(_positions(s), later):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(time_step=0.0), r"time_step = 0.0; must be finite and > 0"),
        (dict(time=float("nan")), r"sim_time = nan"),
        (dict(positions=np.full((25, 3), 1e38)), r"coordinates beyond 1e\+06 m"),
        (dict(positions=np.zeros((24, 3))), r"the mesh needs 75 of each"),
    ],
)
def test_a_state_that_cannot_be_run_is_refused(change, message):
    s = _session()
    s.advance()
    states = [dataclasses.replace(e.state.copy(), **change) for e in s.sim.experiments]
    with pytest.raises(ControlError, match=message):
        s.restore(states=states)
    assert s.frame == 1


def test_replaying_the_interactions_reproduces_the_run_bit_for_bit():
    """What `its resim` relies on: the record of a session, replayed into a fresh one at the
    same frames, gives the same positions (BDF2's history included, across switches of the
    integrator)."""
    live = _session()
    script = {
        2: lambda s: s.set_parameters({"integrator": "bdf2"}),
        3: lambda s: s.pin(12, 5),
        5: lambda s: s.drag(24, (1.2, 1.0, 0.4), experiment="springs"),
        8: lambda s: s.move_drag((1.0, 1.3, 0.6)),
        9: lambda s: s.set_parameters({"experiments.springs.membrane_stiffness": 3500.0}),
        10: lambda s: s.set_parameters(
            {"experiments.shells.membrane_model": "stvk", "experiments.shells.thickness": 2e-4}
        ),
        12: lambda s: s.release(),
        14: lambda s: s.reset(),
        15: lambda s: s.set_parameters({"integrator": "implicit"}),
        16: lambda s: s.set_parameters({"gravity": [0.0, 1.0, -9.81]}),
        17: lambda s: s.set_parameters({"integrator": "bdf2"}),
    }
    log, counts, frames = [], [], []
    for frame in range(20):
        if frame in script:
            script[frame](live)
        counts.append(live.interaction_count)  # what the frame published next counts
        live.advance()
        log += live.take()[0]
        frames.append(_positions(live))

    again = _session()
    pending = list(log)
    for count, expected in zip(counts, frames):
        while pending and pending[0].sequence < count:
            replay(again, pending.pop(0))
        again.advance()
        for a, b in zip(_positions(again), expected):
            np.testing.assert_array_equal(a, b)


def test_loading_a_mesh_keeps_the_scene_and_the_pins_that_still_exist(tmp_path):
    mesh = tmp_path / "tri.m"
    mesh.write_text("Vertex 1 0 0 0\nVertex 2 1 0 0\nVertex 3 0 1 0\nFace 1 1 2 3\n")
    s = _session()
    assert s.load(str(mesh)) == "loaded 'probe' (3 vertices, 2 experiments)"
    assert s.sim.pins == {0: 7}
    assert s.take()[1] == ["declarations", "publishers", "topology", "pacing", "frame"]


def test_the_recorded_value_of_a_parameter_reads_back_as_yaml():
    s = _session()
    s.set_parameters({"gravity": [0.0, 0.0, -1.0], "integrator": "explicit", "adaptive": True})
    values = {i.name: yaml.safe_load(i.value) for i in s.take()[0]}
    assert values == {"gravity": [0.0, 0.0, -1.0], "integrator": "explicit", "adaptive": True}

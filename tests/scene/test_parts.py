"""A scene's experiments shared among several simulation nodes, without ROS: part 0 carries
out the requests and forwards them as commands, the other parts carry the commands out, and
every experiment ends exactly where one session stepping all of them puts it."""

import numpy as np
import pytest
import yaml

from its_sim_node.errors import ControlError
from its_sim_node.scene.options import RunOptions
from its_sim_node.scene.parts import Command, Coordinator, carry_out, catch_up
from its_sim_node.scene.session import Session
from its_sim_node.scene.spec import parse_scene

SCENE = {
    "name": "parts",
    "mesh": {"generator": "sheet", "width": 1.0, "height": 1.0, "columns": 6},
    "globals": {"time_step": 0.01, "total_mass": 0.5},
    "experiments": [
        {"name": f"e{k}", "membrane_stiffness": 1000.0 * (k + 1), "bending_stiffness": 0.02}
        for k in range(5)
    ],
    "colliders": [{"name": "ball", "shape": "sphere", "center": [0.5, 0.5, -0.6], "radius": 0.4}],
    "pins": [{"vertex": 0}],
}


def _session(part=(0, 1)) -> Session:
    return Session(parse_scene(SCENE, source="parts.yaml"), RunOptions(), part=part)


class Shared:
    """Part 0 and its parts, exchanging commands in process as the nodes do over ROS."""

    def __init__(self, count: int):
        self.first = _session((0, count))
        self.others = [_session((j, count)) for j in range(1, count)]
        self.coordinator = Coordinator(self.first)
        for j in range(1, count):
            self.coordinator.answer(j, -1)  # each says it is there

    def request(self, call, *args, **kwargs):
        getattr(self.first, call)(*args, **kwargs)
        interactions, changes = self.first.take()
        self._send(interactions, self.first.frame, kwargs.get("states"))

    def advance(self):
        assert self.coordinator.caught_up
        self._send([], self.first.frame + 1, None)
        self.first.advance()
        self.first.take()

    def _send(self, interactions, frame, states):
        command = self.coordinator.command(interactions, frame=frame, publish=True, states=states)
        for j, part in enumerate(self.others, start=1):
            outcome = carry_out(part, command)
            self.coordinator.answer(j, command.sequence, part.own, outcome.anchors)

    def positions(self):
        """Each experiment's positions from the part that steps it."""
        out = {}
        for session in (self.first, *self.others):
            for index in session.own:
                out[index] = session.sim.experiments[index].state.positions.copy()
        return [out[i] for i in sorted(out)]


def _script(run, other_scene):
    """The same requests for a shared run and a single session (the same methods)."""
    for _ in range(3):
        run.advance()
    run.request("pin", 7, 4)
    run.request("drag", 20, (0.8, 0.6, 0.4), experiment="e3")  # e3: not part 0's
    for k in range(6):
        run.advance()
        run.request("move_drag", (0.8, 0.6 + 0.02 * k, 0.45), experiment="")
    run.request("move_drag", (0.1, 0.2, 0.3), experiment="e1")  # given in another frame
    run.advance()
    changes = {"experiments.e2.membrane_stiffness": 4000.0, "gravity": [0, 1, -9]}
    run.request("set_parameters", changes)
    run.request("pause")
    run.request("step")
    run.request("play")
    run.advance()
    run.request("restore", frame=run.first.frame - 3)
    run.advance()
    run.request("release")
    run.request("unpin", 7)
    run.advance()
    run.request("reset")
    run.advance()
    run.request("drag", 30, (0.2, 0.9, 0.3), experiment="e4")
    run.request("release")  # released in the same frame as grabbed
    run.request("drag", 25, (0.5, 0.9, 0.3), experiment="e1")
    run.advance()
    run.advance()
    # a restore from given states (as a RestoreFrame carries them): every experiment's own
    states = [e.state.copy() for e in _session().sim.experiments]
    for k, state in enumerate(states):
        state.positions[:, 2] += 0.01 * k
    run.request("restore", states=states)
    run.advance()
    # another scene with another number of experiments: a new share of them
    run.request("load", str(other_scene))
    run.request("drag", 8, (0.4, 0.4, 0.6), experiment="f2")
    for _ in range(3):
        run.advance()


class Single:
    def __init__(self):
        self.first = _session()

    def request(self, call, *args, **kwargs):
        getattr(self.first, call)(*args, **kwargs)
        self.first.take()

    def advance(self):
        self.first.advance()
        self.first.take()

    def positions(self):
        return [e.state.positions.copy() for e in self.first.sim.experiments]


@pytest.mark.parametrize("count", [2, 3, 7])
def test_parts_in_lock_step_are_bit_for_bit_one_session(count, tmp_path):
    other = tmp_path / "other.yaml"
    other.write_text(
        yaml.safe_dump(
            {
                **SCENE,
                "name": "other",
                "experiments": [
                    {"name": f"f{k}", "membrane_stiffness": 500.0 * (k + 1)} for k in range(3)
                ],
            }
        )
    )
    shared, single = Shared(count), Single()
    _script(shared, other)
    _script(single, other)
    assert [e.name for e in shared.others[0].sim.experiments] == ["f0", "f1", "f2"]
    assert shared.first.frame == single.first.frame
    for mine, theirs in zip(shared.positions(), single.positions(), strict=True):
        assert np.array_equal(mine, theirs)
    # every part counts the interactions as part 0 (the frames it publishes say so)
    assert {s.interaction_count for s in shared.others} == {single.first.interaction_count}
    assert all(s.frame == single.first.frame for s in shared.others)


def test_a_part_steps_only_its_share_and_keeps_the_others_clock():
    part = _session((1, 2))
    assert part.own == (1, 3)
    rest = part.sim.experiments[0].state.positions.copy()
    part.advance()
    e0, e1 = part.sim.experiments[0].state, part.sim.experiments[1].state
    assert np.array_equal(e0.positions, rest) and e0.frame == 1 and e0.time == pytest.approx(0.01)
    assert not np.array_equal(e1.positions, rest) and e1.frame == 1
    assert part.reports[0] is None and part.reports[1] is not None


def test_no_step_before_every_part_has_the_grab_anchors():
    shared = Shared(2)
    shared.advance()
    coordinator = shared.coordinator
    shared.first.drag(20, (0.8, 0.6, 0.4), experiment="e1")
    interactions, _ = shared.first.take()
    command = coordinator.command(interactions, frame=shared.first.frame, publish=True)
    assert command.report_anchors and not coordinator.caught_up
    outcome = carry_out(shared.others[0], command)
    assert outcome.anchors.shape == (2, 3)  # e1, e3
    coordinator.answer(1, command.sequence, (1, 3), outcome.anchors)
    assert coordinator.caught_up
    step = coordinator.command([], frame=shared.first.frame + 1, publish=True)
    assert step.anchors_for == shared.first.drag_sequence
    assert np.array_equal(step.drag_anchors[1], shared.others[0].sim.drag_anchors[1])


def test_a_part_outside_the_count_is_refused():
    with pytest.raises(ControlError, match="part 2 of 2"):
        _session((2, 2))
    with pytest.raises(ControlError, match="part 3 reported"):
        Coordinator(_session((0, 2))).answer(3, 0)


class Rejoined(Shared):
    """A shared run that also carries every command out in `spares`: parts started again."""

    def __init__(self, count: int):
        super().__init__(count)
        self.log, self.spares = [], []

    def _send(self, interactions, frame, states):
        self.log.extend(interactions)
        command = self.coordinator.command(interactions, frame=frame, publish=True, states=states)
        for j, part in enumerate(self.others, start=1):
            outcome = carry_out(part, command)
            self.coordinator.answer(j, command.sequence, part.own, outcome.anchors)
        for spare in self.spares:
            carry_out(spare, command)


def test_a_part_started_again_is_caught_up_and_steps_on_as_the_one_it_replaces():
    """What its_sim does when a part comes back: the whole session restored to one frame's
    states (a recorded restore, which the parts still there carry out), and the new part given
    every interaction so far and those states. It then steps bit for bit as the part that never
    left, with the same pins, parameters, drag and interaction count."""
    run = Rejoined(2)
    run.advance()
    run.request("pin", 7, 4)
    run.request("set_parameters", {"experiments.e1.membrane_stiffness": 2500.0})
    run.request("drag", 20, (0.8, 0.6, 0.4), experiment="e3")  # e3: the part's
    for _ in range(3):
        run.advance()
    run.request("reset")
    run.advance()
    stepping = {i: s for s in (run.first, *run.others) for i in s.own}
    states = [stepping[i].sim.experiments[i].state.copy() for i in range(5)]
    run.request("restore", states=states)
    fresh = _session((1, 2))
    session = run.first
    command = Command(
        run.coordinator.sequence,
        list(run.log),
        session.frame,
        True,
        states,
        anchors_for=session.drag_sequence,
        drag_anchors=session.sim.drag_anchors,
    )
    catch_up(fresh, command)
    old = run.others[0]
    assert fresh.frame == old.frame and fresh.interaction_count == old.interaction_count
    run.spares.append(fresh)
    for _ in range(4):
        run.advance()
    for index in old.own:
        np.testing.assert_array_equal(
            fresh.sim.experiments[index].state.positions, old.sim.experiments[index].state.positions
        )
        assert fresh.sim.experiments[index].material == old.sim.experiments[index].material
    assert fresh.sim.pins == old.sim.pins and fresh.sim.drag == old.sim.drag

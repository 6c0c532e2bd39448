"""One scene's experiments shared among several simulation nodes, without ROS.

Part 0 (the node users talk to, its_sim) carries out every request in its `Session` as it
does alone, and forwards what it carried out as a `Command`; every other part (its_sim_J)
carries each command out in a `Session` of the same scene with `carry_out`: the same
interactions through the same calls `its resim` makes (`Session.replay`), then the frames up to
the command's. Each session steps only its share of the experiments (`Session.part`), keeping
the clock of the others, so that frame numbers, the history and the interactions' frames agree
everywhere. No part steps a frame before every part has carried out every command before it
(`Coordinator.caught_up`): the frames stay in lock step and a pin, a drag or a parameter change
reaches every experiment in the same frame, as on one node.

The one thing a part cannot compute alone is the drag (thesis 4.2.3): every experiment's
target is its own grabbed vertex plus the target's offset from the grabbed vertex in the
experiment the target was given in, which another part may step. So a grab asks every part for
its experiments' positions of the vertex (`report_anchors`), and the next command hands all of
them to every part (`drag_anchors`) before any frame is stepped with the drag. The arithmetic
is then exactly a single node's: a shared run re-simulates bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ControlError
from ..physics import State
from .session import Interaction, Session, replay


@dataclasses.dataclass
class Command:
    """What part 0 carried out (PartCommand's fields): interactions in order, the states of a
    restore among them, the frame to reach then, whether to publish it when it was not
    stepped, and the drag anchors asked for or handed on."""

    sequence: int
    interactions: list[Interaction]
    frame: int
    publish: bool = False
    states: list[State] | None = None
    report_anchors: bool = False
    anchors_for: int = -1
    drag_anchors: np.ndarray | None = None  # (experiments, 3) [m]


@dataclasses.dataclass(frozen=True)
class Outcome:
    """What `carry_out` did: whether it stepped, whether the frame is to be published, and the
    grabbed vertex's position in each experiment the part steps (report_anchors)."""

    stepped: bool
    publish: bool
    anchors: np.ndarray | None = None  # (len(session.own), 3) [m]
    changes: tuple[str, ...] = ()  # what the session changed (Session.take), for the node


def carry_out(session: Session, command: Command) -> Outcome:
    """Carry a command out in a part's session; ControlError when it cannot be (the parts
    then disagree, and this one must stop)."""
    sim = session.sim
    if command.drag_anchors is not None and command.anchors_for == session.drag_sequence:
        if sim.drag is not None:
            sim.set_drag_anchors(command.drag_anchors)

    # every command's interactions were carried out at part 0's present frame, which is this
    # part's too (no frame is stepped before every part caught up)
    def restore(i: Interaction) -> None:
        if i.value != "states":
            replay(session, i)  # from this part's own history
        elif not command.states:
            raise ControlError(f"interaction {i.sequence} restores states the command lacks")
        else:
            session.restore(states=command.states)

    _carry_out_interactions(session, command.interactions, restore)
    _, changes = session.take()  # part 0 published the interactions
    stepped = False
    while session.frame < command.frame:
        session.advance()
        stepped = True
    anchors = None
    if command.report_anchors and sim.drag is not None:
        anchors = sim.drag_anchors[list(session.own)]
    publish = stepped or command.publish
    return Outcome(stepped, publish, anchors, tuple(changes))


def catch_up(session: Session, command: Command) -> Outcome:
    """Bring a part started again (after it was lost) to the session as it is now: every
    interaction since the start carried out as `its resim` does (a restore among them is
    superseded by the one that follows), then a restore to the states of the last frame the
    lost part published, then the frames up to the command's (its own experiments stepped from
    those states with the present parameters)."""
    _carry_out_interactions(session, command.interactions, lambda i: None)
    count = session.interaction_count
    _, changes = session.take()
    if not command.states:
        raise ControlError("a catch-up without the states to restore")
    session.restore(states=command.states)
    session.interaction_count = count  # the restore is this part's, not an interaction
    changes += [c for c in session.take()[1] if c not in changes]
    sim = session.sim
    if command.drag_anchors is not None and sim.drag is not None:
        sim.set_drag_anchors(command.drag_anchors)
    while session.frame < command.frame:
        session.advance()
    anchors = None
    if command.report_anchors and sim.drag is not None:
        anchors = sim.drag_anchors[list(session.own)]
    return Outcome(True, True, anchors, tuple(changes))


def _carry_out_interactions(session: Session, interactions, restore) -> None:
    """Carry interactions out as part 0 did, each counted as part 0 counted it (so that it is
    recorded the same); `restore(interaction)` carries out a restore."""
    for i in interactions:
        session.interaction_count = i.sequence
        if i.kind == "play":
            session.paused, session.finished = False, False
        elif i.kind in ("pause", "step"):
            session.paused = True
        elif i.kind == "restore":
            restore(i)
        else:
            replay(session, i)
        session.interaction_count = i.sequence + 1


class Coordinator:
    """Part 0's bookkeeping: numbers the commands, knows what each part answered, gathers a
    grab's anchors from the parts and hands them on with the next command."""

    def __init__(self, session: Session):
        self.session = session
        self.parts = tuple(range(1, session.part[1]))
        self.sequence = -1  # the last command made
        self.answered = {part: None for part in self.parts}  # last command each carried out
        self._grab: tuple[int, int] | None = None  # (drag sequence, command) awaiting anchors
        self._reported: dict[int, tuple[tuple[int, ...], np.ndarray]] = {}
        self._hand_on: tuple[int, np.ndarray] | None = None  # (drag sequence, anchors)

    def command(
        self, interactions: list[Interaction], *, frame: int, publish: bool, states=None
    ) -> Command:
        self.sequence += 1
        command = Command(self.sequence, list(interactions), frame, publish, states)
        grabs = [i for i in interactions if i.kind == "drag_start"]
        if grabs:
            command.report_anchors = True
            self._grab, self._reported = (grabs[-1].sequence, self.sequence), {}
            self._hand_on = None
        elif self._hand_on is not None:
            command.anchors_for, command.drag_anchors = self._hand_on
            self._hand_on = None
        return command

    @property
    def heard(self) -> bool:
        """Whether every part has said it is there."""
        return all(answered is not None for answered in self.answered.values())

    @property
    def caught_up(self) -> bool:
        """Whether every part has carried out every command: the next frame may be stepped
        (and, after a grab, every experiment's anchor is known here)."""
        return all(answered == self.sequence for answered in self.answered.values())

    def rejoin(self, part: int) -> bool:
        """A part started again: it has carried out nothing; its catch-up is the latest
        command. True when that command must ask for its anchors (a grab awaits them)."""
        self.answered[part] = -1
        self._reported.pop(part, None)
        if self._grab is None:
            return False
        self._grab = (self._grab[0], self.sequence)
        return True

    def lagging(self) -> list[int]:
        return [p for p, answered in self.answered.items() if answered != self.sequence]

    def answer(self, part: int, sequence: int, experiments=(), anchors=None) -> None:
        """A part's report: it carried out commands up to `sequence` (-1: none yet, it is
        there), with the anchors of its `experiments` when that command asked for them."""
        if part not in self.answered:
            raise ControlError(f"part {part} reported; the scene has parts {self.parts}")
        self.answered[part] = max(sequence, self.answered[part] or -1)
        if self._grab is None or sequence != self._grab[1] or anchors is None:
            return
        rows, values = tuple(experiments), np.asarray(anchors, float).reshape(-1, 3)
        self._reported[part] = (rows, values) if len(values) == len(rows) else ((), values[:0])
        if len(self._reported) < len(self.parts):
            return
        drag, _ = self._grab
        self._grab = None
        sim = self.session.sim
        if self.session.drag_sequence != drag or sim.drag is None:
            return  # released or grabbed again meanwhile: these anchors belong to no drag
        full = sim.drag_anchors
        for rows, values in self._reported.values():
            full[list(rows)] = values
        sim.set_drag_anchors(full)
        self._hand_on = (drag, full)

    @property
    def holds_anchors(self) -> bool:
        """Anchors gathered but not handed on yet: the next command must go before a step."""
        return self._hand_on is not None

"""`its resim`: re-run a recorded session and compare every recorded frame with it.

No ROS node here; messages are decoded with rclpy.serialization, interactions carried out by
the scene's `Session` exactly as the simulation node did."""

from __future__ import annotations

import dataclasses
import os
import pathlib
import sys

import numpy as np
import yaml

from rclpy.serialization import serialize_message

from its_msgs.msg import ExperimentState, Interaction

from ..physics.state import FORCE_KINDS
from ..ros import messages, topics
from ..scene.options import RunOptions
from ..scene.session import Session, replay
from ..scene.spec import parse_scene
from ..scene.text import yaml_problem
from . import bag, packing, stores


@dataclasses.dataclass
class ResimReport:
    """frames: frames compared (all experiments); deviation: largest |x - x_recorded| [m];
    worst_frame: where; skipped: why comparison stopped early, if it did; ignored: sessions
    of other ITS systems recorded beside the one re-simulated (the first recorded)."""

    frames: int
    deviation: float
    worst_frame: int
    skipped: str = ""
    ignored: tuple = ()  # the other ITS sessions whose messages the recording also holds


def resim(path, *, progress=None, to=None) -> ResimReport:
    """Re-run the recorded scene with the recorded interactions; compare every recorded frame.

    The interactions are carried out through the same `Session` calls the node made, in their
    recorded order (Interaction.sequence), before the first frame that counts them
    (ExperimentState.interaction_count). A packed state (`its record --store packed`) is
    compared with the re-simulated one packed alike: the same numbers pack to the same steps.

    to: a path: write the recording again there with the re-simulation's forces in every
    state of the session re-simulated, each at its recorded time (what a recording made with
    `--store no-forces` left out); everything else as recorded."""
    files = bag.attachments(path)
    if "scene.yaml" not in files:
        raise bag.RecordingError(
            f"{path} holds no scene.yaml attachment; it was not written "
            "by `its record` while a simulation ran"
        )
    meta = bag.metadata(path, checked=True).get("its", {})  # attachments checked it
    source = meta.get("scene_path", "scene.yaml")
    try:
        data = yaml.safe_load(files["scene.yaml"])
    except yaml.YAMLError as error:
        raise bag.RecordingError(
            f"{path}: its scene.yaml is not valid YAML: {yaml_problem(error)}"
        ) from None
    session = Session(parse_scene(data, source=source), RunOptions(scene=source))
    writer = _Rewriter(path, to) if to is not None else None
    try:
        interactions, states, sessions = _read(path, writer)
        # The node's timeline: within one interaction count frames only grow, and every
        # reset, restore or load is an interaction; file order interleaves experiments.
        order = {e.name: i for i, e in enumerate(session.sim.experiments)}
        states.sort(
            key=lambda s: (s[0].interaction_count, s[0].frame, order.get(s[0].experiment, -1))
        )
        return _compare(session, states, interactions, writer, progress, tuple(sessions[1:]))
    finally:
        if writer is not None:
            writer.close()  # written only when every state was re-simulated


def _read(path, writer):
    """The first recorded session's interactions {sequence: message}, its states [(message,
    record)] and every session's name in the order first recorded; what is not re-simulated
    goes to `writer` as it is."""
    interactions: dict[int, Interaction] = {}
    states: list[tuple[ExperimentState, bag.Record]] = []
    sessions: list[str] = []  # in the order first recorded: the first is re-simulated
    for record in bag.read_records(path, checked=True):  # attachments checked it
        if record.topic == topics.INTERACTIONS:
            message = record.decode(Interaction)
        elif topics.is_state(record.topic):
            message = record.decode(ExperimentState)
        else:
            message = None
        if message is not None and message.session not in sessions:
            sessions.append(message.session)
        if message is None or message.session != sessions[0]:
            if writer is not None:
                writer.copy(record)  # not re-simulated: as recorded
            continue
        if isinstance(message, Interaction):
            interactions[message.sequence] = message
            if writer is not None:
                writer.copy(record)
        else:
            states.append((message, record))
    return interactions, states, sessions


def _compare(session, states, interactions, writer, progress, ignored) -> ResimReport:
    """Step the session through the recorded states (sorted), comparing each; see resim."""
    applied = 0
    report = ResimReport(0, 0.0, -1, ignored=ignored)
    seen = set()
    pending_restore = None
    for count, (state, record) in enumerate(states):
        names = [e.name for e in session.sim.experiments]
        key = (state.experiment, state.frame, state.interaction_count)
        if key in seen or state.experiment not in names:
            if writer is not None:  # a latched repeat, as its first was written
                writer.state(record, state, writer.forces_of(key))
            continue
        seen.add(key)
        while applied < state.interaction_count:
            if applied not in interactions:
                report.skipped = (
                    f"interaction {applied} is missing from the recording; "
                    f"compared up to frame {report.worst_frame}"
                )
                return report
            action = messages.interaction_from_message(interactions[applied])
            if action.kind == "restore" and action.value == "states":
                pending_restore = {}  # the states are the next recorded frame's
            else:
                replay(session, action)
            applied += 1
        names = [e.name for e in session.sim.experiments]
        index = names.index(state.experiment)
        experiment = session.sim.experiments[index]
        if pending_restore is not None:
            vertex_count = session.sim.model.vertex_count
            pending_restore[index] = (
                messages.state_from_message(state, vertex_count),
                record,
                state,
                key,
            )
            if len(pending_restore) == len(names):
                parts = [pending_restore[i] for i in range(len(names))]
                session.restore(states=[p[0] for p in parts])
                if writer is not None:
                    for i, (_, restored, message, restored_key) in enumerate(parts):
                        forces = session.sim.forces(i)
                        writer.state(restored, message, forces, restored_key)
                pending_restore = None
            continue
        while experiment.state.frame < state.frame:
            session.advance()
        if experiment.state.frame != state.frame:
            report.skipped = (
                f"recorded frame {state.frame} of {state.experiment} is behind the "
                f"re-simulation ({experiment.state.frame})"
            )
            return report
        recorded = np.frombuffer(state.positions, np.float32)
        mine = experiment.state.positions.astype(np.float32)
        if record.type_name == stores.PACKED_TYPE:
            mine = packing.unpack_positions(*packing.pack_positions(mine)).astype(np.float32)
        mine = mine.reshape(-1)
        deviation = float(np.abs(mine.astype(float) - recorded).max()) if recorded.size else 0.0
        if writer is not None:
            writer.state(record, state, session.sim.forces(index), key)
        if deviation > report.deviation or report.worst_frame < 0:
            report.deviation, report.worst_frame = max(deviation, report.deviation), state.frame
        report.frames += 1
        if progress and count % 200 == 0:
            progress(count, len(states))
    if writer is not None:
        writer.whole = True
    return report


class _Rewriter:
    """The recording written again (resim's `to`): records copied on their channels, states
    given the re-simulation's forces. Written beside its final name, renamed when whole."""

    def __init__(self, source, to):
        self.target = pathlib.Path(to)
        if pathlib.Path(source).resolve() == self.target.resolve():
            raise bag.RecordingError(
                f"{to} is the recording being re-simulated; write to another name"
            )
        if not self.target.parent.is_dir():
            raise bag.RecordingError(f"cannot write {to}: folder {self.target.parent} is missing")
        self._partial = self.target.with_name(f".{self.target.name}.partial")
        self._writer = bag.BagWriter(self._partial, flush_interval=float("inf"))
        self._channels = bag.carry_over(source, self._writer, store="full", checked=True)
        self._made: dict[str, int] = {}
        # each experiment's last state written with forces: (its key, the forces); a latched
        # repeat comes right after its first in resim's order
        self._last: dict[str, tuple] = {}
        self.whole = False  # every state was re-simulated: the file is renamed into place

    def copy(self, record: bag.Record) -> None:
        record = record.in_current_layout()  # as the channels' schemas are this ITS's
        self._write(record, record.type_name, record.data)

    def forces_of(self, key: tuple):
        """The forces written with the state of `key` (experiment, frame, interactions), if it
        was its experiment's last one written; else None."""
        last = self._last.get(key[0])
        return last[1] if last is not None and last[0] == key else None

    def state(self, record: bag.Record, state: ExperimentState, forces, key=None) -> None:
        """A state with `forces` (a ForceBreakdown; None: as recorded)."""
        if forces is None:
            self.copy(record)
            return
        for kind in FORCE_KINDS:
            setattr(state, messages.force_field(kind), messages.floats(getattr(forces, kind)))
        if key is not None:
            self._last[key[0]] = (key, forces)
        self._write(record, stores.STATE_TYPE, serialize_message(state))

    def _write(self, record, type_name, data) -> None:
        if record.topic not in self._made:
            profiles = self._channels.get(record.topic, [])
            self._made[record.topic] = self._writer.channel(record.topic, type_name, profiles)
        self._writer.write(
            self._made[record.topic],
            data,
            log_time=record.log_time,
            publish_time=record.publish_time,
        )

    def close(self) -> None:
        self._writer.close()
        if self.whole:
            os.replace(self._partial, self.target)
        else:
            self._partial.unlink(missing_ok=True)


def progress_printer(label: str):
    def show(done: int, total: int):
        print(
            f"{label}: {done}/{total} ({100 * done / max(total, 1):.0f} %)",
            file=sys.stderr,
            flush=True,
        )

    return show

"""`its resim`: re-run a recorded session and compare every recorded frame with it.

No ROS node here; messages are decoded with rclpy.serialization, interactions carried out by
the scene's `Session` exactly as the simulation node did."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import yaml

from its_msgs.msg import ExperimentState, Interaction

from ..ros import messages, topics
from ..scene.options import RunOptions
from ..scene.session import Session, replay
from ..scene.spec import parse_scene
from ..scene.text import yaml_problem
from . import bag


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


def resim(path, *, progress=None) -> ResimReport:
    """Re-run the recorded scene with the recorded interactions; compare every recorded frame.

    The interactions are carried out through the same `Session` calls the node made, in their
    recorded order (Interaction.sequence), before the first frame that counts them
    (ExperimentState.interaction_count)."""
    files = bag.attachments(path)
    if "scene.yaml" not in files:
        raise bag.RecordingError(
            f"{path} holds no scene.yaml attachment; it was not written "
            "by `its record` while a simulation ran"
        )
    meta = _metadata(path)
    source = meta.get("scene_path", "scene.yaml")
    try:
        data = yaml.safe_load(files["scene.yaml"])
    except yaml.YAMLError as error:
        raise bag.RecordingError(
            f"{path}: its scene.yaml is not valid YAML: {yaml_problem(error)}"
        ) from None
    session = Session(parse_scene(data, source=source), RunOptions(scene=source))
    interactions: dict[int, Interaction] = {}
    states: list[ExperimentState] = []
    sessions: list[str] = []  # in the order first recorded: the first is re-simulated
    for record in bag.read_records(path, checked=True):  # attachments checked it
        if record.topic == topics.INTERACTIONS:
            message = record.decode(Interaction)
        elif topics.is_state(record.topic):
            message = record.decode(ExperimentState)
        else:
            continue
        if message.session not in sessions:
            sessions.append(message.session)
        if message.session != sessions[0]:
            continue
        if isinstance(message, Interaction):
            interactions[message.sequence] = message
        else:
            states.append(message)
    # The node's timeline: within one interaction count frames only grow, and every reset,
    # restore or load is an interaction; file order interleaves experiments arbitrarily.
    order = {e.name: i for i, e in enumerate(session.sim.experiments)}
    states.sort(key=lambda s: (s.interaction_count, s.frame, order.get(s.experiment, -1)))
    applied = 0
    report = ResimReport(0, 0.0, -1, ignored=tuple(sessions[1:]))
    seen = set()
    pending_restore = None
    for count, state in enumerate(states):
        names = [e.name for e in session.sim.experiments]
        key = (state.experiment, state.frame, state.interaction_count)
        if key in seen or state.experiment not in names:
            continue  # a latched repeat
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
            pending_restore[index] = messages.state_from_message(state, vertex_count)
            if len(pending_restore) == len(names):
                session.restore(states=[pending_restore[i] for i in range(len(names))])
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
        mine = experiment.state.positions.astype(np.float32).reshape(-1)
        deviation = float(np.abs(mine.astype(float) - recorded).max()) if recorded.size else 0.0
        if deviation > report.deviation or report.worst_frame < 0:
            report.deviation, report.worst_frame = max(deviation, report.deviation), state.frame
        report.frames += 1
        if progress and count % 200 == 0:
            progress(count, len(states))
    return report


def _metadata(path) -> dict:
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        for m in make_reader(stream).iter_metadata():
            if m.name == "its":
                return dict(m.metadata)
    return {}


def progress_printer(label: str):
    def show(done: int, total: int):
        print(
            f"{label}: {done}/{total} ({100 * done / max(total, 1):.0f} %)",
            file=sys.stderr,
            flush=True,
        )

    return show

"""Using recordings: `its info`, `its resim` (re-run a recorded session and compare) and the
state of a recording needed for that. No ROS node here; messages are decoded with
rclpy.serialization."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import yaml
from rclpy.serialization import deserialize_message

from its_msgs.msg import ExperimentState, Interaction, MeshTopology

from ..ros import messages
from ..scene import commands as control
from ..scene.spec import build_simulation, parse_scene
from . import bag


def is_state_topic(topic: str) -> bool:
    """/its/experiments/<name>/state (not the histograms or views beside it)."""
    return topic.startswith("/its/experiments/") and topic.endswith("/state")


def _decode(record: bag.Record, cls):
    return deserialize_message(record.data, cls)


def info(path) -> str:
    """A readable account of a recording: topics, counts, duration, experiments, parameters."""
    summary = bag.summarize(path)
    lines = [
        f"file:       {path}",
        f"duration:   {summary['duration']:.3f} s (log time), {summary['messages']} "
        f"messages, {summary['attachments']} attachments",
    ]
    topology = None
    first_states: dict[str, ExperimentState] = {}
    changes = []
    frames: dict[str, list[int]] = {}
    for record in bag.read_records(path):
        if record.topic == "/its/topology" and topology is None:
            topology = _decode(record, MeshTopology)
        elif is_state_topic(record.topic):
            state = _decode(record, ExperimentState)
            first_states.setdefault(state.experiment, state)
            frames.setdefault(state.experiment, []).append(state.frame)
        elif record.topic == "/its/interactions":
            i = _decode(record, Interaction)
            if i.kind == Interaction.KIND_SET_PARAMETER:
                changes.append(f"  frame {i.frame:6d}  {i.name} = {i.value}")
            else:
                what = i.kind + (f" vertex {i.vertex}" if i.vertex >= 0 else "")
                changes.append(f"  frame {i.frame:6d}  {what}")
    lines.append("topics:")
    width = max(len(t) for t in summary["topics"])
    for topic, t in sorted(summary["topics"].items()):
        lines.append(
            f"  {topic.ljust(width)}  {t['count']:7d}  {t['type']}  ({', '.join(t['durability'])})"
        )
    if topology is not None:
        lines.append(
            f"scene:      {topology.scene}: {topology.vertex_count} vertices, mesh "
            f"{topology.mesh_source}"
        )
    lines.append("experiments:")
    for name, state in first_states.items():
        p = state.parameters
        f = frames[name]
        lines.append(
            f"  {name}: frames {min(f)}..{max(f)}; membrane {p.membrane_stiffness:g} N/m "
            f"(damping {p.membrane_damping:g}), bending {p.bending_model} "
            f"{p.bending_stiffness:g} (damping {p.bending_damping:g}); {p.integrator}, "
            f"dt {p.requested_time_step:g} s, mass {p.total_mass:g} kg, gravity "
            f"[{', '.join(f'{g:g}' for g in p.gravity)}] m/s^2"
        )
    lines.append("interactions and parameter changes:" if changes else "interactions: none")
    lines += changes
    return "\n".join(lines)


@dataclasses.dataclass
class ResimReport:
    """frames: frames compared (all experiments); deviation: largest |x - x_recorded| [m];
    worst_frame: where; skipped: why comparison stopped early, if it did."""

    frames: int
    deviation: float
    worst_frame: int
    skipped: str = ""


def resim(path, *, progress=None) -> ResimReport:
    """Re-run the recorded scene with the recorded interactions; compare every recorded frame.

    The interactions are applied in their recorded order (Interaction.sequence) before the
    first frame that counts them (ExperimentState.interaction_count), as the node did."""
    files = bag.attachments(path)
    if "scene.yaml" not in files:
        raise bag.RecordingError(
            f"{path} holds no scene.yaml attachment; it was not written "
            "by `its record` while a simulation ran"
        )
    meta = _metadata(path)
    spec = parse_scene(
        yaml.safe_load(files["scene.yaml"]), source=meta.get("scene_path", "scene.yaml")
    )
    sim = build_simulation(spec)
    interactions: dict[int, Interaction] = {}
    states: list[ExperimentState] = []
    for record in bag.read_records(path):
        if record.topic == "/its/interactions":
            i = _decode(record, Interaction)
            interactions[i.sequence] = i
        elif is_state_topic(record.topic):
            states.append(_decode(record, ExperimentState))
    names = [e.name for e in sim.experiments]
    # The node's timeline: within one interaction count frames only grow, and every reset,
    # restore or load is an interaction; file order interleaves experiments arbitrarily.
    order = {name: i for i, name in enumerate(names)}
    states.sort(key=lambda s: (s.interaction_count, s.frame, order.get(s.experiment, -1)))
    applied = 0
    history = {}
    report = ResimReport(0, 0.0, -1)
    seen = set()
    pending_restore = None
    for count, state in enumerate(states):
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
            action = interactions[applied]
            if action.kind == Interaction.KIND_RESTORE and action.value == "states":
                pending_restore = {}
            else:
                spec, sim = _apply(action, spec, sim, history)
            applied += 1
        index = names.index(state.experiment)
        experiment = sim.experiments[index]
        if pending_restore is not None:
            pending_restore[index] = messages.state_from_message(state, sim.model.vertex_count)
            if len(pending_restore) == len(names):
                snapshot = dataclasses.replace(
                    sim.save(), states=tuple(pending_restore[i] for i in range(len(names)))
                )
                sim.restore(snapshot, parameters=False)
                pending_restore = None
            continue
        while experiment.state.frame < state.frame:
            sim.step()
            history[sim.experiments[0].state.frame] = sim.save()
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


def _apply(i: Interaction, spec, sim, history):
    """Carry out one recorded interaction as the node did; returns the (new) spec and sim."""
    kind = i.kind
    if kind == Interaction.KIND_RESET:
        sim.reset()
        history.clear()
    elif kind == Interaction.KIND_PIN:
        sim.pin(i.vertex, i.dof_mask)
    elif kind == Interaction.KIND_UNPIN:
        sim.unpin(i.vertex)
    elif kind == Interaction.KIND_DRAG_START:
        sim.grab(
            i.vertex, tuple(i.point), experiment=i.experiment or 0, stiffness=i.stiffness or None
        )
    elif kind == Interaction.KIND_DRAG_MOVE:
        control.grab_or_move(
            sim, i.vertex, tuple(i.point), i.experiment or None, i.stiffness or None
        )
    elif kind == Interaction.KIND_DRAG_END:
        sim.release()
    elif kind == Interaction.KIND_SET_PARAMETER:
        control.apply_parameters(
            sim, control.plan_parameters(sim, {i.name: yaml.safe_load(i.value)})
        )
    elif kind == Interaction.KIND_LOAD_SCENE:
        spec, sim = control.load(spec, i.name)
        history.clear()
    elif kind == Interaction.KIND_RESTORE:  # from the node's own history
        sim.restore(history[i.frame], parameters=False)
    return spec, sim


def progress_printer(label: str):
    def show(done: int, total: int):
        print(
            f"{label}: {done}/{total} ({100 * done / max(total, 1):.0f} %)",
            file=sys.stderr,
            flush=True,
        )

    return show

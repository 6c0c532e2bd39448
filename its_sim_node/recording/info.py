"""`its info`: what a recording holds, in words."""

from __future__ import annotations

from its_msgs.msg import ExperimentState, Interaction, MeshTopology

from ..ros import topics
from . import bag, schemas, stores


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
    sessions: dict[str, int] = {}  # messages of each ITS system, in the order first recorded
    with_forces = 0  # states that carry forces
    for record in bag.read_records(path, checked=True):  # summarize checked it
        if record.topic == topics.TOPOLOGY and topology is None:
            topology = record.decode(MeshTopology)
        elif topics.is_state(record.topic):
            state = record.decode(ExperimentState)
            sessions[state.session] = sessions.get(state.session, 0) + 1
            with_forces += len(state.total_force) > 0
            first_states.setdefault(state.experiment, state)
            frames.setdefault(state.experiment, []).append(state.frame)
        elif record.topic == topics.INTERACTIONS:
            i = record.decode(Interaction)
            if i.kind == Interaction.KIND_SET_PARAMETER:
                changes.append(f"  frame {i.frame:6d}  {i.name} = {i.value}")
            else:
                what = i.kind + (f" vertex {i.vertex}" if i.vertex >= 0 else "")
                changes.append(f"  frame {i.frame:6d}  {what}")
    lines.append("topics:" if summary["topics"] else "topics:     none (the file holds no message)")
    width = max((len(t) for t in summary["topics"]), default=0)
    for topic, t in sorted(summary["topics"].items()):
        lines.append(
            f"  {topic.ljust(width)}  {t['count']:7d}  {t['type']}  ({', '.join(t['durability'])})"
        )
    if summary["differences"]:
        lines.append("written by an earlier ITS, whose messages differ from this one's:")
        lines += [f"  {line}" for line in schemas.described(summary["differences"])]
    store = bag.store_of(path, checked=True)
    states = sum(sessions.values())
    lines.append(
        f"store:      {store}: {stores.STORES.get(store, 'unknown to this ITS')}"
        + (f"; {with_forces} of {states} states carry forces" if store != "no-forces" else "")
    )
    if topology is not None:
        lines.append(
            f"scene:      {topology.scene}: {topology.vertex_count} vertices, mesh "
            f"{topology.mesh_source}"
        )
    if len(sessions) == 1:
        lines.append(f"session:    {next(iter(sessions)) or 'none named (an earlier ITS)'}")
    elif sessions:
        lines.append(
            f"sessions:   {len(sessions)} ITS systems shared the ROS domain while recording "
            "(states per session; its resim re-runs the first):"
        )
        lines += [f"  {name}  {count} states" for name, count in sessions.items()]
    lines.append("experiments:" if first_states else "experiments: none")
    for name, state in first_states.items():
        p = state.parameters
        f = frames[name]
        lines.append(
            f"  {name}: frames {min(f)}..{max(f)}{_completeness(f)}; membrane "
            f"{p.membrane_stiffness:g} N/m "
            f"(damping {p.membrane_damping:g}), bending {p.bending_model} "
            f"{p.bending_stiffness:g} (damping {p.bending_damping:g}); {p.integrator}, "
            f"dt {p.requested_time_step:g} s, mass {p.total_mass:g} kg, gravity "
            f"[{', '.join(f'{g:g}' for g in p.gravity)}] m/s^2"
        )
    lines.append("interactions and parameter changes:" if changes else "interactions: none")
    lines += changes
    return "\n".join(lines)


def _completeness(frames: list[int]) -> str:
    """Whether every frame the simulation published between the first and last recorded is
    in the recording (frames count up by one; a reset or a scene load starts again from 0, a
    paused session publishes its frame again): empty when whole, else what is missing."""
    missing, runs = [], 1
    for before, after in zip(frames, frames[1:]):
        if after > before + 1:
            missing.append((before + 1, after - 1))
        elif after < before:
            runs += 1  # numbered again from a reset or a scene load
    if not missing:
        return f" (whole{f', {runs} runs from resets, restores or loads' if runs > 1 else ''})"
    count = sum(last - first + 1 for first, last in missing)
    shown = ", ".join(f"{a}..{b}" if a != b else f"{a}" for a, b in missing[:3])
    more = f" and {len(missing) - 3} more gaps" if len(missing) > 3 else ""
    return f" ({count} published frames missing: {shown}{more})"

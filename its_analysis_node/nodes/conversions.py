"""Between the analysis core and its_msgs: cached frames, views and histograms as messages.

The force kinds, histogram modes and scopes are numbered in the messages (ForceHistogram's
FORCE_*, MODE_*, SCOPE_* constants) in the order of the core's tables, FORCE_KINDS, MODES and
SCOPES, so a message's number is an index into them (tests/test_interfaces.py checks it).
"""

from __future__ import annotations

import numpy as np

from its_msgs.msg import ExperimentState, ForceHistogram
from its_sim_node.errors import ControlError
from its_sim_node.physics.state import FORCE_KINDS
from its_sim_node.ros import messages

from ..analysis.cache import Frame
from ..analysis.histogram import Histogram
from ..analysis.policy import SCOPES, HistogramChoice, MODES

__all__ = ["FORCE_KINDS", "MODES", "SCOPES"]


def force_vectors(msg: ExperimentState, kind: str) -> np.ndarray | None:
    """(n, 3) float32 view of a force field of a state [N], None when it came without forces."""
    field = getattr(msg, messages.force_field(kind))
    return np.frombuffer(field, np.float32).reshape(-1, 3) if len(field) else None


def frame_input(msg: ExperimentState) -> Frame:
    """What the cache keeps of a received state."""
    return Frame(
        frame=msg.frame,
        sim_time=msg.sim_time,
        time_step=msg.time_step,
        requested_time_step=msg.requested_time_step,
        interaction_count=msg.interaction_count,
        positions=np.frombuffer(msg.positions, np.float32).reshape(-1, 3),
        **{kind: force_vectors(msg, kind) for kind in FORCE_KINDS},
        parameters=messages.parameters_dict(msg.parameters),
        pins=dict(zip(msg.constrained_vertices, msg.constrained_dof_masks)),
        drag_vertex=msg.drag_vertex,
        drag_target=tuple(msg.drag_target),
        diverged=msg.diverged,
        cg_iterations=msg.cg_iterations,
    )


def live_view(state: ExperimentState, kind: str) -> ExperimentState:
    """What a view carries of a received state: all but the velocities and the force kinds
    the histograms do not show (a view is for drawing; at 10,000 vertices that is a third of
    the bytes)."""
    view = ExperimentState()
    for field in ExperimentState.get_fields_and_field_types():
        if field == "velocities" or (
            field.endswith("_force") and field != messages.force_field(kind)
        ):
            continue
        setattr(view, field, getattr(state, field))
    return view


def view_message(
    name: str, index: int, f: Frame, *, paused: bool, kind: str, session: str
) -> ExperimentState:
    """An ExperimentState for a cached frame as `live_view` would have made it from the
    simulation's state: positions and the force of `kind` (the histograms' kind); session: the
    system's name the frame came from."""
    msg = ExperimentState(
        session=session,
        experiment=name,
        experiment_index=index,
        frame=f.frame,
        sim_time=f.sim_time,
        time_step=f.time_step,
        requested_time_step=f.requested_time_step,
        interaction_count=f.interaction_count,
        paused=paused,
        diverged=f.diverged,
        cg_iterations=f.cg_iterations,
        cg_converged=True,
    )
    msg.header.stamp = messages.stamp(f.sim_time)
    msg.header.frame_id = "world"
    msg.positions = messages.floats(f.positions)
    if getattr(f, kind) is not None:
        setattr(msg, messages.force_field(kind), messages.floats(getattr(f, kind)))
    pins = sorted(f.pins)
    msg.constrained_vertices = messages.uints(pins)
    msg.constrained_dof_masks = messages.uints([f.pins[v] for v in pins], "B")
    msg.drag_vertex, msg.drag_target = f.drag_vertex, list(f.drag_target)
    msg.parameters = messages.parameters_from_dict(f.parameters)
    return msg


def histogram_message(
    name: str, frame: int, stamp, choice: HistogramChoice, h: Histogram, session: str
) -> ForceHistogram:
    msg = ForceHistogram(
        session=session,
        experiment=name,
        all_experiments=choice.all_experiments,
        frame=frame,
        force=FORCE_KINDS.index(choice.force),
        mode=MODES.index(choice.mode),
        scope=SCOPES.index(choice.scope),
        minimum=float(h.boundaries[0]),
        maximum=float(h.boundaries[-1]),
    )
    msg.header.stamp = stamp
    msg.header.frame_id = "world"
    msg.boundaries = [float(b) for b in h.boundaries]
    msg.counts = messages.uints(h.counts)
    msg.vertex_segments = messages.uints(h.segment, "H")
    return msg


def name_of(table: tuple[str, ...], number: int) -> str:
    """The name a message's number stands for in a table, or "?" outside it."""
    return table[number] if 0 <= number < len(table) else f"{number}?"


def names(**numbers: tuple[int, tuple[str, ...]]) -> dict[str, str]:
    """{field: name} of message numbers, e.g. names(force=(2, FORCE_KINDS)); ControlError
    naming every number outside its table and what is allowed."""
    problems = [
        f"{field} {number} unknown; allowed "
        + ", ".join(f"{i} {name}" for i, name in enumerate(table))
        for field, (number, table) in numbers.items()
        if not 0 <= number < len(table)
    ]
    if problems:
        raise ControlError("; ".join(problems))
    return {field: table[number] for field, (number, table) in numbers.items()}

"""Conversions between the physics core and its_msgs: the one module that knows both.

Vertex arrays go on the wire as float32, xyz interleaved, built from `array.array` (numpy
assignment would copy element by element); received arrays are read with `np.frombuffer`.
"""

from __future__ import annotations

import array
from typing import TYPE_CHECKING

import numpy as np
from builtin_interfaces.msg import Time

from its_msgs.msg import (
    Collider,
    ColliderArray,
    ExperimentParameters,
    ExperimentState,
    Interaction,
    MeshTopology,
)

from ..errors import ControlError
from ..physics import Cube, Material, Settings, Sphere
from ..physics.state import FORCE_KINDS, ForceBreakdown, State, StepReport

if TYPE_CHECKING:  # the session (and with it the step) is loaded only by those that convert them
    from ..scene.session import Interaction as InteractionRecord

# ExperimentParameters fields that are named differently in Settings
_SETTINGS_NAMES = {"requested_time_step": "time_step", "adaptive_time_step": "adaptive"}
PARAMETER_FIELDS = tuple(ExperimentParameters.get_fields_and_field_types())


def force_field(kind: str) -> str:
    """The ExperimentState field of a force kind (FORCE_KINDS): membrane -> membrane_force."""
    return f"{kind}_force"


def floats(a: np.ndarray) -> array.array:
    """A float32[] field value from any array (flattened)."""
    return array.array("f", np.ascontiguousarray(a, np.float32).tobytes())


def uints(a, code: str = "I") -> array.array:
    dtype = {"I": np.uint32, "B": np.uint8, "H": np.uint16}[code]
    return array.array(code, np.ascontiguousarray(a, dtype).tobytes())


def vertices(field) -> np.ndarray:
    """(n, 3) float64 from a float32[] field."""
    return np.frombuffer(field, np.float32).reshape(-1, 3).astype(float)


def stamp(seconds: float) -> Time:
    nanoseconds = int(round(seconds * 1e9))
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def parameters_message(material: Material, settings: Settings) -> ExperimentParameters:
    """Each field from the Material of that name, or else the Settings field."""
    values = {}
    for name in PARAMETER_FIELDS:
        source = material if hasattr(material, name) else settings
        value = getattr(source, _SETTINGS_NAMES.get(name, name))
        values[name] = list(value) if isinstance(value, tuple) else value
    return ExperimentParameters(**values)


def parameters_from_dict(values: dict) -> ExperimentParameters:
    """The inverse of parameters_dict."""
    return ExperimentParameters(
        **{k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}
    )


def parameters_dict(p: ExperimentParameters) -> dict:
    """An ExperimentParameters message as a plain dict, vectors as tuples (the cache and the
    Rerun panel keep these)."""
    values = {name: getattr(p, name) for name in PARAMETER_FIELDS}
    scalar = (str, bool, int, float)
    return {k: v if isinstance(v, scalar) else tuple(v) for k, v in values.items()}


def session_id() -> str:
    """A name for one ITS system, made by its_sim when it starts and carried by every message
    the system publishes, so that a reader can tell two systems apart: the host, the process
    and the start time (UTC), e.g. lab-4711-20261216T161100."""
    import datetime
    import os
    import re
    import socket

    host = re.sub(r"[^A-Za-z0-9.-]", "", socket.gethostname())[:32] or "host"
    start = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%S")
    return f"{host}-{os.getpid()}-{start}"


def state_message(
    *,
    name: str,
    index: int,
    state: State,
    report: StepReport | None,
    forces: ForceBreakdown | None,
    paused: bool,
    material: Material,
    settings: Settings,
    pins: dict[int, int],
    drag,
    interaction_count: int = 0,
    session: str,
) -> ExperimentState:
    """The ExperimentState of one experiment; forces None leaves the force fields empty.

    drag: None or (vertex, target in this experiment [m]); session: the system's name
    (session_id)."""
    msg = ExperimentState(session=session)
    msg.header.stamp = stamp(state.time)
    msg.header.frame_id = "world"
    msg.experiment, msg.experiment_index = name, index
    msg.frame, msg.sim_time = state.frame, state.time
    msg.interaction_count = interaction_count
    msg.time_step, msg.requested_time_step = state.time_step, settings.time_step
    msg.positions = floats(state.positions)
    msg.velocities = floats(state.velocities)
    if forces is not None:
        for kind in FORCE_KINDS:
            setattr(msg, force_field(kind), floats(getattr(forces, kind)))
    msg.paused = paused
    if report is not None:
        msg.diverged = report.diverged
        msg.step_count, msg.rejected_step_count = report.step_count, report.rejected_step_count
        msg.cg_iterations, msg.cg_residual = report.cg_iterations, report.cg_residual
        msg.cg_converged = report.cg_converged
    else:
        msg.cg_converged = True
    vertices_pinned = sorted(pins)
    msg.constrained_vertices = uints(vertices_pinned)
    msg.constrained_dof_masks = uints([pins[v] for v in vertices_pinned], "B")
    msg.contact_count = state.contacts.count
    if drag is None:
        msg.drag_vertex = -1
    else:
        msg.drag_vertex = int(drag[0])
        msg.drag_target = [float(c) for c in drag[1]]
    msg.parameters = parameters_message(material, settings)
    return msg


def session_state(session, index: int, forces: ForceBreakdown | None, session_id: str):
    """The ExperimentState of experiment `index` of a scene.session.Session now: what the
    simulation node publishes, and a headless run's recording holds."""
    sim = session.sim
    experiment = sim.experiments[index]
    control = sim.control(index)
    drag = None if control.drag_vertex < 0 else (control.drag_vertex, control.drag_target)
    return state_message(
        name=experiment.name,
        index=index,
        state=experiment.state,
        report=session.reports[index],
        forces=forces,
        paused=session.paused,
        material=experiment.material,
        settings=sim.settings,
        pins=sim.pins,
        drag=drag,
        interaction_count=session.interaction_count,
        session=session_id,
    )


def session_topology(session, session_id: str) -> MeshTopology:
    """The MeshTopology of a scene.session.Session's scene."""
    sim = session.sim
    return topology_message(
        scene=session.spec.name,
        model=sim.model,
        total_mass=sim.settings.total_mass,
        experiments=[e.name for e in sim.experiments],
        spacing=session.spec.spacing,
        bounds=sim.bounds,
        when=session.time,
        session=session_id,
    )


def topology_message(
    *,
    scene: str,
    model,
    total_mass: float,
    experiments: list[str],
    spacing,
    bounds,
    when: float = 0.0,
    session: str,
) -> MeshTopology:
    msg = MeshTopology(session=session)
    msg.header.stamp = stamp(when)
    msg.header.frame_id = "world"
    msg.scene, msg.mesh_source = scene, model.source
    msg.vertex_count = model.vertex_count
    msg.triangles = uints(model.triangles)
    msg.rest_positions = floats(model.rest_positions)
    msg.edges = uints(model.edges)
    msg.vertex_masses = floats(model.masses(total_mass))
    msg.color = [float(c) for c in model.color]
    msg.experiments = list(experiments)
    msg.experiment_offsets = [float(c) for c in spacing]
    if bounds is not None:
        msg.world_min, msg.world_max = list(bounds.lower), list(bounds.upper)
    return msg


def colliders_message(colliders, when: float, session: str) -> ColliderArray:
    msg = ColliderArray(session=session)
    msg.header.stamp = stamp(when)
    msg.header.frame_id = "world"
    for c in colliders:
        sphere = isinstance(c, Sphere)
        msg.colliders.append(
            Collider(
                name=c.name,
                shape=Collider.SHAPE_SPHERE if sphere else Collider.SHAPE_CUBE,
                enabled=c.enabled,
                center=list(c.center),
                size=c.radius if sphere else c.half_size,
            )
        )
    return msg


def colliders_from_message(msg: ColliderArray) -> list:
    out = []
    for c in msg.colliders:
        if c.shape == Collider.SHAPE_SPHERE:
            out.append(Sphere(c.name, tuple(c.center), c.size, c.enabled))
        else:
            out.append(Cube(c.name, tuple(c.center), c.size, c.enabled))
    return out


def interaction_message(record: InteractionRecord, session: str) -> Interaction:
    """The Interaction message of a request the session carried out."""
    msg = Interaction(
        session=session,
        kind=record.kind,
        sequence=record.sequence,
        frame=record.frame,
        experiment=record.experiment,
        vertex=record.vertex,
        dof_mask=record.dof_mask,
        point=[float(c) for c in record.point],
        stiffness=record.stiffness,
        name=record.name,
        value=record.value,
    )
    msg.header.stamp = stamp(record.time)
    msg.header.frame_id = "world"
    return msg


def interaction_from_message(msg: Interaction) -> InteractionRecord:
    """The inverse of interaction_message (what a re-simulation replays)."""
    from ..scene.session import Interaction as InteractionRecord

    return InteractionRecord(
        msg.kind,
        msg.sequence,
        msg.frame,
        msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec,
        msg.experiment,
        msg.vertex,
        msg.dof_mask,
        tuple(msg.point),
        msg.stiffness,
        msg.name,
        msg.value,
    )


def state_from_message(msg: ExperimentState, vertex_count: int) -> State:
    """A core State from a received ExperimentState (float32 precision, no contacts); the
    session checks that it can be run (scene/session.py)."""
    if len(msg.positions) != 3 * vertex_count or len(msg.velocities) != 3 * vertex_count:
        raise ControlError(
            f"experiment {msg.experiment!r}: state has {len(msg.positions)} "
            f"position and {len(msg.velocities)} velocity values; the mesh needs "
            f"{3 * vertex_count} of each"
        )
    x = vertices(msg.positions)
    v = vertices(msg.velocities)
    return State(
        x,
        v,
        float(msg.sim_time),
        float(msg.time_step) or float(msg.requested_time_step),
        frame=int(msg.frame),
    )

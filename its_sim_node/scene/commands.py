"""What the node does to a Simulation for each request, without ROS, so that `its resim` can
do exactly the same with a recording's interactions."""

from __future__ import annotations

import dataclasses
import math
import pathlib

from ..errors import ControlError, ParameterError
from ..physics import Settings, Simulation, load_mesh
from ..physics.mesh import MESH_SUFFIXES, rotation_from_degrees
from .spec import SceneSpec, build_simulation, load_scene

FORCE_MODES = ("auto", "always", "never")


@dataclasses.dataclass(frozen=True)
class ParameterPlan:
    """A validated change: the settings, materials and colliders after it, and node options."""

    settings: Settings
    materials: tuple
    colliders: tuple
    node: dict


def plan_parameters(sim: Simulation, values: dict) -> ParameterPlan:
    """Validate a set of parameter changes {name: value} as a whole; raise ParameterError,
    ControlError or ValueError naming the first bad one. Nothing is changed."""
    settings_changes, node_changes = {}, {}
    material_changes = [dict() for _ in sim.experiments]
    collider_changes: dict[str, dict] = {}
    names = [e.name for e in sim.experiments]
    collider_names = [c.name for c in sim.colliders]
    settings_fields = {f.name for f in dataclasses.fields(Settings)}
    for name, value in values.items():
        value = list(value) if isinstance(value, (list, tuple)) else value
        parts = name.split(".")
        if name in settings_fields:
            settings_changes[name] = tuple(value) if isinstance(value, list) else value
        elif parts[0] == "experiments" and len(parts) == 3 and parts[1] in names:
            material_changes[names.index(parts[1])][parts[2]] = value
        elif parts[0] == "colliders" and len(parts) == 3 and parts[1] in collider_names:
            collider_changes.setdefault(parts[1], {})[parts[2]] = (
                tuple(value) if isinstance(value, list) else value
            )
        elif name == "forces":
            if value not in FORCE_MODES:
                raise ValueError(f"forces = {value!r}; allowed: {', '.join(FORCE_MODES)}")
            node_changes[name] = value
        elif name in ("real_time", "duration", "real_time_factor"):
            if name != "real_time" and (not math.isfinite(value) or value < 0):
                raise ValueError(f"{name} = {value}; must be finite and >= 0")
            node_changes[name] = value
        else:
            raise ValueError(f"parameter {name!r} cannot be set")
    settings = dataclasses.replace(sim.settings, **settings_changes)
    materials = tuple(
        dataclasses.replace(e.material, **c) for e, c in zip(sim.experiments, material_changes)
    )
    colliders = tuple(
        dataclasses.replace(c, **collider_changes.get(c.name, {})) for c in sim.colliders
    )
    return ParameterPlan(settings, materials, colliders, node_changes)


def apply_parameters(sim: Simulation, plan: ParameterPlan) -> bool:
    """Apply a validated plan between two frames; True when the colliders changed."""
    sim.settings = plan.settings
    for experiment, material in zip(sim.experiments, plan.materials):
        experiment.material = material
    changed = plan.colliders != sim.colliders
    sim.colliders = plan.colliders
    return changed


def load(current: SceneSpec, path: str) -> tuple[SceneSpec, Simulation]:
    """A scene file, or a mesh file put into the current scene's experiments (its rotation,
    translation and the pins that still exist are kept)."""
    if pathlib.Path(path).suffix.lower() in MESH_SUFFIXES:
        mesh = load_mesh(path)
        m = current.mesh
        mesh = mesh.transformed(rotation=rotation_from_degrees(m.rotate), translation=m.translate)
        spec = dataclasses.replace(
            current, pins=tuple(p for p in current.pins if p.vertex < mesh.vertex_count)
        )
        return spec, build_simulation(spec, mesh)
    spec = load_scene(path)
    return spec, build_simulation(spec)


def grab_or_move(sim: Simulation, vertex: int, target, experiment, stiffness) -> str:
    """The drag service: grab, or move the target when the same vertex is held already.
    Returns the interaction kind (drag_start or drag_move)."""
    if (
        sim.drag is not None
        and sim.drag[0] == vertex
        and (stiffness is None or stiffness == sim.drag[1])
    ):
        sim.move_drag(target, experiment=experiment)
        return "drag_move"
    sim.grab(vertex, target, experiment=experiment, stiffness=stiffness)
    return "drag_start"


__all__ = [
    "ControlError",
    "ParameterError",
    "ParameterPlan",
    "apply_parameters",
    "grab_or_move",
    "load",
    "plan_parameters",
]

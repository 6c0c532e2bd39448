"""The parameters of a running scene by name, as a user and ROS see them.

Names: every `Settings` field and run option at the top level (`time_step`, `real_time`),
`experiments.<experiment>.<Material field>`, `colliders.<collider>.<field>`. Each has its Spec
(unit, range, help) from the dataclass it belongs to; `entries` walks them once for everyone
(the node's declarations and re-synchronisation, `its get`), `template` gives the same list
with placeholders for the README and `its parameters`, and `plan` validates a change as a
whole before `apply` carries it out between two frames.
"""

from __future__ import annotations

import dataclasses

from typing import TYPE_CHECKING

from ..errors import ParameterError
from ..physics.model import Cube, Material, Settings, Sphere
from ..physics.parameters import Spec, specs
from .options import RunOptions

if TYPE_CHECKING:  # the step's modules load the compiled kernels: `its parameters` needs none
    from ..physics.simulation import Simulation


@dataclasses.dataclass(frozen=True)
class Entry:
    """One parameter: its name, present value and Spec."""

    name: str
    value: object
    spec: Spec


def entries(sim: Simulation, options: RunOptions) -> list[Entry]:
    """Every parameter of the running scene with its value, in a stable order."""
    out = [Entry(n, getattr(options, n), s) for n, s in specs(RunOptions).items()]
    out += [Entry(n, getattr(sim.settings, n), s) for n, s in specs(Settings).items()]
    for e in sim.experiments:
        out += [
            Entry(f"experiments.{e.name}.{n}", getattr(e.material, n), s)
            for n, s in specs(Material).items()
        ]
    for c in sim.colliders:
        out += [
            Entry(f"colliders.{c.name}.{n}", getattr(c, n), s) for n, s in specs(type(c)).items()
        ]
    return out


def template() -> list[tuple[str, Spec]]:
    """Every parameter name a scene can have, with <experiment> and <collider> placeholders."""
    out = [(n, s) for n, s in specs(RunOptions).items()]
    out += [(n, s) for n, s in specs(Settings).items()]
    out += [(f"experiments.<experiment>.{n}", s) for n, s in specs(Material).items()]
    seen = set()
    for shape in (Sphere, Cube):
        for n, s in specs(shape).items():
            if n not in seen:
                seen.add(n)
                shown = {"radius": "radius (sphere)", "half_size": "half_size (cube)"}.get(n, n)
                out.append((f"colliders.<collider>.{shown}", s))
    return out


@dataclasses.dataclass(frozen=True)
class Plan:
    """A validated change: the settings, materials, colliders and run options after it."""

    settings: Settings
    materials: tuple
    colliders: tuple
    options: RunOptions


def plan(sim: Simulation, options: RunOptions, values: dict) -> Plan:
    """Validate a set of changes {name: value} as a whole; ParameterError names the first bad
    one, or an unknown or read-only name with what exists. Nothing is changed."""
    settings_changes, option_changes = {}, {}
    material_changes = [dict() for _ in sim.experiments]
    collider_changes: dict[str, dict] = {}
    names = [e.name for e in sim.experiments]
    colliders = {c.name: c for c in sim.colliders}
    settings_specs, option_specs = specs(Settings), specs(RunOptions)
    for name, value in values.items():
        parts = name.split(".")
        if name in settings_specs:
            settings_changes[name] = value
        elif name in option_specs:
            if option_specs[name].read_only:
                raise ParameterError(f"{name} is read-only: it is fixed when the node starts")
            option_changes[name] = value
        elif parts[0] == "experiments" and len(parts) == 3 and parts[1] in names:
            _known(name, parts[2], specs(Material))
            material_changes[names.index(parts[1])][parts[2]] = value
        elif parts[0] == "colliders" and len(parts) == 3 and parts[1] in colliders:
            _known(name, parts[2], specs(type(colliders[parts[1]])))
            collider_changes.setdefault(parts[1], {})[parts[2]] = value
        else:
            raise ParameterError(
                f"unknown parameter {name!r}; `its parameters` lists the names, "
                f"`its get` the running scene's"
            )
    # each dataclass validates its fields (and their combination) when it is made
    return Plan(
        dataclasses.replace(sim.settings, **settings_changes),
        tuple(
            dataclasses.replace(e.material, **c) for e, c in zip(sim.experiments, material_changes)
        ),
        tuple(dataclasses.replace(c, **collider_changes.get(c.name, {})) for c in sim.colliders),
        dataclasses.replace(options, **option_changes),
    )


def _known(name: str, field: str, allowed: dict[str, Spec]) -> None:
    if field not in allowed:
        raise ParameterError(f"unknown parameter {name!r}; allowed fields: {', '.join(allowed)}")


def apply(sim: Simulation, plan: Plan) -> bool:
    """Carry out a validated plan between two frames through the Simulation's checked setters,
    each given the fields the plan changes; True when the colliders changed. (The run options
    are the caller's to take from the plan.)"""
    if changes := _changed(sim.settings, plan.settings):
        sim.set_settings(**changes)
    for index, material in enumerate(plan.materials):
        if changes := _changed(sim.experiments[index].material, material):
            sim.set_material(index, **changes)
    if [c.name for c in plan.colliders] != [c.name for c in sim.colliders]:
        raise ParameterError("a parameter change cannot add, remove or rename colliders")
    moved = False
    for old, new in zip(sim.colliders, plan.colliders):
        if changes := _changed(old, new):
            sim.set_collider(old.name, **changes)
            moved = True
    return moved


def _changed(old, new) -> dict:
    """The fields of dataclass `new` whose values differ from `old`'s."""
    return {
        f.name: getattr(new, f.name)
        for f in dataclasses.fields(new)
        if getattr(new, f.name) != getattr(old, f.name)
    }

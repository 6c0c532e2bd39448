"""The ITS thin-shell physics core: plain numpy/scipy, no ROS, MCAP or Rerun.

from its_sim_node.physics import generators, Simulation, Material, Settings
sim = Simulation(generators.sheet(1.0, 1.0, columns=11),
                 {"stiff": Material(bending_stiffness=10.0)}, Settings())
sim.pin(0); sim.pin(10)
for _ in range(60):
    sim.step()

The names below are imported when first used (PEP 562), so that importing one light module of
the package (the parameter specs a command line reads, say) does not load numba and compile-
cache lookups for the whole step.
"""

import importlib

from ..errors import ControlError, MeshError, ParameterError

_HOMES = {
    "Evaluation": "evaluation",
    "GENERATORS": "generators",
    "Mesh": "mesh",
    "load_mesh": "mesh",
    "Bounds": "model",
    "Cube": "model",
    "Material": "model",
    "Model": "model",
    "Settings": "model",
    "Sphere": "model",
    "Simulation": "simulation",
    "Snapshot": "simulation",
    "Control": "state",
    "Environment": "state",
    "ForceBreakdown": "state",
    "PhaseTimer": "state",
    "State": "state",
    "StepReport": "state",
}

__all__ = [
    "Bounds",
    "Control",
    "ControlError",
    "Cube",
    "Environment",
    "Evaluation",
    "ForceBreakdown",
    "GENERATORS",
    "Material",
    "Mesh",
    "MeshError",
    "Model",
    "ParameterError",
    "PhaseTimer",
    "Settings",
    "Simulation",
    "Snapshot",
    "Sphere",
    "State",
    "StepReport",
    "load_mesh",
]


def __getattr__(name: str):
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{home}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__

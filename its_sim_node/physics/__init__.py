"""The ITS thin-shell physics core: plain numpy/scipy, no ROS, MCAP or Rerun.

from its_sim_node.physics import generators, Simulation, Material, Settings
sim = Simulation(generators.sheet(1.0, 1.0, columns=11),
                 {"stiff": Material(bending_stiffness=10.0)}, Settings())
sim.pin(0); sim.pin(10)
for _ in range(60):
    sim.step()
"""

from .generators import GENERATORS
from .integrator import Control, Environment, ForceBreakdown, State, StepReport
from .mesh import Mesh, MeshError, load_mesh
from .model import Bounds, Cube, Material, Model, ParameterError, Settings, Sphere
from .simulation import ControlError, Simulation, Snapshot

__all__ = [
    "GENERATORS",
    "Bounds",
    "Control",
    "ControlError",
    "Cube",
    "Environment",
    "ForceBreakdown",
    "Material",
    "Mesh",
    "MeshError",
    "Model",
    "ParameterError",
    "Settings",
    "Simulation",
    "Snapshot",
    "Sphere",
    "State",
    "StepReport",
    "load_mesh",
]

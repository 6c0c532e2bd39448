"""The ITS thin-shell physics core: plain numpy/scipy, no ROS, MCAP or Rerun.

from its_sim_node.physics import generators, Simulation, Material, Settings
sim = Simulation(generators.sheet(1.0, 1.0, columns=11),
                 {"stiff": Material(bending_stiffness=10.0)}, Settings())
sim.pin(0); sim.pin(10)
for _ in range(60):
    sim.step()
"""

from ..errors import ControlError, MeshError, ParameterError
from .evaluation import Evaluation
from .generators import GENERATORS
from .mesh import Mesh, load_mesh
from .model import Bounds, Cube, Material, Model, Settings, Sphere
from .simulation import Simulation, Snapshot
from .state import Control, Environment, ForceBreakdown, PhaseTimer, State, StepReport

__all__ = [
    "GENERATORS",
    "Bounds",
    "Control",
    "ControlError",
    "Cube",
    "Environment",
    "Evaluation",
    "ForceBreakdown",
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

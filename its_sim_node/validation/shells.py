"""The shell obstacle course (MacNeal & Harder 1985; Belytschko et al. 1985): the Scordelis-Lo
roof, the pinched cylinder with end diaphragms and the pinched hemisphere with an 18-degree hole,
each against its published reference, on three refinements, for each membrane model.

Each shell is meshed whole (no symmetry planes: Discrete Shells' hinges cannot mirror across
one) on a grid of alternating diagonals, and solved statically by Newton's method with the
model's own forces and stiffness (`statics.equilibrium`). The references are linear, so the loads
are applied scaled by LINEAR (small enough that geometric nonlinearity is below 1e-4 of the
answer) and the displacement divided by it. Bending: Discrete Shells with k_b from the plate's D
on each mesh (`statics.plate_bending_stiffness`). Membranes: `stvk` (St. Venant-Kirchhoff
triangles of E, nu and t), `discrete_shells` (the paper's edge-length and area energies of the
same constants, terms/discrete_shells_membrane.py) and `spring` (an edge spring of k = sqrt(3)/2
E t, the spring network whose equilateral patch has the plate's E t, with the implied nu = 1/3
springs always have).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from its_sim_node.errors import SolverError
from its_sim_node.physics import Material, Model, Settings, generators, terms
from its_sim_node.physics.mesh import Mesh
from its_sim_node.physics.statics import equilibrium

LINEAR = 1e-3  # load scale of the linear solve
MODELS = ("stvk", "discrete_shells", "spring")


@dataclasses.dataclass(frozen=True)
class Problem:
    """A shell, loaded and held: model, material constants, the held directions (n, 3), loads
    (n, 3) [N] (self-weight included), and the measure (positions -> the displacement the
    reference gives)."""

    name: str
    model: Model
    young_modulus: float
    poisson_ratio: float
    thickness: float
    held: np.ndarray
    loads: np.ndarray
    measure: object
    reference: float


def grid(rows: int, columns: int) -> np.ndarray:
    """Triangles of a rows x columns vertex grid (vertex i * columns + j) closed around, the
    last column joined to the first (columns even), each cell split along the diagonal that
    alternates with the cell's parity (generators' "alternate", there for open grids only)."""
    triangles = []
    for i in range(rows - 1):
        for j in range(columns):
            a, b = i * columns + j, i * columns + (j + 1) % columns
            c, d = a + columns, b + columns
            if (i + j) % 2 == 0:
                triangles += [(a, b, d), (a, d, c)]
            else:
                triangles += [(a, b, c), (b, d, c)]
    return np.array(triangles, np.int64)


def roof(n: int) -> Problem:
    """Scordelis-Lo: R = 25, L = 50, 80-degree arc, t = 0.25, E = 4.32e8, nu = 0, self-weight
    90 per area, rigid diaphragms at both ends (u_y = u_z = 0 there), free straight edges.
    Reference: the vertical displacement at the middle of a free edge, 0.3024 (MacNeal &
    Harder). n cells each way (even)."""
    radius, length, half = 25.0, 50.0, math.radians(40.0)
    mesh = generators.cylindrical_panel(radius, length, 80.0, along=n + 1, across=n + 1)
    positions = np.array(mesh.positions)
    model = Model.build(mesh)
    held = np.zeros((model.vertex_count, 3), bool)
    ends = np.isclose(positions[:, 0], 0) | np.isclose(positions[:, 0], length)
    held[ends, 1:] = True
    held[np.isclose(positions[:, 0], length / 2), 0] = True  # the symmetry plane: no rigid slide
    area = float(model.triangle_area.sum())
    edge = np.flatnonzero(
        np.isclose(positions[:, 0], length / 2)
        & np.isclose(np.abs(positions[:, 1]), radius * math.sin(half))
    )

    def measure(shape):
        return float(-(shape[edge, 2] - positions[edge, 2]).mean())

    loads = np.zeros_like(positions)
    loads[:, 2] = -90.0 * area * model.mass_fraction  # self-weight, lumped by area as masses are

    return Problem("Scordelis-Lo roof", model, 4.32e8, 0.0, 0.25, held, loads, measure, 0.3024)


def pinched_cylinder(n: int) -> Problem:
    """R = 300, L = 600, t = 3, E = 3e6, nu = 0.3, rigid diaphragms at both ends, two opposite
    radial loads P = 1 at mid-length. Reference: the displacement under a load, 1.8248e-5
    (MacNeal & Harder). n cells on an octant: 4n around, 2n along."""
    radius, length = 300.0, 600.0
    around = 4 * n
    x, phi = np.meshgrid(
        np.linspace(-length / 2, length / 2, 2 * n + 1),
        np.arange(around) * 2 * math.pi / around,
        indexing="ij",
    )
    positions = np.stack([x, radius * np.sin(phi), radius * np.cos(phi)], -1).reshape(-1, 3)
    model = Model.build(Mesh(positions, grid(2 * n + 1, around)))
    held = np.zeros((model.vertex_count, 3), bool)
    held[np.isclose(np.abs(positions[:, 0]), length / 2), 1:] = True
    held[np.isclose(positions[:, 0], 0.0), 0] = True  # the mid-length symmetry plane
    top = n * around  # the middle ring, phi = 0
    bottom = top + around // 2
    loads = np.zeros_like(positions)
    loads[top, 2], loads[bottom, 2] = -1.0, 1.0

    def measure(shape):
        return (
            float(-(shape[top, 2] - positions[top, 2]) + (shape[bottom, 2] - positions[bottom, 2]))
            / 2
        )

    return Problem("pinched cylinder", model, 3e6, 0.3, 3.0, held, loads, measure, 1.8248e-5)


def pinched_hemisphere(n: int) -> Problem:
    """R = 10, t = 0.04, E = 6.825e7, nu = 0.3, an 18-degree hole at the top, free edges, four
    radial loads P = 2 at the equator 90 degrees apart, alternately out and in. Reference: the
    radial displacement under a load, 0.0924 (MacNeal & Harder). n cells from the hole to the
    equator, 4n around (n even); the six rigid motions held at the hole by directions the
    loads' symmetry leaves still."""
    radius = 10.0
    around = 4 * n
    theta, phi = np.meshgrid(
        np.linspace(math.radians(18.0), math.pi / 2, n + 1),
        np.arange(around) * 2 * math.pi / around,
        indexing="ij",
    )
    positions = radius * np.stack(
        [np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1
    ).reshape(-1, 3)
    model = Model.build(Mesh(positions, grid(n + 1, around)))
    quarter = around // 4
    equator = n * around + np.arange(4) * quarter  # phi = 0, 90, 180, 270
    outward = positions[equator] / radius
    loads = np.zeros_like(positions)
    loads[equator] = 2.0 * outward * np.array([1, -1, 1, -1])[:, None]
    held = np.zeros((model.vertex_count, 3), bool)
    held[[0, 2 * quarter], 1] = True  # on the xz plane: u_y = 0
    held[quarter, 0] = True  # on the yz plane: u_x = 0
    held[[quarter // 2, quarter + quarter // 2, 2 * quarter + quarter // 2], 2] = True  # 45 deg

    def measure(shape):
        radial = np.einsum("ij,ij->i", shape[equator] - positions[equator], outward)
        return float(np.mean(np.abs(radial)))

    return Problem("pinched hemisphere", model, 6.825e7, 0.3, 0.04, held, loads, measure, 0.0924)


SHELLS = {
    "roof": (roof, (8, 16, 32, 64, 128)),
    "cylinder": (pinched_cylinder, (8, 16, 32, 64)),
    "hemisphere": (pinched_hemisphere, (8, 16, 32, 64)),
}


def material(problem: Problem, membrane: str, bending: str = "discrete_shells") -> Material:
    """The problem's material for a membrane and a bending model, bending from the plate on its
    mesh as the term makes it (terms' plate_stiffness: Discrete Shells' k_b calibrated on the
    mesh, shape_operator's the plate's D itself), as a scene of the plate's constants does."""
    base = Material(
        membrane_model=membrane,
        young_modulus=problem.young_modulus,
        poisson_ratio=problem.poisson_ratio,
        thickness=problem.thickness,
        membrane_damping=0.0,
        bending_damping=0.0,
        bending_model=bending,
    )
    k_b = terms.module(terms.BENDINGS, bending).plate_stiffness(problem.model, base)
    return dataclasses.replace(
        base,
        membrane_stiffness=math.sqrt(3.0) / 2.0 * problem.young_modulus * problem.thickness,
        bending_stiffness=k_b,
    )


@dataclasses.dataclass(frozen=True)
class Result:
    shell: str
    n: int
    membrane: str
    vertices: int
    displacement: float  # what the reference gives [m], or nan if Newton failed
    ratio: float  # displacement / reference
    newton: int  # Newton iterations
    seconds: float
    failure: str = ""


def solve(shell: str, n: int, membrane: str, bending: str = "discrete_shells") -> Result:
    """One shell at one refinement with one membrane and one bending model."""
    build, _ = SHELLS[shell]
    return solve_problem(build(n), membrane, bending, shell, n)


def solve_problem(
    problem: Problem, membrane: str, bending: str, label: str = "", n: int = 0
) -> Result:
    """A problem's linear static answer (its measure of the displacement under LINEAR times
    its loads, divided by LINEAR) with one membrane and one bending model."""
    settings = Settings(gravity=(0.0, 0.0, 0.0))
    start = time.perf_counter()
    vertices = problem.model.vertex_count
    try:
        result = equilibrium(
            problem.model,
            material(problem, membrane, bending),
            settings,
            np.zeros(0, np.int64),
            held=problem.held,
            loads=LINEAR * problem.loads,
            tolerance=1e-10,
            max_iterations=50,
        )
    except SolverError as error:
        seconds = time.perf_counter() - start
        return Result(label, n, membrane, vertices, math.nan, math.nan, 0, seconds, str(error))
    displacement = problem.measure(result.positions) / LINEAR
    return Result(
        label,
        n,
        membrane,
        vertices,
        displacement,
        displacement / problem.reference,
        result.iterations,
        time.perf_counter() - start,
    )

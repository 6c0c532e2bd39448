"""The static model of a mesh and the parameters it is stepped with.

`Model` is built once per mesh and frozen: rest geometry, topology, mass distribution, bending
weights and the sparse matrix pattern. `Material` holds one experiment's constants, `Settings`
the globals every experiment shares, `Sphere`/`Cube` the colliders and `Bounds` the world box.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError
from .terms.registry import BENDINGS, DEFAULT_BENDING, DEFAULT_MEMBRANE, MEMBRANES
from .geometry import hinge_geometry
from .mesh import Mesh, Topology, frozen, triangle_areas
from .mesh import validate as validate_mesh
from .parameters import parameter, validate

if TYPE_CHECKING:  # the solver loads the compiled kernels: only a built Model needs them
    from .solver import BlockPattern

BENDING_MODELS = tuple(BENDINGS)
MEMBRANE_MODELS = tuple(MEMBRANES)
INTEGRATORS = ("implicit", "explicit", "bdf2")  # integrator.INTEGRATORS: one object each
PRECONDITIONERS = ("auto", "block_jacobi", "multigrid")
STIFFNESS_LIMIT = 1e11  # [N/m] beyond it float64 rounding of a stretch outweighs any load
DAMPING_LIMIT = 1e9  # [N s/m]


@dataclasses.dataclass(frozen=True)
class Material:
    """One experiment's material constants (units, ranges and help: each field's Spec)."""

    membrane_stiffness: float = parameter(
        1.0e4,
        "spring model: spring constant of every edge",
        unit="N/m",
        minimum=0.0,
        maximum=STIFFNESS_LIMIT,
    )
    membrane_damping: float = parameter(
        1.0,
        "spring model: damping of every edge along its direction [N s/m]; discrete_shells and "
        "stvk: the Rayleigh time beta [s], damping beta times the stiffness times the velocity",
        minimum=0.0,
        maximum=DAMPING_LIMIT,
    )
    bending_stiffness: float = parameter(
        1.0,
        "spring model: k_b of the opposite-vertex springs, scaled per hinge by |e|/h_e [N/m]; "
        "discrete_shells: k_b of E = k_b (theta - theta0)^2 |e|/h_e [N m]; shape_operator: the "
        "plate's D [N m]",
        minimum=0.0,
        maximum=STIFFNESS_LIMIT,
    )
    bending_damping: float = parameter(
        0.01,
        "bending damping: spring model [N s/m], discrete_shells and shape_operator [N m s]",
        minimum=0.0,
        maximum=DAMPING_LIMIT,
    )
    bending_model: str = parameter(
        DEFAULT_BENDING,
        "spring (the thesis, Fig. 3), discrete_shells (Grinspun et al. 2003) or shape_operator "
        "(the plate's bending energy with poisson_ratio on Morley's triangle; the default where "
        "a scene gives young_modulus, poisson_ratio or thickness instead of bending_stiffness)",
        choices=BENDING_MODELS,
    )
    membrane_model: str = parameter(
        DEFAULT_MEMBRANE,
        "spring (the thesis: a spring on every edge, membrane_stiffness), discrete_shells "
        "(Grinspun et al. 2003: edge-length and triangle-area energies) or stvk (St. "
        "Venant-Kirchhoff triangles); the last two from young_modulus, poisson_ratio, thickness",
        choices=MEMBRANE_MODELS,
    )
    young_modulus: float = parameter(
        1.0e7, "stvk: Young's modulus E", unit="Pa", above=0.0, maximum=1e13
    )
    poisson_ratio: float = parameter(
        0.3,
        "stvk and shape_operator: Poisson's ratio nu (plane stress)",
        unit="1",
        minimum=-0.99,
        maximum=0.5,
    )
    thickness: float = parameter(
        1.0e-3, "stvk: shell thickness t", unit="m", above=0.0, maximum=1e3
    )

    def __post_init__(self):
        validate(self)

    @property
    def has_bending(self) -> bool:
        return self.bending_stiffness > 0 or self.bending_damping > 0

    @property
    def lame(self) -> tuple[float, float]:
        """(mu t, lambda t) of the plane-stress St. Venant-Kirchhoff membrane [N/m]:
        mu = E / (2 (1 + nu)), lambda = E nu / (1 - nu^2)."""
        e, nu, t = self.young_modulus, self.poisson_ratio, self.thickness
        return e * t / (2.0 * (1.0 + nu)), e * t * nu / (1.0 - nu * nu)

    @property
    def plate_rigidity(self) -> float:
        """D = E t^3 / (12 (1 - nu^2)) [N m], the bending stiffness of a plate of the
        membrane's constants."""
        nu = self.poisson_ratio
        return self.young_modulus * self.thickness**3 / (12.0 * (1.0 - nu * nu))


@dataclasses.dataclass(frozen=True)
class Settings:
    """Globals shared by every experiment of a scene (units, ranges and help: each field's Spec).

    The adaptive step (thesis 4.1.4): a step whose largest vertex position change exceeds
    max_position_change or velocity change exceeds max_velocity_change is retried with half
    the step, down to min_time_step; after a success the step grows by step_growth toward
    time_step. The CG tolerance's default is chosen by what it costs in accuracy
    (docs/benchmarks/accuracy.md, "CG's tolerance").
    """

    gravity: tuple[float, float, float] = parameter(
        (0.0, 0.0, -9.81), "gravitational acceleration, world frame", unit="m/s^2", maximum=1e3
    )
    time_step: float = parameter(
        1.0 / 60.0,
        "requested time step, the simulated time of one frame",
        unit="s",
        above=0.0,
        maximum=1.0,
    )
    total_mass: float = parameter(
        1.0,
        "mass of the whole mesh, lumped to vertices by area",
        unit="kg",
        above=0.0,
        maximum=1e8,
    )
    integrator: str = parameter(
        "implicit",
        "implicit (backward Euler, Baraff-Witkin: damps motion), bdf2 (second-order backward"
        " differentiation, the same cost a step: keeps motion) or explicit (forward Euler)",
        choices=INTEGRATORS,
    )
    adaptive: bool = parameter(True, "halve the step on large changes and regrow it (4.1.4)")
    min_time_step: float = parameter(
        1.0e-6, "floor of the adaptive step (at most time_step)", unit="s", above=0.0, maximum=1.0
    )
    max_position_change: float = parameter(
        0.1,
        "largest vertex position change of an accepted step",
        unit="m",
        above=0.0,
        maximum=1e3,
    )
    max_velocity_change: float = parameter(
        5.0,
        "largest free vertex velocity change of an accepted step",
        unit="m/s",
        above=0.0,
        maximum=1e5,
    )
    step_growth: float = parameter(
        1.05,
        "factor by which the step regrows after an accepted step",
        unit="1",
        minimum=1.0,
        maximum=10.0,
    )
    cg_tolerance: float = parameter(
        1.0e-2,
        "relative residual at which CG stops (bdf2: at most 0.03, a looser one feeds it energy)",
        unit="1",
        above=0.0,
        maximum=1.0,
    )
    cg_max_iterations: int = parameter(
        500, "CG iteration limit per solve", minimum=1, maximum=100_000
    )
    preconditioner: str = parameter(
        "auto",
        "CG's preconditioner: block_jacobi, multigrid (aggregation, for large stiff systems) "
        "or auto (multigrid where it is the faster, see docs/physics.md)",
        choices=PRECONDITIONERS,
    )
    clamp_compression: bool = parameter(
        True,
        "clamp spring Jacobians and the stvk geometric stiffness under compression (keeps A "
        "positive definite)",
    )
    contact_release_force: float = parameter(
        0.0,
        "force pulling a vertex off a surface that releases it (4.1.3)",
        unit="N",
        minimum=0.0,
        maximum=1e6,
    )
    drag_stiffness: float = parameter(
        50.0,
        "default spring constant of the drag spring",
        unit="N/m",
        above=0.0,
        maximum=STIFFNESS_LIMIT,
    )

    def __post_init__(self):
        validate(self)
        if self.min_time_step > self.time_step:
            raise ParameterError(
                f"min_time_step = {self.min_time_step:g} s; must not exceed "
                f"time_step = {self.time_step:g} s"
            )


WORLD_SIZE = 1e4  # [m] largest coordinate of a collider or bound


@dataclasses.dataclass(frozen=True)
class Sphere:
    """A sphere collider; a disabled collider does nothing."""

    name: str
    center: tuple[float, float, float] = parameter(
        (0.0, 0.0, 0.0), "collider centre", unit="m", maximum=WORLD_SIZE
    )
    radius: float = parameter(1.0, "sphere radius", unit="m", above=0.0, maximum=WORLD_SIZE)
    enabled: bool = parameter(True, "collider takes part in collisions")

    def __post_init__(self):
        validate(self, prefix=f"{self.name}.")


@dataclasses.dataclass(frozen=True)
class Cube:
    """An axis-aligned cube collider; a disabled collider does nothing."""

    name: str
    center: tuple[float, float, float] = parameter(
        (0.0, 0.0, 0.0), "collider centre", unit="m", maximum=WORLD_SIZE
    )
    half_size: float = parameter(
        1.0, "half the cube's edge length", unit="m", above=0.0, maximum=WORLD_SIZE
    )
    enabled: bool = parameter(True, "collider takes part in collisions")

    def __post_init__(self):
        validate(self, prefix=f"{self.name}.")


@dataclasses.dataclass(frozen=True)
class Bounds:
    """The world box: vertices are kept inside lower <= x <= upper (thesis 3.1)."""

    lower: tuple[float, float, float] = parameter(
        (-1.0, -1.0, -1.0), "lower corner of the world box", unit="m", maximum=WORLD_SIZE
    )
    upper: tuple[float, float, float] = parameter(
        (1.0, 1.0, 1.0), "upper corner of the world box", unit="m", maximum=WORLD_SIZE
    )

    def __post_init__(self):
        validate(self, prefix="bounds.")
        if not all(lo < hi for lo, hi in zip(self.lower, self.upper)):
            raise ParameterError(
                f"bounds: lower {list(self.lower)} must be below upper {list(self.upper)} on "
                "every axis"
            )


def rest_gradients(x: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(m, 3, 2) the gradients g_k of every triangle's barycentric coordinates in an
    orthonormal frame of its plane (first axis along its first edge): with D the 2 x 2 matrix
    of its edges from vertex 0 in that frame, g_1 and g_2 are the rows of D^-1 and g_0 = -g_1 -
    g_2, so that F = sum_k x_k g_k^T is the identity map of the plane at rest."""
    p0, p1, p2 = (x[triangles[:, k]] for k in range(3))
    u, w = p1 - p0, p2 - p0
    length = np.linalg.norm(u, axis=1)
    e1 = u / length[:, None]
    normal = np.cross(u, w)
    e2 = np.cross(normal / np.linalg.norm(normal, axis=1)[:, None], e1)
    d = np.zeros((len(triangles), 2, 2))
    d[:, 0, 0] = length
    d[:, 0, 1] = np.einsum("ij,ij->i", w, e1)
    d[:, 1, 1] = np.einsum("ij,ij->i", w, e2)
    inverse = np.linalg.inv(d)
    g = np.empty((len(triangles), 3, 2))
    g[:, 1], g[:, 2] = inverse[:, 0], inverse[:, 1]
    g[:, 0] = -g[:, 1] - g[:, 2]
    return g


@dataclasses.dataclass(frozen=True, eq=False)  # identity equality: holds arrays
class Model:
    """Everything about a mesh that does not change while it is simulated.

    rest_positions: (n, 3) [m]; triangles: (m, 3); color: RGB
    mass_fraction: (n,) share of the total mass lumped at each vertex by area [1]
    edges: (e, 2); edge_rest_length: (e,) [m]
    hinges: (h, 4) [i, j, a, b]; hinge_rest_angle: (h,) [rad]; hinge_weight: (h,) |e|/h_e [1]
        with h_e a third of the mean height of the two triangles (Grinspun et al. 2003)
    hinge_rest_length: (h,) rest distance of a and b, the bending springs' rest length [m]
    triangle_area: (m,) rest areas [m^2]; triangle_gradients: (m, 3, 2) the gradients of each
        triangle's barycentric coordinates in its rest plane [1/m] (F = sum_k x_k g_k^T)
    pattern: the block sparsity pattern of the system matrix
    edge_pattern: its blocks of the mesh's edges alone, the matrix the multigrid smooths
    """

    rest_positions: np.ndarray
    triangles: np.ndarray
    color: tuple[float, float, float]
    source: str
    mass_fraction: np.ndarray
    edges: np.ndarray
    edge_rest_length: np.ndarray
    hinges: np.ndarray
    hinge_rest_angle: np.ndarray
    hinge_weight: np.ndarray
    hinge_rest_length: np.ndarray
    triangle_area: np.ndarray
    triangle_gradients: np.ndarray
    pattern: BlockPattern
    edge_pattern: BlockPattern

    @classmethod
    def build(cls, mesh: Mesh) -> "Model":
        validate_mesh(mesh)
        x, t = np.asarray(mesh.positions, float), np.asarray(mesh.triangles, np.int64)
        topology = Topology.of(mesh)
        area = triangle_areas(x, t)
        vertex_area = np.bincount(t.ravel(), np.repeat(area / 3.0, 3), minlength=len(x))
        edges, hinges = topology.edges, topology.hinges
        edge_rest = np.linalg.norm(x[edges[:, 0]] - x[edges[:, 1]], axis=1)
        i, j, a, b = hinges.T
        e_len = np.linalg.norm(x[j] - x[i], axis=1)
        pair_area = 0.5 * np.linalg.norm(
            np.cross(x[a] - x[i], x[a] - x[j]), axis=1
        ) + 0.5 * np.linalg.norm(np.cross(x[b] - x[i], x[b] - x[j]), axis=1)
        # h_e = (h_1 + h_2) / 6 with h_k = 2 A_k / |e|, so |e| / h_e = 3 |e|^2 / (A_1 + A_2)
        weight = 3.0 * e_len**2 / pair_area
        rest_angle = hinge_geometry(x, hinges).angle if len(hinges) else np.zeros(0)
        from .solver import BlockPattern

        pattern = BlockPattern(len(x), np.concatenate([edges, hinges[:, 2:]]))
        return cls(
            frozen(x),
            frozen(t),
            tuple(mesh.color),
            mesh.source,
            frozen(vertex_area / vertex_area.sum()),
            edges,
            frozen(edge_rest),
            hinges,
            frozen(rest_angle),
            frozen(weight),
            frozen(np.linalg.norm(x[a] - x[b], axis=1)),
            frozen(area),
            frozen(rest_gradients(x, t)),
            pattern,
            BlockPattern(len(x), edges),
        )

    @property
    def vertex_count(self) -> int:
        return len(self.rest_positions)

    @property
    def edge_count(self) -> int:
        return len(self.edges)

    @property
    def hinge_count(self) -> int:
        return len(self.hinges)

    @property
    def triangle_count(self) -> int:
        return len(self.triangles)

    def masses(self, total_mass: float) -> np.ndarray:
        """(n,) vertex masses [kg] for a mesh of total_mass [kg]."""
        return total_mass * self.mass_fraction

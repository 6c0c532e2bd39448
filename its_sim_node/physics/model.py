"""The static model of a mesh and the parameters it is stepped with.

`Model` is built once per mesh and frozen: rest geometry, topology, mass distribution, bending
weights and the sparse matrix pattern. `Material` holds one experiment's constants, `Settings`
the globals every experiment shares, `Sphere`/`Cube` the colliders and `Bounds` the world box.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .forces import hinge_geometry
from .mesh import Mesh, Topology, frozen, triangle_areas, validate
from .system import BlockPattern

BENDING_MODELS = ("spring", "discrete_shells")
INTEGRATORS = ("implicit", "explicit")


class ParameterError(ValueError):
    """A parameter value out of its allowed range; the message names it and the range."""


def _check(name: str, value, *, minimum: float = 0.0, strictly: bool = False, unit: str = ""):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ParameterError(f"{name} = {value!r}; must be a number")
    value = float(value)
    bad = not math.isfinite(value) or value < minimum or (strictly and value == minimum)
    if bad:
        bound = f"> {minimum:g}" if strictly else f">= {minimum:g}"
        raise ParameterError(
            f"{name} = {value:g}{' ' + unit if unit else ''}; must be finite and {bound}"
        )
    return value


def _check_choice(name: str, value, choices) -> str:
    if value not in choices:
        raise ParameterError(f"{name} = {value!r}; allowed: {', '.join(choices)}")
    return value


def _check_vector(name: str, value, unit: str) -> tuple[float, float, float]:
    try:
        vector = tuple(float(c) for c in value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r}; must be three numbers [{unit}]") from None
    if len(vector) != 3 or not all(math.isfinite(c) for c in vector):
        raise ParameterError(f"{name} = {value!r}; must be three finite numbers [{unit}]")
    return vector


@dataclasses.dataclass(frozen=True)
class Material:
    """One experiment's material constants.

    membrane_stiffness: spring constant of every edge [N/m]
    membrane_damping: damping of every edge along its direction [N s/m]
    bending_stiffness: spring model: constant k_b of the opposite-vertex springs, scaled per
        hinge by |e|/h_e [N/m]; discrete_shells: k_b of E = k_b (theta - theta0)^2 |e|/h_e [N m]
    bending_damping: [N s/m] (spring) or [N m s] (discrete_shells)
    bending_model: "spring" (the thesis, Fig. 3) or "discrete_shells" (Grinspun et al. 2003)
    """

    membrane_stiffness: float = 1.0e4
    membrane_damping: float = 1.0
    bending_stiffness: float = 1.0
    bending_damping: float = 0.01
    bending_model: str = "discrete_shells"

    def __post_init__(self):
        for name in (
            "membrane_stiffness",
            "membrane_damping",
            "bending_stiffness",
            "bending_damping",
        ):
            object.__setattr__(self, name, _check(name, getattr(self, name)))
        _check_choice("bending_model", self.bending_model, BENDING_MODELS)

    @property
    def has_bending(self) -> bool:
        return self.bending_stiffness > 0 or self.bending_damping > 0


@dataclasses.dataclass(frozen=True)
class Settings:
    """Globals shared by every experiment of a scene.

    gravity: acceleration [m/s^2]; time_step: the requested step, and the simulated time of
    one frame [s]; total_mass: of the whole mesh [kg]; integrator: "implicit" (backward Euler)
    or "explicit" (forward Euler).
    Adaptive step (thesis 4.1.4): a step whose largest vertex position change exceeds
    max_position_change [m] or velocity change exceeds max_velocity_change [m/s] is retried
    with half the step, down to min_time_step [s]; after a success the step grows by
    step_growth toward time_step.
    cg_tolerance: relative residual at which CG stops [1] (1e-2: on the benchmark sheet at
    41 x 41 and 101 x 101 it moves the trajectory by a few per cent of the time step's own
    error at dt = 1 ms, and takes a third fewer iterations than 1e-3; docs/physics.md);
    cg_max_iterations.
    clamp_compression: clamp spring Jacobians under compression (keeps A positive definite).
    contact_release_force: a contact is released when the force pulling the vertex off the
    surface exceeds this [N] (thesis 4.1.3).
    drag_stiffness: default spring constant of the drag spring [N/m].
    """

    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    time_step: float = 1.0 / 60.0
    total_mass: float = 1.0
    integrator: str = "implicit"
    adaptive: bool = True
    min_time_step: float = 1.0e-6
    max_position_change: float = 0.1
    max_velocity_change: float = 5.0
    step_growth: float = 1.05
    cg_tolerance: float = 1.0e-2
    cg_max_iterations: int = 500
    clamp_compression: bool = True
    contact_release_force: float = 0.0
    drag_stiffness: float = 50.0

    def __post_init__(self):
        object.__setattr__(self, "gravity", _check_vector("gravity", self.gravity, "m/s^2"))
        _check("time_step", self.time_step, strictly=True, unit="s")
        _check("total_mass", self.total_mass, strictly=True, unit="kg")
        _check_choice("integrator", self.integrator, INTEGRATORS)
        _check("min_time_step", self.min_time_step, strictly=True, unit="s")
        if self.min_time_step > self.time_step:
            raise ParameterError(
                f"min_time_step = {self.min_time_step:g} s; must not exceed "
                f"time_step = {self.time_step:g} s"
            )
        _check("max_position_change", self.max_position_change, strictly=True, unit="m")
        _check("max_velocity_change", self.max_velocity_change, strictly=True, unit="m/s")
        _check("step_growth", self.step_growth, minimum=1.0)
        _check("cg_tolerance", self.cg_tolerance, strictly=True)
        if int(self.cg_max_iterations) != self.cg_max_iterations or self.cg_max_iterations < 1:
            raise ParameterError(
                f"cg_max_iterations = {self.cg_max_iterations!r}; must be an integer >= 1"
            )
        _check("contact_release_force", self.contact_release_force, unit="N")
        _check("drag_stiffness", self.drag_stiffness, strictly=True, unit="N/m")
        for name in ("adaptive", "clamp_compression"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"{name} = {getattr(self, name)!r}; must be true or false")


@dataclasses.dataclass(frozen=True)
class Sphere:
    """A sphere collider: centre [m], radius [m]; disabled colliders do nothing."""

    name: str
    center: tuple[float, float, float]
    radius: float
    enabled: bool = True

    def __post_init__(self):
        object.__setattr__(self, "center", _check_vector(f"{self.name}.center", self.center, "m"))
        _check(f"{self.name}.radius", self.radius, strictly=True, unit="m")


@dataclasses.dataclass(frozen=True)
class Cube:
    """An axis-aligned cube collider: centre [m], half_size: half the edge length [m]."""

    name: str
    center: tuple[float, float, float]
    half_size: float
    enabled: bool = True

    def __post_init__(self):
        object.__setattr__(self, "center", _check_vector(f"{self.name}.center", self.center, "m"))
        _check(f"{self.name}.half_size", self.half_size, strictly=True, unit="m")


@dataclasses.dataclass(frozen=True)
class Bounds:
    """The world box [m]: vertices are kept inside lower <= x <= upper (thesis 3.1)."""

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def __post_init__(self):
        lower = _check_vector("bounds.lower", self.lower, "m")
        upper = _check_vector("bounds.upper", self.upper, "m")
        if not all(lo < hi for lo, hi in zip(lower, upper)):
            raise ParameterError(f"bounds: lower {lower} must be below upper {upper} on every axis")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)


@dataclasses.dataclass(frozen=True, eq=False)  # identity equality: holds arrays
class Model:
    """Everything about a mesh that does not change while it is simulated.

    rest_positions: (n, 3) [m]; triangles: (m, 3); color: RGB
    mass_fraction: (n,) share of the total mass lumped at each vertex by area [1]
    edges: (e, 2); edge_rest_length: (e,) [m]
    hinges: (h, 4) [i, j, a, b]; hinge_rest_angle: (h,) [rad]; hinge_weight: (h,) |e|/h_e [1]
        with h_e a third of the mean height of the two triangles (Grinspun et al. 2003)
    hinge_rest_length: (h,) rest distance of a and b, the bending springs' rest length [m]
    pattern: the block sparsity pattern of the system matrix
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
    pattern: BlockPattern

    @classmethod
    def build(cls, mesh: Mesh) -> "Model":
        validate(mesh)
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
            pattern,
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

    def masses(self, total_mass: float) -> np.ndarray:
        """(n,) vertex masses [kg] for a mesh of total_mass [kg]."""
        return total_mass * self.mass_fraction
